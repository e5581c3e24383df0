//! Why the node did not start, or ended: what the binary prints before it exits non-zero.

use crate::params::ParamError;

/// Why the node did not start, or ended.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Args(#[from] super::args::ArgsError),
    #[error(transparent)]
    Params(#[from] ParamError),
    #[error("topics collide: {0}")]
    Collision(String),
    #[error(transparent)]
    ParamsFile(#[from] crate::params::ConfigError),
    #[error("ROS_DOMAIN_ID '{0}' is not a domain id (0..=232)")]
    DomainId(String),
    #[error("ROS 2: {0}")]
    Ros(String),
    #[error(transparent)]
    Build(#[from] super::model::BuildError),
    #[error("{0}")]
    DdsLost(String),
    #[error("another node named {name} is running (DDS participant {participant}): two nodes of one name would each turn a command into a target and each apply a parameter set; stop it or give this one another name or namespace (-r __node:=NAME, -r __ns:=/NS)")]
    Duplicate { name: String, participant: String },
}

/// A ros2-client error as a [`NodeError`] that says what was being made.
pub fn ros<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Ros(format!("{what}: {e:?}"))
}
