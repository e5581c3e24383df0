//! Why the node did not start, or ended: what the binary prints before it exits non-zero.

use crate::params::ParamError;

/// Why the node did not start, or ended.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The command line is not valid `--ros-args`.
    #[error(transparent)]
    Args(#[from] super::args::ArgsError),
    /// A parameter (file, `-p`) is refused.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// Two of the node's inputs and outputs resolve to one topic.
    #[error("topics collide: {0}")]
    Collision(String),
    /// A params file could not be read.
    #[error(transparent)]
    ParamsFile(#[from] crate::params::ConfigError),
    /// `ROS_DOMAIN_ID` is not a domain id.
    #[error("ROS_DOMAIN_ID '{0}' is not a domain id (0..=232)")]
    DomainId(String),
    /// ros2-client or DDS failed (creating the context, node, endpoints or runtime).
    #[error("ROS 2: {0}")]
    Ros(String),
    /// The model could not be built from the settings.
    #[error(transparent)]
    Build(#[from] super::model::BuildError),
    /// The DDS threads stopped while the node ran.
    #[error("{0}")]
    DdsLost(String),
    /// Another node of the same fully qualified name is already running.
    #[error("another node named {name} is running (DDS participant {participant}): two nodes of one name would each turn a command into a target and each apply a parameter set; stop it or give this one another name or namespace (-r __node:=NAME, -r __ns:=/NS)")]
    Duplicate {
        /// The node's fully qualified name.
        name: String,
        /// The DDS participant of the other node.
        participant: String,
    },
}

/// A ros2-client error as a [`NodeError`] that says what was being made.
pub fn ros<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Ros(format!("{what}: {e:?}"))
}
