//! What a link brings back for a sample: the bridge's one vocabulary for a board's frames
//! and a ROS 2 node's messages.

use hil_common::wire::{Command, ControllerTrace};

/// What came back for a sample.
pub enum Answer {
    Command(Command),
    Trace(ControllerTrace),
    /// An answer to an older sample.
    Late,
    /// A frame that is neither a command nor a trace.
    Malformed,
    /// A ROS 2 message refused: its kind, and why.
    Rejected(&'static str, String),
}
