//! `launcher diff <a.mcap> <b.mcap> [--topic T]... [--json]`: whether two recordings hold the
//! same messages, topic by topic and byte for byte (the wall-clock fields aside:
//! [`recorder::diff::without_wall_clock`]); else the first difference (topic, index,
//! sequence number, simulated time, field, both values) and, per topic, how far each numeric
//! field is off from there on. Two lockstep runs of one scenario must be identical: the
//! stack's determinism contract. Exit 0 identical, 1 different, 2 bad input.

use serde::Serialize;
use std::path::PathBuf;

/// Arguments of `launcher diff`.
#[derive(clap::Args)]
pub struct DiffArgs {
    /// One recording.
    pub a: PathBuf,
    /// The other.
    pub b: PathBuf,
    /// Compare only this topic (`/mixer/actuators`; repeatable). Default: every topic.
    #[arg(long = "topic")]
    pub topics: Vec<String>,
    /// Print the report as one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// The report, with the files.
#[derive(Serialize)]
struct Out<'a> {
    a: String,
    b: String,
    #[serde(flatten)]
    report: &'a recorder::diff::Report,
}

/// Runs `diff`; returns the exit code.
pub fn diff(args: &DiffArgs) -> crate::Outcome {
    let read = |p: &PathBuf| {
        std::fs::read(p)
            .map_err(|e| crate::Failure::bad(format!("{}: cannot read: {e}", p.display())))
    };
    let (a, b) = (read(&args.a)?, read(&args.b)?);
    let (na, nb) = (args.a.display().to_string(), args.b.display().to_string());
    let keep = |t: &str| args.topics.is_empty() || args.topics.iter().any(|x| x == t);
    let report = recorder::diff::compare(&a, &b, (&na, &nb), &keep)
        .map_err(|e| crate::Failure::bad(format!("diff: {e}")))?;
    for t in &args.topics {
        if !report.topics.iter().any(|d| &d.topic == t) {
            return Err(crate::Failure::bad(format!(
                "diff: neither recording has the topic {t}"
            )));
        }
    }
    print(&report, &na, &nb);
    if args.json {
        let out = Out {
            a: na,
            b: nb,
            report: &report,
        };
        match serde_json::to_string(&out) {
            Ok(j) => println!("{j}"),
            Err(e) => eprintln!("launcher diff: {e}"),
        }
    }
    Ok(if report.identical {
        crate::exit::OK
    } else {
        crate::exit::EXPECTATION_FAILED
    })
}

/// The report as text.
fn print(r: &recorder::diff::Report, a: &str, b: &str) {
    let topics = r.topics.len();
    if r.identical {
        println!(
            "identical: {} messages on {topics} topics, every payload equal (wall-clock fields aside)",
            r.compared
        );
        return;
    }
    let differing = r.topics.iter().filter(|t| t.first.is_some()).count();
    println!(
        "different: {differing} of {topics} topics ({} message pairs compared)",
        r.compared
    );
    if let Some(d) = &r.first {
        println!("first difference: {}", d.describe((a, b)));
    }
    for t in r.topics.iter().filter(|t| t.first.is_some()) {
        let counts = match t.a_messages == t.b_messages {
            true => format!("{} messages", t.a_messages),
            false => format!("{} against {} messages", t.a_messages, t.b_messages),
        };
        println!("  {}: {counts}, {} differ", t.topic, t.differing);
        for f in t.deviations.iter().take(5) {
            println!("    {f}");
        }
        if t.deviations.len() > 5 {
            println!("    ... {} more fields", t.deviations.len() - 5);
        }
    }
}
