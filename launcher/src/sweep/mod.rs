//! `launcher sweep <campaign.toml>`: a campaign's runs, in parallel, each in its own
//! namespace, their figures in one table (`runs.csv`), resumable; `--plan` writes them as
//! one command per run for a scheduler (GNU parallel, a Slurm array job), `--collect`
//! merges what such runs wrote.
//!
//! Each run is `launcher start <scenario> --set ... --json` in a process of its own (a run
//! that crashes takes nothing else down), its summary kept as `<out>/runs/<index>.json`,
//! written whole once the run has ended: a campaign stopped (Ctrl-C) or killed half-way
//! resumes with the runs that have no such file, and the table is made from the files alone,
//! so the same campaign gives the same table however and wherever its runs were flown.

mod campaign;
mod files;
mod table;

use crate::{Failure, Outcome, exit};
use campaign::{Campaign, Run};
use files::{summary_path, write_whole};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// `launcher sweep`.
#[derive(clap::Args)]
pub struct SweepArgs {
    /// The campaign file.
    pub campaign: PathBuf,
    /// The campaign's directory: its runs' summaries, the table, the report; default
    /// `logs/sweeps/<campaign name>`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Runs at once (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Which runs keep their recording (`<out>/recordings/`): none, the failed ones, all.
    #[arg(long, value_enum, default_value_t = Record::None)]
    pub record: Record,
    /// Fly only run N (0-based) and write its summary: the command of a scheduler's job.
    #[arg(long, value_name = "N", conflicts_with_all = ["plan", "collect"])]
    pub run: Option<u64>,
    /// Write the campaign as one command per run (`<out>/plan/jobs.txt`, for GNU
    /// parallel) and a Slurm array job (`<out>/plan/slurm.sh`), and fly nothing.
    #[arg(long, conflicts_with = "collect")]
    pub plan: bool,
    /// Merge the runs' summaries of these campaign directories (each machine's `<out>`)
    /// into `<out>` and make its table and report.
    #[arg(long, num_args = 1.., value_name = "DIR")]
    pub collect: Vec<PathBuf>,
}

/// `--record`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Record {
    /// No recording.
    None,
    /// The recordings of the runs that did not succeed.
    Failed,
    /// Every run's recording.
    All,
}

/// `launcher sweep`.
pub fn sweep(a: &SweepArgs) -> Outcome {
    let c = Campaign::load(&a.campaign).map_err(Failure::bad)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("logs/sweeps").join(&c.name));
    let runs = check(&c)?;
    std::fs::create_dir_all(out.join("runs"))
        .map_err(|e| Failure::failed(format!("{}: {e}", out.display())))?;
    claim(&c, &out)?;
    if a.plan {
        return plan(&c, &out, a);
    }
    if !a.collect.is_empty() {
        let merged = collect(&c, &out, &a.collect)?;
        eprintln!(
            "sweep: {merged} runs' summaries merged into {}",
            out.display()
        );
        return finish(&c, &out, &runs);
    }
    if let Some(k) = a.run {
        let run = runs.get(k as usize).ok_or_else(|| {
            Failure::bad(format!("--run {k}: the campaign has {} runs", runs.len()))
        })?;
        fly(&c, &out, run, a.record)?;
        return Ok(exit::OK);
    }
    let todo: Vec<&Run> = runs
        .iter()
        .filter(|r| !summary_path(&out, r.index).exists())
        .collect();
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    eprintln!(
        "sweep {}: {} runs, {} done before, {} to fly, {jobs} at once, into {}",
        c.name,
        runs.len(),
        runs.len() - todo.len(),
        todo.len(),
        out.display()
    );
    let stop = runtime::StopFlag::install().map_err(Failure::failed)?;
    let next = AtomicU64::new(0);
    let progress = Mutex::new(Progress::new(todo.len()));
    let children: Arc<Mutex<Vec<u32>>> = Arc::default();
    let failure: Mutex<Option<Failure>> = Mutex::new(None);
    let workers = std::sync::atomic::AtomicUsize::new(jobs.min(todo.len()));
    // Two runs or more at once: each worker's runs on a core of their own (`--one-core`),
    // so parallel runs never share the default layout's chain core; one at a time, the
    // default layout's two cores.
    let cpus = crate::layout::allowed_cpus();
    let core_of = |w: usize| (jobs > 1 && !cpus.is_empty()).then(|| cpus[w % cpus.len()]);
    std::thread::scope(|s| {
        for w in 0..jobs.min(todo.len()) {
            let (workers, next, progress, children, failure, stop, todo, c, out) = (
                &workers, &next, &progress, &children, &failure, &stop, &todo, &c, &out,
            );
            let core = core_of(w);
            s.spawn(move || {
                let _done = Leave(workers);
                loop {
                    if stop.is_set() {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed) as usize;
                    let Some(run) = todo.get(i) else { return };
                    let t0 = Instant::now();
                    match fly_watched(c, out, run, a.record, core, children, stop) {
                        Ok(Some(outcome)) => {
                            if let Ok(mut p) = progress.lock() {
                                p.done(run.index, &outcome, t0.elapsed().as_secs_f64());
                            }
                        }
                        // Stopped: its summary is not written, a resume flies it.
                        Ok(None) => return,
                        Err(e) => {
                            stop.set();
                            if let Ok(mut f) = failure.lock() {
                                f.get_or_insert(e);
                            }
                            return;
                        }
                    }
                }
            });
        }
        // The stop reaches the runs as their own Ctrl-C would: each ends cleanly (again
        // every 100 ms, for a run that started as the stop came).
        s.spawn(|| {
            while workers.load(Ordering::Relaxed) > 0 {
                if stop.is_set()
                    && let Ok(pids) = children.lock()
                {
                    for &pid in pids.iter() {
                        // SAFETY: kill(2) of a child's pid. A pid leaves the list just
                        // after its child is reaped: a signal in that instant could reach
                        // a pid the kernel reused, had it gone round its whole pid space.
                        unsafe { libc::kill(pid as i32, libc::SIGINT) };
                    }
                }
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
        });
    });
    if let Some(e) = failure.into_inner().ok().flatten() {
        return Err(e);
    }
    if stop.is_set() {
        let left = runs
            .iter()
            .filter(|r| !summary_path(&out, r.index).exists())
            .count();
        eprintln!(
            "sweep: stopped, {left} runs not flown: `launcher sweep {}` again resumes",
            a.campaign.display()
        );
        finish(&c, &out, &runs)?;
        return Ok(exit::RUN_FAILED);
    }
    finish(&c, &out, &runs)
}

/// Every run of the campaign, each checked before any flies: its scenario (the base changed
/// by its sets) must be valid, and every figure and success bound must name a figure of the
/// summary.
fn check(c: &Campaign) -> Result<Vec<Run>, Failure> {
    let known = crate::summary::figure_paths();
    for f in c.figures.iter().chain(c.success.iter().map(|s| &s.figure)) {
        if !known.contains(f) {
            let near: Vec<&String> = known
                .iter()
                .filter(|k| k.rsplit('.').next() == f.rsplit('.').next() || k.starts_with(f))
                .take(5)
                .collect();
            return Err(Failure::bad(format!(
                "{}: figure '{f}' is not a figure of the summary{}",
                c.file.display(),
                match near.is_empty() {
                    true => " (`launcher start --json` prints one)".to_string(),
                    false => format!(
                        " (did you mean {}?)",
                        near.iter()
                            .map(|s| s.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                }
            )));
        }
    }
    let text = scenario::resolved_text(&c.scenario).map_err(|e| {
        Failure::bad(format!(
            "{}: {}: {e}",
            c.file.display(),
            c.scenario.display()
        ))
    })?;
    let runs: Vec<Run> = (0..c.len()).map(|k| c.run(k)).collect();
    for r in &runs {
        let bad = |e: String| {
            Failure::bad(format!(
                "{}: run {} (--set {}): {e}",
                c.file.display(),
                r.index,
                r.sets.join(" --set ")
            ))
        };
        let changed = scenario::set::apply_to_text(&text, &r.sets).map_err(bad)?;
        scenario::Scenario::parse(&c.scenario, &changed).map_err(|e| bad(e.to_string()))?;
    }
    Ok(runs)
}

/// Marks `out` as this campaign's (`<out>/campaign.toml`, a copy of the file): a directory
/// of another campaign, or of this one changed, is refused rather than mixed.
fn claim(c: &Campaign, out: &Path) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&c.file)
        .map_err(|e| Failure::bad(format!("{}: {e}", c.file.display())))?;
    let mine = out.join("campaign.toml");
    match std::fs::read_to_string(&mine) {
        Ok(old) if old != text => Err(Failure::bad(format!(
            "{} holds another campaign (or this one before a change): give another --out, or \
             remove it",
            out.display()
        ))),
        Ok(_) => Ok(()),
        // Whole or not at all: a scheduler's jobs may claim a new directory at once.
        Err(_) => write_whole(&mine, &text),
    }
}

/// What one run came to.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome1 {
    /// Its expectations and the campaign's bounds held.
    Success,
    /// It flew, and an expectation or a bound did not hold: what.
    Unmet(Vec<String>),
    /// The run itself failed (a process died, a stall): exit 3.
    Failed(Vec<String>),
}

impl Outcome1 {
    /// Its word in the table.
    pub fn word(&self) -> &'static str {
        match self {
            Self::Success => "success",
            Self::Unmet(_) => "unmet",
            Self::Failed(_) => "failed",
        }
    }
}

/// Flies `run` and waits for it.
fn fly(c: &Campaign, out: &Path, run: &Run, record: Record) -> Result<Outcome1, Failure> {
    let stop = runtime::StopFlag::install().map_err(Failure::failed)?;
    fly_watched(c, out, run, record, None, &Arc::default(), &stop)?
        .ok_or_else(|| Failure::failed(format!("run {} stopped before its end", run.index)))
}

/// Flies `run` (on core `core` alone when given; its pid in `children` while it flies); its
/// outcome, `None` when `stop` came before its end (no summary written).
fn fly_watched(
    c: &Campaign,
    out: &Path,
    run: &Run,
    record: Record,
    core: Option<usize>,
    children: &Mutex<Vec<u32>>,
    stop: &runtime::StopFlag,
) -> Result<Option<Outcome1>, Failure> {
    let exe = std::env::current_exe().map_err(Failure::failed)?;
    let run_id = format!("sw-{}-{}-{}", short(&c.name), run.index, std::process::id());
    let recordings = out.join("recordings");
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("start").arg(&c.scenario).arg("--json");
    cmd.args(["--run-id", &run_id]);
    match record {
        Record::None => {
            cmd.arg("--no-record");
        }
        Record::Failed | Record::All => {
            cmd.arg("--output-dir").arg(&recordings);
        }
    }
    for s in &run.sets {
        cmd.args(["--set", s]);
    }
    let log = out.join("runs").join(format!("{:06}.log", run.index));
    let stderr = std::fs::File::create(&log)
        .map_err(|e| Failure::failed(format!("{}: {e}", log.display())))?;
    cmd.stdout(std::process::Stdio::piped()).stderr(stderr);
    if let Some(core) = core {
        cmd.args(["--one-core", &core.to_string()]);
    }
    let child = cmd
        .spawn()
        .map_err(|e| Failure::failed(format!("starting run {}: {e}", run.index)))?;
    let pid = child.id();
    if let Ok(mut p) = children.lock() {
        p.push(pid);
    }
    let output = child.wait_with_output();
    if let Ok(mut p) = children.lock() {
        p.retain(|&q| q != pid);
    }
    let output = output.map_err(|e| Failure::failed(format!("run {}: {e}", run.index)))?;
    let code = output.status.code();
    if stop.is_set() {
        let _ = std::fs::remove_file(&log);
        return Ok(None);
    }
    let stdout = String::from_utf8_lossy(&output.stdout);
    let summary: Option<Value> = stdout
        .lines()
        .last()
        .and_then(|l| serde_json::from_str(l).ok());
    let outcome = match (&summary, code) {
        (Some(s), Some(0 | 1)) => {
            let mut unmet = table::strings(&s["failures"]);
            unmet.extend(bounds(c, s));
            match unmet.is_empty() {
                true => Outcome1::Success,
                false => Outcome1::Unmet(unmet),
            }
        }
        (Some(s), _) => Outcome1::Failed(table::strings(&s["failures"])),
        (None, Some(2)) => {
            // Bad input: the campaign's checks should have caught it; nothing else will fly
            // better.
            let why = std::fs::read_to_string(&log).unwrap_or_default();
            return Err(Failure::bad(format!(
                "run {} refused its input: {}",
                run.index,
                why.trim()
            )));
        }
        (None, _) => Outcome1::Failed(vec![format!(
            "no summary (exit {code:?}); its log: {}",
            log.display()
        )]),
    };
    if outcome == Outcome1::Success {
        let _ = std::fs::remove_file(&log);
        if record == Record::Failed {
            let _ = std::fs::remove_file(recordings.join(format!("{run_id}.mcap")));
        }
    }
    let record_file = match record {
        Record::All => Some(recordings.join(format!("{run_id}.mcap"))),
        Record::Failed if outcome != Outcome1::Success => {
            Some(recordings.join(format!("{run_id}.mcap")))
        }
        _ => None,
    };
    let why = match &outcome {
        Outcome1::Success => Vec::new(),
        Outcome1::Unmet(w) | Outcome1::Failed(w) => w.clone(),
    };
    let kept = serde_json::json!({
        "run": run.index,
        "values": run.values,
        "sets": run.sets,
        "outcome": outcome.word(),
        "why": why,
        "exit": code,
        "recording": record_file.map(|p| p.display().to_string()),
        "summary": summary,
    });
    write_whole(&summary_path(out, run.index), &kept.to_string())?;
    Ok(Some(outcome))
}

/// The campaign's bounds a summary breaks, each said.
fn bounds(c: &Campaign, s: &Value) -> Vec<String> {
    let mut broken = Vec::new();
    for b in &c.success {
        let v = crate::summary::figure(s, &b.figure);
        let Some(v) = v.filter(|v| !v.is_nan()) else {
            broken.push(format!("{}: no value", b.figure));
            continue;
        };
        if let Some(most) = b.at_most
            && v > most
        {
            broken.push(format!("{} = {v} > {most}", b.figure));
        }
        if let Some(least) = b.at_least
            && v < least
        {
            broken.push(format!("{} = {v} < {least}", b.figure));
        }
    }
    broken
}

/// A name short enough for a run id.
fn short(name: &str) -> String {
    name.chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '-')
        .take(16)
        .collect()
}

/// The table, the wall-clock file and the report of every summary in `out`.
fn finish(c: &Campaign, out: &Path, runs: &[Run]) -> Outcome {
    let t = table::Table::read(c, out, runs).map_err(Failure::failed)?;
    t.write(c, out).map_err(Failure::failed)?;
    eprintln!("{}", t.headline());
    eprintln!("sweep: {}", out.join("runs.csv").display());
    Ok(match t.all_succeeded() {
        true => exit::OK,
        false => exit::EXPECTATION_FAILED,
    })
}

/// `--plan`: one command a run.
fn plan(c: &Campaign, out: &Path, a: &SweepArgs) -> Outcome {
    let dir = out.join("plan");
    std::fs::create_dir_all(&dir)
        .map_err(|e| Failure::failed(format!("{}: {e}", dir.display())))?;
    let exe = std::env::current_exe().map_err(Failure::failed)?;
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (exe, file, out_abs) = (abs(&exe), abs(&c.file), abs(out));
    let record = match a.record {
        Record::None => "none",
        Record::Failed => "failed",
        Record::All => "all",
    };
    let one = |k: &str| {
        format!(
            "{} sweep {} --out {} --record {record} --run {k}",
            quote(&exe.display().to_string()),
            quote(&file.display().to_string()),
            quote(&out_abs.display().to_string()),
        )
    };
    let jobs: String = (0..c.len()).map(|k| one(&k.to_string()) + "\n").collect();
    let jobs_file = dir.join("jobs.txt");
    std::fs::write(&jobs_file, jobs)
        .map_err(|e| Failure::failed(format!("{}: {e}", jobs_file.display())))?;
    let slurm = format!(
        "#!/bin/bash\n\
         # The campaign {name} as a Slurm array job: one task a run, each writing its summary\n\
         # into the campaign's directory (a shared file system), then on any machine:\n\
         #   launcher sweep {campaign} --collect {out}\n\
         #SBATCH --job-name={name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --cpus-per-task=2\n\
         {cmd}\n",
        name = short(&c.name),
        campaign = quote(&file.display().to_string()),
        out = quote(&out_abs.display().to_string()),
        last = c.len().saturating_sub(1),
        cmd = one("\"$SLURM_ARRAY_TASK_ID\""),
    );
    let slurm_file = dir.join("slurm.sh");
    std::fs::write(&slurm_file, slurm)
        .map_err(|e| Failure::failed(format!("{}: {e}", slurm_file.display())))?;
    eprintln!(
        "sweep: {} runs planned: {} (parallel --jobs N < it), {}",
        c.len(),
        jobs_file.display(),
        slurm_file.display()
    );
    Ok(exit::OK)
}

/// A word for a POSIX shell.
fn quote(s: &str) -> String {
    if s.chars()
        .all(|c| c.is_ascii_alphanumeric() || "/._-=:,".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// `--collect`: copies each directory's run summaries into `out` (a run flown twice keeps
/// its first); how many were copied.
fn collect(c: &Campaign, out: &Path, dirs: &[PathBuf]) -> Result<usize, Failure> {
    let mut n = 0;
    for d in dirs {
        let theirs = std::fs::read_to_string(d.join("campaign.toml")).map_err(|e| {
            Failure::bad(format!(
                "{}: no campaign.toml ({e}): not a campaign's directory",
                d.display()
            ))
        })?;
        let mine = std::fs::read_to_string(&c.file).map_err(|e| Failure::bad(e.to_string()))?;
        if theirs != mine {
            return Err(Failure::bad(format!(
                "{} holds another campaign than {}",
                d.display(),
                c.file.display()
            )));
        }
        if std::path::absolute(d).ok() == std::path::absolute(out).ok() {
            continue;
        }
        let entries = std::fs::read_dir(d.join("runs"))
            .map_err(|e| Failure::bad(format!("{}: {e}", d.join("runs").display())))?;
        for e in entries.flatten() {
            let name = e.file_name();
            if !name.to_string_lossy().ends_with(".json") {
                continue;
            }
            let to = out.join("runs").join(&name);
            if to.exists() {
                continue;
            }
            let text = std::fs::read_to_string(e.path())
                .map_err(|err| Failure::failed(format!("{}: {err}", e.path().display())))?;
            write_whole(&to, &text)?;
            n += 1;
        }
    }
    Ok(n)
}

/// Counts a worker out when it ends, however it ends.
struct Leave<'a>(&'a std::sync::atomic::AtomicUsize);

impl Drop for Leave<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

/// The terminal's progress line.
struct Progress {
    total: usize,
    finished: usize,
    failed: usize,
    start: Instant,
}

impl Progress {
    fn new(total: usize) -> Self {
        Self {
            total,
            finished: 0,
            failed: 0,
            start: Instant::now(),
        }
    }

    fn done(&mut self, index: u64, outcome: &Outcome1, took_s: f64) {
        self.finished += 1;
        if *outcome != Outcome1::Success {
            self.failed += 1;
        }
        let elapsed = self.start.elapsed().as_secs_f64();
        let rate = self.finished as f64 / elapsed.max(1e-9) * 60.0;
        let left = (self.total - self.finished) as f64 / (rate / 60.0).max(1e-9);
        eprintln!(
            "[{}/{}] run {index} {} in {took_s:.1} s · {} not successful · {rate:.1} runs/min · {} left",
            self.finished,
            self.total,
            outcome.word(),
            self.failed,
            duration(left)
        );
    }
}

/// `s` seconds as `1 h 2 min`, `3 min 4 s` or `5 s`.
fn duration(s: f64) -> String {
    let s = s.round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {} s", s / 60, s % 60),
        _ => format!("{} h {} min", s / 3600, s % 3600 / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every shipped campaign loads, names figures of the summary, and each of its runs is a
    /// valid scenario (what `launcher sweep` checks before it flies any).
    #[test]
    fn every_shipped_campaign_is_valid_before_any_run() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../campaigns");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).expect("campaigns/").flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "toml") {
                let c = Campaign::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                if let Err(e) = check(&c) {
                    panic!("{}: {e}", p.display());
                }
                n += 1;
            }
        }
        assert!(n >= 4, "{n} campaigns");
    }
}
