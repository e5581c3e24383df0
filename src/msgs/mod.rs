//! The ROS 2 messages the crate reads and writes, as plain serde structs shared by the
//! bag code and the node (no ROS client here: the node adds ros2-client's marker trait).
//!
//! CDR has no field names: the bytes are the fields in declaration order, so each struct
//! lists its fields exactly as its `.msg` file does. Every struct carries a `FIELDS`
//! table (name, ROS type as written in the `.msg`); the tests compare it with the `.msg`
//! files of `msg/msg/` (for `leg_msgs`), with the installed definitions in
//! [`definitions`] (for the standard types) and with the serde field order, and check
//! the CDR bytes against layouts written out by hand.

pub mod cdr;
mod common;
pub mod definitions;
mod leg;

pub use cdr::{from_cdr, to_cdr, to_cdr_into, CdrError};
pub use common::{
    DiagnosticArray, DiagnosticStatus, Header, JointState, KeyValue, Point, PointStamped, Pose,
    PoseStamped, Quaternion, StringMsg, TFMessage, Time, Transform, TransformStamped, Vector3,
};
pub use definitions::Definition;
pub use leg::{KneeCalibration, LegJointAngles, ModelError};

/// A ROS 2 message type: its name and its fields as its `.msg` declares them.
pub trait RosMessage: serde::Serialize + serde::de::DeserializeOwned {
    /// The type name as ROS 2 and rosbag2 write it, e.g. `geometry_msgs/msg/PoseStamped`.
    const TYPE_NAME: &'static str;
    /// (name, ROS type) per field, in declaration order.
    const FIELDS: &'static [(&'static str, &'static str)];
}

macro_rules! ros_message {
    ($ty:ty, $name:literal, [$(($f:literal, $t:literal)),* $(,)?]) => {
        impl $crate::msgs::RosMessage for $ty {
            const TYPE_NAME: &'static str = $name;
            const FIELDS: &'static [(&'static str, &'static str)] = &[$(($f, $t)),*];
        }
    };
}
pub(crate) use ros_message;

#[cfg(test)]
mod tests;
