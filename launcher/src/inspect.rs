//! `launcher inspect <file.mcap> [--json]`: what a recording holds.
//!
//! Duration, topics with their counts and rates, the recorder's gap counts, the run and its
//! scenario. A file without its summary (a recorder killed mid-run) or with a corrupt one is
//! reported as such, with how much of it is still readable: never a panic.

use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Arguments of `launcher inspect`.
#[derive(clap::Args)]
pub struct InspectArgs {
    /// The MCAP file.
    pub file: PathBuf,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// One topic of a recording.
#[derive(Debug, Serialize)]
pub struct TopicInfo {
    /// Topic name.
    pub topic: String,
    /// Schema (the iceoryx2 type name).
    pub schema: String,
    /// Messages.
    pub messages: u64,
    /// Messages per second of simulated time.
    pub rate_hz: f64,
    /// Sequence gaps the recorder counted.
    pub gaps: u64,
    /// Messages missing at those gaps.
    pub missing: u64,
}

/// What `inspect` reports.
#[derive(Debug, Serialize)]
pub struct Report {
    /// The file.
    pub file: String,
    /// Simulated time from the first message to the last (s).
    pub duration_s: f64,
    /// Messages in all.
    pub messages: u64,
    /// Per topic.
    pub topics: Vec<TopicInfo>,
    /// The run's metadata (id, scenario, mode, software).
    pub run: BTreeMap<String, String>,
    /// Whether the recorder finished the file.
    pub complete: bool,
    /// Sequence gaps over every topic.
    pub gaps: u64,
    /// The scenario file as recorded.
    pub scenario: Option<String>,
}

/// Reads a recording's summary; a clear error when it cannot.
pub fn report(file: &std::path::Path) -> Result<Report, String> {
    let name = file.display().to_string();
    let bytes = std::fs::read(file).map_err(|e| format!("{name}: cannot read: {e}"))?;
    let summary = match mcap::Summary::read(&bytes) {
        Ok(Some(s)) => s,
        Ok(None) | Err(_) => {
            // No usable summary: count what a linear read still gets.
            let mut n = 0u64;
            let mut last_ns = 0u64;
            let mut error = None;
            match mcap::MessageStream::new(&bytes) {
                Ok(stream) => {
                    for m in stream {
                        match m {
                            Ok(m) => {
                                n += 1;
                                last_ns = last_ns.max(m.log_time);
                            }
                            Err(e) => {
                                error = Some(e.to_string());
                                break;
                            }
                        }
                    }
                }
                Err(e) => error = Some(e.to_string()),
            }
            return Err(format!(
                "{name}: not a finished MCAP recording (no valid summary: truncated, or the recorder was killed); \
                 {n} messages readable up to t = {:.3} s{}",
                last_ns as f64 * 1e-9,
                error.map(|e| format!(", then: {e}")).unwrap_or_default()
            ));
        }
    };
    let stats = summary
        .stats
        .clone()
        .ok_or_else(|| format!("{name}: the summary has no statistics"))?;
    let mut meta: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for idx in &summary.metadata_indexes {
        let m = mcap::read::metadata(&bytes, idx)
            .map_err(|e| format!("{name}: bad metadata record: {e}"))?;
        meta.insert(m.name, m.metadata);
    }
    let mut scenario = None;
    for idx in &summary.attachment_indexes {
        if idx.name == "scenario.toml" {
            let a = mcap::read::attachment(&bytes, idx)
                .map_err(|e| format!("{name}: bad attachment: {e}"))?;
            scenario = Some(String::from_utf8_lossy(&a.data).into_owned());
        }
    }
    let duration_s = (stats
        .message_end_time
        .saturating_sub(stats.message_start_time)) as f64
        * 1e-9;
    let rec = meta.get("recording").cloned().unwrap_or_default();
    let num = |k: String| rec.get(&k).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    let mut topics: Vec<TopicInfo> = summary
        .channels
        .values()
        .map(|c| {
            let messages = stats
                .channel_message_counts
                .get(&c.id)
                .copied()
                .unwrap_or(0);
            TopicInfo {
                topic: c.topic.clone(),
                schema: c
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default(),
                messages,
                rate_hz: if duration_s > 0.0 {
                    messages as f64 / duration_s
                } else {
                    0.0
                },
                gaps: num(format!("{}.gaps", c.topic)),
                missing: num(format!("{}.missing", c.topic)),
            }
        })
        .collect();
    topics.sort_by(|a, b| a.topic.cmp(&b.topic));
    Ok(Report {
        file: name,
        duration_s,
        messages: stats.message_count,
        gaps: topics.iter().map(|t| t.gaps).sum(),
        topics,
        run: meta.get("run").cloned().unwrap_or_default(),
        complete: rec.get("complete").is_some_and(|v| v == "true"),
        scenario,
    })
}

/// Prints the report; exit 2 for an unreadable file.
pub fn inspect(args: &InspectArgs) -> crate::Outcome {
    let r = report(&args.file).map_err(crate::Failure::bad)?;
    {
        {
            println!(
                "{}: {:.3} s of simulated time, {} messages, {} gaps, {}",
                r.file,
                r.duration_s,
                r.messages,
                r.gaps,
                if r.complete { "complete" } else { "INCOMPLETE" }
            );
            for (k, v) in &r.run {
                println!("  {k:<10} {v}");
            }
            println!(
                "  {:<28} {:<28} {:>9} {:>10} {:>6}",
                "topic", "schema", "messages", "rate Hz", "gaps"
            );
            for t in &r.topics {
                println!(
                    "  {:<28} {:<28} {:>9} {:>10.1} {:>6}",
                    t.topic, t.schema, t.messages, t.rate_hz, t.gaps
                );
            }
            if let Some(s) = &r.scenario {
                println!("  scenario attached ({} bytes)", s.len());
            }
            if args.json {
                match serde_json::to_string(&r) {
                    Ok(j) => println!("{j}"),
                    Err(e) => eprintln!("launcher: cannot write JSON: {e}"),
                }
            }
            Ok(crate::exit::OK)
        }
    }
}
