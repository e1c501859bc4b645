//! The run's child processes: spawned, reaped (so iceoryx2 sees a dead node as dead),
//! stopped in order with SIGTERM and, past a grace period, SIGKILL.

use anyhow::{Context, Result};
use ipc_types::ServiceId;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// One service process.
pub struct Proc {
    /// The service it runs.
    pub id: ServiceId,
    child: Child,
    /// Its exit status once reaped.
    pub status: Option<ExitStatus>,
}

/// Where the service binaries are: `--bin-dir`, or beside the launcher's own executable.
pub fn bin_dir(explicit: Option<&Path>) -> Result<PathBuf> {
    if let Some(d) = explicit {
        return Ok(d.into());
    }
    let exe = std::env::current_exe().context("locating the launcher's executable")?;
    Ok(exe
        .parent()
        .context("the launcher's executable has no directory")?
        .into())
}

impl Proc {
    /// Starts `bin_dir/<service> --run-id .. --scenario .. --mode ..`.
    pub fn spawn(
        bin_dir: &Path,
        id: ServiceId,
        run_id: &str,
        scenario: &Path,
        mode: &str,
        extra: &[&std::ffi::OsStr],
        env: &[(&str, &std::ffi::OsStr)],
    ) -> Result<Self> {
        let bin = bin_dir.join(id.name());
        let how = format!(
            "starting {} (the services are started from beside the launcher: cargo build --release, or cargo install --path launcher)",
            bin.display()
        );
        Self::start(
            &[bin.into_os_string()],
            &how,
            id,
            run_id,
            scenario,
            mode,
            extra,
            env,
        )
    }

    /// Starts the program that plays `id` (`[external.<service>] command`), with the
    /// command line of a service after its own arguments.
    #[allow(clippy::too_many_arguments)] // the command line of every service, and its program
    pub fn spawn_external(
        command: &[String],
        id: ServiceId,
        run_id: &str,
        scenario: &Path,
        mode: &str,
        extra: &[&std::ffi::OsStr],
        env: &[(&str, &std::ffi::OsStr)],
    ) -> Result<Self> {
        let how = format!(
            "starting {} for the {} ([external.{}] command {command:?}; the program is looked up on PATH)",
            command.first().map_or("", String::as_str),
            id.name(),
            id.name()
        );
        let program: Vec<std::ffi::OsString> = command.iter().map(Into::into).collect();
        Self::start(&program, &how, id, run_id, scenario, mode, extra, env)
    }

    #[allow(clippy::too_many_arguments)] // spawn's and spawn_external's, passed on
    fn start(
        program: &[std::ffi::OsString],
        how: &str,
        id: ServiceId,
        run_id: &str,
        scenario: &Path,
        mode: &str,
        extra: &[&std::ffi::OsStr],
        env: &[(&str, &std::ffi::OsStr)],
    ) -> Result<Self> {
        let parent = std::process::id() as libc::pid_t;
        let Some((bin, own)) = program.split_first() else {
            anyhow::bail!("{how}: no program");
        };
        let mut cmd = Command::new(bin);
        cmd.args(own);
        // SAFETY: between fork and exec only async-signal-safe calls: prctl, getppid, _exit.
        // The child gets SIGTERM when the launcher dies (even by SIGKILL), so it stops and
        // cleans up its own ports; if the launcher died before prctl, the child exits.
        unsafe {
            use std::os::unix::process::CommandExt;
            cmd.pre_exec(move || {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let child = cmd
            .envs(env.iter().copied())
            .args(extra)
            .arg("--run-id")
            .arg(run_id)
            .arg("--scenario")
            .arg(scenario)
            .arg("--mode")
            .arg(mode)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| how.to_string())?;
        Ok(Self {
            id,
            child,
            status: None,
        })
    }

    /// Process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Pins every thread of the process to `cpu` and gives it SCHED_FIFO `priority`, as far
    /// as the system allows: what was applied, or why not, in one line.
    pub fn apply_realtime(
        &self,
        cpu: Option<usize>,
        priority: Option<i32>,
        allowed: &[usize],
    ) -> String {
        let tasks = crate::layout::threads(Some(self.pid()));
        let mut done = Vec::new();
        let mut refused = Vec::new();
        if let Some(cpu) = cpu.filter(|c| !allowed.contains(c)) {
            refused.push(format!(
                "pinning to cpu {cpu} refused: no such core here (the launcher may use cpu {})",
                crate::layout::cpu_list(allowed)
            ));
        } else if let Some(cpu) = cpu {
            match crate::layout::set_affinity(&tasks, &[cpu]) {
                Ok(()) => done.push(format!("cpu {cpu}")),
                Err(e) => refused.push(format!("pinning to cpu {cpu} refused: {e}")),
            }
        }
        if let Some(p) = priority {
            let param = libc::sched_param { sched_priority: p };
            let failed = tasks.iter().find_map(|&t| {
                // SAFETY: sched_setscheduler reads `param`, which outlives the call.
                let rc = unsafe { libc::sched_setscheduler(t, libc::SCHED_FIFO, &param) };
                (rc != 0).then(std::io::Error::last_os_error)
            });
            match failed {
                None => done.push(format!("SCHED_FIFO {p}")),
                Some(e) => refused.push(format!(
                    "SCHED_FIFO {p} refused: {e} (needs CAP_SYS_NICE, or an rtprio limit in /etc/security/limits.conf)"
                )),
            }
        }
        let mut out = format!("{}: ", self.id.name());
        out.push_str(&done.join(", "));
        if !refused.is_empty() {
            if !done.is_empty() {
                out.push_str("; ");
            }
            out.push_str(&refused.join("; "));
        }
        out
    }

    /// CPU time the process has used so far (user + system), from `/proc/<pid>/stat`; `None`
    /// once it is reaped or where /proc cannot be read.
    pub fn cpu_seconds(&self) -> Option<f64> {
        if self.status.is_some() {
            return None;
        }
        let stat = std::fs::read_to_string(format!("/proc/{}/stat", self.child.id())).ok()?;
        // Fields after the command name, which is in parentheses and may hold spaces.
        let rest = &stat[stat.rfind(')')? + 2..];
        let f: Vec<&str> = rest.split_whitespace().collect();
        let (utime, stime): (f64, f64) = (f.get(11)?.parse().ok()?, f.get(12)?.parse().ok()?);
        // SAFETY: sysconf has no preconditions.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
        (hz > 0.0).then(|| (utime + stime) / hz)
    }

    /// Reaps the process if it has exited; returns its status then.
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none()
            && let Ok(Some(s)) = self.child.try_wait()
        {
            self.status = Some(s);
        }
        self.status
    }

    /// Sends a signal (no-op once reaped).
    pub fn signal(&self, sig: libc::c_int) {
        if self.status.is_none() {
            // SAFETY: kill(2) on our own child's pid, which is not reaped yet, so the pid is
            // still ours.
            unsafe { libc::kill(self.child.id() as libc::pid_t, sig) };
        }
    }

    /// SIGTERM, then waits up to `grace` (calling `between` meanwhile, to keep draining the
    /// bus so the process is never blocked on a full queue), then SIGKILL. Returns whether
    /// it exited by itself.
    pub fn stop(&mut self, grace: Duration, mut between: impl FnMut()) -> bool {
        if self.poll().is_some() {
            return true;
        }
        self.signal(libc::SIGTERM);
        let t0 = Instant::now();
        let mut last_term = t0;
        while t0.elapsed() < grace {
            if self.poll().is_some() {
                return true;
            }
            // Again every 100 ms: a SIGTERM that came just before a blocking wait began is
            // not seen by it; the next one interrupts it.
            if last_term.elapsed() >= Duration::from_millis(100) {
                self.signal(libc::SIGTERM);
                last_term = Instant::now();
            }
            between();
            std::thread::sleep(Duration::from_millis(1));
        }
        self.signal(libc::SIGKILL);
        let _ = self.child.wait().map(|s| self.status = Some(s));
        false
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.poll().is_none() {
            self.signal(libc::SIGKILL);
            let _ = self.child.wait();
        }
    }
}
