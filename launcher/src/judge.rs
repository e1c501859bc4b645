//! Judging a finished run: the scenario's expectations against the run's summary, a pure
//! function of the two (unit-tested without processes).

use crate::summary::Summary;
use scenario::Expectations;

/// What of `e` the run summarised in `s` did not meet, one line each; empty when all held.
pub fn judge(e: &Expectations, s: &Summary) -> Vec<String> {
    let mut out = Vec::new();
    rotors(e, s, &mut out);
    estimation(e, s, &mut out);
    fallback(e, s, &mut out);
    envelope(e, s, &mut out);
    if let Some(want) = e.reached_wayset
        && want != s.reached_wayset
    {
        out.push(format!(
            "expected reached_wayset = {want}, got {}",
            s.reached_wayset
        ));
    }
    if let Some(within) = e.wayset_within_ns {
        let limit = scenario::units::secs(within);
        match s.time_to_wayset_s {
            Some(t) if t <= limit => {}
            Some(t) => out.push(format!(
                "expected the wayset within {limit} s, reached at {t:.3} s"
            )),
            None => out.push(format!(
                "expected the wayset within {limit} s, never reached"
            )),
        }
    }
    if let Some(most) = e.guidance_deadline_misses_at_most {
        let misses = s.guidance_deadline_misses.unwrap_or(0);
        if misses > most {
            out.push(format!(
                "expected at most {most} guidance deadline misses, got {misses}"
            ));
        }
    }
    // Judged on the recording; a run with --no-record has none to judge.
    if e.recording_complete == Some(true) && s.recording.is_some() {
        let gaps = s.recording_gaps.unwrap_or(0);
        if s.recording_complete != Some(true) {
            out.push("expected a complete recording: the recorder did not finish it".into());
        } else if gaps > 0 && !e.gaps_allowed {
            out.push(format!(
                "expected a complete recording: it has {gaps} sequence gaps and no fault drops messages"
            ));
        }
    }
    if let Some(n) = e.restarts
        && s.restarts != n
    {
        out.push(format!("expected {n} process restarts, got {}", s.restarts));
    }
    tracking(e, s, &mut out);
    if s.truth_gaps > 0 {
        out.push(format!(
            "plant/truth had {} gaps at the launcher",
            s.truth_gaps
        ));
    }
    out
}

fn tracking(e: &Expectations, s: &Summary, out: &mut Vec<String>) {
    let t = s.tracking.as_ref();
    let most =
        |want: Option<f64>, got: Option<f64>, what: &str, unit: &str, out: &mut Vec<String>| {
            if let Some(w) = want {
                match got {
                    Some(g) if g <= w => {}
                    Some(g) => out.push(format!(
                        "expected {what} at most {w} {unit}, got {g:.6} {unit}"
                    )),
                    None => out.push(format!(
                        "expected {what} at most {w} {unit}, the run has none"
                    )),
                }
            }
        };
    most(
        e.tracking_rms_at_most_m,
        t.map(|t| t.position_rms_m),
        "the tracking RMS",
        "m",
        out,
    );
    most(
        e.tracking_max_at_most_m,
        t.map(|t| t.position_max_m),
        "the largest tracking error",
        "m",
        out,
    );
    most(
        e.end_altitude_error_at_most_m,
        t.map(|t| t.end_altitude_error_m.abs()),
        "the altitude error at the window's end",
        "m",
        out,
    );
    most(
        e.attitude_error_rms_at_most_rad,
        s.attitude_error_rms_rad,
        "the attitude error RMS",
        "rad",
        out,
    );
    most(
        e.battery_min_at_most_v,
        s.battery_min_v,
        "the lowest battery voltage",
        "V",
        out,
    );
    most(
        e.step_error_at_most_rad,
        s.step_response
            .as_ref()
            .map(|r| r.steady_state_error_rad.abs()),
        "the step's steady-state error",
        "rad",
        out,
    );
    if let Some(least) = e.saturated_ticks_at_least {
        let got = s.saturated_ticks.unwrap_or(0);
        if got < least {
            out.push(format!(
                "expected at least {least} saturated ticks, got {got}"
            ));
        }
    }
}

/// Whether `got` breaks an upper bound `most`: a NaN does (a comparison with NaN is false, so
/// a plain `got > most` would let a run whose figure is NaN pass). A lower bound `least` is
/// `over(least, got)`.
fn over(got: f64, most: f64) -> bool {
    got.is_nan() || most.is_nan() || got > most
}

/// Whether `got` is strictly above `above`, as a lower bound asks; a NaN is not.
fn exceeds(got: f64, above: f64) -> bool {
    got > above
}

fn rotors(e: &Expectations, s: &Summary, out: &mut Vec<String>) {
    if let Some(most) = e.saturated_commands_at_most
        && s.saturated_commands > most
    {
        out.push(format!(
            "expected at most {most} saturated commands, got {}",
            s.saturated_commands
        ));
    }
    if let Some(most) = e.plant_clamps_at_most
        && s.plant_clamps > most
    {
        out.push(format!(
            "expected at most {most} plant clamps, got {}",
            s.plant_clamps
        ));
    }
    if let Some(above) = e.max_spin_demand_above_radps
        && !exceeds(s.max_spin_demand_radps, above)
    {
        out.push(format!(
            "expected a demanded spin above {above} rad/s, got at most {:.3}",
            s.max_spin_demand_radps
        ));
    }
    if let (Some(most), Some(tilt)) = (e.max_tilt_at_most_rad, s.max_tilt_rad)
        && over(tilt, most)
    {
        out.push(format!(
            "expected no applied rotor tilt above {most} rad, got {tilt:.6}"
        ));
    }
    if let Some(most) = e.max_spin_applied_at_most_radps
        && over(s.max_spin_applied_radps, most)
    {
        out.push(format!(
            "expected no applied spin above {most} rad/s, got {:.6}",
            s.max_spin_applied_radps
        ));
    }
}

fn estimation(e: &Expectations, s: &Summary, out: &mut Vec<String>) {
    let est = &s.estimation_rms;
    for (name, bound, got) in [
        (
            "RMS position error",
            e.estimation_position_rms_at_most_m,
            est.position_m,
        ),
        (
            "RMS attitude error",
            e.estimation_attitude_rms_at_most_rad,
            est.attitude_rad,
        ),
        (
            "largest position error",
            e.estimation_position_max_at_most_m,
            est.max_position_m,
        ),
    ] {
        if let Some(most) = bound
            && over(got, most)
        {
            out.push(format!(
                "expected an estimation {name} of at most {most}, got {got:.6}"
            ));
        }
    }
}

fn fallback(e: &Expectations, s: &Summary, out: &mut Vec<String>) {
    let Some(want) = e.fallback else {
        return;
    };
    let Some(r) = &s.fault_response else {
        out.push(format!(
            "expected the {} fallback, but the scenario has no faults",
            want.name()
        ));
        return;
    };
    match (r.fallback_after_s, e.fallback_within_ns) {
        (None, _) => out.push(format!(
            "expected the {} fallback after the first fault (t = {:.3} s): it never engaged",
            want.name(),
            r.first_fault_s
        )),
        (Some(after), Some(w)) if after > scenario::units::secs(w) => out.push(format!(
            "expected the {} fallback within {} s of the first fault, it took {after:.3} s",
            want.name(),
            scenario::units::secs(w)
        )),
        _ => {}
    }
}

fn envelope(e: &Expectations, s: &Summary, out: &mut Vec<String>) {
    let env = &s.envelope;
    for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
        if let Some(lo) = e.envelope_min_position_m
            && over(lo[k], env.min_position_m[k])
        {
            out.push(format!(
                "expected the true {axis} to stay above {} m, it reached {:.4} m",
                lo[k], env.min_position_m[k]
            ));
        }
        if let Some(hi) = e.envelope_max_position_m
            && over(env.max_position_m[k], hi[k])
        {
            out.push(format!(
                "expected the true {axis} to stay below {} m, it reached {:.4} m",
                hi[k], env.max_position_m[k]
            ));
        }
    }
    if let Some(most) = e.ground_contacts_at_most
        && env.ground_contacts > most
    {
        out.push(format!(
            "expected at most {most} ground contacts, got {} (the first at {:.3} s, hit at up to {:.2} m/s)",
            env.ground_contacts,
            env.first_ground_contact_s.unwrap_or(0.0),
            env.max_impact_speed_mps
        ));
    }
    if let Some(most) = e.envelope_max_tilt_rad
        && over(env.max_tilt_rad, most)
    {
        out.push(format!(
            "expected a tilt of at most {most} rad, got {:.4}",
            env.max_tilt_rad
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::summary::{EstimationRms, FaultResponse, StepResponse, Tracking};
    use scenario::faults::ExpectedFallback;

    fn flown() -> Summary {
        Summary {
            reached_wayset: true,
            max_spin_demand_radps: 800.0,
            max_spin_applied_radps: 754.0,
            max_tilt_rad: Some(0.4),
            guidance_deadline_misses: Some(2),
            recording: Some("r.mcap".into()),
            recording_complete: Some(true),
            recording_gaps: Some(0),
            restarts: 1,
            ..Summary::default()
        }
    }

    #[test]
    fn nothing_expected_nothing_fails() {
        assert!(judge(&Expectations::default(), &flown()).is_empty());
    }

    #[test]
    fn each_bound_fails_just_past_it_and_holds_on_it() {
        let s = flown();
        let cases: [(Expectations, Expectations); 6] = [
            (
                Expectations {
                    max_spin_demand_above_radps: Some(800.0),
                    ..Default::default()
                },
                Expectations {
                    max_spin_demand_above_radps: Some(799.9),
                    ..Default::default()
                },
            ),
            (
                Expectations {
                    max_spin_applied_at_most_radps: Some(753.9),
                    ..Default::default()
                },
                Expectations {
                    max_spin_applied_at_most_radps: Some(754.0),
                    ..Default::default()
                },
            ),
            (
                Expectations {
                    max_tilt_at_most_rad: Some(0.39),
                    ..Default::default()
                },
                Expectations {
                    max_tilt_at_most_rad: Some(0.4),
                    ..Default::default()
                },
            ),
            (
                Expectations {
                    guidance_deadline_misses_at_most: Some(1),
                    ..Default::default()
                },
                Expectations {
                    guidance_deadline_misses_at_most: Some(2),
                    ..Default::default()
                },
            ),
            (
                Expectations {
                    reached_wayset: Some(false),
                    ..Default::default()
                },
                Expectations {
                    reached_wayset: Some(true),
                    ..Default::default()
                },
            ),
            (
                Expectations {
                    restarts: Some(0),
                    ..Default::default()
                },
                Expectations {
                    restarts: Some(1),
                    ..Default::default()
                },
            ),
        ];
        for (fails, holds) in cases {
            assert_eq!(judge(&fails, &s).len(), 1, "{fails:?}");
            assert!(judge(&holds, &s).is_empty(), "{holds:?}");
        }
    }

    /// A summary with a figure for every key of the tracking, estimation and envelope
    /// checks.
    fn tracked() -> Summary {
        let mut s = flown();
        s.tracking = Some(Tracking {
            position_rms_m: 0.002,
            position_max_m: 0.004,
            end_altitude_error_m: -0.01,
            ..Tracking::default()
        });
        s.attitude_error_rms_rad = Some(0.05);
        s.battery_min_v = Some(11.0);
        s.step_response = Some(StepResponse {
            steady_state_error_rad: -0.02,
            ..StepResponse::default()
        });
        s.saturated_ticks = Some(40);
        s.estimation_rms = EstimationRms {
            position_m: 0.001,
            attitude_rad: 0.002,
            max_position_m: 0.003,
            ..EstimationRms::default()
        };
        s.envelope.ground_contacts = 2;
        s
    }

    #[test]
    fn the_tracking_estimation_and_contact_keys_fail_just_past_them_and_hold_on_them() {
        let s = tracked();
        type Set = fn(&mut Expectations, f64);
        // (the key, its figure in `tracked`, a step past it in the failing direction)
        let cases: [(&str, Set, f64, f64); 11] = [
            (
                "tracking-rms",
                |e, v| e.tracking_rms_at_most_m = Some(v),
                0.002,
                -1e-6,
            ),
            (
                "tracking-max",
                |e, v| e.tracking_max_at_most_m = Some(v),
                0.004,
                -1e-6,
            ),
            // The size of the error, whatever its sign.
            (
                "end-altitude",
                |e, v| e.end_altitude_error_at_most_m = Some(v),
                0.01,
                -1e-6,
            ),
            (
                "attitude-rms",
                |e, v| e.attitude_error_rms_at_most_rad = Some(v),
                0.05,
                -1e-6,
            ),
            (
                "battery-min",
                |e, v| e.battery_min_at_most_v = Some(v),
                11.0,
                -1e-3,
            ),
            (
                "step-error",
                |e, v| e.step_error_at_most_rad = Some(v),
                0.02,
                -1e-6,
            ),
            (
                "est-position",
                |e, v| e.estimation_position_rms_at_most_m = Some(v),
                0.001,
                -1e-6,
            ),
            (
                "est-attitude",
                |e, v| e.estimation_attitude_rms_at_most_rad = Some(v),
                0.002,
                -1e-6,
            ),
            (
                "est-max",
                |e, v| e.estimation_position_max_at_most_m = Some(v),
                0.003,
                -1e-6,
            ),
            (
                "saturated-ticks",
                |e, v| e.saturated_ticks_at_least = Some(v as u64),
                40.0,
                1.0,
            ),
            (
                "ground-contacts",
                |e, v| e.ground_contacts_at_most = Some(v as u32),
                2.0,
                -1.0,
            ),
        ];
        for (key, set, on, past) in cases {
            let mut holds = Expectations::default();
            set(&mut holds, on);
            assert!(
                judge(&holds, &s).is_empty(),
                "{key}: {:?}",
                judge(&holds, &s)
            );
            let mut fails = Expectations::default();
            set(&mut fails, on + past);
            let f = judge(&fails, &s);
            assert_eq!(f.len(), 1, "{key}: {f:?}");
        }
        // A run without the figure fails a bound on it.
        let e = Expectations {
            tracking_rms_at_most_m: Some(1.0),
            step_error_at_most_rad: Some(1.0),
            ..Default::default()
        };
        let f = judge(&e, &flown());
        assert_eq!(f.len(), 2, "{f:?}");
        assert!(f.iter().all(|m| m.contains("the run has none")), "{f:?}");
    }

    #[test]
    fn a_nan_figure_fails_every_bound_on_it() {
        let e = Expectations {
            max_spin_demand_above_radps: Some(100.0),
            max_spin_applied_at_most_radps: Some(1e9),
            max_tilt_at_most_rad: Some(1e9),
            estimation_position_rms_at_most_m: Some(1e9),
            estimation_attitude_rms_at_most_rad: Some(1e9),
            estimation_position_max_at_most_m: Some(1e9),
            envelope_min_position_m: Some([-1e9; 3]),
            envelope_max_position_m: Some([1e9; 3]),
            envelope_max_tilt_rad: Some(1e9),
            tracking_rms_at_most_m: Some(1e9),
            attitude_error_rms_at_most_rad: Some(1e9),
            battery_min_at_most_v: Some(1e9),
            step_error_at_most_rad: Some(1e9),
            ..Default::default()
        };
        let mut s = tracked();
        assert!(judge(&e, &s).is_empty(), "{:?}", judge(&e, &s));
        let nan = f64::NAN;
        s.max_spin_demand_radps = nan;
        s.max_spin_applied_radps = nan;
        s.max_tilt_rad = Some(nan);
        s.estimation_rms.position_m = nan;
        s.estimation_rms.attitude_rad = nan;
        s.estimation_rms.max_position_m = nan;
        s.envelope.min_position_m = [nan, 0.0, 0.0];
        s.envelope.max_position_m = [0.0, nan, 0.0];
        s.envelope.max_tilt_rad = nan;
        s.tracking.as_mut().expect("set").position_rms_m = nan;
        s.attitude_error_rms_rad = Some(nan);
        s.battery_min_v = Some(nan);
        s.step_response
            .as_mut()
            .expect("set")
            .steady_state_error_rad = nan;
        let f = judge(&e, &s);
        assert_eq!(f.len(), 13, "{f:#?}");
    }

    #[test]
    fn the_wayset_time_and_the_saturation_counts_are_bounds() {
        let e = Expectations {
            wayset_within_ns: Some(5_000_000_000),
            saturated_commands_at_most: Some(0),
            plant_clamps_at_most: Some(2),
            ..Default::default()
        };
        let mut s = flown();
        s.time_to_wayset_s = Some(5.0);
        s.plant_clamps = 2;
        assert!(judge(&e, &s).is_empty(), "{:?}", judge(&e, &s));
        s.time_to_wayset_s = Some(5.001);
        s.saturated_commands = 1;
        s.plant_clamps = 3;
        let f = judge(&e, &s);
        assert_eq!(f.len(), 3, "{f:?}");
        assert!(f[0].contains("saturated commands, got 1"), "{f:?}");
        assert!(f[1].contains("plant clamps, got 3"), "{f:?}");
        assert!(f[2].contains("reached at 5.001 s"), "{f:?}");
        s.time_to_wayset_s = None;
        assert!(judge(&e, &s).iter().any(|m| m.contains("never reached")));
    }

    #[test]
    fn a_gap_fails_a_complete_recording_unless_a_fault_drops_messages() {
        let e = Expectations {
            recording_complete: Some(true),
            ..Default::default()
        };
        let mut s = flown();
        s.recording_gaps = Some(3);
        assert!(judge(&e, &s)[0].contains("3 sequence gaps"));
        let dropping = Expectations {
            gaps_allowed: true,
            ..e
        };
        assert!(judge(&dropping, &s).is_empty());
        s.recording_complete = Some(false);
        assert!(judge(&dropping, &s)[0].contains("did not finish"));
        // Without a recording there is nothing to judge.
        s.recording = None;
        assert!(judge(&e, &s).is_empty());
    }

    #[test]
    fn the_fallback_must_engage_in_time() {
        let e = Expectations {
            fallback: Some(ExpectedFallback::MixerFailsafe),
            fallback_within_ns: Some(100_000_000),
            ..Default::default()
        };
        let mut s = flown();
        assert!(judge(&e, &s)[0].contains("no faults"));
        s.fault_response = Some(FaultResponse {
            first_fault_s: 2.0,
            ..FaultResponse::default()
        });
        assert!(judge(&e, &s)[0].contains("never engaged"));
        s.fault_response.as_mut().expect("set").fallback_after_s = Some(0.15);
        assert!(judge(&e, &s)[0].contains("within 0.1 s"));
        s.fault_response.as_mut().expect("set").fallback_after_s = Some(0.1);
        assert!(judge(&e, &s).is_empty());
    }

    #[test]
    fn the_envelope_is_judged_per_axis_and_truth_gaps_always_fail() {
        let e = Expectations {
            envelope_min_position_m: Some([-1.0, -1.0, 0.5]),
            envelope_max_position_m: Some([2.0, 1.0, 2.0]),
            envelope_max_tilt_rad: Some(0.5),
            ..Default::default()
        };
        let mut s = flown();
        s.envelope.min_position_m = [0.0, 0.0, 0.4];
        s.envelope.max_position_m = [2.1, 0.0, 1.0];
        s.envelope.max_tilt_rad = 0.6;
        let f = judge(&e, &s);
        assert_eq!(f.len(), 3, "{f:?}");
        assert!(f[0].contains("true x to stay below") && f[1].contains("true z to stay above"));
        s.truth_gaps = 1;
        assert!(judge(&Expectations::default(), &s)[0].contains("gaps at the launcher"));
    }
}
