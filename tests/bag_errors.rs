//! Damaged bags, missing topics and wrong types are refused with errors that name them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use leg_dh::bag::{
    read_topic, read_tracking, BagError, BagWriter, Header, JointState, PoseStamped, TrackingTopics,
};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("leg_dh_bagerr_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn tracking() -> TrackingTopics {
    TrackingTopics {
        pelvis: "/tracking/pelvis".into(),
        femur: "/tracking/femur".into(),
        tibia: "/tracking/tibia".into(),
    }
}

fn pose(i: i64) -> PoseStamped {
    PoseStamped::new(
        Header::from_nanos(i, "tracking"),
        [i as f64, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    )
}

/// Enough messages for several 1 MiB chunks.
fn write_good(path: &Path, femur_as_joint_state: bool) {
    let mut w = BagWriter::create(path).unwrap();
    let p = w.add_topic::<PoseStamped>("/tracking/pelvis").unwrap();
    let t = w.add_topic::<PoseStamped>("/tracking/tibia").unwrap();
    let f = if femur_as_joint_state {
        let js = w.add_topic::<JointState>("/tracking/femur").unwrap();
        w.write(js, 0, &JointState::default()).unwrap();
        None
    } else {
        Some(w.add_topic::<PoseStamped>("/tracking/femur").unwrap())
    };
    for i in 0..30_000 {
        w.write(p, i as u64, &pose(i)).unwrap();
        w.write(t, i as u64, &pose(i)).unwrap();
        if let Some(f) = f {
            w.write(f, i as u64, &pose(i)).unwrap();
        }
    }
    w.finish().unwrap();
}

#[test]
fn truncated_bags_are_refused() {
    let dir = tmp("trunc");
    let good = dir.join("good.mcap");
    write_good(&good, false);
    let bytes = std::fs::read(&good).unwrap();
    assert!(bytes.len() > 3 << 20, "several chunks: {}", bytes.len());
    for cut in [bytes.len() / 2, bytes.len() - 1, bytes.len() - 40, 100, 10] {
        let path = dir.join(format!("cut_{cut}.mcap"));
        std::fs::write(&path, &bytes[..cut]).unwrap();
        match read_tracking(&path, &tracking()) {
            Err(e @ BagError::Corrupt { .. }) => {
                let text = e.to_string();
                assert!(text.contains(&path.display().to_string()), "{text}");
                assert!(text.contains("truncated or corrupt"), "{text}");
            }
            other => panic!("cut at {cut}: expected a corrupt-file error, got {other:?}"),
        }
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn flipped_bytes_and_trailing_garbage_are_refused() {
    let dir = tmp("flip");
    let good = dir.join("good.mcap");
    write_good(&good, false);
    let mut bytes = std::fs::read(&good).unwrap();
    let mut tail = bytes.clone();
    tail.extend_from_slice(b"junk");
    let path = dir.join("tail.mcap");
    std::fs::write(&path, &tail).unwrap();
    assert!(matches!(
        read_tracking(&path, &tracking()),
        Err(BagError::Corrupt { .. })
    ));
    // A byte in the middle of the data (a float inside a chunk): the chunk CRC fails.
    let mid = bytes.len() / 3;
    bytes[mid] ^= 0x40;
    let path = dir.join("flip.mcap");
    std::fs::write(&path, &bytes).unwrap();
    let err = read_tracking(&path, &tracking()).unwrap_err();
    assert!(matches!(err, BagError::Corrupt { .. }), "{err}");
    assert!(err.to_string().contains("CRC"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn missing_topic_names_it_and_lists_the_others() {
    let dir = tmp("missing");
    let path = dir.join("s.mcap");
    write_good(&path, false);
    let mut topics = tracking();
    topics.femur = "/tracking/thigh".into();
    let err = read_tracking(&path, &topics).unwrap_err();
    assert!(matches!(err, BagError::MissingTopic { .. }));
    let text = err.to_string();
    assert!(
        text.starts_with(&format!(
            "topic /tracking/thigh is not in {}; topics present: ",
            path.display()
        )),
        "{text}"
    );
    assert!(
        text.ends_with("/tracking/femur, /tracking/pelvis, /tracking/tibia"),
        "{text}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn wrong_type_names_the_topic() {
    let dir = tmp("type");
    let path = dir.join("s.mcap");
    write_good(&path, true);
    let err = read_tracking(&path, &tracking()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "topic /tracking/femur has type sensor_msgs/msg/JointState, \
         expected geometry_msgs/msg/PoseStamped"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// A bag written with the raw mcap writer, for encodings BagWriter never produces.
fn raw_bag(path: &Path, schema_encoding: &str, message_encoding: &str, payload: &[u8]) {
    raw_bag_with(
        path,
        mcap::WriteOptions::new(),
        schema_encoding,
        message_encoding,
        payload,
    );
}

fn raw_bag_with(
    path: &Path,
    options: mcap::WriteOptions,
    schema_encoding: &str,
    message_encoding: &str,
    payload: &[u8],
) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = options
        .profile("ros2")
        .compression(None)
        .create(file)
        .unwrap();
    let schema = w
        .add_schema("geometry_msgs/msg/PoseStamped", schema_encoding, b"")
        .unwrap();
    let ch = w
        .add_channel(
            schema,
            "/tracking/femur",
            message_encoding,
            &BTreeMap::new(),
        )
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: ch,
        sequence: 0,
        log_time: 5,
        publish_time: 5,
    };
    w.write_to_known_channel(&header, payload).unwrap();
    w.finish().unwrap();
}

#[test]
fn wrong_encodings_and_undecodable_messages_name_the_topic() {
    let dir = tmp("enc");
    let good_payload = leg_dh::msgs::to_cdr(&pose(1)).unwrap();

    let path = dir.join("json.mcap");
    raw_bag(&path, "ros2msg", "json", &good_payload);
    let err = read_topic::<PoseStamped>(&path, "/tracking/femur").unwrap_err();
    assert_eq!(
        err.to_string(),
        "topic /tracking/femur has message encoding 'json', expected 'cdr'"
    );

    let path = dir.join("schema.mcap");
    raw_bag(&path, "jsonschema", "cdr", &good_payload);
    let err = read_topic::<PoseStamped>(&path, "/tracking/femur").unwrap_err();
    assert!(matches!(err, BagError::WrongSchemaEncoding { .. }), "{err}");
    assert!(err
        .to_string()
        .starts_with("topic /tracking/femur has schema encoding 'jsonschema'"));

    let path = dir.join("short.mcap");
    raw_bag(&path, "ros2msg", "cdr", &good_payload[..30]);
    let err = read_topic::<PoseStamped>(&path, "/tracking/femur").unwrap_err();
    assert!(matches!(err, BagError::Decode { index: 0, .. }), "{err}");
    assert!(
        err.to_string()
            .starts_with("topic /tracking/femur, message index 0 (log time 5 ns)"),
        "{err}"
    );

    let path = dir.join("ok.mcap");
    raw_bag(&path, "ros2msg", "cdr", &good_payload);
    let ok = read_topic::<PoseStamped>(&path, "/tracking/femur").unwrap();
    assert_eq!(ok[0].message, pose(1));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn not_a_bag() {
    let dir = tmp("notabag");
    let err = read_tracking(&dir, &tracking()).unwrap_err();
    assert!(matches!(err, BagError::NotABag { .. }), "{err}");
    let path = dir.join("x.mcap");
    std::fs::write(
        &path,
        b"hello, this is not an mcap file at all, just some text",
    )
    .unwrap();
    let err = read_tracking(&path, &tracking()).unwrap_err();
    assert!(matches!(err, BagError::Corrupt { .. }), "{err}");
    std::fs::write(
        dir.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n  relative_file_paths: [a.db3]\n",
    )
    .unwrap();
    let err = read_tracking(&dir, &tracking()).unwrap_err();
    assert!(err.to_string().contains("storage 'sqlite3'"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// rosbag2's `fastwrite` preset: no chunks, no message indexes, no CRCs; and a bag
/// whose file lacks a summary section. Both read.
#[test]
fn unchunked_and_unsummarised_bags_read() {
    let dir = tmp("fastwrite");
    let payload = leg_dh::msgs::to_cdr(&pose(3)).unwrap();
    let fast = mcap::WriteOptions::new()
        .use_chunks(false)
        .emit_message_indexes(false)
        .calculate_data_section_crc(false)
        .calculate_summary_section_crc(false);
    let path = dir.join("fast.mcap");
    raw_bag_with(&path, fast, "ros2msg", "cdr", &payload);
    let got = read_topic::<PoseStamped>(&path, "/tracking/femur").unwrap();
    assert_eq!(got[0].message, pose(3));

    let bare = mcap::WriteOptions::new()
        .emit_summary_records(false)
        .emit_summary_offsets(false)
        .emit_statistics(false)
        .emit_chunk_indexes(false);
    let path = dir.join("bare.mcap");
    raw_bag_with(&path, bare, "ros2msg", "cdr", &payload);
    let got = read_topic::<PoseStamped>(&path, "/tracking/femur").unwrap();
    assert_eq!(got[0].message, pose(3));
    // Without a summary the missing topic is found after the scan, still named.
    let err = read_topic::<PoseStamped>(&path, "/tracking/tibia").unwrap_err();
    assert!(
        err.to_string().ends_with("topics present: /tracking/femur"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}
