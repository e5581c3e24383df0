//! A parameter value as ROS 2 types it, without ROS: the node converts these to and
//! from `ros2_client::ParameterValue`, the params file parser builds them from YAML by
//! the type the schema declares (never by guessing from the YAML's shape).

use std::fmt;

/// A parameter value of one of the ROS 2 types the schema uses.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `PARAMETER_BOOL`.
    Bool(bool),
    /// `PARAMETER_DOUBLE`.
    Double(f64),
    /// `PARAMETER_STRING`.
    String(String),
    /// `PARAMETER_DOUBLE_ARRAY`.
    Doubles(Vec<f64>),
    /// `PARAMETER_STRING_ARRAY`.
    Strings(Vec<String>),
}

/// The ROS 2 parameter type of a [`Value`], as `ros2 param describe` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type {
    /// [`Value::Bool`].
    Bool,
    /// [`Value::Double`].
    Double,
    /// [`Value::String`].
    String,
    /// [`Value::Doubles`].
    Doubles,
    /// [`Value::Strings`].
    Strings,
}

impl Type {
    /// The type as a refusal names it ("a double array").
    pub fn name(self) -> &'static str {
        match self {
            Type::Bool => "a bool",
            Type::Double => "a double",
            Type::String => "a string",
            Type::Doubles => "a double array",
            Type::Strings => "a string array",
        }
    }
}

/// Longest text a refusal repeats as it is; a longer one is described by its size.
const QUOTE_MAX: usize = 64;
/// Most elements of an array a refusal lists; a longer one is described by its size.
const LIST_MAX: usize = 8;

/// `s` in quotes when short, else by its size: a refusal never copies a payload (a 1 MB
/// string in a reply, a log line and /rosout would be 3 MB of noise, and a DDS reply over
/// 64 KB is not delivered by RustDDS 0.15.1).
pub fn quote(s: &str) -> String {
    if s.len() <= QUOTE_MAX {
        format!("'{s}'")
    } else {
        format!("a string of {} bytes", s.len())
    }
}

impl Value {
    /// The value as a refusal names it: in full when short, else its type and size ("a
    /// string array of 20000 elements").
    pub fn describe(&self) -> String {
        match self {
            Value::String(s) => quote(s),
            Value::Doubles(v) if v.len() > LIST_MAX => {
                format!("a double array of {} elements", v.len())
            }
            Value::Strings(v) if v.len() > LIST_MAX || v.iter().any(|s| s.len() > QUOTE_MAX) => {
                format!("a string array of {} elements", v.len())
            }
            v => v.to_string(),
        }
    }

    /// The value's type.
    pub fn ty(&self) -> Type {
        match self {
            Value::Bool(_) => Type::Bool,
            Value::Double(_) => Type::Double,
            Value::String(_) => Type::String,
            Value::Doubles(_) => Type::Doubles,
            Value::Strings(_) => Type::Strings,
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Bool(b) => write!(f, "{b}"),
            Value::Double(x) => write!(f, "{x}"),
            Value::String(s) => write!(f, "'{s}'"),
            Value::Doubles(v) => write!(f, "{v:?}"),
            Value::Strings(v) => write!(f, "{v:?}"),
        }
    }
}
