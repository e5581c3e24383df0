//! The node's ROS 2 messages as serde structs, for ros2-client's CDR (cdr-encoding).
//!
//! CDR has no field names: the bytes are the fields in declaration order, so each struct
//! must list its fields exactly as the `.msg` file does. Every struct carries a `FIELDS`
//! table (name, ROS type as written in the `.msg`) that the tests compare with the
//! `.msg` files of `msg/msg/` (for `leg_msgs`) and with the serde field order, and the
//! standard types are checked byte for byte against the hand-written CDR of
//! [`crate::bag::messages`], so the bag code and the node can never disagree.

use serde::{Deserialize, Serialize};

use crate::model::{Anatomical, Joint, JOINT_NAMES};

/// A message struct's fields as its `.msg` declares them: (name, ROS type).
pub trait MsgFields {
    /// The ROS type name, e.g. `leg_msgs/msg/LegJointAngles`.
    const TYPE_NAME: &'static str;
    const FIELDS: &'static [(&'static str, &'static str)];
}

macro_rules! msg_fields {
    ($ty:ty, $name:literal, [$(($f:literal, $t:literal)),* $(,)?]) => {
        impl MsgFields for $ty {
            const TYPE_NAME: &'static str = $name;
            const FIELDS: &'static [(&'static str, &'static str)] = &[$(($f, $t)),*];
        }
        impl ros2_client::Message for $ty {}
    };
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}
msg_fields!(
    Time,
    "builtin_interfaces/msg/Time",
    [("sec", "int32"), ("nanosec", "uint32")]
);

impl Time {
    /// ROS's split of nanoseconds since the epoch (seconds saturate at the `i32` range).
    pub fn from_nanos(ns: i64) -> Self {
        let h = crate::bag::Header::from_nanos(ns, "");
        Self {
            sec: h.stamp_sec,
            nanosec: h.stamp_nanosec,
        }
    }

    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }

    pub fn is_zero(self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }

    /// The system clock now (the node does not use sim time).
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
    pub stamp: Time,
    pub frame_id: String,
}
msg_fields!(
    Header,
    "std_msgs/msg/Header",
    [("stamp", "builtin_interfaces/Time"), ("frame_id", "string")]
);

/// `geometry_msgs/msg/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}
msg_fields!(
    Point,
    "geometry_msgs/msg/Point",
    [("x", "float64"), ("y", "float64"), ("z", "float64")]
);

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}
msg_fields!(
    Vector3,
    "geometry_msgs/msg/Vector3",
    [("x", "float64"), ("y", "float64"), ("z", "float64")]
);

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}
msg_fields!(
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
    pub position: Point,
    pub orientation: Quaternion,
}
msg_fields!(
    Pose,
    "geometry_msgs/msg/Pose",
    [("position", "Point"), ("orientation", "Quaternion")]
);

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}
msg_fields!(
    PoseStamped,
    "geometry_msgs/msg/PoseStamped",
    [("header", "std_msgs/Header"), ("pose", "Pose")]
);

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}
msg_fields!(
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
    pub data: String,
}
msg_fields!(StringMsg, "std_msgs/msg/String", [("data", "string")]);

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}
msg_fields!(
    KeyValue,
    "diagnostic_msgs/msg/KeyValue",
    [("key", "string"), ("value", "string")]
);

/// `diagnostic_msgs/msg/DiagnosticStatus` (`level` is a ROS `byte`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}
msg_fields!(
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
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}
msg_fields!(
    DiagnosticArray,
    "diagnostic_msgs/msg/DiagnosticArray",
    [
        ("header", "std_msgs/Header"),
        ("status", "DiagnosticStatus[]")
    ]
);

/// `leg_msgs/msg/LegJointAngles`: anatomical values (rad, m), 0 = straight leg.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LegJointAngles {
    pub header: Header,
    pub body_align: f64,
    pub hip_flexion: f64,
    pub hip_adduction: f64,
    pub hip_rotation: f64,
    pub knee_flexion: f64,
    pub knee_sliding: f64,
    pub knee_varus: f64,
    pub knee_medial: f64,
    pub knee_gap: f64,
    pub knee_rotation: f64,
    pub procedure: String,
}
msg_fields!(
    LegJointAngles,
    "leg_msgs/msg/LegJointAngles",
    [
        ("header", "std_msgs/Header"),
        ("body_align", "float64"),
        ("hip_flexion", "float64"),
        ("hip_adduction", "float64"),
        ("hip_rotation", "float64"),
        ("knee_flexion", "float64"),
        ("knee_sliding", "float64"),
        ("knee_varus", "float64"),
        ("knee_medial", "float64"),
        ("knee_gap", "float64"),
        ("knee_rotation", "float64"),
        ("procedure", "string"),
    ]
);

impl LegJointAngles {
    /// The joint values in canonical (DH) order.
    pub fn anatomical(&self) -> Anatomical {
        Anatomical([
            self.body_align,
            self.hip_flexion,
            self.hip_adduction,
            self.hip_rotation,
            self.knee_flexion,
            self.knee_sliding,
            self.knee_varus,
            self.knee_medial,
            self.knee_gap,
            self.knee_rotation,
        ])
    }

    pub fn from_anatomical(header: Header, a: &Anatomical, procedure: String) -> Self {
        Self {
            header,
            body_align: a.get(Joint::BodyAlign),
            hip_flexion: a.get(Joint::HipFlexion),
            hip_adduction: a.get(Joint::HipAdduction),
            hip_rotation: a.get(Joint::HipRotation),
            knee_flexion: a.get(Joint::KneeFlexion),
            knee_sliding: a.get(Joint::KneeSliding),
            knee_varus: a.get(Joint::KneeVarus),
            knee_medial: a.get(Joint::KneeMedial),
            knee_gap: a.get(Joint::KneeGap),
            knee_rotation: a.get(Joint::KneeRotation),
            procedure,
        }
    }
}

/// `leg_msgs/msg/ModelError`: the DH model driven by the measured angles versus the
/// tracked leg, in the tracking frame (m).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelError {
    pub header: Header,
    pub knee_measured: Point,
    pub knee_model: Point,
    pub foot_measured: Point,
    pub foot_model: Point,
    pub knee_error: Vector3,
    pub foot_error: Vector3,
    pub foot_error_coupled: Vector3,
    pub knee_error_norm: f64,
    pub foot_error_norm: f64,
    pub foot_error_coupled_norm: f64,
    pub uncertainty_bound: f64,
    pub within_bound: bool,
    pub measured_angles: LegJointAngles,
    pub out_of_limits: Vec<String>,
}
msg_fields!(
    ModelError,
    "leg_msgs/msg/ModelError",
    [
        ("header", "std_msgs/Header"),
        ("knee_measured", "geometry_msgs/Point"),
        ("knee_model", "geometry_msgs/Point"),
        ("foot_measured", "geometry_msgs/Point"),
        ("foot_model", "geometry_msgs/Point"),
        ("knee_error", "geometry_msgs/Vector3"),
        ("foot_error", "geometry_msgs/Vector3"),
        ("foot_error_coupled", "geometry_msgs/Vector3"),
        ("knee_error_norm", "float64"),
        ("foot_error_norm", "float64"),
        ("foot_error_coupled_norm", "float64"),
        ("uncertainty_bound", "float64"),
        ("within_bound", "bool"),
        ("measured_angles", "LegJointAngles"),
        ("out_of_limits", "string[]"),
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

impl ModelError {
    /// The message for one measured sample.
    pub fn from_measurement(header: Header, m: &crate::measure::Measurement) -> Self {
        let out_of_limits = JOINT_NAMES
            .iter()
            .zip(m.out_of_limits)
            .filter(|(_, out)| *out)
            .map(|(n, _)| (*n).to_owned())
            .collect();
        Self {
            measured_angles: LegJointAngles::from_anatomical(
                header.clone(),
                &m.angles,
                String::new(),
            ),
            header,
            knee_measured: m.knee_measured.into(),
            knee_model: m.knee_model.into(),
            foot_measured: m.foot_measured.into(),
            foot_model: m.foot_model.into(),
            knee_error: m.knee_error.into(),
            foot_error: m.foot_error.into(),
            foot_error_coupled: m.foot_error_coupled.into(),
            knee_error_norm: m.knee_error_norm,
            foot_error_norm: m.foot_error_norm,
            foot_error_coupled_norm: m.foot_error_coupled_norm,
            uncertainty_bound: m.uncertainty_bound,
            within_bound: m.within_bound,
            out_of_limits,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::RosMessage;

    /// (name, type) of every field of a `.msg` text: comments, blank lines and
    /// constants (`TYPE NAME=VALUE`) skipped; default values (`TYPE NAME VALUE`) ignored.
    fn parse_msg(text: &str) -> Vec<(String, String)> {
        text.lines()
            .map(|l| l.split('#').next().unwrap_or("").trim())
            .filter(|l| !l.is_empty())
            .filter_map(|l| {
                let mut it = l.split_whitespace();
                let ty = it.next()?;
                let name = it.next()?;
                (!name.contains('=')).then(|| (name.to_owned(), ty.to_owned()))
            })
            .collect()
    }

    fn msg_file(name: &str) -> String {
        let path = format!("{}/msg/msg/{name}.msg", env!("CARGO_MANIFEST_DIR"));
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
    }

    /// The serde field names in declaration order (serde_yaml keeps struct order).
    fn serde_order<T: Serialize>(v: &T) -> Vec<String> {
        let yaml = serde_yaml_ng::to_value(v).unwrap();
        yaml.as_mapping()
            .unwrap()
            .keys()
            .map(|k| k.as_str().unwrap().to_owned())
            .collect()
    }

    fn check<T: MsgFields + Serialize + Default>() {
        let names: Vec<&str> = T::FIELDS.iter().map(|(n, _)| *n).collect();
        assert_eq!(serde_order(&T::default()), names, "{}", T::TYPE_NAME);
    }

    fn fields_of<T: MsgFields>() -> Vec<(String, String)> {
        T::FIELDS
            .iter()
            .map(|(n, t)| ((*n).to_owned(), (*t).to_owned()))
            .collect()
    }

    #[test]
    fn leg_msgs_structs_match_the_msg_files_field_by_field() {
        assert_eq!(
            parse_msg(&msg_file("LegJointAngles")),
            fields_of::<LegJointAngles>()
        );
        assert_eq!(
            parse_msg(&msg_file("ModelError")),
            fields_of::<ModelError>()
        );
        // The canonical joints, in DH order, between the header and the procedure.
        let joints: Vec<&str> = LegJointAngles::FIELDS[1..11]
            .iter()
            .map(|(n, _)| *n)
            .collect();
        assert_eq!(joints, JOINT_NAMES);
    }

    #[test]
    fn serde_field_order_is_the_declared_order() {
        check::<Time>();
        check::<Header>();
        check::<Point>();
        check::<Vector3>();
        check::<Quaternion>();
        check::<Pose>();
        check::<PoseStamped>();
        check::<JointState>();
        check::<StringMsg>();
        check::<KeyValue>();
        check::<DiagnosticStatus>();
        check::<DiagnosticArray>();
        check::<LegJointAngles>();
        check::<ModelError>();
    }

    #[test]
    fn standard_structs_match_their_ros_definitions() {
        // The bag module carries the installed .msg texts of these types.
        let joint_state = crate::bag::JointState::definition();
        let root = joint_state.split("\n=").next().unwrap();
        assert_eq!(parse_msg(root), fields_of::<JointState>());
        let pose = crate::bag::PoseStamped::definition();
        let sections: Vec<&str> = pose.split(&"=".repeat(80)).collect();
        assert_eq!(parse_msg(sections[0]), fields_of::<PoseStamped>());
        let body = |s: &str| s.split_once('\n').map(|x| x.1).unwrap_or("").to_owned();
        let find = |name: &str| {
            sections
                .iter()
                .find(|s| s.trim_start().starts_with(&format!("MSG: {name}\n")))
                .map(|s| body(s.trim_start()))
                .unwrap()
        };
        assert_eq!(parse_msg(&find("geometry_msgs/Pose")), fields_of::<Pose>());
        assert_eq!(
            parse_msg(&find("geometry_msgs/Point")),
            fields_of::<Point>()
        );
        assert_eq!(
            parse_msg(&find("geometry_msgs/Quaternion")),
            fields_of::<Quaternion>()
        );
        assert_eq!(parse_msg(&find("std_msgs/Header")), fields_of::<Header>());
        assert_eq!(
            parse_msg(&find("builtin_interfaces/Time")),
            fields_of::<Time>()
        );
    }

    fn cdr<T: Serialize>(v: &T) -> Vec<u8> {
        cdr_encoding::to_vec::<T, byteorder::LittleEndian>(v).unwrap()
    }

    #[test]
    fn serde_cdr_equals_the_bag_codes_hand_written_cdr() {
        let pose = PoseStamped {
            header: Header {
                stamp: Time {
                    sec: -3,
                    nanosec: 7,
                },
                frame_id: "tracker_odd".into(),
            },
            pose: Pose {
                position: Point {
                    x: 1.5,
                    y: -2.0,
                    z: 0.25,
                },
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.6,
                    z: 0.0,
                    w: 0.8,
                },
            },
        };
        let bag = crate::bag::PoseStamped {
            header: crate::bag::Header {
                stamp_sec: -3,
                stamp_nanosec: 7,
                frame_id: "tracker_odd".into(),
            },
            position: [1.5, -2.0, 0.25],
            orientation: [0.0, 0.6, 0.0, 0.8],
        };
        let hand = bag.to_cdr();
        assert_eq!(cdr(&pose), hand[4..]);
        let (back, _) =
            cdr_encoding::from_bytes::<PoseStamped, byteorder::LittleEndian>(&hand[4..]).unwrap();
        assert_eq!(back, pose);

        let js = JointState {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "x".into(),
            },
            name: vec!["knee_flexion".into(), "ab".into()],
            position: vec![0.5, -1.0],
            velocity: vec![],
            effort: vec![3.0],
        };
        let bag_js = crate::bag::JointState {
            header: crate::bag::Header {
                stamp_sec: 1,
                stamp_nanosec: 2,
                frame_id: "x".into(),
            },
            name: js.name.clone(),
            position: js.position.clone(),
            velocity: vec![],
            effort: vec![3.0],
        };
        assert_eq!(cdr(&js), bag_js.to_cdr()[4..]);
    }

    #[test]
    fn model_error_layout_is_plain_cdr() {
        // header (4+4, then string "f\0" len 2 → 4+2, pad to 8) then 22 doubles of points
        // and vectors + 4 norms, a bool, and the nested LegJointAngles.
        let m = ModelError {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "f".into(),
            },
            within_bound: true,
            out_of_limits: vec!["knee_gap".into()],
            ..Default::default()
        };
        let bytes = cdr(&m);
        let (back, _) =
            cdr_encoding::from_bytes::<ModelError, byteorder::LittleEndian>(&bytes).unwrap();
        assert_eq!(back, m);
        // Time (8) + string len (4) + "f\0" (2) → 14, padded to 16 for the first double.
        let first_double = 16;
        let doubles = 7 * 3 + 4;
        assert_eq!(
            bytes[first_double + doubles * 8],
            1,
            "within_bound after 25 doubles"
        );
    }

    #[test]
    fn time_splits_like_ros() {
        let t = Time::from_nanos(-1_700_000_000);
        assert_eq!((t.sec, t.nanosec), (-2, 300_000_000));
        assert_eq!(t.to_nanos(), -1_700_000_000);
    }
}
