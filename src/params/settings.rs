//! Everything the program runs with, as typed Rust, and the flat parameter map it is
//! built from (the conversions between the two are in `map.rs`).

use std::collections::BTreeMap;

use super::patient::LegConfig;
use super::value::Value;

/// The flat parameter map: dotted names → values, as the parameter services see it.
pub type Params = BTreeMap<String, Value>;

/// Topic names of the node's own endpoints (tracking topics live in `tracking.*`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Topics {
    /// Commands as `leg_msgs/msg/LegJointAngles`.
    pub desired_joint_angles: String,
    /// Commands by canonical joint name, as `sensor_msgs/msg/JointState`.
    pub desired_joint_states: String,
    /// Foot targets out, as `geometry_msgs/msg/PoseStamped`.
    pub foot_target: String,
    /// Model versus measured out, as `leg_msgs/msg/ModelError`.
    pub model_error: String,
    /// Measured joints out, URDF names, as `sensor_msgs/msg/JointState`.
    pub joint_states: String,
    /// The URDF out, as `std_msgs/msg/String` (transient local).
    pub robot_description: String,
    /// Status out, as `diagnostic_msgs/msg/DiagnosticArray`.
    pub diagnostics: String,
    /// The tracked leg out, as `tf2_msgs/msg/TFMessage`.
    pub tf: String,
    /// The URDF's fixed joints out, as `tf2_msgs/msg/TFMessage` (transient local).
    pub tf_static: String,
    /// What the node learns of the patient's knee, as `leg_msgs/msg/KneeCalibration`
    /// (transient local).
    pub knee_calibration: String,
}

/// The limits between consecutive published foot targets, in the published frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotionLimits {
    /// m
    pub max_foot_step: f64,
    /// rad
    pub max_foot_rotation_step: f64,
    /// m/s over arrival time
    pub max_foot_speed: f64,
    /// rad/s over arrival time
    pub max_foot_angular_speed: f64,
    /// s: how far back the speed limits judge every pair of held targets.
    pub motion_window: f64,
}

impl MotionLimits {
    /// `motion_window` as a duration (the schema keeps it finite and positive).
    pub fn window(&self) -> std::time::Duration {
        std::time::Duration::try_from_secs_f64(self.motion_window).unwrap_or_default()
    }
}

/// The node-only parameters.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NodeParams {
    /// The node's own topic names.
    pub topics: Topics,
    /// The frame foot targets are published in: `pelvis` (the URDF root) or the tracker's frame.
    pub foot_target_frame: String,
    /// Prepended to the URDF's frame ids on `/tf` and in foot targets (may be empty).
    pub frame_prefix: String,
    /// Publish the tracked leg on `/tf` and its fixed joints on `/tf_static`.
    pub publish_tf: bool,
    /// The limits between consecutive published foot targets.
    pub limits: MotionLimits,
    /// s: a body whose last pose arrived longer ago than this is stale.
    pub tracking_timeout: f64,
    /// Replace the commanded knee translations by the coupling curves of knee_flexion.
    pub apply_coupling_to_commands: bool,
    /// Learn the patient's hip center and knee curves from tracking.
    pub learn: bool,
    /// s between periodic /diagnostics messages.
    pub diagnostics_period: f64,
    /// s: the liveliness lease the foot-target writer offers.
    pub target_liveliness_lease: f64,
    /// s a foot-target send window may stay full before the writer is replaced.
    pub target_writer_reset_after: f64,
    /// s a command may arrive later than the command stream's commands do.
    pub command_max_delay: f64,
    /// s of discovery at start-up before the check for another node of this name.
    pub startup_discovery_wait: f64,
}

/// Everything the node runs with, validated together.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The patient: the model and measurement parameters.
    pub config: LegConfig,
    /// The node-only parameters.
    pub node: NodeParams,
}
