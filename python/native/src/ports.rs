//! The ports of a topic behind one dynamic face: Python names a topic by its path, and
//! [`ipc_types::visit_topics`] finds its wire type, for which the typed [`runtime::Sub`]
//! and [`runtime::Pub`] are made.

use ipc_types::{Payload, Topic, TopicVisitor, visit_topics};
use runtime::{Bus, Delivery, Pub, Sub};
use std::time::Duration;

/// A held sample's bytes, in shared memory.
pub trait Held {
    /// The message's bytes where they lie.
    fn bytes(&self) -> &[u8];
}

impl<T: Payload> Held for iceoryx2::sample::Sample<runtime::Ipc, T, ()> {
    fn bytes(&self) -> &[u8] {
        bytemuck::bytes_of(self.payload())
    }
}

/// A subscriber of any topic.
pub trait AnySub {
    /// [`Sub::wait`].
    fn wait(&self, timeout: Duration) -> runtime::Result<bool>;
    /// Calls `f` on the next message's bytes in shared memory; whether there was one.
    fn with_next(&self, f: &mut dyn FnMut(&[u8])) -> runtime::Result<bool>;
    /// [`Sub::hold`].
    fn hold(&self) -> runtime::Result<Option<Box<dyn Held>>>;
    /// [`Sub::publishers`].
    fn publishers(&self) -> usize;
    /// The payload's size.
    fn size(&self) -> usize;
    /// The topic.
    fn topic(&self) -> Topic;
}

impl<T: Payload> AnySub for Sub<T> {
    fn wait(&self, timeout: Duration) -> runtime::Result<bool> {
        Sub::wait(self, timeout)
    }
    fn with_next(&self, f: &mut dyn FnMut(&[u8])) -> runtime::Result<bool> {
        Ok(Sub::with_next(self, |m| f(bytemuck::bytes_of(m)))?.is_some())
    }
    fn hold(&self) -> runtime::Result<Option<Box<dyn Held>>> {
        Ok(Sub::hold(self)?.map(|s| Box::new(s) as Box<dyn Held>))
    }
    fn publishers(&self) -> usize {
        Sub::publishers(self)
    }
    fn size(&self) -> usize {
        size_of::<T>()
    }
    fn topic(&self) -> Topic {
        Sub::topic(self)
    }
}

/// A publisher of any topic.
pub trait AnyPub {
    /// Publishes the payload of `bytes` (its header stamped here); the sequence number sent.
    fn publish(&mut self, bytes: &[u8], sim_ns: u64, source_ns: u64) -> runtime::Result<u64>;
    /// [`Pub::sent`].
    fn sent(&self) -> u64;
    /// The payload's size.
    fn size(&self) -> usize;
    /// The topic.
    fn topic(&self) -> Topic;
}

struct Typed<T: Payload> {
    publisher: Pub<T>,
    topic: Topic,
}

impl<T: Payload> AnyPub for Typed<T> {
    fn publish(&mut self, bytes: &[u8], sim_ns: u64, source_ns: u64) -> runtime::Result<u64> {
        let m: T = bytemuck::pod_read_unaligned(bytes);
        Ok(self.publisher.publish(sim_ns, source_ns, |p| *p = m)?.seq)
    }
    fn sent(&self) -> u64 {
        self.publisher.sent()
    }
    fn size(&self) -> usize {
        size_of::<T>()
    }
    fn topic(&self) -> Topic {
        self.topic
    }
}

/// Calls `f` with each topic of the table, its wire type name and size.
pub fn each_topic(mut f: impl FnMut(Topic, &'static str, usize)) {
    struct Each<F>(F);
    impl<F: FnMut(Topic, &'static str, usize)> TopicVisitor for Each<F> {
        type Error = std::convert::Infallible;
        fn visit<T: Payload>(&mut self, topic: Topic) -> Result<(), Self::Error> {
            (self.0)(topic, T::wire_name(), size_of::<T>());
            Ok(())
        }
    }
    let Ok(()) = visit_topics(&mut Each(&mut f));
}

/// A subscriber of `topic` on `bus`.
pub fn subscriber(bus: &Bus, topic: Topic, woken: bool) -> runtime::Result<Box<dyn AnySub>> {
    struct Make<'a> {
        bus: &'a Bus,
        topic: Topic,
        woken: bool,
        out: Option<Box<dyn AnySub>>,
    }
    impl TopicVisitor for Make<'_> {
        type Error = runtime::Error;
        fn visit<T: Payload>(&mut self, topic: Topic) -> runtime::Result<()> {
            if topic == self.topic {
                let sub: Sub<T> = if self.woken {
                    self.bus.subscriber(topic)?
                } else {
                    self.bus.subscriber_unwoken(topic)?
                };
                self.out = Some(Box::new(sub));
            }
            Ok(())
        }
    }
    let mut m = Make {
        bus,
        topic,
        woken,
        out: None,
    };
    visit_topics(&mut m)?;
    m.out
        .ok_or_else(|| runtime::Error::Invalid(format!("no topic {}", topic.path())))
}

/// A publisher of `topic` on `bus`.
pub fn publisher(bus: &Bus, topic: Topic, delivery: Delivery) -> runtime::Result<Box<dyn AnyPub>> {
    struct Make<'a> {
        bus: &'a Bus,
        topic: Topic,
        delivery: Delivery,
        out: Option<Box<dyn AnyPub>>,
    }
    impl TopicVisitor for Make<'_> {
        type Error = runtime::Error;
        fn visit<T: Payload>(&mut self, topic: Topic) -> runtime::Result<()> {
            if topic == self.topic {
                let publisher: Pub<T> = self.bus.publisher(topic, self.delivery)?;
                self.out = Some(Box::new(Typed { publisher, topic }));
            }
            Ok(())
        }
    }
    let mut m = Make {
        bus,
        topic,
        delivery,
        out: None,
    };
    visit_topics(&mut m)?;
    m.out
        .ok_or_else(|| runtime::Error::Invalid(format!("no topic {}", topic.path())))
}
