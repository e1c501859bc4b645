//! `flightstack._native`: the stack's own runtime for Python. The same [`runtime::Bus`],
//! ports, event services, waker and wire types as every Rust service, so a Python process
//! is one more node of the run: it waits on a topic's event (no polling), takes messages
//! as copies or as read-only views of the sample in shared memory, publishes with the
//! header a Rust publisher stamps (its sequence number and clocks) and the scenario's
//! topic faults, and reports on `health/<service>`. The pure-Python `flightstack` package
//! wraps it (numpy structured scalars, `flightstack.Service`).
//!
//! Each file holds one idea: `ports.rs` the topic-typed ports behind one dynamic face,
//! `view.rs` a held sample and its buffer, `scenario.rs` what a service reads of its
//! scenario.

mod ports;
mod scenario;
mod view;

use ports::{AnyPub, AnySub};
use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use runtime::{Bus, Delivery, WaitMode};
use std::time::Duration;
use view::View;

/// A runtime error as Python's RuntimeError, its chain of causes in the message.
fn err(e: impl std::error::Error) -> PyErr {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    PyRuntimeError::new_err(text)
}

fn topic_of(path: &str) -> PyResult<ipc_types::Topic> {
    ipc_types::Topic::from_path(path).ok_or_else(|| {
        let mut all = Vec::new();
        ports::each_topic(|t, _, _| all.push(t.path()));
        PyKeyError::new_err(format!(
            "no topic '{path}' in the stack (topics: {})",
            all.join(", ")
        ))
    })
}

/// One node of a run's namespace.
#[pyclass(unsendable)]
struct Node {
    bus: Option<Bus>,
}

impl Node {
    fn bus(&self) -> PyResult<&Bus> {
        self.bus
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("this node is closed"))
    }
}

#[pymethods]
impl Node {
    /// The node `name` of run `run_id`; its subscribers wait as `waits` says: "block"
    /// (realtime: sem_wait until the event), "poll" (lockstep: iceoryx2's timed wait) or
    /// "block-timed" (lockstep on the blocking layout: blocks, the timeout kept by a waker
    /// thread to within 5 ms).
    #[new]
    #[pyo3(signature = (run_id, name, waits = "block"))]
    fn new(run_id: &str, name: &str, waits: &str) -> PyResult<Self> {
        let waits = match waits {
            "block" => WaitMode::Block,
            "poll" => WaitMode::Poll,
            "block-timed" => WaitMode::BlockTimed,
            other => {
                return Err(PyValueError::new_err(format!(
                    "waits must be \"block\", \"poll\" or \"block-timed\", got \"{other}\""
                )));
            }
        };
        let bus = Bus::new(run_id, name, waits).map_err(err)?;
        Ok(Self { bus: Some(bus) })
    }

    /// Arms the scenario's topic faults (drop, delay, corrupt, pause) on the publishers
    /// made from now on, as a Rust service does: the scenario file at `path`.
    fn arm_faults(&mut self, path: &str) -> PyResult<()> {
        let sc = ::scenario::Scenario::load(std::path::Path::new(path)).map_err(err)?;
        self.bus
            .as_mut()
            .ok_or_else(|| PyRuntimeError::new_err("this node is closed"))?
            .arm_faults(&sc.faults);
        Ok(())
    }

    /// A subscriber of `topic`; `woken`: its waits are woken by the topic's event (else
    /// `wait` sleeps its timeout).
    #[pyo3(signature = (topic, woken = true))]
    fn subscriber(&self, topic: &str, woken: bool) -> PyResult<Subscriber> {
        let t = topic_of(topic)?;
        let inner = ports::subscriber(self.bus()?, t, woken).map_err(err)?;
        Ok(Subscriber { inner })
    }

    /// A publisher of `topic`: `reliable` waits for room in a full queue (lockstep), else a
    /// full subscriber misses the message (realtime).
    #[pyo3(signature = (topic, reliable = true))]
    fn publisher(&self, topic: &str, reliable: bool) -> PyResult<Publisher> {
        let t = topic_of(topic)?;
        let delivery = if reliable {
            Delivery::Reliable
        } else {
            Delivery::BestEffort
        };
        let inner = ports::publisher(self.bus()?, t, delivery).map_err(err)?;
        Ok(Publisher { inner })
    }

    /// The health reporter of `service` (`health/<service>`).
    fn health(&self, service: &str) -> PyResult<Health> {
        let id = ipc_types::ServiceId::from_name(service).ok_or_else(|| {
            PyValueError::new_err(format!(
                "no service '{service}' (services: {})",
                ipc_types::ServiceId::ALL
                    .iter()
                    .map(|s| s.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?;
        let inner = self.bus()?.health(id).map_err(err)?;
        Ok(Health { inner })
    }

    /// Removes the node (its ports stay usable until they are dropped).
    fn close(&mut self) {
        self.bus = None;
    }
}

/// A subscriber of one topic with its listener.
#[pyclass(unsendable)]
struct Subscriber {
    inner: Box<dyn AnySub>,
}

/// A pointer that crosses into a GIL-free section of the same thread.
struct SameThread<T: ?Sized>(*const T);
// SAFETY: the pointer is only dereferenced inside `Python::detach`, which runs its closure
// on the calling thread, while the pointee (owned by a pyclass borrowed for the call)
// lives.
unsafe impl<T: ?Sized> Send for SameThread<T> {}
// SAFETY: as above: one thread only.
unsafe impl<T: ?Sized> Sync for SameThread<T> {}

#[pymethods]
impl Subscriber {
    /// Blocks (the GIL released) until the topic's event fires or `timeout_s` passes, then
    /// drains the event; whether an event came. A signal (SIGTERM) ends the wait: `False`.
    #[pyo3(signature = (timeout_s = 1.0))]
    fn wait(&self, py: Python<'_>, timeout_s: f64) -> PyResult<bool> {
        if !(timeout_s.is_finite() && timeout_s >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "timeout_s must be a finite number of seconds >= 0, got {timeout_s}"
            )));
        }
        let sub = SameThread(&*self.inner as *const dyn AnySub);
        let timeout = Duration::from_secs_f64(timeout_s);
        py.detach(move || {
            let s = sub;
            // SAFETY: see `SameThread`: `self` is borrowed for this call.
            unsafe { &*s.0 }.wait(timeout)
        })
        .map_err(err)
    }

    /// The next message's bytes (a copy), or None when the queue is empty.
    fn take<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyBytes>>> {
        let mut out = None;
        self.inner
            .with_next(&mut |b| out = Some(PyBytes::new(py, b)))
            .map_err(err)?;
        Ok(out)
    }

    /// The next message held in shared memory (a `View`), or None when the queue is empty.
    /// A subscriber holds at most `ipc_types::MAX_HELD_SAMPLES` at once: one more is an
    /// error naming the limit, never a wait.
    fn view(&self) -> PyResult<Option<View>> {
        match self.inner.hold() {
            Ok(h) => Ok(h.map(View::new)),
            Err(e) => Err(err(e)),
        }
    }

    /// Publishers the topic has now.
    fn publishers(&self) -> usize {
        self.inner.publishers()
    }

    /// The payload's size in bytes.
    #[getter]
    fn size(&self) -> usize {
        self.inner.size()
    }

    /// The payload's wire type name.
    #[getter]
    fn type_name(&self) -> &'static str {
        self.inner.topic().payload_name()
    }
}

/// A publisher of one topic with its notifier.
#[pyclass(unsendable)]
struct Publisher {
    inner: Box<dyn AnyPub>,
}

#[pymethods]
impl Publisher {
    /// Publishes `payload` (the wire type's bytes, header included: the header is stamped
    /// here, its sequence number and wall clock, with `sim_time_ns` and
    /// `source_sim_time_ns`), then notifies. Returns the sequence number sent. The
    /// scenario's faults on the topic act here, as in a Rust publisher.
    fn send(&mut self, payload: &[u8], sim_time_ns: u64, source_sim_time_ns: u64) -> PyResult<u64> {
        let size = self.inner.size();
        if payload.len() != size {
            return Err(PyValueError::new_err(format!(
                "{} carries {} bytes ({}), got {}",
                self.inner.topic().path(),
                size,
                self.inner.topic().payload_name(),
                payload.len()
            )));
        }
        self.inner
            .publish(payload, sim_time_ns, source_sim_time_ns)
            .map_err(err)
    }

    /// Messages sent so far.
    fn sent(&self) -> u64 {
        self.inner.sent()
    }

    /// The payload's size in bytes.
    #[getter]
    fn size(&self) -> usize {
        self.inner.size()
    }
}

/// `health/<service>`: state, counters and step times, as a Rust service reports them.
#[pyclass(unsendable)]
struct Health {
    inner: runtime::HealthReporter,
}

#[pymethods]
impl Health {
    /// Sets the state (one of `service_state`), reached at simulated time `sim_ns`;
    /// publishes at once when it changed.
    #[pyo3(signature = (state, sim_ns = 0))]
    fn set_state(&mut self, state: u32, sim_ns: u64) -> PyResult<()> {
        self.inner.set_state_at(state, sim_ns).map_err(err)
    }

    /// One step computed at simulated time `sim_ns` that took `wall_ns` from input to
    /// output; publishes every 100 ms of simulated time.
    fn step(&mut self, sim_ns: u64, wall_ns: u64) -> PyResult<()> {
        self.inner.step(sim_ns, wall_ns).map_err(err)
    }

    /// Counts `n` rejected inputs (reported within 10 ms of simulated time).
    fn rejected(&mut self, n: u64) {
        self.inner.counters().rejected_inputs += n;
    }

    /// Counts `n` deadline misses.
    fn missed(&mut self, n: u64) {
        self.inner.counters().deadline_misses += n;
    }

    /// Publishes the final counters with state STOPPING.
    fn finish(&mut self) -> PyResult<()> {
        self.inner.finish().map_err(err)
    }
}

/// Installs the stack's SIGINT and SIGTERM handlers (a flag, and blocking waits
/// interrupted), as every Rust service does.
#[pyfunction]
fn install_stop() -> PyResult<()> {
    runtime::StopFlag::install().map(|_| ()).map_err(err)
}

/// Whether SIGINT or SIGTERM asked this process to stop (after `install_stop`).
#[pyfunction]
fn stop_requested() -> bool {
    runtime::stop_requested()
}

/// The stack's topics: (path, wire type name, size in bytes), in the topic table's order.
#[pyfunction]
fn topics() -> Vec<(String, &'static str, usize)> {
    let mut out = Vec::new();
    ports::each_topic(|t, name, size| out.push((t.path(), name, size)));
    out
}

/// The scenario at `path` validated as every service loads it, with the time mode `mode`
/// (the launcher's `--mode`) when given: a JSON text of what a service reads of it.
#[pyfunction]
#[pyo3(signature = (path, mode = None))]
fn scenario_json(path: &str, mode: Option<&str>) -> PyResult<String> {
    scenario::json(std::path::Path::new(path), mode).map_err(PyValueError::new_err)
}

/// The scenario file at `path` as one TOML text, its `extends` chain resolved.
#[pyfunction]
fn scenario_text(path: &str) -> PyResult<String> {
    ::scenario::resolved_text(std::path::Path::new(path))
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The runs on this machine (their iceoryx2 files), by id.
#[pyfunction]
fn runs() -> Vec<String> {
    runtime::runs_present()
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Node>()?;
    m.add_class::<Subscriber>()?;
    m.add_class::<Publisher>()?;
    m.add_class::<Health>()?;
    m.add_class::<View>()?;
    m.add_function(wrap_pyfunction!(install_stop, m)?)?;
    m.add_function(wrap_pyfunction!(stop_requested, m)?)?;
    m.add_function(wrap_pyfunction!(topics, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_text, m)?)?;
    m.add_function(wrap_pyfunction!(runs, m)?)?;
    m.add("MAX_HELD_SAMPLES", ipc_types::MAX_HELD_SAMPLES)?;
    // What health and wrench messages say, by name (`ipc_types::service_state`,
    // `ipc_types::control_mode`).
    use ipc_types::{control_mode as c, service_state as s};
    for (name, v) in [
        ("STARTING", s::STARTING),
        ("READY", s::READY),
        ("RUNNING", s::RUNNING),
        ("DEGRADED", s::DEGRADED),
        ("STOPPING", s::STOPPING),
    ] {
        m.add(name, v)?;
    }
    for (name, v) in [
        ("NOMINAL", c::NOMINAL),
        ("HOLD", c::HOLD),
        ("STALE_PLAN", c::STALE_PLAN),
        ("DESCENT", c::DESCENT),
        ("MOTORS_OFF", c::MOTORS_OFF),
    ] {
        m.add(format!("MODE_{name}"), v)?;
    }
    m.add("PLAN_NO_PLAN", ipc_types::plan_status::NO_PLAN)?;
    Ok(())
}
