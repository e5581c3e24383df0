//! The standard message types (builtin_interfaces, std_msgs, geometry_msgs,
//! sensor_msgs, diagnostic_msgs, tf2_msgs) the crate uses.

use serde::{Deserialize, Serialize};

use super::ros_message;

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds since the epoch (floor for negative times).
    pub sec: i32,
    /// Nanoseconds past `sec`, 0 ..= 999 999 999.
    pub nanosec: u32,
}
ros_message!(
    Time,
    "builtin_interfaces/msg/Time",
    [("sec", "int32"), ("nanosec", "uint32")]
);

impl Time {
    /// ROS's split of nanoseconds since the epoch (seconds saturate at the `i32` range).
    /// Negative times split as ROS does: -1.7 s is sec -2, nanosec 3e8.
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        Self {
            sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the epoch.
    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }

    /// The zero stamp, which ROS reads as "no time" (e.g. tf's "latest available").
    pub fn is_zero(self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }

    /// The system clock now (nothing here runs on ROS sim time).
    pub fn now() -> Self {
        let ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
            .unwrap_or(0);
        Self::from_nanos(ns)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    /// When the data hold (the measurement time, not the publish time).
    pub stamp: Time,
    #[serde(deserialize_with = "super::cdr::strict_string")]
    /// The frame the data are stated in (empty where none applies).
    pub frame_id: String,
}
ros_message!(
    Header,
    "std_msgs/msg/Header",
    [("stamp", "builtin_interfaces/Time"), ("frame_id", "string")]
);

impl Header {
    /// A header stamped `ns` nanoseconds since the epoch.
    pub fn from_nanos(ns: i64, frame_id: impl Into<String>) -> Self {
        Self {
            stamp: Time::from_nanos(ns),
            frame_id: frame_id.into(),
        }
    }

    /// The stamp in nanoseconds since the epoch (an out-of-range nanosec is kept as is).
    pub fn stamp_ns(&self) -> i64 {
        self.stamp.to_nanos()
    }
}

/// `geometry_msgs/msg/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// m.
    pub x: f64,
    /// m.
    pub y: f64,
    /// m.
    pub z: f64,
}
ros_message!(
    Point,
    "geometry_msgs/msg/Point",
    [("x", "float64"), ("y", "float64"), ("z", "float64")]
);

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x component (m, m/s or rad/s, as the field that holds it says).
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
}
ros_message!(
    Vector3,
    "geometry_msgs/msg/Vector3",
    [("x", "float64"), ("y", "float64"), ("z", "float64")]
);

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Quaternion {
    /// Vector part, x.
    pub x: f64,
    /// Vector part, y.
    pub y: f64,
    /// Vector part, z.
    pub z: f64,
    /// Scalar part (1 for the identity).
    pub w: f64,
}
ros_message!(
    Quaternion,
    "geometry_msgs/msg/Quaternion",
    [
        ("x", "float64"),
        ("y", "float64"),
        ("z", "float64"),
        ("w", "float64")
    ]
);

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// m, the origin of the body in the parent frame.
    pub position: Point,
    /// The body's rotation in the parent frame (unit quaternion).
    pub orientation: Quaternion,
}
ros_message!(
    Pose,
    "geometry_msgs/msg/Pose",
    [("position", "Point"), ("orientation", "Quaternion")]
);

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame of the pose.
    pub header: Header,
    /// The pose in `header.frame_id`.
    pub pose: Pose,
}
ros_message!(
    PoseStamped,
    "geometry_msgs/msg/PoseStamped",
    [("header", "std_msgs/Header"), ("pose", "Pose")]
);

impl PoseStamped {
    /// From a position (m) and a quaternion in ROS order (x, y, z, w).
    pub fn new(header: Header, position: [f64; 3], orientation: [f64; 4]) -> Self {
        let [x, y, z] = position;
        let [qx, qy, qz, qw] = orientation;
        Self {
            header,
            pose: Pose {
                position: Point { x, y, z },
                orientation: Quaternion {
                    x: qx,
                    y: qy,
                    z: qz,
                    w: qw,
                },
            },
        }
    }

    /// x, y, z in metres.
    pub fn position(&self) -> [f64; 3] {
        let p = &self.pose.position;
        [p.x, p.y, p.z]
    }

    /// x, y, z, w.
    pub fn orientation(&self) -> [f64; 4] {
        let q = &self.pose.orientation;
        [q.x, q.y, q.z, q.w]
    }
}

/// `geometry_msgs/msg/Transform`: the child frame's pose in the parent frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Transform {
    /// m, the child origin in the parent frame.
    pub translation: Vector3,
    /// The child frame's rotation in the parent frame (unit quaternion).
    pub rotation: Quaternion,
}
ros_message!(
    Transform,
    "geometry_msgs/msg/Transform",
    [("translation", "Vector3"), ("rotation", "Quaternion")]
);

/// `geometry_msgs/msg/TransformStamped`: `child_frame_id`'s pose in `header.frame_id`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// The frame whose pose this is.
    pub child_frame_id: String,
    /// The child's pose in the parent frame.
    pub transform: Transform,
}
ros_message!(
    TransformStamped,
    "geometry_msgs/msg/TransformStamped",
    [
        ("header", "std_msgs/Header"),
        ("child_frame_id", "string"),
        ("transform", "Transform")
    ]
);

/// `tf2_msgs/msg/TFMessage`, what `/tf` and `/tf_static` carry.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TFMessage {
    /// The transforms, each with its own stamp and frames.
    pub transforms: Vec<TransformStamped>,
}
ros_message!(
    TFMessage,
    "tf2_msgs/msg/TFMessage",
    [("transforms", "geometry_msgs/TransformStamped[]")]
);

/// `geometry_msgs/msg/PointStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PointStamped {
    /// Stamp and frame of the point.
    pub header: Header,
    /// m, in `header.frame_id`.
    pub point: Point,
}
ros_message!(
    PointStamped,
    "geometry_msgs/msg/PointStamped",
    [("header", "std_msgs/Header"), ("point", "Point")]
);

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp of the joint values (frame unused).
    pub header: Header,
    #[serde(deserialize_with = "super::cdr::strict_strings")]
    /// Joint names; the other arrays are indexed like it.
    pub name: Vec<String>,
    /// rad for revolute joints, m for prismatic ones.
    pub position: Vec<f64>,
    /// rad/s or m/s; empty when not known.
    pub velocity: Vec<f64>,
    /// N·m or N; empty when not known.
    pub effort: Vec<f64>,
}
ros_message!(
    JointState,
    "sensor_msgs/msg/JointState",
    [
        ("header", "std_msgs/Header"),
        ("name", "string[]"),
        ("position", "float64[]"),
        ("velocity", "float64[]"),
        ("effort", "float64[]"),
    ]
);

/// `std_msgs/msg/String`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}
ros_message!(StringMsg, "std_msgs/msg/String", [("data", "string")]);

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KeyValue {
    /// The value's name.
    pub key: String,
    /// The value, as text.
    pub value: String,
}
ros_message!(
    KeyValue,
    "diagnostic_msgs/msg/KeyValue",
    [("key", "string"), ("value", "string")]
);

/// `diagnostic_msgs/msg/DiagnosticStatus` (`level` is a ROS `byte`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// 0 OK, 1 WARN, 2 ERROR, 3 STALE.
    pub level: u8,
    /// What is reported on, e.g. `<node name>: tracking`.
    pub name: String,
    /// A one-line human-readable summary.
    pub message: String,
    /// The hardware (or node) the status is about.
    pub hardware_id: String,
    /// Further named values.
    pub values: Vec<KeyValue>,
}
ros_message!(
    DiagnosticStatus,
    "diagnostic_msgs/msg/DiagnosticStatus",
    [
        ("level", "byte"),
        ("name", "string"),
        ("message", "string"),
        ("hardware_id", "string"),
        ("values", "KeyValue[]"),
    ]
);

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// The time of the report.
    pub header: Header,
    /// One status per component.
    pub status: Vec<DiagnosticStatus>,
}
ros_message!(
    DiagnosticArray,
    "diagnostic_msgs/msg/DiagnosticArray",
    [
        ("header", "std_msgs/Header"),
        ("status", "DiagnosticStatus[]")
    ]
);

impl From<nalgebra::Vector3<f64>> for Point {
    fn from(v: nalgebra::Vector3<f64>) -> Self {
        Self {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

impl From<nalgebra::Vector3<f64>> for Vector3 {
    fn from(v: nalgebra::Vector3<f64>) -> Self {
        Self {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

impl From<&nalgebra::IsometryMatrix3<f64>> for Transform {
    fn from(t: &nalgebra::IsometryMatrix3<f64>) -> Self {
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&t.rotation);
        Self {
            translation: t.translation.vector.into(),
            rotation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        }
    }
}
