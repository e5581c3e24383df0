//! ROS 2 bags in MCAP: the message structs and their CDR ([`messages`], [`cdr`]; no MCAP
//! in them, so a ROS node can reuse them), writing ([`BagWriter`]) and reading
//! ([`read_topic`], [`read_tracking`]) `.mcap` files and rosbag2 directories.

pub mod cdr;
mod error;
pub mod messages;
pub mod read;
mod tracking;
mod write;

pub use cdr::CdrError;
pub use error::BagError;
pub use messages::{Header, JointState, PointStamped, PoseStamped, RosMessage};
pub use read::{bag_files, read_topic, read_topics, topics, Stamped, TopicInfo};
pub use tracking::{read_tracking, TimedPose, TrackingStreams, TrackingTopics};
pub use write::{BagWriter, Topic};
