//! ROS 2 bags in MCAP: writing ([`BagWriter`]) and reading ([`read_topic`],
//! [`read_tracking`]) `.mcap` files and rosbag2 directories. The messages and their CDR
//! are [`crate::msgs`], shared with the node.

mod error;
pub mod read;
mod records;
mod tracking;
mod write;

pub use crate::msgs::{
    CdrError, Definition, Header, JointState, PointStamped, PoseStamped, RosMessage,
};
pub use error::BagError;
pub use read::{bag_files, read_topic, read_topics, topics, Stamped, TopicInfo};
pub use tracking::{read_tracking, TimedPose, TrackingStreams, TrackingTopics};
pub use write::{BagWriter, Topic};
