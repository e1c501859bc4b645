//! Fault injection on the wire: what a `topic-corrupt` fault does to a message in flight.
//! Each wire type's field is part of its contract, in `ipc_types::corrupt`; the runtime's
//! publishers apply it.

pub use ipc_types::corrupt::{Corruptible, corrupt_value};
