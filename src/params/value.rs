//! A parameter value as ROS 2 types it, without ROS: the node converts these to and
//! from `ros2_client::ParameterValue`, the params file parser builds them from YAML by
//! the type the schema declares (never by guessing from the YAML's shape).

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Bool(bool),
    Double(f64),
    String(String),
    Doubles(Vec<f64>),
    Strings(Vec<String>),
}

/// The ROS 2 parameter type of a [`Value`], as `ros2 param describe` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type {
    Bool,
    Double,
    String,
    Doubles,
    Strings,
}

impl Type {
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

impl Value {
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
