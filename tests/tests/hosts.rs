//! Two "hosts" on one machine: two network namespaces joined by a veth pair, each process
//! group in a mount namespace of its own with a private `/dev/shm` and iceoryx2 directory, so
//! nothing passes between them through shared memory: only the bridge's TCP crosses, over
//! the veth pair. The vehicle's host flies paper-a with its guidance on the other host; in
//! lockstep the flight is the local one to the bit. It needs root (and `ip`): without, the
//! test says skipped.

use e2e::{ChildGuard, run_id, test_logs, wait_child};
use std::process::{Command, Stdio};
use std::time::Duration;

/// The two namespaces, removed (with the veth pair) when dropped.
struct Hosts {
    vehicle: String,
    ground: String,
    /// The ground host's address.
    ground_ip: String,
}

impl Hosts {
    /// The namespaces, or why not.
    fn new() -> Result<Self, String> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            return Err("needs root (network and mount namespaces)".into());
        }
        let pid = std::process::id();
        let k = pid % 200 + 20;
        let h = Self {
            vehicle: format!("fsveh-{pid}"),
            ground: format!("fsgnd-{pid}"),
            ground_ip: format!("10.78.{k}.2"),
        };
        let (a, b) = (format!("fsha{pid}"), format!("fshb{pid}"));
        let ip = |args: &[&str]| -> Result<(), String> {
            let out = Command::new("ip")
                .args(args)
                .output()
                .map_err(|e| format!("ip: {e}"))?;
            match out.status.success() {
                true => Ok(()),
                false => Err(format!(
                    "ip {}: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&out.stderr).trim()
                )),
            }
        };
        ip(&["netns", "add", &h.vehicle])?;
        ip(&["netns", "add", &h.ground])?;
        ip(&["link", "add", &a, "type", "veth", "peer", "name", &b])?;
        for (ns, dev, addr) in [
            (&h.vehicle, &a, format!("10.78.{k}.1/30")),
            (&h.ground, &b, format!("10.78.{k}.2/30")),
        ] {
            ip(&["link", "set", dev, "netns", ns])?;
            ip(&["-n", ns, "addr", "add", &addr, "dev", dev])?;
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(h)
    }

    /// `program args` on host `ns`, with its own `/dev/shm` (which holds the iceoryx2 root,
    /// `ipc_types::IOX_ROOT`, too).
    fn on(ns: &str, program: &str, args: &[&str]) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns, "sh", "-c"])
            .arg("mount -t tmpfs fs-shm /dev/shm && exec \"$0\" \"$@\"")
            .arg(e2e::bin(program))
            .args(args);
        c
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for ns in [&self.vehicle, &self.ground] {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

#[test]
fn offboard_guidance_on_another_host_flies_the_local_flight_to_the_bit() {
    let hosts = match Hosts::new() {
        Ok(h) => h,
        Err(why) => {
            e2e::skip(&why);
            return;
        }
    };
    let _rt = e2e::realtime_lock();
    let endpoint = format!("tcp/{}:7447", hosts.ground_ip);
    let mut guidance = ChildGuard(
        Hosts::on(
            &hosts.ground,
            "guidance",
            &["--zenoh", &endpoint, "--runs", "1"],
        )
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("the ground host's guidance"),
    );
    let id = run_id("hosts-offboard");
    let logs = test_logs();
    std::fs::create_dir_all(&logs).expect("the logs");
    let scenario = e2e::scenario("paper-a.toml");
    let remote = format!("guidance={endpoint}");
    let out = Hosts::on(
        &hosts.vehicle,
        "launcher",
        &[
            "start",
            scenario.to_str().expect("utf-8"),
            "--json",
            "--run-id",
            &id,
            "--output-dir",
            logs.to_str().expect("utf-8"),
            "--remote",
            &remote,
        ],
    )
    .stdin(Stdio::null())
    .output()
    .expect("the vehicle host's launcher");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let st = wait_child(
        &mut guidance,
        Duration::from_secs(30),
        "the ground's guidance",
    );
    assert!(st.success(), "the ground's guidance: {st}");
    let j: serde_json::Value =
        serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("the summary");
    assert_eq!(e2e::digest(&j), e2e::pinned_digest("paper-a"));
    assert_eq!(j["remote"]["guidance"], endpoint.as_str());
    assert!(
        j["bridge"]["plan_link_ms"]["p50"]
            .as_f64()
            .is_some_and(|ms| ms > 0.0)
    );
    // Nothing of the run is in this host's shared memory: the vehicle's had its own.
    e2e::assert_no_resources(&id);
}
