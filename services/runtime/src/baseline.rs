//! The baseline transport of `launcher timing`: the plant-to-estimator hop carried, in the same
//! run and between the same two processes, over a Unix domain datagram socket as well as over
//! iceoryx2, so the report can state their ratio.
//!
//! The launcher names the socket in [`BASELINE_ENV`]; only then do the plant and the
//! estimator open it. Each datagram is the tick's simulated time and the sender's
//! `CLOCK_MONOTONIC` stamp; the receiver, a thread of its own blocked in `recv`, stamps its
//! wakeup and keeps the difference.

use crate::clock::monotonic_ns;
use crate::error::{Context, Result};
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The environment variable naming the baseline socket's path.
pub const BASELINE_ENV: &str = "FLIGHTSTACK_BASELINE_UDS";

/// The baseline socket's path, when this is a timing run.
pub fn baseline_path() -> Option<PathBuf> {
    std::env::var_os(BASELINE_ENV).map(PathBuf::from)
}

/// The sending end (the plant).
pub struct BaselineSender {
    sock: UnixDatagram,
}

impl BaselineSender {
    /// Connects to the receiver's socket (the estimator binds it before it reports READY,
    /// and the plant starts after that).
    pub fn connect(path: &Path) -> Result<Self> {
        let sock = UnixDatagram::unbound().context("creating the baseline socket")?;
        sock.connect(path)
            .with_context(|| format!("connecting the baseline socket {}", path.display()))?;
        sock.set_nonblocking(true)
            .context("making the baseline socket non-blocking")?;
        Ok(Self { sock })
    }

    /// Sends the stamp of tick `t_ns`; a full socket drops it (the receiver is behind).
    pub fn send(&self, t_ns: u64) {
        let mut buf = [0u8; 16];
        buf[..8].copy_from_slice(&t_ns.to_le_bytes());
        buf[8..].copy_from_slice(&monotonic_ns().to_le_bytes());
        let _ = self.sock.send(&buf);
    }
}

/// The receiving end (the estimator): a thread collecting hop latencies.
pub struct BaselineReceiver {
    latencies: Arc<Mutex<Vec<u32>>>,
    path: PathBuf,
}

impl BaselineReceiver {
    /// Binds `path` (removing a stale socket file) and starts the receiving thread.
    pub fn bind(path: &Path) -> Result<Self> {
        let _ = std::fs::remove_file(path);
        let sock = UnixDatagram::bind(path)
            .with_context(|| format!("binding the baseline socket {}", path.display()))?;
        let latencies = Arc::new(Mutex::new(Vec::with_capacity(4096)));
        let sink = Arc::clone(&latencies);
        std::thread::Builder::new()
            .name("baseline-uds".into())
            .spawn(move || {
                let mut buf = [0u8; 16];
                while let Ok(n) = sock.recv(&mut buf) {
                    let now = monotonic_ns();
                    if n != 16 {
                        continue;
                    }
                    let mut sent = [0u8; 8];
                    sent.copy_from_slice(&buf[8..]);
                    let lat = now.saturating_sub(u64::from_le_bytes(sent));
                    if let Ok(mut v) = sink.lock()
                        && v.len() < 65_536
                    {
                        v.push(u32::try_from(lat).unwrap_or(u32::MAX));
                    }
                }
            })
            .context("starting the baseline receiver")?;
        Ok(Self {
            latencies,
            path: path.into(),
        })
    }

    /// Takes up to `max` collected latencies (ns), oldest first.
    pub fn take(&self, max: usize) -> Vec<u32> {
        match self.latencies.lock() {
            Ok(mut v) => {
                let n = v.len().min(max);
                v.drain(..n).collect()
            }
            Err(_) => Vec::new(),
        }
    }
}

impl Drop for BaselineReceiver {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_datagram_arrives_with_its_latency() {
        let path =
            std::env::temp_dir().join(format!("fs-baseline-test-{}.sock", std::process::id()));
        let rx = BaselineReceiver::bind(&path).expect("bind");
        let tx = BaselineSender::connect(&path).expect("connect");
        for k in 0..10 {
            tx.send(k);
        }
        let t0 = std::time::Instant::now();
        let mut got = Vec::new();
        while got.len() < 10 && t0.elapsed().as_secs() < 5 {
            got.extend(rx.take(100));
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        assert_eq!(got.len(), 10);
        assert!(got.iter().all(|&l| l < 1_000_000_000));
        drop(rx);
        assert!(!path.exists());
    }
}
