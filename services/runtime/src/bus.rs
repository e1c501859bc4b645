//! [`Bus`]: one iceoryx2 node in a run's namespace, creating each topic as a
//! publish-subscribe service paired with an event service of the same name, with one QoS
//! for every process.

use crate::corrupt::Corruptible;
use crate::error::Context;
use crate::error::{Error, Result};
use crate::{HealthReporter, Ipc, Pub, Sub, WAKE_EVENT, WaitMode, run_config, waker::Waker};
use iceoryx2::prelude::*;
use ipc_types::{Health, ServiceId, Stamped, Topic};
use scenario::faults::Fault;
use std::fmt::Debug;

/// A payload that can travel on the bus.
pub trait Message: Debug + Copy + Default + ZeroCopySend + Stamped + 'static {}
impl<T: Debug + Copy + Default + ZeroCopySend + Stamped + 'static> Message for T {}

/// What a publisher does when a subscriber's queue is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Wait until there is room: nothing is lost (lockstep).
    Reliable,
    /// Drop the message for that subscriber: a slow consumer never delays the publisher
    /// (realtime).
    BestEffort,
}

/// One iceoryx2 node in a run's namespace.
pub struct Bus {
    run_id: String,
    node: Node<Ipc>,
    faults: Vec<Fault>,
    waits: WaitMode,
    /// The timeouts of a [`WaitMode::BlockTimed`] bus's waits.
    waker: Option<Waker>,
}

impl Bus {
    /// Creates the node `name` of run `run_id`, whose subscribers wait as `waits` says.
    pub fn new(run_id: &str, name: &str, waits: WaitMode) -> Result<Self> {
        ipc_types::validate_run_id(run_id).map_err(Error::Invalid)?;
        let config = run_config(run_id)?;
        let node = NodeBuilder::new()
            .name(&NodeName::new(name).with_context(|| format!("node name '{name}'"))?)
            .config(&config)
            // Signals are ours: a StopFlag that every loop polls between timed waits.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .with_context(|| format!("creating iceoryx2 node '{name}' of run '{run_id}'"))?;
        let waker = match waits {
            WaitMode::BlockTimed => Some(Waker::spawn(run_id, name, *node.id())?),
            WaitMode::Poll | WaitMode::Block => None,
        };
        Ok(Self {
            run_id: run_id.into(),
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
        let state = self.node.try_cleanup_dead_nodes();
        state.cleanups as usize
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    fn service_name(&self, topic: Topic) -> Result<ServiceName> {
        let name = topic.service_name(&self.run_id);
        ServiceName::new(&name).with_context(|| format!("service name '{name}'"))
    }

    fn pubsub<T: Debug + ZeroCopySend + 'static>(
        &self,
        topic: Topic,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>> {
        let name = self.service_name(topic)?;
        // SAFETY: `type_name` only returns the type's `#[type_name]` string.
        let wire = unsafe { <T as ZeroCopySend>::type_name() };
        if wire != topic.payload_name() {
            return Err(Error::Invalid(format!(
                "{} carries {}, not {wire} (ipc_types::visit_topics)",
                topic.path(),
                topic.payload_name()
            )));
        }
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(2)
            .max_subscribers(ipc_types::MAX_SUBSCRIBERS)
            .max_nodes(16)
            .subscriber_max_buffer_size(1024)
            .history_size(topic.history())
            // A full queue is never overwritten: the publisher's Delivery decides.
            .enable_safe_overflow(false)
            .open_or_create()
            .with_context(|| format!("opening publish-subscribe service '{name}'"))
    }

    pub(crate) fn event(
        &self,
        topic: Topic,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>> {
        let name = self.service_name(topic)?;
        self.node
            .service_builder(&name)
            .event()
            .max_listeners(ipc_types::MAX_LISTENERS)
            // A topic's publishers, a realtime watchdog and the waker of each process that
            // waits on it.
            .max_notifiers(16)
            .max_nodes(16)
            // Two event ids, a message's (0) and a waker's (WAKE_EVENT): a listener's drain
            // swaps one counter per possible id, and iceoryx2's default of 256 ids cost a
            // microsecond or more on every wakeup, a fifth of a lockstep tick.
            .event_id_max_value(WAKE_EVENT)
            .open_or_create()
            .with_context(|| format!("opening event service '{name}'"))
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
