//! `launcher compare <a.mcap> <b.mcap> [--json]`: how far two recorded flights are apart,
//! tick by tick on `plant/truth` (matched by simulated time): the largest and the RMS
//! distance between the true positions, when the largest was, and the attitude angle
//! between them. A faulted run against the same scenario without its faults gives the
//! fault's worst deviation from the path.

use crate::recorded::load;
use serde::Serialize;
use std::path::PathBuf;

/// Arguments of `launcher compare`.
#[derive(clap::Args)]
pub struct CompareArgs {
    /// The reference recording.
    pub reference: PathBuf,
    /// The recording compared with it.
    pub other: PathBuf,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// What `compare` reports.
#[derive(Debug, Serialize, Default, PartialEq)]
pub struct Deviation {
    /// Ticks present in both.
    pub ticks: u64,
    /// Largest distance between the true positions (m).
    pub max_position_m: f64,
    /// When it was (s).
    pub at_s: f64,
    /// RMS distance (m).
    pub rms_position_m: f64,
    /// Largest angle between the true attitudes (rad).
    pub max_attitude_rad: f64,
    /// Distance at the last common tick (m).
    pub final_position_m: f64,
}

/// The deviation of `b` from `a`, over the ticks both have.
pub fn deviation(a: &[ipc_types::Truth], b: &[ipc_types::Truth]) -> Deviation {
    let mut d = Deviation::default();
    let mut sum2 = 0.0;
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        let (ta, tb) = (a[i].header.sim_time_ns, b[j].header.sim_time_ns);
        if ta < tb {
            i += 1;
            continue;
        }
        if tb < ta {
            j += 1;
            continue;
        }
        let dist = (0..3)
            .map(|k| (a[i].pos_g_m[k] - b[j].pos_g_m[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        let dot: f64 = (0..4)
            .map(|k| a[i].quat_gb[k] * b[j].quat_gb[k])
            .sum::<f64>();
        let angle = 2.0 * dot.abs().min(1.0).acos();
        d.ticks += 1;
        sum2 += dist * dist;
        if dist > d.max_position_m {
            d.max_position_m = dist;
            d.at_s = ta as f64 * 1e-9;
        }
        d.max_attitude_rad = d.max_attitude_rad.max(angle);
        d.final_position_m = dist;
        i += 1;
        j += 1;
    }
    d.rms_position_m = (sum2 / d.ticks.max(1) as f64).sqrt();
    d
}

/// Runs `compare`; returns the exit code.
pub fn compare(args: &CompareArgs) -> crate::Outcome {
    let (a, b) = match (load(&args.reference), load(&args.other)) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => return Err(crate::Failure::bad(format!("compare: {e}"))),
    };
    let d = deviation(&a.truth, &b.truth);
    if d.ticks == 0 {
        return Err(crate::Failure::bad(
            "compare: the recordings have no tick in common",
        ));
    }
    println!(
        "{} against {}: {} common ticks; position apart at most {:.4} m (t = {:.3} s), RMS {:.4} m, {:.4} m at the end; attitude apart at most {:.2} deg",
        b.label,
        a.label,
        d.ticks,
        d.max_position_m,
        d.at_s,
        d.rms_position_m,
        d.final_position_m,
        d.max_attitude_rad.to_degrees()
    );
    if args.json {
        match serde_json::to_string(&d) {
            Ok(j) => println!("{j}"),
            Err(e) => eprintln!("launcher compare: {e}"),
        }
    }
    Ok(crate::exit::OK)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::Truth;

    fn truth(t_ms: u64, x: f64) -> Truth {
        let mut t = Truth {
            pos_g_m: [x, 0.0, 1.0],
            quat_gb: [1.0, 0.0, 0.0, 0.0],
            ..Truth::default()
        };
        t.header.sim_time_ns = t_ms * 1_000_000;
        t
    }

    /// Matched by time (a tick only one run has is skipped), by hand: distances 0, 3, 4 m.
    #[test]
    fn deviation_by_hand() {
        let a = [truth(0, 0.0), truth(1, 0.0), truth(2, 0.0), truth(3, 0.0)];
        let b = [truth(0, 0.0), truth(2, 3.0), truth(3, -4.0), truth(4, 9.0)];
        let d = deviation(&a, &b);
        assert_eq!(d.ticks, 3);
        assert_eq!(d.max_position_m, 4.0);
        assert!((d.at_s - 0.003).abs() < 1e-12);
        assert!((d.rms_position_m - (25.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(d.final_position_m, 4.0);
        assert_eq!(d.max_attitude_rad, 0.0);
    }
}
