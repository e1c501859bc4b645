//! What travels on the bus ([`Message`]) and what a publisher does when a subscriber's
//! queue is full ([`Delivery`]).

use iceoryx2::prelude::ZeroCopySend;
use ipc_types::Stamped;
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
