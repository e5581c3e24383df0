//! Compressed bags: MCAP's zstd and lz4 chunks read like uncompressed ones; rosbag2's
//! file- and message-level compression is refused with a reason, not misread.

use std::collections::BTreeMap;
use std::path::PathBuf;

use leg_dh::bag::{read_topic, BagError, Header, PoseStamped};
use leg_dh::msgs::Definition;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("leg_dh_bagzip_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn pose(i: i64) -> PoseStamped {
    PoseStamped::new(
        Header::from_nanos(i, "tracking"),
        [i as f64 * 1e-3, -(i as f64) * 2e-3, 0.5],
        [0.0, 0.0, (i as f64 * 1e-3).sin(), (i as f64 * 1e-3).cos()],
    )
}

const N: i64 = 20_000;

/// `N` poses on one channel, with small chunks so that the file holds many of them.
fn write(path: &std::path::Path, compression: Option<mcap::Compression>) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(compression)
        .chunk_size(Some(64 * 1024))
        .create(file)
        .unwrap();
    let schema = w
        .add_schema(
            "geometry_msgs/msg/PoseStamped",
            "ros2msg",
            <PoseStamped as Definition>::definition().as_bytes(),
        )
        .unwrap();
    let ch = w
        .add_channel(schema, "/tracking/femur", "cdr", &BTreeMap::new())
        .unwrap();
    for i in 0..N {
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: i as u32,
            log_time: i as u64 * 1_000_000,
            publish_time: i as u64 * 1_000_000,
        };
        let payload = leg_dh::msgs::to_cdr(&pose(i)).unwrap();
        w.write_to_known_channel(&header, &payload).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn zstd_and_lz4_chunks_read_every_message() {
    let dir = tmp("chunks");
    for (name, compression) in [
        ("zstd", Some(mcap::Compression::Zstd)),
        ("lz4", Some(mcap::Compression::Lz4)),
    ] {
        let path = dir.join(format!("{name}.mcap"));
        write(&path, compression);
        // The chunks really are compressed, as the file's own chunk index says.
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() > 10, "{name}: too few chunks");
        assert!(
            summary.chunk_indexes.iter().all(|c| c.compression == name),
            "{name}: a chunk is not {name}-compressed"
        );
        let got = read_topic::<PoseStamped>(&path, "/tracking/femur").unwrap();
        assert_eq!(got.len(), N as usize, "{name}");
        for (i, m) in got.iter().enumerate() {
            assert_eq!(m.log_time_ns, i as u64 * 1_000_000, "{name}");
            assert_eq!(m.message, pose(i as i64), "{name} message {i}");
        }
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn rosbag2_file_and_message_compression_are_refused_by_name() {
    for (mode, what) in [("FILE", "files"), ("MESSAGE", "messages")] {
        let dir = tmp(mode);
        write(&dir.join("bag_0.mcap"), None);
        std::fs::write(
            dir.join("metadata.yaml"),
            format!(
                "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  \
                 relative_file_paths: [bag_0.mcap]\n  compression_format: zstd\n  \
                 compression_mode: {mode}\n"
            ),
        )
        .unwrap();
        let err = read_topic::<PoseStamped>(&dir, "/tracking/femur").unwrap_err();
        assert!(matches!(err, BagError::Metadata { .. }), "{err}");
        let text = err.to_string();
        assert!(
            text.contains(&format!("compression_mode '{mode}' (zstd) is not read"))
                && text.contains(&format!("compresses the {what} rather than MCAP chunks")),
            "{text}"
        );
        // An explicit "no compression" is an ordinary bag.
        std::fs::write(
            dir.join("metadata.yaml"),
            "rosbag2_bagfile_information:\n  storage_identifier: mcap\n  \
             relative_file_paths: [bag_0.mcap]\n  compression_format: ''\n  \
             compression_mode: ''\n",
        )
        .unwrap();
        assert_eq!(
            read_topic::<PoseStamped>(&dir, "/tracking/femur")
                .unwrap()
                .len(),
            N as usize
        );
        std::fs::remove_dir_all(dir).unwrap();
    }
}
