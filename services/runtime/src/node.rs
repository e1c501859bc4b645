//! [`RunNode`]: an iceoryx2 node in a run's namespace (its own config prefix), and the
//! services it opens: a topic's publish-subscribe service and the event service of the same
//! name, with one QoS for every process. What a [`crate::Bus`] and the threads that wake its
//! waits are built on.

use crate::error::{Context, Error, Result};
use crate::{Ipc, WAKE_EVENT, run_config};
use iceoryx2::prelude::*;
use ipc_types::Topic;
use std::fmt::Debug;

/// An iceoryx2 node of run `run_id`.
pub(crate) struct RunNode {
    pub(crate) run_id: String,
    pub(crate) node: Node<Ipc>,
}

impl RunNode {
    /// Creates the node `name` of run `run_id`.
    pub(crate) fn new(run_id: &str, name: &str) -> Result<Self> {
        ipc_types::validate_run_id(run_id).map_err(Error::Invalid)?;
        let config = run_config(run_id)?;
        let node = NodeBuilder::new()
            .name(&NodeName::new(name).with_context(|| format!("node name '{name}'"))?)
            .config(&config)
            // Signals are ours: a StopFlag that every loop polls between timed waits.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .with_context(|| format!("creating iceoryx2 node '{name}' of run '{run_id}'"))?;
        Ok(Self {
            run_id: run_id.into(),
            node,
        })
    }

    /// The node's id.
    pub(crate) fn id(&self) -> iceoryx2::identifiers::UniqueNodeId {
        *self.node.id()
    }

    pub(crate) fn service_name(&self, topic: Topic) -> Result<ServiceName> {
        let name = topic.service_name(&self.run_id);
        ServiceName::new(&name).with_context(|| format!("service name '{name}'"))
    }

    pub(crate) fn pubsub<T: Debug + ZeroCopySend + 'static>(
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
            // commander/request has three: the MAVLink endpoint, the bridge's ROS 2 side and
            // the live view's Foxglove goals.
            .max_publishers(3)
            .max_subscribers(ipc_types::MAX_SUBSCRIBERS)
            .max_nodes(16)
            .subscriber_max_buffer_size(1024)
            .subscriber_max_borrowed_samples(ipc_types::MAX_HELD_SAMPLES)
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
}
