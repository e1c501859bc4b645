//! Threads that wake waits: a topic's watchdog (a consumer that must judge its input's age
//! when its publisher is silent) and the bus's waker (the timeouts of a blocking lockstep
//! process).

use crate::error::{Context, Result};
use crate::node::RunNode;
use crate::{WAKE_EVENT, WAKE_PERIOD};
use iceoryx2::prelude::*;
use ipc_types::Topic;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// A thread that notifies a topic's event every `period` of wall time, so a consumer that
/// blocks on that topic (realtime mode) wakes even when its publisher has gone silent and
/// can judge the input's age. It has its own node (iceoryx2 ports stay in their thread);
/// dropping the returned handle stops the thread and removes its node.
pub fn spawn_watchdog(
    run_id: &str,
    service: &str,
    topic: Topic,
    period: Duration,
) -> Result<Watchdog> {
    let run_id = run_id.to_string();
    let name = format!("{service}-watchdog");
    let (tx, rx) = std::sync::mpsc::channel::<Result<()>>();
    let stop = Arc::new(AtomicBool::new(false));
    let stop_thread = Arc::clone(&stop);
    let handle = std::thread::Builder::new()
        .name(name.clone())
        .spawn(move || {
            let made = (|| -> Result<_> {
                let bus = RunNode::new(&run_id, &name)?;
                let notifier =
                    bus.event(topic)?
                        .notifier_builder()
                        .create()
                        .with_context(|| {
                            format!("creating the watchdog notifier of {}", topic.path())
                        })?;
                Ok((bus, notifier))
            })();
            let (_bus, notifier) = match made {
                Ok(m) => {
                    let _ = tx.send(Ok(()));
                    m
                }
                Err(e) => {
                    let _ = tx.send(Err(e));
                    return;
                }
            };
            while !stop_thread.load(Ordering::Relaxed) {
                std::thread::sleep(period);
                if notifier.notify().is_err() {
                    return;
                }
            }
        })
        .context("spawning the watchdog thread")?;
    rx.recv()
        .context("the watchdog thread ended before it started")??;
    Ok(Watchdog {
        stop,
        handle: Some(handle),
    })
}

/// The thread of a [`WaitMode::BlockTimed`] process that keeps its waits' timeouts: every
/// [`WAKE_PERIOD`] it notifies each topic the process waits on with [`WAKE_EVENT`], to this
/// process's listeners only (iceoryx2's per-listener notification), so no other process
/// wakes for it. It has its own node (iceoryx2 ports stay in their thread); dropping it
/// stops the thread and removes its node.
pub(crate) struct Waker {
    topics: Arc<std::sync::Mutex<Vec<Topic>>>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Waker {
    /// Starts the waker of the process whose node is `owner` (named `{service}-waker`).
    pub(crate) fn spawn(
        run_id: &str,
        service: &str,
        owner: iceoryx2::identifiers::UniqueNodeId,
    ) -> Result<Self> {
        let run_id = run_id.to_string();
        let name = format!("{service}-waker");
        let topics = Arc::new(std::sync::Mutex::new(Vec::<Topic>::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = std::sync::mpsc::channel::<Result<()>>();
        let (topics_thread, stop_thread) = (Arc::clone(&topics), Arc::clone(&stop));
        let handle = std::thread::Builder::new()
            .name(name.clone())
            .spawn(move || {
                let bus = match RunNode::new(&run_id, &name) {
                    Ok(b) => {
                        let _ = tx.send(Ok(()));
                        b
                    }
                    Err(e) => {
                        let _ = tx.send(Err(e));
                        return;
                    }
                };
                let wake = iceoryx2::port::EventId::new(WAKE_EVENT);
                let mut notifiers = Vec::new();
                while !stop_thread.load(Ordering::Relaxed) {
                    std::thread::sleep(WAKE_PERIOD);
                    let watched = topics_thread.lock().map(|t| t.clone()).unwrap_or_default();
                    for &topic in &watched[notifiers.len()..] {
                        let made = bus.event(topic).and_then(|e| {
                            e.notifier_builder().create().with_context(|| {
                                format!("creating the waker's notifier of {}", topic.path())
                            })
                        });
                        match made {
                            Ok(n) => notifiers.push(n),
                            // Its waits then keep no timeout: the process still runs, on its
                            // messages and signals.
                            Err(e) => {
                                tracing::warn!("{e}");
                                return;
                            }
                        }
                    }
                    for n in &notifiers {
                        n.for_each_listener(|listener, details| {
                            if details.node_id == owner {
                                let _ = listener.notify_with_custom_event_id(wake);
                            }
                            CallbackProgression::Continue
                        });
                    }
                }
            })
            .context("spawning the waker thread")?;
        rx.recv()
            .context("the waker thread ended before it started")??;
        Ok(Self {
            topics,
            stop,
            handle: Some(handle),
        })
    }

    /// Wakes the waits on `topic` from the next period on.
    pub(crate) fn watch(&self, topic: Topic) {
        if let Ok(mut t) = self.topics.lock()
            && !t.contains(&topic)
        {
            t.push(topic);
        }
    }
}

impl Drop for Waker {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The handle of [`spawn_watchdog`]'s thread.
pub struct Watchdog {
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
