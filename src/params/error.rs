//! What is wrong with a parameter, named as `ros2 param` shows it.

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("{key}: {reason}")]
    Invalid { key: String, reason: String },
    #[error("malformed parameter file: {0}")]
    Malformed(String),
}

impl ParamError {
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
