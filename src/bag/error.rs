//! Errors of bag reading and writing. Each names the file or the topic it is about.

use crate::msgs::CdrError;

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    /// Not a `.mcap` file nor a rosbag2 directory of them.
    #[error("{path} is not a bag: {reason}")]
    NotABag { path: String, reason: String },
    /// The rosbag2 `metadata.yaml` is unreadable or points at files that are not there.
    #[error("{path}: {reason}")]
    Metadata { path: String, reason: String },
    /// The file is truncated or damaged; nothing of it is returned.
    #[error("{path} is truncated or corrupt ({what}): {detail}")]
    Corrupt {
        path: String,
        what: String,
        detail: String,
    },
    #[error(
        "{path}: chunks are compressed with '{compression}', which is not read (MCAP defines \
         zstd and lz4; rewrite the bag with one of those or uncompressed, e.g. with \
         `mcap compress` or `ros2 bag convert`)"
    )]
    UnsupportedCompression { path: String, compression: String },
    #[error("topic {topic} is not in {bag}; topics present: {present}")]
    MissingTopic {
        topic: String,
        bag: String,
        present: String,
    },
    #[error("topic {topic} has type {found}, expected {expected}")]
    WrongType {
        topic: String,
        found: String,
        expected: String,
    },
    #[error("topic {topic} has message encoding '{found}', expected 'cdr'")]
    WrongMessageEncoding { topic: String, found: String },
    #[error("topic {topic} has schema encoding '{found}', expected 'ros2msg' or 'ros2idl'")]
    WrongSchemaEncoding { topic: String, found: String },
    /// A message whose bytes do not decode as its type; `index` counts from 0 per topic.
    #[error(
        "topic {topic}, message index {index} (log time {log_time_ns} ns) in {path}: {source}"
    )]
    Decode {
        topic: String,
        index: usize,
        log_time_ns: u64,
        path: String,
        source: CdrError,
    },
    #[error("writing {path}: {detail}")]
    Write { path: String, detail: String },
    #[error("topic {topic} was already added to {path}")]
    DuplicateTopic { topic: String, path: String },
}
