//! [`Sub`]: waits on its topic's event and drains it; takes the messages in order.

use crate::error::{Context, Error, Result};
use crate::{Ipc, Message, WAKE_EVENT, WaitMode};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use ipc_types::Topic;
use std::time::Duration;

/// A subscriber of one topic with its listener.
pub struct Sub<T: Message> {
    pub(crate) subscriber: Subscriber<Ipc, T, ()>,
    pub(crate) listener: Option<Listener<Ipc>>,
    pub(crate) waits: WaitMode,
    pub(crate) topic: Topic,
    pub(crate) service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
}

impl<T: Message> Sub<T> {
    /// Blocks until the topic's event fires or `timeout` passes, then drains the listener.
    /// Returns whether an event came. Interrupted waits (a signal) return `false`. An unwoken
    /// subscriber sleeps for `timeout` and returns `true`.
    pub fn wait(&self, timeout: Duration) -> Result<bool> {
        let Some(listener) = &self.listener else {
            std::thread::sleep(timeout);
            return Ok(true);
        };
        // iceoryx2's timed wait on a semaphore event polls (an adaptive spin, yield and sleep
        // loop on sem_trywait): the fastest wakeup, which lockstep wants, but it burns a
        // third of a core per waiting process, and under SCHED_FIFO that spinning starves
        // the core until the kernel throttles it (50 ms stalls every second). In realtime
        // mode the wait blocks in sem_wait instead: woken by the notification or by a signal
        // (SIGTERM interrupts it; the launcher repeats SIGTERM until the process exits, so
        // one that arrives just before the wait is not lost); `timeout` is not used.
        // BlockTimed blocks too, and returns on a message's event or on the first wake of
        // the process's Waker after the timeout.
        let since = std::time::Instant::now();
        loop {
            let mut message = false;
            let mut seen = |e: iceoryx2::port::EventActivation| {
                message |= e.id.as_value() != WAKE_EVENT;
            };
            let result = match self.waits {
                WaitMode::Block | WaitMode::BlockTimed => listener.blocking_wait(&mut seen),
                WaitMode::Poll => listener.timed_wait(&mut seen, timeout),
            };
            match result {
                Ok(_) if message || self.waits != WaitMode::BlockTimed => return Ok(message),
                Ok(_) if since.elapsed() >= timeout => return Ok(false),
                Ok(_) => {}
                Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {
                    return Ok(false);
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("waiting on {}", self.topic.path()));
                }
            }
        }
    }

    /// The next message in the queue, copied out.
    pub fn try_recv(&self) -> Result<Option<T>> {
        match self
            .subscriber
            .receive()
            .with_context(|| format!("receiving on {}", self.topic.path()))?
        {
            Some(sample) => Ok(Some(*sample)),
            None => Ok(None),
        }
    }

    /// Calls `f` on the next message in the queue where it lies in shared memory (no copy),
    /// and returns what `f` returns; `None` when the queue is empty.
    pub fn with_next<R>(&self, f: impl FnOnce(&T) -> R) -> Result<Option<R>> {
        let sample = self
            .subscriber
            .receive()
            .with_context(|| format!("receiving on {}", self.topic.path()))?;
        Ok(sample.map(|s| f(&s)))
    }

    /// The next message held where it lies in shared memory, until the returned sample is
    /// dropped; `None` when the queue is empty. A subscriber holds at most
    /// [`ipc_types::MAX_HELD_SAMPLES`] at once: one more is refused (an error naming the
    /// limit), never waited for.
    pub fn hold(&self) -> Result<Option<iceoryx2::sample::Sample<Ipc, T, ()>>> {
        match self.subscriber.receive() {
            Err(iceoryx2::port::ReceiveError::ExceedsMaxBorrows) => Err(Error::Invalid(format!(
                "{}: {} samples are held already (ipc_types::MAX_HELD_SAMPLES): give one back (end its with-block, drop its view) before holding another",
                self.topic.path(),
                ipc_types::MAX_HELD_SAMPLES
            ))),
            received => received.with_context(|| format!("receiving on {}", self.topic.path())),
        }
    }

    /// The next message that is not older (in simulated time) than `newest`, the newest
    /// accepted so far, which it advances; older ones (out of order, replayed) are dropped
    /// and counted in `rejected`.
    pub fn try_recv_in_order(
        &self,
        newest: &mut Option<u64>,
        rejected: &mut u64,
    ) -> Result<Option<T>> {
        while let Some(m) = self.try_recv()? {
            let t = m.header().sim_time_ns;
            if newest.is_some_and(|n| t < n) {
                *rejected += 1;
                continue;
            }
            *newest = Some(t);
            return Ok(Some(m));
        }
        Ok(None)
    }

    /// The topic.
    pub fn topic(&self) -> Topic {
        self.topic
    }

    /// Publishers the topic has now. A subscriber is connected to a publisher from its first
    /// `try_recv` after the publisher appeared.
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }
}
