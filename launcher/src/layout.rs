//! Where and how the processes of a run run: the scenario's `[realtime]` table, or, when it
//! has none (and always in lockstep), a default layout the launcher applies where the
//! machine allows it.
//!
//! The default is the layout `scenarios/timing.toml` was tuned to on a 2-core machine: the
//! 1 kHz chain (plant, estimator, controller, mixer) on the last core the launcher may use,
//! under SCHED_FIFO with the consumers (85) above the plant (80), so each hop of a tick is a
//! same-core preemption; the plant sleeps to 300 us before each tick's deadline and spins the
//! rest; the guidance, the recorder and the launcher on the other cores, so a 10-40 ms solve
//! or a chunk's compression never delays a tick. In lockstep the same placement, without the
//! deadline spin, and the services' waits block: a tick is then four same-core switches
//! (about 3 us each on this VM) where polling processes on two cores took turns, and the
//! recorder has the other core to itself. It needs at least two cores and SCHED_FIFO;
//! without either the run goes on with the kernel's placement (lockstep: polling waits),
//! and the summary says why.

use ipc_types::ServiceId;
use scenario::{RealtimeSetting, Scenario, TimeMode};

/// The plant's deadline spin of the default layout (us).
pub const DEFAULT_DEADLINE_SPIN_US: u64 = 300;

/// The layout of a run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Layout {
    /// Core and priority per service.
    pub settings: Vec<RealtimeSetting>,
    /// The plant's deadline spin the launcher passes (the default layout, when the scenario
    /// sets none).
    pub plant_deadline_spin_us: Option<u64>,
    /// Where the launcher itself runs (the default layout: off the chain's core).
    pub launcher_cpus: Vec<usize>,
    /// What was chosen and why, for the summary.
    pub notes: Vec<String>,
    /// Lockstep waits block (`--lockstep-blocks` to the flight services): the lockstep
    /// layout, where a poller would starve the chain's core.
    pub lockstep_blocks: bool,
    /// The cores the launcher could use when the layout was chosen (before it pinned
    /// itself): a setting's core is checked against them, a successor's too.
    pub cpus: Vec<usize>,
}

/// The cores this process may run on (its affinity mask), in order.
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is the empty set; sched_getaffinity fills it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: `set` outlives the call and has the size passed.
    let rc = unsafe { libc::sched_getaffinity(0, size_of::<libc::cpu_set_t>(), &mut set) };
    if rc != 0 {
        return Vec::new();
    }
    // SAFETY: CPU_ISSET reads within `set`.
    (0..libc::CPU_SETSIZE as usize)
        .filter(|&c| unsafe { libc::CPU_ISSET(c, &set) })
        .collect()
}

/// Whether this process may use SCHED_FIFO: tried on the calling thread at priority 1,
/// then put back to the policy it had.
pub fn fifo_permitted() -> Result<(), String> {
    // SAFETY: sched_getscheduler/sched_getparam/sched_setscheduler on the calling thread
    // (0), with params that outlive the calls.
    unsafe {
        let policy = libc::sched_getscheduler(0);
        let mut old = libc::sched_param { sched_priority: 0 };
        libc::sched_getparam(0, &mut old);
        let fifo = libc::sched_param { sched_priority: 1 };
        if libc::sched_setscheduler(0, libc::SCHED_FIFO, &fifo) != 0 {
            return Err(format!(
                "SCHED_FIFO refused: {} (needs CAP_SYS_NICE, or an rtprio limit in /etc/security/limits.conf)",
                std::io::Error::last_os_error()
            ));
        }
        libc::sched_setscheduler(0, policy.max(0), &old);
    }
    Ok(())
}

/// A readable list of cores, `0-1` or `0, 2, 5`.
pub fn cpu_list(cpus: &[usize]) -> String {
    match cpus {
        [] => "none".into(),
        [a, .., b] if b - a + 1 == cpus.len() => format!("{a}-{b}"),
        _ => cpus
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// The layout of `sc` in its mode, on a machine whose launcher may use `cpus` and may (or
/// may not, with the reason) use SCHED_FIFO.
///
/// Lockstep gets the default layout too, with blocking waits (`--lockstep-blocks`): each
/// hop of a tick is then one same-core switch, and the other core is the recorder's. A
/// `[realtime]` table is for realtime runs and is not applied in lockstep. Without the
/// layout, lockstep waits poll and the kernel places the processes.
pub fn choose(sc: &Scenario, cpus: Vec<usize>, fifo: Result<(), String>) -> Layout {
    let layout = place(sc, &cpus, fifo);
    Layout { cpus, ..layout }
}

/// `launcher start --one-core N`, lockstep: every process of the run on core `core`, the
/// waits blocking, no SCHED_FIFO (a FIFO chain sharing its core would starve the launcher
/// and the guidance): a tick is the kernel's same-core wakeups, and a campaign's parallel
/// runs, each on a core of its own, never meet. A core the launcher may not use, or a
/// realtime run, gets [`choose`]'s layout, and its note says why.
pub fn one_core(sc: &Scenario, core: usize, cpus: Vec<usize>, fifo: Result<(), String>) -> Layout {
    let refused = |why: String| {
        let mut l = choose(sc, cpus.clone(), fifo.clone());
        l.notes
            .insert(0, format!("layout: --one-core {core} not applied ({why})"));
        l
    };
    if sc.mode != TimeMode::Lockstep {
        return refused("it is for lockstep runs".into());
    }
    if !cpus.contains(&core) {
        return refused(format!("the launcher may use cpu {} only", cpu_list(&cpus)));
    }
    let settings = ServiceId::ALL
        .into_iter()
        .map(|service| RealtimeSetting {
            service,
            cpu: Some(core),
            priority: None,
        })
        .collect();
    Layout {
        settings,
        launcher_cpus: vec![core],
        notes: vec![format!(
            "layout: one-core lockstep: every process on cpu {core}, blocking waits"
        )],
        lockstep_blocks: true,
        cpus,
        ..Layout::default()
    }
}

fn place(sc: &Scenario, cpus: &[usize], fifo: Result<(), String>) -> Layout {
    let lockstep = sc.mode == TimeMode::Lockstep;
    if !lockstep && !sc.realtime.is_empty() {
        return Layout {
            settings: sc.realtime.clone(),
            notes: vec!["layout: the scenario's [realtime] table".into()],
            ..Layout::default()
        };
    }
    let refused = |why: String| Layout {
        notes: vec![match lockstep {
            false => format!(
                "layout: the default realtime layout was not applied ({why}); the kernel places the processes"
            ),
            true => format!(
                "layout: the default lockstep layout was not applied ({why}); the waits poll and the kernel places the processes"
            ),
        }],
        ..Layout::default()
    };
    let (Some(&first), Some(&last)) = (cpus.first(), cpus.last()) else {
        return refused("the launcher's cores are unknown".into());
    };
    if cpus.len() < 2 {
        return refused(format!(
            "only cpu {} is available to the launcher: it needs one core for the 1 kHz chain and one for the rest",
            cpu_list(cpus)
        ));
    }
    if let Err(why) = fifo {
        return refused(why);
    }
    let others: Vec<usize> = cpus.iter().copied().filter(|&c| c != last).collect();
    let chain = |service, priority| RealtimeSetting {
        service,
        cpu: Some(last),
        priority: Some(priority),
    };
    let mut settings = vec![
        chain(ServiceId::Plant, 80),
        chain(ServiceId::Estimator, 85),
        chain(ServiceId::Controller, 85),
        chain(ServiceId::Mixer, 85),
    ];
    for service in [ServiceId::Guidance, ServiceId::Recorder] {
        settings.push(RealtimeSetting {
            service,
            cpu: Some(first),
            priority: None,
        });
    }
    let placement = format!(
        "the 1 kHz chain on cpu {last} under SCHED_FIFO (plant 80, estimator, controller and mixer 85), the guidance and the recorder on cpu {first}, the launcher on cpu {}",
        cpu_list(&others)
    );
    if lockstep {
        let mut note = format!("layout: default lockstep: {placement}, blocking waits");
        if !sc.realtime.is_empty() {
            note.push_str(" (the scenario's [realtime] table is for realtime runs)");
        }
        return Layout {
            settings,
            launcher_cpus: others,
            notes: vec![note],
            lockstep_blocks: true,
            ..Layout::default()
        };
    }
    let spin = (sc.plant.deadline_spin_us == 0).then_some(DEFAULT_DEADLINE_SPIN_US);
    let mut note = format!("layout: default (the scenario has no [realtime] table): {placement}");
    match spin {
        Some(us) => note.push_str(&format!(", the plant's deadline spin {us} us")),
        None => note.push_str(&format!(
            ", the plant's deadline spin the scenario's {} us",
            sc.plant.deadline_spin_us
        )),
    }
    Layout {
        settings,
        plant_deadline_spin_us: spin,
        launcher_cpus: others,
        notes: vec![note],
        ..Layout::default()
    }
}

/// The launcher pinned off the chain's core for a run; its cores as before when dropped (a
/// `fault-table` flies its next scenarios from the same process, and its children inherit
/// its affinity).
pub struct PinnedSelf(Vec<usize>);

impl PinnedSelf {
    /// Pins the launcher to `cpus`: the guard, and what was done or why not.
    pub fn pin(cpus: &[usize]) -> (Self, String) {
        let before = allowed_cpus();
        (Self(before), pin_self(cpus))
    }
}

impl Drop for PinnedSelf {
    fn drop(&mut self) {
        if !self.0.is_empty() {
            pin_self(&self.0);
        }
    }
}

/// Pins the calling process's threads to `cpus`; what was done or why not.
fn pin_self(cpus: &[usize]) -> String {
    match set_affinity(&threads(None), cpus) {
        Ok(()) => format!("launcher: cpu {}", cpu_list(cpus)),
        Err(e) => format!("launcher: pinning to cpu {} refused: {e}", cpu_list(cpus)),
    }
}

/// The threads of process `pid` (`None`: this one), from `/proc`; the process alone when
/// they cannot be read.
pub fn threads(pid: Option<u32>) -> Vec<libc::pid_t> {
    let dir = pid.map_or("/proc/self/task".to_string(), |p| format!("/proc/{p}/task"));
    std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok())
                .collect()
        })
        .unwrap_or_else(|_| vec![pid.map_or(0, |p| p as libc::pid_t)])
}

/// Pins each of `tasks` to the cores `cpus`; the first refusal.
pub fn set_affinity(tasks: &[libc::pid_t], cpus: &[usize]) -> std::io::Result<()> {
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes within it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &c in cpus {
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    for &t in tasks {
        // SAFETY: sched_setaffinity reads `set`, which outlives the call.
        if unsafe { libc::sched_setaffinity(t, size_of::<libc::cpu_set_t>(), &set) } != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(mode: TimeMode, table: bool) -> Scenario {
        let mut sc = Scenario::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/paper-a.toml"
        )))
        .expect("paper-a");
        sc.mode = mode;
        if table {
            sc.realtime = vec![RealtimeSetting {
                service: ServiceId::Plant,
                cpu: Some(0),
                priority: None,
            }];
        }
        sc
    }

    #[test]
    fn the_default_layout_puts_the_chain_on_the_last_core() {
        let l = choose(&scenario(TimeMode::Realtime, false), vec![0, 1], Ok(()));
        let of = |s| l.settings.iter().find(|r| r.service == s).cloned();
        assert_eq!(of(ServiceId::Plant).and_then(|r| r.priority), Some(80));
        for s in [
            ServiceId::Estimator,
            ServiceId::Controller,
            ServiceId::Mixer,
        ] {
            assert_eq!(
                of(s).map(|r| (r.cpu, r.priority)),
                Some((Some(1), Some(85)))
            );
        }
        for s in [ServiceId::Guidance, ServiceId::Recorder] {
            assert_eq!(of(s).map(|r| (r.cpu, r.priority)), Some((Some(0), None)));
        }
        assert_eq!(l.plant_deadline_spin_us, Some(DEFAULT_DEADLINE_SPIN_US));
        assert_eq!(l.launcher_cpus, vec![0]);
        // On cores 2, 5 and 7 of a larger machine: the chain on 7, the rest on 2.
        let l = choose(&scenario(TimeMode::Realtime, false), vec![2, 5, 7], Ok(()));
        assert!(l.settings.iter().take(4).all(|r| r.cpu == Some(7)));
        assert_eq!(l.launcher_cpus, vec![2, 5]);
    }

    #[test]
    fn the_default_layout_is_refused_with_its_reason() {
        let one = choose(&scenario(TimeMode::Realtime, false), vec![0], Ok(()));
        assert!(one.settings.is_empty() && one.plant_deadline_spin_us.is_none());
        assert!(
            one.notes[0].contains("only cpu 0 is available"),
            "{:?}",
            one.notes
        );
        let no_fifo = choose(
            &scenario(TimeMode::Realtime, false),
            vec![0, 1],
            Err("SCHED_FIFO refused: EPERM".into()),
        );
        assert!(no_fifo.settings.is_empty());
        assert!(
            no_fifo.notes[0].contains("SCHED_FIFO refused"),
            "{:?}",
            no_fifo.notes
        );
    }

    #[test]
    fn a_realtime_table_wins_in_realtime_and_lockstep_blocks_on_the_default_layout() {
        let l = choose(&scenario(TimeMode::Realtime, true), vec![0, 1], Ok(()));
        assert_eq!(l.settings.len(), 1);
        assert!(l.plant_deadline_spin_us.is_none() && l.launcher_cpus.is_empty());
        assert!(!l.lockstep_blocks);
        // Lockstep: the default placement, table or not, blocking waits, no deadline spin.
        for table in [false, true] {
            let l = choose(&scenario(TimeMode::Lockstep, table), vec![0, 1], Ok(()));
            assert_eq!(l.settings.len(), 6, "{l:?}");
            assert!(l.settings.iter().take(4).all(|r| r.cpu == Some(1)));
            assert!(l.lockstep_blocks && l.plant_deadline_spin_us.is_none());
            assert_eq!(l.launcher_cpus, vec![0]);
            assert_eq!(l.cpus, vec![0, 1]);
            assert_eq!(
                l.notes[0].contains("[realtime] table"),
                table,
                "{:?}",
                l.notes
            );
        }
        // Refused: polling waits, and the reason.
        let one = choose(&scenario(TimeMode::Lockstep, false), vec![0], Ok(()));
        assert!(one.settings.is_empty() && !one.lockstep_blocks);
        assert!(one.notes[0].contains("the waits poll"), "{:?}", one.notes);
        let no_fifo = choose(
            &scenario(TimeMode::Lockstep, false),
            vec![0, 1],
            Err("SCHED_FIFO refused: EPERM".into()),
        );
        assert!(no_fifo.settings.is_empty() && !no_fifo.lockstep_blocks);
    }

    #[test]
    fn one_core_puts_every_process_on_its_core_in_lockstep_only() {
        let l = one_core(&scenario(TimeMode::Lockstep, false), 1, vec![0, 1], Ok(()));
        assert!(l.lockstep_blocks && l.launcher_cpus == [1]);
        assert_eq!(l.settings.len(), ServiceId::ALL.len());
        assert!(
            l.settings
                .iter()
                .all(|s| s.cpu == Some(1) && s.priority.is_none())
        );
        let far = one_core(&scenario(TimeMode::Lockstep, false), 7, vec![0, 1], Ok(()));
        assert!(
            far.notes[0].contains("--one-core 7 not applied (the launcher may use cpu 0-1 only)"),
            "{:?}",
            far.notes
        );
        assert!(far.notes[1].contains("default lockstep"), "{:?}", far.notes);
        let rt = one_core(&scenario(TimeMode::Realtime, false), 1, vec![0, 1], Ok(()));
        assert!(
            rt.notes[0].contains("it is for lockstep runs"),
            "{:?}",
            rt.notes
        );
        assert_ne!(rt.settings, l.settings);
    }

    #[test]
    fn cpu_lists_read_as_ranges() {
        assert_eq!(cpu_list(&[0, 1]), "0-1");
        assert_eq!(cpu_list(&[3]), "3");
        assert_eq!(cpu_list(&[0, 2, 5]), "0, 2, 5");
    }
}
