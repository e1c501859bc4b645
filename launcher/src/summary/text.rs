//! The summary as a person reads it, one section a part of the run: what `launcher start`
//! prints before the JSON line.

use super::Summary;

impl Summary {
    /// The report a person reads.
    pub fn print_human(&self) {
        self.print_heading();
        self.print_flight();
        self.print_actuators();
        self.print_estimation();
        self.print_guidance();
        self.print_outputs();
        self.print_bridge();
        self.print_mavlink();
        self.print_envelope();
        self.print_events();
        self.print_services();
        self.print_verdict();
    }

    /// The run, and where the flight went: the wayset, the waypoints, simulated time.
    fn print_heading(&self) {
        println!(
            "run {} — scenario '{}' ({}), {}",
            self.run_id, self.scenario, self.scenario_file, self.mode
        );
        if !self.model_keys.is_empty() {
            println!(
                "  model                the services fly on [model] ({}), the plant on [vehicle]",
                self.model_keys.join(", ")
            );
        }
        match self.time_to_wayset_s {
            Some(t) if self.reached_wayset => {
                println!("  wayset reached       yes, at t = {t:.3} s (held)")
            }
            _ => println!("  wayset reached       no"),
        }
        for (k, w) in self.waypoints.iter().enumerate() {
            let c = w.center_position_m;
            match w.reached_s {
                Some(t) => println!(
                    "  waypoint {}           [{}, {}, {}] m at t = {t:.3} s",
                    k + 1,
                    c[0],
                    c[1],
                    c[2]
                ),
                None => println!(
                    "  waypoint {}           [{}, {}, {}] m never reached",
                    k + 1,
                    c[0],
                    c[1],
                    c[2]
                ),
            }
        }
        println!(
            "  simulated time       {:.3} s in {:.3} s wall: {:.1}x real time",
            self.sim_time_s, self.wall_time_s, self.realtime_factor
        );
        if let Some(slip) = self.clock_slip_s.filter(|&s| s > 0.0) {
            println!(
                "  clock slipped        {:.3} s: the plant fell behind its schedule and went on from then",
                slip
            );
        }
    }

    /// A trajectory's tracking, the attitude reference's error, saturation, the battery, a step.
    fn print_flight(&self) {
        if let Some(t) = &self.tracking {
            println!(
                "  tracking             position RMS {:.2} mm, max {:.2} mm over t = {:.2}..{:.2} s ({} ticks); altitude error at its end {:+.2} mm",
                t.position_rms_m * 1e3,
                t.position_max_m * 1e3,
                t.window_s[0],
                t.window_s[1],
                t.samples,
                t.end_altitude_error_m * 1e3
            );
        }
        if let Some(a) = self.attitude_error_rms_rad {
            println!(
                "  attitude error       RMS {:.4} rad against the reference",
                a
            );
        }
        if let Some(n) = self.saturated_ticks {
            println!("  rotor saturation     {n} ticks");
        }
        if let Some(v) = self.battery_min_v {
            println!("  battery              lowest {v:.3} V");
        }
        if let Some(r) = &self.step_response {
            let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3} s"));
            println!(
                "  step response        {} {:.4} -> {:.4} rad at {:.2} s: rise {}, overshoot {:.1} %, 2 % settling {}, steady-state error {:+.2e} rad",
                r.axis,
                r.from_rad,
                r.to_rad,
                r.at_s,
                opt(r.rise_time_s),
                r.overshoot_pct,
                opt(r.settling_time_s),
                r.steady_state_error_rad
            );
            let d = &r.design;
            let db = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1} dB"));
            println!(
                "  {} loop          {} design: crossover {:.2} rad/s, phase margin {:.1} deg, gain margin {} (lower {})",
                r.axis,
                d.method,
                d.crossover_radps,
                d.phase_margin_deg,
                db(d.gain_margin_db),
                db(d.lower_gain_margin_db)
            );
        }
    }

    /// The rotors' spins and tilts, the limits, the truth's count and digest.
    fn print_actuators(&self) {
        println!(
            "  spin rate            max demanded {:.1} rad/s, max applied {:.1} rad/s",
            self.max_spin_demand_radps, self.max_spin_applied_radps
        );
        if let (Some(demanded), Some(applied)) = (self.max_tilt_demand_rad, self.max_tilt_rad) {
            println!(
                "  rotor tilt           max demanded {demanded:.3} rad, max applied {applied:.3} rad"
            );
        }
        println!(
            "  limits               {} saturated commands, {} plant clamps, {} late commands",
            self.saturated_commands, self.plant_clamps, self.late_commands
        );
        println!(
            "  plant/truth          {} messages, {} gaps, digest {}",
            self.truth_messages, self.truth_gaps, self.truth_digest
        );
    }

    /// The estimate against the truth.
    fn print_estimation(&self) {
        let e = &self.estimation_rms;
        println!(
            "  estimation ({})   RMS position {:.2} mm, velocity {:.2} mm/s, attitude {:.3} deg, rates {:.4} rad/s; {} degraded ticks",
            e.mode,
            e.position_m * 1e3,
            e.velocity_mps * 1e3,
            e.attitude_rad.to_degrees(),
            e.body_rates_radps,
            e.degraded_ticks
        );
    }

    /// The guidance's plans and solve times.
    fn print_guidance(&self) {
        if let Some(g) = &self.guidance {
            println!(
                "  guidance             {} plans ({} converged, {} degraded, {} previous shifted, {} no plan), {} deadline misses",
                g.plans,
                g.converged,
                g.degraded,
                g.previous_shifted,
                g.no_plan,
                self.guidance_deadline_misses.unwrap_or(0)
            );
            println!(
                "  guidance solve       p50 {:.1} ms, p90 {:.1} ms, p99 {:.1} ms, max {:.1} ms; {} SQP iterations median, {} max",
                g.solve_ms.p50,
                g.solve_ms.p90,
                g.solve_ms.p99,
                g.solve_ms.max,
                g.iterations_p50,
                g.iterations_max
            );
            if let (Some(p), Some(s)) = (&g.prepare_ms, &g.step_ms) {
                println!(
                    "  real-time iteration  preparation p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; whole step p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
                    p.p50, p.p99, p.max, s.p50, s.p99, s.max
                );
            }
            println!(
                "  guidance QPs         {} interior-point iterations a plan median, {} max",
                g.qp_iterations_p50, g.qp_iterations_max
            );
            println!(
                "  guidance plans       max spin {:.1} rad/s at the samples, {:.1} rad/s between them",
                g.max_predicted_spin_radps, g.max_intersample_spin_radps
            );
        }
    }

    /// The recording and the live view.
    fn print_outputs(&self) {
        if let Some(r) = &self.recording {
            println!(
                "  recording            {r}: {} messages, {} gaps{}",
                self.recording_messages.unwrap_or(0),
                self.recording_gaps.unwrap_or(0),
                if self.recording_complete == Some(true) {
                    ""
                } else {
                    ", INCOMPLETE (the recorder did not finish)"
                }
            );
        }
        if let Some(l) = &self.live {
            println!(
                "  live view            ws://{}: {} client(s), {} messages dropped",
                l.address,
                l.clients.len(),
                l.dropped
            );
            for c in &l.clients {
                println!(
                    "    client {} {}  {} sent, {} dropped, {} unsent at the end, {:.1} s",
                    c.id, c.address, c.sent, c.dropped, c.unsent, c.connected_s
                );
            }
        }
    }

    /// The MAVLink endpoint: what it received, by outcome, and sent.
    fn print_mavlink(&self) {
        if let Some(m) = &self.mavlink {
            let by: Vec<String> = m
                .frames_in
                .iter()
                .map(|(k, n)| format!("{n} {k}"))
                .collect();
            println!(
                "  mavlink              udp {}: {} datagrams in ({}), {} frames out to {} peer(s), {} GCS heartbeats",
                m.bind,
                m.datagrams_in,
                if by.is_empty() {
                    "none".to_string()
                } else {
                    by.join(", ")
                },
                m.frames_out,
                m.gcs.len() + m.peers.len(),
                m.gcs_heartbeats
            );
        }
    }

    /// The bridge: what it carried, the plans' delay, the link's cuts.
    fn print_bridge(&self) {
        if let Some(b) = &self.bridge {
            let carried: u64 = b.topics.iter().map(|t| t.carried).sum();
            let refused: u64 = b.topics.iter().map(|t| t.refused).sum();
            let lost: u64 = b.topics.iter().map(|t| t.lost_while_cut).sum();
            println!(
                "  bridge               {} topics, {carried} messages carried, {refused} refused, {lost} lost while cut; listen {:?}, connect {:?}",
                b.topics.len(),
                b.listen,
                b.connect
            );
            for (name, endpoint) in &self.remote {
                println!("    {name:<18} on {endpoint}");
            }
            if let Some(d) = &b.plan_delay_ms {
                let link = b.plan_link_ms.clone().unwrap_or_default();
                println!(
                    "    plan delay         estimate out to plan back: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms ({} plans); without the solve p50 {:.2} ms, p99 {:.2} ms",
                    d.p50, d.p99, d.max, d.n, link.p50, link.p99
                );
            }
            for c in &b.cuts {
                let f = |v: Option<f64>| v.map_or("never".into(), |v| format!("t = {v:.3} s"));
                println!(
                    "    link cut           at t = {:.3} s, open again {}, first message back {}{}",
                    c.cut_at_s,
                    f(c.reopened_at_s),
                    f(c.back_at_s),
                    c.back_after_ms
                        .map_or(String::new(), |ms| format!(" ({ms:.0} ms after reopening)"))
                );
            }
        }
    }

    /// Where the vehicle went, the ground, the faults and the response.
    fn print_envelope(&self) {
        let e = &self.envelope;
        println!(
            "  envelope             x [{:.3}, {:.3}] m, y [{:.3}, {:.3}] m, z [{:.3}, {:.3}] m, tilt at most {:.1} deg",
            e.min_position_m[0],
            e.max_position_m[0],
            e.min_position_m[1],
            e.max_position_m[1],
            e.min_position_m[2],
            e.max_position_m[2],
            e.max_tilt_rad.to_degrees()
        );
        if let Some(first) = e.first_ground_contact_s {
            println!(
                "  ground               {} contact(s), the first at {first:.3} s, hit at up to {:.2} m/s",
                e.ground_contacts, e.max_impact_speed_mps
            );
        }
        if let Some(r) = &self.fault_response {
            let t = |v: Option<f64>| v.map_or("never".to_string(), |v| format!("{:.3} s", v));
            println!(
                "  faults               {} from t = {:.3} s; noticed after {}; fallback {} after {}; {} restarts",
                self.faults.join(", "),
                r.first_fault_s,
                t(r.detect_after_s),
                r.fallback.as_deref().unwrap_or("(none expected)"),
                t(r.fallback_after_s),
                self.restarts
            );
        }
    }

    /// The run's events.
    fn print_events(&self) {
        if !self.events.is_empty() {
            println!("  events");
            for ev in &self.events {
                println!(
                    "    t = {:>8.3} s  {:<18} {:<10} {}",
                    ev.t_s, ev.kind, ev.service, ev.detail
                );
            }
            if self.events_unlisted > 0 {
                println!(
                    "    ... and {} more (in the recording)",
                    self.events_unlisted
                );
            }
        }
    }

    /// Each service's steps, rejections, CPU and exit.
    fn print_services(&self) {
        println!("  service       steps   mean us    max us  rejected   cpu %  exit");
        for (name, s) in &self.services {
            println!(
                "  {name:<10} {:>8} {:>9.2} {:>9.1} {:>9} {:>7.1}  {}",
                s.steps,
                s.mean_step_us,
                s.max_step_us,
                s.rejected_inputs,
                100.0 * s.cpu_share,
                s.exit
            );
        }
    }

    /// Whether the expectations held, and what failed.
    fn print_verdict(&self) {
        let yes_no = |b: bool| if b { "yes" } else { "no" };
        println!("  expectations met     {}", yes_no(self.expectations_met));
        for f in &self.failures {
            println!("  FAILED: {f}");
        }
    }
}
