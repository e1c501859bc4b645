//! Where a recorded topic's messages come from: the run's shared memory here, or Zenoh (a
//! run on another host, through its bridge: [`crate::zenoh_feed`]).

use anyhow::Result;
use runtime::{Message, Sub};

/// Where a recorded topic's messages come from: the run's shared memory, or Zenoh (a run on
/// another host, through its bridge).
pub(crate) trait Feed<T> {
    /// Calls `f` on the next message, if there is one; returns whether there was.
    fn next(&mut self, f: &mut dyn FnMut(&T) -> Result<()>) -> Result<bool>;
    /// Publishers the topic has now (Zenoh: 1 while samples come).
    fn publishers(&self) -> usize;
}

impl<T: Message> Feed<T> for Sub<T> {
    fn next(&mut self, f: &mut dyn FnMut(&T) -> Result<()>) -> Result<bool> {
        // Each message written from where it lies in shared memory.
        match self.with_next(|m: &T| f(m))? {
            Some(r) => r.map(|()| true),
            None => Ok(false),
        }
    }

    fn publishers(&self) -> usize {
        Sub::publishers(self)
    }
}
