//! What is wrong with a parameter, named as `ros2 param` shows it.

/// Why a parameter, or a set of them, is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// A parameter has a value it does not accept.
    #[error("{key}: {reason}")]
    Invalid {
        /// The parameter's dotted name, as `ros2 param` shows it.
        key: String,
        /// Why the value is refused.
        reason: String,
    },
    /// The text is not a parameter file for the node (YAML syntax, shape, size, nesting, or
    /// no section for the node).
    #[error("malformed parameter file: {0}")]
    Malformed(String),
}

impl ParamError {
    /// [`ParamError::Invalid`] for the parameter `key`.
    pub fn invalid(key: impl Into<String>, reason: impl Into<String>) -> Self {
        ParamError::Invalid {
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// The offending parameter, when the error is about one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ParamError::Invalid { key, .. } => Some(key),
            ParamError::Malformed(_) => None,
        }
    }
}
