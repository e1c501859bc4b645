//! Run ids: their form, a run's iceoryx2 config prefix, and the run a shared-memory file
//! belongs to.

/// iceoryx2's root path for the stack's runs: its node and service files (`nodes/`,
/// `services/`), beside the shared memory itself, on the tmpfs of `/dev/shm`. iceoryx2's
/// default, `/tmp/iceoryx2/`, is a disk directory on most machines, where creating and
/// removing the few hundred small files a run's start makes cost 0.4 s of kernel time a run
/// (ext4's inode allocation).
pub const IOX_ROOT: &str = "/dev/shm/flightstack/";

/// Checks that a run id is a valid namespace: 1 to 40 characters of `[a-z0-9-]`.
pub fn validate_run_id(run_id: &str) -> Result<(), String> {
    if run_id.is_empty() || run_id.len() > 40 {
        return Err(format!("run id '{run_id}' must have 1 to 40 characters"));
    }
    if !run_id
        .bytes()
        .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
    {
        return Err(format!("run id '{run_id}' may hold only a-z, 0-9 and '-'"));
    }
    Ok(())
}

/// The iceoryx2 file prefix of a run: every shared-memory file of the run starts with it,
/// so a run's resources are found and removed by prefix. Run ids hold no `_`, so no run's
/// prefix is a prefix of another's.
pub fn config_prefix(run_id: &str) -> String {
    format!("fs_{run_id}_")
}

/// The run id of an iceoryx2 file of the stack, from its name (the inverse of
/// [`config_prefix`]).
pub fn run_id_of_file(name: &str) -> Option<&str> {
    let rest = name.strip_prefix("fs_")?;
    let id = &rest[..rest.find('_')?];
    validate_run_id(id).is_ok().then_some(id)
}
