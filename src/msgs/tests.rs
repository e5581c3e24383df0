//! The structs against their `.msg` files and the CDR bytes against layouts written out
//! by hand (not against this codec's own output).

use serde::Serialize;

use super::*;
use crate::model::JOINT_NAMES;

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

fn check<T: RosMessage + Serialize + Default>() {
    let names: Vec<&str> = T::FIELDS.iter().map(|(n, _)| *n).collect();
    assert_eq!(serde_order(&T::default()), names, "{}", T::TYPE_NAME);
}

fn fields_of<T: RosMessage>() -> Vec<(String, String)> {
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
    assert_eq!(
        parse_msg(&msg_file("KneeCalibration")),
        fields_of::<KneeCalibration>()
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
    check::<PointStamped>();
    check::<Transform>();
    check::<TransformStamped>();
    check::<TFMessage>();
    check::<JointState>();
    check::<StringMsg>();
    check::<KeyValue>();
    check::<DiagnosticStatus>();
    check::<DiagnosticArray>();
    check::<LegJointAngles>();
    check::<ModelError>();
    check::<KneeCalibration>();
}

#[test]
fn standard_structs_match_their_ros_definitions() {
    // The bag module carries the installed .msg texts of these types.
    let joint_state = JointState::definition();
    let root = joint_state.split("\n=").next().unwrap();
    assert_eq!(parse_msg(root), fields_of::<JointState>());
    let pose = PoseStamped::definition();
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

#[test]
fn joint_state_bytes_are_the_hand_written_layout() {
    let m = JointState {
        header: Header::from_nanos(1_000_000_002, "x"),
        name: vec!["ab".into()],
        position: vec![0.5],
        velocity: vec![],
        effort: vec![3.0],
    };
    let mut want = vec![0x00, 0x01, 0x00, 0x00];
    want.extend(1i32.to_le_bytes());
    want.extend(2u32.to_le_bytes());
    want.extend(2u32.to_le_bytes()); // "x\0"
    want.extend(b"x\0");
    want.extend([0u8; 2]); // body offset 14 -> 16 for the next u32
    want.extend(1u32.to_le_bytes()); // name: 1 string
    want.extend(3u32.to_le_bytes());
    want.extend(b"ab\0");
    want.push(0); // 16 + 4 + 4 + 3 = 27 -> 28
    want.extend(1u32.to_le_bytes()); // position: 1 double, at body offset 32
    want.extend(0.5f64.to_le_bytes());
    want.extend(0u32.to_le_bytes()); // velocity: none
    want.extend(1u32.to_le_bytes()); // effort: 1 double, at body offset 48
    want.extend(3.0f64.to_le_bytes());
    assert_eq!(to_cdr(&m).unwrap(), want);
    assert_eq!(from_cdr::<JointState>(&want).unwrap(), m);
}

#[test]
fn big_endian_is_read_too() {
    let mut b = vec![0x00, 0x00, 0x00, 0x00];
    b.extend(5i32.to_be_bytes());
    b.extend(6u32.to_be_bytes());
    b.extend(1u32.to_be_bytes());
    b.push(0); // frame_id ""
    b.extend([0u8; 3]); // 13 -> 16
    for v in [1.0f64, 2.0, 3.0] {
        b.extend(v.to_be_bytes());
    }
    let p = from_cdr::<PointStamped>(&b).unwrap();
    assert_eq!(p.header.stamp_ns(), 5_000_000_006);
    assert_eq!((p.point.x, p.point.y, p.point.z), (1.0, 2.0, 3.0));
}

#[test]
fn bad_bytes_are_refused_with_the_reason() {
    assert_eq!(
        from_cdr::<PoseStamped>(&[0, 1]),
        Err(CdrError::NoHeader { len: 2 })
    );
    assert_eq!(
        from_cdr::<PoseStamped>(&[0, 7, 0, 0]),
        Err(CdrError::Encapsulation(0, 7))
    );
    let good = to_cdr(&PoseStamped::default()).unwrap();
    let e = from_cdr::<PoseStamped>(&good[..good.len() - 3]).unwrap_err();
    assert!(matches!(e, CdrError::Decode { .. }), "{e}");
    // A sequence claiming a billion doubles ends in an error, not a huge allocation.
    let mut b = to_cdr(&JointState::default()).unwrap();
    b.truncate(4 + 12);
    b.extend(0u32.to_le_bytes()); // no names
    b.extend(1_000_000_000u32.to_le_bytes());
    assert!(from_cdr::<JointState>(&b).is_err());
}

#[test]
fn definitions_follow_rosbag2() {
    let d = PoseStamped::definition();
    let sep = "=".repeat(80);
    assert!(d.starts_with("# A Pose with reference"));
    let msgs: Vec<&str> = d.lines().filter(|l| l.starts_with("MSG: ")).collect();
    assert_eq!(
        msgs,
        [
            "MSG: geometry_msgs/Pose",
            "MSG: geometry_msgs/Point",
            "MSG: geometry_msgs/Quaternion",
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time"
        ]
    );
    assert_eq!(d.lines().filter(|l| *l == sep).count(), 5);
    assert!(d.contains(&format!("Pose pose\n\n{sep}\nMSG: geometry_msgs/Pose\n")));
    let p = PointStamped::definition();
    assert_eq!(
        parse_msg(p.split(&sep).next().unwrap()),
        fields_of::<PointStamped>()
    );
}

/// The TFMessage of `tests/harness/tf_message.cdr.hex`, whose bytes rclpy's serializer
/// must produce too (tests/harness/test_tf_msgs.py).
fn tf_message_sample() -> TFMessage {
    let stamp = Time {
        sec: 7,
        nanosec: 500,
    };
    let tf = |frame: &str, child: &str, t: [f64; 3], q: [f64; 4]| TransformStamped {
        header: Header {
            stamp,
            frame_id: frame.into(),
        },
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 {
                x: t[0],
                y: t[1],
                z: t[2],
            },
            rotation: Quaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            },
        },
    };
    TFMessage {
        transforms: vec![
            tf("world", "pelvis", [0.5, -1.25, 2.0], [0.0, 0.0, 0.6, 0.8]),
            tf("pelvis", "knee", [0.0, 0.0, -0.25], [0.0, 0.0, 0.0, 1.0]),
        ],
    }
}

#[test]
fn tf_message_bytes_are_the_hand_written_layout() {
    let mut want = vec![0x00, 0x01, 0x00, 0x00];
    want.extend(2u32.to_le_bytes()); // transforms: 2 elements
                                     // [0] at body offset 4
    want.extend(7i32.to_le_bytes());
    want.extend(500u32.to_le_bytes());
    want.extend(6u32.to_le_bytes()); // "world\0", body 12..16
    want.extend(b"world\0"); // 16..22
    want.extend([0u8; 2]); // -> 24 for the next u32
    want.extend(7u32.to_le_bytes()); // "pelvis\0"
    want.extend(b"pelvis\0"); // 28..35
    want.extend([0u8; 5]); // -> 40 for the first double
    for v in [0.5f64, -1.25, 2.0, 0.0, 0.0, 0.6, 0.8] {
        want.extend(v.to_le_bytes()); // 40..96
    }
    // [1] at body offset 96
    want.extend(7i32.to_le_bytes());
    want.extend(500u32.to_le_bytes());
    want.extend(7u32.to_le_bytes()); // "pelvis\0", 104..108
    want.extend(b"pelvis\0"); // 108..115
    want.push(0); // -> 116
    want.extend(5u32.to_le_bytes()); // "knee\0"
    want.extend(b"knee\0"); // 120..125
    want.extend([0u8; 3]); // -> 128
    for v in [0.0f64, 0.0, -0.25, 0.0, 0.0, 0.0, 1.0] {
        want.extend(v.to_le_bytes()); // 128..184
    }
    let m = tf_message_sample();
    assert_eq!(to_cdr(&m).unwrap(), want);
    assert_eq!(from_cdr::<TFMessage>(&want).unwrap(), m);

    let path = format!(
        "{}/tests/harness/tf_message.cdr.hex",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let hex: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .flat_map(|l| l.chars().filter(|c| !c.is_whitespace()))
        .collect();
    let fixture: Vec<u8> = (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
        .collect();
    assert_eq!(fixture, want, "{path} is not this layout");
}

#[test]
fn tf_message_matches_its_msg_file() {
    let path = format!(
        "{}/msg/tf2_msgs/msg/TFMessage.msg",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    assert_eq!(parse_msg(&text), fields_of::<TFMessage>());
    // geometry_msgs, as installed (comments left out).
    let transform = "Vector3 translation\nQuaternion rotation\n";
    assert_eq!(parse_msg(transform), fields_of::<Transform>());
    let stamped = "std_msgs/Header header\nstring child_frame_id\nTransform transform\n";
    assert_eq!(parse_msg(stamped), fields_of::<TransformStamped>());
}

#[test]
fn transform_from_an_isometry_is_translation_and_unit_quaternion() {
    use std::f64::consts::FRAC_PI_2;
    let t = nalgebra::IsometryMatrix3::from_parts(
        nalgebra::Translation3::new(1.0, 2.0, 3.0),
        nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), FRAC_PI_2),
    );
    let m = Transform::from(&t);
    assert_eq!(
        (m.translation.x, m.translation.y, m.translation.z),
        (1.0, 2.0, 3.0)
    );
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let q = m.rotation;
    for (got, want) in [(q.x, 0.0), (q.y, 0.0), (q.z, h), (q.w, h)] {
        assert!((got - want).abs() < 1e-15, "{q:?}");
    }
}

/// `header` of a PoseStamped, little endian: stamp 1 s 2 ns, then `frame` as its bytes
/// with the length field `len`.
fn pose_with_frame(len: u32, frame: &[u8]) -> Vec<u8> {
    let mut b = vec![0x00, 0x01, 0x00, 0x00];
    b.extend(1i32.to_le_bytes());
    b.extend(2u32.to_le_bytes());
    b.extend(len.to_le_bytes());
    b.extend(frame);
    while (b.len() - 4) % 8 != 0 {
        b.push(0);
    }
    for v in [0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] {
        b.extend(v.to_le_bytes());
    }
    b
}

#[test]
fn a_string_must_end_in_its_one_nul() {
    let p = from_cdr::<PoseStamped>(&pose_with_frame(6, b"world\0")).unwrap();
    assert_eq!(p.header.frame_id, "world");
    // The same length, the terminator replaced: refused, not read as "worl".
    let e = from_cdr::<PoseStamped>(&pose_with_frame(6, b"worldX")).unwrap_err();
    assert!(e.to_string().contains("does not end in NUL"), "{e}");
    let e = from_cdr::<PoseStamped>(&pose_with_frame(6, b"wo\0ld\0")).unwrap_err();
    assert!(e.to_string().contains("NUL at byte 2"), "{e}");
    // Length 0 (no terminator at all), as some DDS write "": the empty string.
    let p = from_cdr::<PoseStamped>(&pose_with_frame(0, b"")).unwrap();
    assert_eq!(p.header.frame_id, "");
    // The names of a JointState and the procedure of a command are read the same way.
    let mut j = to_cdr(&JointState {
        name: vec!["ab".into()],
        ..JointState::default()
    })
    .unwrap();
    let at = j.windows(3).position(|w| w == b"ab\0").unwrap();
    j[at + 2] = b'c';
    let e = from_cdr::<JointState>(&j).unwrap_err();
    assert!(e.to_string().contains("does not end in NUL"), "{e}");
    let mut a = to_cdr(&LegJointAngles {
        procedure: "tka".into(),
        ..LegJointAngles::default()
    })
    .unwrap();
    let n = a.len();
    assert_eq!(&a[n - 4..], b"tka\0");
    a[n - 1] = b'!';
    assert!(from_cdr::<LegJointAngles>(&a).is_err());
}
