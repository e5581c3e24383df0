//! The node's messages are [`crate::msgs`] (shared with the bag code); ros2-client only
//! needs its marker trait on each type it sends or receives.

pub use crate::msgs::{
    DiagnosticArray, DiagnosticStatus, Header, JointState, KeyValue, KneeCalibration,
    LegJointAngles, ModelError, Point, Pose, PoseStamped, Quaternion, RosMessage, StringMsg,
    TFMessage, Time, Transform, TransformStamped, Vector3,
};

macro_rules! ros2_message {
    ($($ty:ty),* $(,)?) => {
        $(impl ros2_client::Message for $ty {})*
    };
}

ros2_message!(
    DiagnosticArray,
    JointState,
    LegJointAngles,
    ModelError,
    PoseStamped,
    StringMsg,
    TFMessage,
    KneeCalibration,
    TriggerRequest,
    TriggerResponse,
);

/// `std_srvs/srv/Trigger` request: empty, which the IDL makes one placeholder byte.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct TriggerRequest {
    /// The IDL's placeholder member of an empty structure (always 0).
    pub structure_needs_at_least_one_member: u8,
}

/// `std_srvs/srv/Trigger` response.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct TriggerResponse {
    /// Whether the triggered action succeeded.
    pub success: bool,
    /// What happened, for the caller.
    pub message: String,
}
