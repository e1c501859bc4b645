//! [`Bus`]: one iceoryx2 node in a run's namespace, creating each topic as a
//! publish-subscribe service paired with an event service of the same name, with one QoS
//! for every process.

use crate::corrupt::Corruptible;
use crate::error::Context;
use crate::error::{Error, Result};
use crate::node::RunNode;
use crate::waker::Waker;
use crate::{Delivery, HealthReporter, Ipc, Message, Pub, Sub, WaitMode};
use iceoryx2::prelude::*;
use ipc_types::{Health, ServiceId, Topic};
use scenario::faults::Fault;
use std::fmt::Debug;

/// One iceoryx2 node in a run's namespace.
pub struct Bus {
    node: RunNode,
    faults: Vec<Fault>,
    waits: WaitMode,
    /// The timeouts of a [`WaitMode::BlockTimed`] bus's waits.
    waker: Option<Waker>,
}

impl Bus {
    /// Creates the node `name` of run `run_id`, whose subscribers wait as `waits` says.
    pub fn new(run_id: &str, name: &str, waits: WaitMode) -> Result<Self> {
        let node = RunNode::new(run_id, name)?;
        let waker = match waits {
            WaitMode::BlockTimed => Some(Waker::spawn(run_id, name, node.id())?),
            WaitMode::Poll | WaitMode::Block => None,
        };
        Ok(Self {
            node,
            faults: Vec::new(),
            waits,
            waker,
        })
    }

    /// Arms the scenario's topic faults (`topic-drop`, `topic-delay`, `topic-corrupt`) on
    /// the publishers this bus creates from now on: the fault acts in the publishing
    /// process, on the real message, as a faulty link would.
    pub fn arm_faults(&mut self, faults: &[Fault]) {
        self.faults = faults
            .iter()
            .filter(|f| f.topic().is_some())
            .cloned()
            .collect();
    }

    /// Removes the resources of dead nodes of the run (a process that crashed and was
    /// reaped): their ports go, so no publisher keeps waiting on a dead subscriber's full
    /// queue. Returns how many nodes were cleaned.
    pub fn cleanup_dead_nodes(&self) -> usize {
        let state = self.node.node.try_cleanup_dead_nodes();
        state.cleanups as usize
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.node.run_id
    }

    fn pubsub<T: Debug + ZeroCopySend + 'static>(
        &self,
        topic: Topic,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>> {
        self.node.pubsub(topic)
    }

    pub(crate) fn event(
        &self,
        topic: Topic,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>> {
        self.node.event(topic)
    }

    /// Creates (or opens) both services of a topic without ports: the launcher does this for
    /// every topic before it starts the processes.
    pub fn ensure_topic<T: Debug + ZeroCopySend + 'static>(&self, topic: Topic) -> Result<()> {
        self.pubsub::<T>(topic)?;
        self.event(topic)?;
        Ok(())
    }

    /// Creates (or opens) every topic of the table ([`ipc_types::visit_topics`]).
    pub fn create_all_topics(&self) -> Result<()> {
        struct Create<'a>(&'a Bus);
        impl ipc_types::TopicVisitor for Create<'_> {
            type Error = Error;
            fn visit<T: ipc_types::Payload>(&mut self, topic: Topic) -> Result<()> {
                self.0.ensure_topic::<T>(topic)
            }
        }
        ipc_types::visit_topics(&mut Create(self))
    }

    /// A publisher of `topic`.
    pub fn publisher<T: Message + Corruptible>(
        &self,
        topic: Topic,
        delivery: Delivery,
    ) -> Result<Pub<T>> {
        let strategy = match delivery {
            Delivery::Reliable => BackpressureStrategy::RetryUntilDelivered,
            Delivery::BestEffort => BackpressureStrategy::DiscardData,
        };
        let publisher = self
            .pubsub::<T>(topic)?
            .publisher_builder()
            .backpressure_strategy(strategy)
            .max_loaned_samples(2)
            .create()
            .with_context(|| format!("creating publisher of {}", topic.path()))?;
        let notifier = self
            .event(topic)?
            .notifier_builder()
            .create()
            .with_context(|| format!("creating notifier of {}", topic.path()))?;
        Ok(Pub {
            publisher,
            notifier,
            seq: 0,
            topic,
            faults: self
                .faults
                .iter()
                .filter(|f| f.topic() == Some(topic))
                .cloned()
                .collect(),
            delayed: std::collections::VecDeque::new(),
        })
    }

    /// A subscriber of `topic`, with the topic's queue depth, woken by the topic's event.
    pub fn subscriber<T: Message>(&self, topic: Topic) -> Result<Sub<T>> {
        self.subscriber_with(topic, true)
    }

    /// A subscriber of `topic` that is never woken: a supervisor that drains it on its own
    /// cadence costs the publisher no wakeup per message.
    pub fn subscriber_unwoken<T: Message>(&self, topic: Topic) -> Result<Sub<T>> {
        self.subscriber_with(topic, false)
    }

    fn subscriber_with<T: Message>(&self, topic: Topic, woken: bool) -> Result<Sub<T>> {
        let service = self.pubsub::<T>(topic)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(topic.subscriber_buffer())
            .history_request(topic.history())
            .create()
            .with_context(|| format!("creating subscriber of {}", topic.path()))?;
        let listener = if woken {
            let listener = self
                .event(topic)?
                .listener_builder()
                .create()
                .with_context(|| format!("creating listener of {}", topic.path()))?;
            if let Some(w) = &self.waker {
                w.watch(topic);
            }
            Some(listener)
        } else {
            None
        };
        Ok(Sub {
            subscriber,
            listener,
            topic,
            service,
            waits: self.waits,
        })
    }

    /// A health reporter for `service`.
    pub fn health(&self, service: ServiceId) -> Result<HealthReporter> {
        let publisher = self.publisher::<Health>(Topic::Health(service), Delivery::BestEffort)?;
        let health = Health {
            service: service.name_bytes(),
            pid: std::process::id(),
            ..Health::default()
        };
        Ok(HealthReporter {
            publisher,
            health,
            last_publish_sim_ns: None,
            last_rejected: 0,
        })
    }
}
