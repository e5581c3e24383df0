//! Bags written by `leg_dh::bag` read back exactly, from a file or a rosbag2 directory,
//! and the CDR bytes are the ROS 2 layout.

use std::path::{Path, PathBuf};

use leg_dh::bag::{
    read_topic, read_tracking, topics, BagWriter, Header, JointState, PointStamped, PoseStamped,
    TrackingTopics,
};
use leg_dh::msgs::{from_cdr, to_cdr, Definition, Point};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("leg_dh_bag_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn pose(i: u64, frame: &str) -> PoseStamped {
    let x = i as f64;
    PoseStamped::new(
        Header::from_nanos(1_700_000_000_000_000_000 + i as i64 * 8_333_333, frame),
        [x, -x * 0.5, 1e-3 * x],
        [0.1, 0.2, 0.3, (1.0f64 - 0.14).sqrt()],
    )
}

fn topics_default() -> TrackingTopics {
    TrackingTopics {
        pelvis: "/tracking/pelvis".into(),
        femur: "/tracking/femur".into(),
        tibia: "/tracking/tibia".into(),
    }
}

/// Writes `n` samples of the three bodies (log times `t0 + i`), plus ground truth.
fn write_bag(path: &Path, t0: u64, n: u64) {
    let mut w = BagWriter::create(path).unwrap();
    let p = w.add_topic::<PoseStamped>("/tracking/pelvis").unwrap();
    let f = w.add_topic::<PoseStamped>("/tracking/femur").unwrap();
    let t = w.add_topic::<PoseStamped>("/tracking/tibia").unwrap();
    let js = w
        .add_topic::<JointState>("/ground_truth/joint_states")
        .unwrap();
    let k = w.add_topic::<PointStamped>("/ground_truth/knee").unwrap();
    for i in t0..t0 + n {
        let log = 1_000 + i;
        w.write(p, log, &pose(i, "tracking")).unwrap();
        w.write(f, log, &pose(i + 1, "tracking")).unwrap();
        w.write(t, log, &pose(i + 2, "tracking")).unwrap();
        let j = JointState {
            header: pose(i, "leg").header,
            name: vec!["hip_flexion".into(), "knee_flexion".into()],
            position: vec![i as f64, -(i as f64)],
            velocity: vec![],
            effort: vec![],
        };
        w.write(js, log, &j).unwrap();
        let point = PointStamped {
            header: pose(i, "tracking").header,
            point: Point {
                x: 1.0,
                y: 2.0,
                z: i as f64,
            },
        };
        w.write(k, log, &point).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn file_round_trips() {
    let dir = tmp("file");
    let path = dir.join("s.mcap");
    write_bag(&path, 0, 500);
    assert!(!dir.join("s.mcap.partial").exists());
    let s = read_tracking(&path, &topics_default()).unwrap();
    assert_eq!(
        (s.pelvis.len(), s.femur.len(), s.tibia.len()),
        (500, 500, 500)
    );
    for (i, p) in s.femur.iter().enumerate() {
        let want = pose(i as u64 + 1, "tracking");
        assert_eq!(p.log_time_ns, 1_000 + i as u64);
        assert_eq!(p.stamp_ns, want.header.stamp_ns());
        assert_eq!(p.frame_id, "tracking");
        assert_eq!(p.position, want.position());
        assert_eq!(p.orientation, want.orientation());
    }
    let js = read_topic::<JointState>(&path, "/ground_truth/joint_states").unwrap();
    assert_eq!(js.len(), 500);
    assert_eq!(js[7].message.position, vec![7.0, -7.0]);
    assert_eq!(js[7].message.header.frame_id, "leg");
    let knee = read_topic::<PointStamped>(&path, "/ground_truth/knee").unwrap();
    let k = knee[499].message.point;
    assert_eq!([k.x, k.y, k.z], [1.0, 2.0, 499.0]);

    // A topic asked for twice comes back twice.
    let twice = leg_dh::bag::read_topics::<PointStamped>(
        &path,
        &["/ground_truth/knee", "/ground_truth/knee"],
    )
    .unwrap();
    assert_eq!(twice[0], twice[1]);
    assert_eq!(twice[1].len(), 500);

    let info = topics(&path).unwrap();
    let femur = info.iter().find(|t| t.topic == "/tracking/femur").unwrap();
    assert_eq!(femur.type_name, "geometry_msgs/msg/PoseStamped");
    assert_eq!(femur.schema_encoding, "ros2msg");
    assert_eq!(femur.message_encoding, "cdr");
    assert_eq!(femur.message_count, Some(500));
    assert_eq!(info.len(), 5);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn header_is_the_ros2_profile_with_full_definitions() {
    let dir = tmp("header");
    let path = dir.join("s.mcap");
    write_bag(&path, 0, 3);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    let schema = summary
        .schemas
        .values()
        .find(|s| s.name == "geometry_msgs/msg/PoseStamped")
        .unwrap();
    assert_eq!(schema.encoding, "ros2msg");
    assert_eq!(schema.data.as_ref(), PoseStamped::definition().as_bytes());
    assert!(!summary.chunk_indexes.is_empty());
    assert!(summary.stats.is_some());
    // Header record: magic, opcode 0x01, length, then profile string "ros2".
    assert_eq!(&bytes[..8], b"\x89MCAP0\r\n");
    assert_eq!(bytes[8], 0x01);
    assert_eq!(&bytes[17..21], &4u32.to_le_bytes());
    assert_eq!(&bytes[21..25], b"ros2");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn rosbag2_directory_reads_every_file_in_order() {
    let dir = tmp("dir");
    let bag = dir.join("session");
    std::fs::create_dir_all(&bag).unwrap();
    // Later log times in the first listed file: the result is still sorted.
    write_bag(&bag.join("session_0.mcap"), 0, 100);
    write_bag(&bag.join("session_1.mcap"), 100, 50);
    std::fs::write(
        bag.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  \
         relative_file_paths:\n    - session_0.mcap\n    - session_1.mcap\n",
    )
    .unwrap();
    let s = read_tracking(&bag, &topics_default()).unwrap();
    assert_eq!(s.tibia.len(), 150);
    assert!(s
        .tibia
        .windows(2)
        .all(|w| w[0].log_time_ns < w[1].log_time_ns));
    assert_eq!(s.tibia[149].position, pose(151, "").position());
    let info = topics(&bag).unwrap();
    let pelvis = info.iter().find(|t| t.topic == "/tracking/pelvis").unwrap();
    assert_eq!(pelvis.message_count, Some(150));

    // Without metadata.yaml the .mcap files are still found, in split order.
    std::fs::remove_file(bag.join("metadata.yaml")).unwrap();
    assert_eq!(read_tracking(&bag, &topics_default()).unwrap(), s);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn pose_stamped_cdr_is_the_ros2_layout() {
    let m = PoseStamped::new(
        Header::from_nanos(1_700_000_000_123_456_789, "tracking"),
        [1.0, 2.0, 3.0],
        [0.0, 0.0, 0.0, 1.0],
    );
    let mut want = vec![0x00, 0x01, 0x00, 0x00];
    want.extend_from_slice(&1_700_000_000i32.to_le_bytes()); // body offset 0
    want.extend_from_slice(&123_456_789u32.to_le_bytes()); // 4
    want.extend_from_slice(&9u32.to_le_bytes()); // 8: length with the NUL
    want.extend_from_slice(b"tracking\0"); // 12..21
    want.extend_from_slice(&[0, 0, 0]); // pad 21 → 24, 8-aligned from the body start
    for v in [1.0f64, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
        want.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(to_cdr(&m).unwrap(), want);
    assert_eq!(from_cdr::<PoseStamped>(&want).unwrap(), m);

    // A 2-character frame: string ends at body offset 15, one pad byte to 16.
    let m2 = PoseStamped {
        header: Header {
            frame_id: "ab".into(),
            ..m.header.clone()
        },
        ..m.clone()
    };
    let b = to_cdr(&m2).unwrap();
    assert_eq!(&b[12..16], &3u32.to_le_bytes());
    assert_eq!(&b[16..20], b"ab\0\0");
    assert_eq!(&b[20..28], &1.0f64.to_le_bytes());
    assert_eq!(b.len(), 4 + 16 + 56);
}
