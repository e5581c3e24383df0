//! Errors of bag reading and writing. Each names the file or the topic it is about.

use crate::msgs::CdrError;

/// Why a bag could not be read or written; every variant names the file or topic.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// A file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file the operation was on.
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// Not a `.mcap` file nor a rosbag2 directory of them.
    #[error("{path} is not a bag: {reason}")]
    NotABag {
        /// The path given as the bag.
        path: String,
        /// Why not (e.g. a directory without `.mcap` files).
        reason: String,
    },
    /// The rosbag2 `metadata.yaml` is unreadable or points at files that are not there.
    #[error("{path}: {reason}")]
    Metadata {
        /// The `metadata.yaml` or the file it names.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The file is truncated or damaged; nothing of it is returned.
    #[error("{path} is truncated or corrupt ({what}): {detail}")]
    Corrupt {
        /// The damaged `.mcap` file.
        path: String,
        /// The part that failed (footer, summary, a chunk, a record, …).
        what: String,
        /// How it failed (the MCAP parser's error or the length that does not fit).
        detail: String,
    },
    /// The chunks use a compression other than zstd, lz4 or none.
    #[error(
        "{path}: chunks are compressed with '{compression}', which is not read (MCAP defines \
         zstd and lz4; rewrite the bag with one of those or uncompressed, e.g. with \
         `mcap compress` or `ros2 bag convert`)"
    )]
    UnsupportedCompression {
        /// The `.mcap` file.
        path: String,
        /// The compression its chunk index names.
        compression: String,
    },
    /// A requested topic is not recorded in the bag.
    #[error("topic {topic} is not in {bag}; topics present: {present}")]
    MissingTopic {
        /// The topic asked for.
        topic: String,
        /// The bag (file or rosbag2 directory).
        bag: String,
        /// The bag's topics, comma separated, so a typo shows.
        present: String,
    },
    /// A topic's schema is not the message type it is read as.
    #[error("topic {topic} has type {found}, expected {expected}")]
    WrongType {
        /// The topic.
        topic: String,
        /// The schema name in the bag.
        found: String,
        /// The type it is read as (`pkg/msg/Type`).
        expected: String,
    },
    /// A topic's messages are not CDR encoded.
    #[error("topic {topic} has message encoding '{found}', expected 'cdr'")]
    WrongMessageEncoding {
        /// The topic.
        topic: String,
        /// The channel's message encoding.
        found: String,
    },
    /// A topic's schema is neither `ros2msg` nor `ros2idl`.
    #[error("topic {topic} has schema encoding '{found}', expected 'ros2msg' or 'ros2idl'")]
    WrongSchemaEncoding {
        /// The topic.
        topic: String,
        /// The schema's encoding.
        found: String,
    },
    /// A message whose bytes do not decode as its type; `index` counts from 0 per topic.
    #[error(
        "topic {topic}, message index {index} (log time {log_time_ns} ns) in {path}: {source}"
    )]
    Decode {
        /// The topic.
        topic: String,
        /// The message's position on its topic, from 0.
        index: usize,
        /// The message's log time as the recorder stamped it, ns.
        log_time_ns: u64,
        /// The `.mcap` file that holds it.
        path: String,
        /// What the CDR decoder found wrong.
        source: CdrError,
    },
    /// The MCAP writer failed (other than at the file system).
    #[error("writing {path}: {detail}")]
    Write {
        /// The file being written.
        path: String,
        /// The writer's error.
        detail: String,
    },
    /// A topic was added twice to one [`BagWriter`](super::BagWriter).
    #[error("topic {topic} was already added to {path}")]
    DuplicateTopic {
        /// The topic.
        topic: String,
        /// The file being written.
        path: String,
    },
}
