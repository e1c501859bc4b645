//! The run on a ROS 2 graph of rmw_zenoh (`[bridge.ros2]`): [`graph`] the keys, tokens and
//! attachments, [`msg`] the message definitions and their type hashes, [`cdr`] and
//! [`messages`] the messages' bytes, [`views`] the run in the standard types (live and exported
//! alike), [`node`] the node that publishes the run and takes goals.

pub mod cdr;
pub mod graph;
pub mod messages;
pub mod msg;
#[cfg(feature = "zenoh")]
pub mod node;
pub mod views;
