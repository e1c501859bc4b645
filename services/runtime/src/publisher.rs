//! [`Pub`]: stamps the header, applies the topic's faults (drop, delay, corrupt, pause),
//! sends and notifies.

use crate::corrupt::Corruptible;
use crate::error::{Context, Result};
use crate::{Ipc, Message, clock, stop_requested};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use ipc_types::{Header, Topic};
use scenario::faults::{Fault, FaultKind};

/// A publisher of one topic with its notifier.
pub struct Pub<T: Message + Corruptible> {
    pub(crate) publisher: Publisher<Ipc, T, ()>,
    pub(crate) notifier: Notifier<Ipc>,
    pub(crate) seq: u64,
    pub(crate) topic: Topic,
    /// Topic faults of the scenario on this topic.
    pub(crate) faults: Vec<Fault>,
    /// Messages a `topic-delay` holds: (due sim time, payload, sim time, source sim time).
    pub(crate) delayed: std::collections::VecDeque<(u64, T, u64, u64)>,
}

impl<T: Message + Corruptible> Pub<T> {
    /// Loans a sample, lets `fill` write the payload in place, stamps the header and sends it,
    /// then wakes the listeners. Returns the header sent.
    ///
    /// An armed topic fault acts here: a drop consumes the sequence number and sends nothing
    /// (the consumers see the gap), a delay holds the message until `delay` of simulated
    /// time has passed (sent in order before the first later message), a corruption spoils
    /// the payload, a pause sleeps after the send.
    pub fn publish(
        &mut self,
        sim_time_ns: u64,
        source_sim_time_ns: u64,
        fill: impl FnOnce(&mut T),
    ) -> Result<Header> {
        if self.faults.is_empty() {
            return self.send(sim_time_ns, source_sim_time_ns, fill);
        }
        let mut drop = false;
        let mut delay_ns = 0;
        let mut corrupt = None;
        let mut pause = None;
        for f in self.faults.iter().filter(|f| f.active(sim_time_ns)) {
            match f.kind {
                FaultKind::TopicDrop { .. } => drop = true,
                FaultKind::TopicDelay { delay_ns: d, .. } => delay_ns = d,
                FaultKind::TopicPause { pause: p, .. } => pause = Some(p),
                FaultKind::TopicCorrupt { nan, .. } => corrupt = Some(nan),
                _ => {}
            }
        }
        let mut payload = T::default();
        fill(&mut payload);
        if let Some(nan) = corrupt {
            payload.corrupt(nan);
        }
        if drop {
            self.seq += 1;
            return Ok(Header {
                seq: self.seq - 1,
                sim_time_ns,
                source_sim_time_ns,
                wall_publish_ns: clock::monotonic_ns(),
            });
        }
        self.delayed.push_back((
            sim_time_ns + delay_ns,
            payload,
            sim_time_ns,
            source_sim_time_ns,
        ));
        let mut last = None;
        while let Some(&(due, p, t, src)) = self.delayed.front() {
            if due > sim_time_ns {
                break;
            }
            self.delayed.pop_front();
            last = Some(self.send(t, src, |m| *m = p)?);
        }
        if let Some(p) = pause {
            std::thread::sleep(p);
        }
        Ok(last.unwrap_or(Header {
            seq: self.seq,
            sim_time_ns,
            source_sim_time_ns,
            wall_publish_ns: 0,
        }))
    }

    fn send(
        &mut self,
        sim_time_ns: u64,
        source_sim_time_ns: u64,
        fill: impl FnOnce(&mut T),
    ) -> Result<Header> {
        let mut sample = self
            .publisher
            .loan()
            .with_context(|| format!("loaning a sample of {}", self.topic.path()))?;
        let payload = sample.payload_mut();
        fill(payload);
        let header = Header {
            seq: self.seq,
            sim_time_ns,
            source_sim_time_ns,
            wall_publish_ns: clock::monotonic_ns(),
        };
        *payload.header_mut() = header;
        match sample.send() {
            // A reliable send blocked on a full queue (a subscriber behind) and the stop
            // signal interrupted it (iceoryx2 reports the interrupted wait as an internal
            // error): the process is stopping, and the message goes no further.
            Err(iceoryx2::port::SendError::InternalError) if stop_requested() => {
                return Ok(header);
            }
            sent => {
                sent.with_context(|| format!("sending on {}", self.topic.path()))?;
            }
        }
        self.seq += 1;
        self.notifier
            .notify()
            .with_context(|| format!("notifying {}", self.topic.path()))?;
        Ok(header)
    }

    /// Sends `m` as it is, its header included, and wakes the listeners: a replay
    /// re-publishes a recording's messages byte for byte. The next [`Pub::publish`] goes on
    /// from its sequence number.
    pub fn republish(&mut self, m: &T) -> Result<()> {
        let mut sample = self
            .publisher
            .loan()
            .with_context(|| format!("loaning a sample of {}", self.topic.path()))?;
        *sample.payload_mut() = *m;
        sample
            .send()
            .with_context(|| format!("sending on {}", self.topic.path()))?;
        self.seq = m.header().seq + 1;
        self.notifier
            .notify()
            .with_context(|| format!("notifying {}", self.topic.path()))?;
        Ok(())
    }

    /// Messages sent so far (with those a drop fault swallowed: they use up sequence
    /// numbers).
    pub fn sent(&self) -> u64 {
        self.seq
    }

    /// Connects subscribers that appeared since the last send and hands them the topic's
    /// history: a publisher that waits (the plant in lockstep) calls it so that a consumer
    /// started meanwhile learns the last message.
    pub fn update_connections(&self) -> Result<()> {
        self.publisher
            .update_connections()
            .with_context(|| format!("updating the connections of {}", self.topic.path()))
    }
}
