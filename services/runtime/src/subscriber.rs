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
    /// Returns whether a message's event came. Interrupted waits (a signal) return `false`. An unwoken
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
        //
        // A wake without a message is not an answer in any mode: besides the waker's, the
        // listener wakes with nothing to drain when a notifier's datagram trails the bit it
        // set and an earlier drain took that bit already (iceoryx2's notify sets the bit,
        // then sends). Returning `false` there told a caller "no message" while the next was
        // a millisecond away (a Python wait(1.0) of a 1 kHz topic failed so in CI).
        let since = std::time::Instant::now();
        loop {
            let mut message = false;
            let mut seen = |e: iceoryx2::port::EventActivation| {
                message |= e.id.as_value() != WAKE_EVENT;
            };
            let result = match self.waits {
                WaitMode::Block | WaitMode::BlockTimed => listener.blocking_wait(&mut seen),
                WaitMode::Poll => {
                    listener.timed_wait(&mut seen, timeout.saturating_sub(since.elapsed()))
                }
            };
            match result {
                Ok(_) if message => return Ok(true),
                Ok(_) if self.waits != WaitMode::Block && since.elapsed() >= timeout => {
                    return Ok(false);
                }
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

#[cfg(test)]
mod tests {
    use crate::{Bus, Delivery, WaitMode};
    use ipc_types::{Topic, Truth};
    use std::time::Duration;

    /// A blocking wait answers `true` for every wake it returns from while a publisher in
    /// another thread sends as fast as it can: a wake with nothing to drain (a datagram
    /// trailing a bit an earlier drain took) is waited through, never reported as "no
    /// message" (a caller reads `false` as a timeout or a signal).
    #[test]
    fn a_blocking_wait_never_reports_a_wake_without_a_message() {
        let run_id = format!("t-unit-wait-{}", std::process::id());
        const N: u64 = 20_000;
        let result = std::panic::catch_unwind(|| {
            let bus = Bus::new(&run_id, "sub", WaitMode::Block).expect("sub bus");
            let sub = bus
                .subscriber::<Truth>(Topic::PlantTruth)
                .expect("subscriber");
            let (ready_tx, ready_rx) = std::sync::mpsc::channel();
            let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
            let id = run_id.clone();
            let publisher = std::thread::spawn(move || {
                let bus = Bus::new(&id, "pub", WaitMode::Block).expect("pub bus");
                let mut p = bus
                    .publisher::<Truth>(Topic::PlantTruth, Delivery::Reliable)
                    .expect("publisher");
                ready_tx.send(()).expect("ready");
                go_rx.recv().expect("go");
                for k in 0..N {
                    p.publish(k, k, |_| {}).expect("publish");
                    // A few hundred nanoseconds apart: the listener often drains while a
                    // notification is under way.
                    for _ in 0..(k % 64) * 8 {
                        std::hint::spin_loop();
                    }
                }
            });
            ready_rx.recv().expect("publisher ready");
            // The subscriber connects to the publisher on a receive after it appeared.
            assert!(sub.try_recv().expect("receive").is_none());
            go_tx.send(()).expect("go");
            let (mut got, mut waits) = (0u64, 0u64);
            while got < N {
                assert!(
                    sub.wait(Duration::from_secs(10)).expect("wait"),
                    "wait {waits} returned false with {got} of {N} messages taken"
                );
                waits += 1;
                while let Some(m) = sub.try_recv().expect("receive") {
                    assert_eq!(m.header.seq, got, "a gap");
                    got += 1;
                }
            }
            publisher.join().expect("the publisher thread");
        });
        crate::remove_run_resources(&run_id);
        if let Err(e) = result {
            std::panic::resume_unwind(e);
        }
    }
}
