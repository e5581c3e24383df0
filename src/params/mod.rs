//! Parameters, without ROS: the one [`schema()`] table (name, type, unit, default, range,
//! description, owning layer), typed [`Value`]s, params files and `-p` overrides read by
//! that table, whole-request sets, and dumps. The CLI's `--config`, the node's
//! declarations and its parameter services all go through here.

mod dump;
mod error;
mod file;
mod map;
mod patient;
pub mod schema;
mod settings;
mod value;

pub use dump::{constraint, markdown_table, params_file, DEFAULTS_HEADER};
pub use error::ParamError;
pub use file::{
    file_entries, load, read_params_file, typed, ConfigError, NodeId, MAX_FILE_BYTES,
    MAX_FILE_DEPTH, NODE_NAME,
};
pub use map::{defaults, judge_request};
pub use patient::{procedure_named, CouplingKnots, LegConfig, TrackingConfig};
pub use schema::{lookup, schema, Kind, Layer, Spec, Text};
pub use settings::{MotionLimits, NodeParams, Params, Settings, Topics};
pub use value::{Type, Value};
