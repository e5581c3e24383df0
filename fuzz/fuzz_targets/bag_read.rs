//! The MCAP / rosbag2 reader on arbitrary bytes, through the paths the CLI uses: the
//! topic list, every topic of a known type read whole, the three tracking streams, and
//! the replay measurement over them.
//!
//! Input: `[mode u8][yaml_len u16 LE][metadata.yaml bytes][mcap bytes]`. Even `mode`: the
//! mcap bytes as one `.mcap` file (the yaml part is ignored). Odd `mode`: a rosbag2
//! directory, `metadata.yaml` and `bag_0.mcap` in it.
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use leg_dh::bag::{read_topic, read_tracking, topics, JointState, PoseStamped};
use leg_dh::msgs::LegJointAngles;
use leg_dh::params::LegConfig;
use leg_dh_fuzz::Scratch;
use libfuzzer_sys::fuzz_target;

static SCRATCH: OnceLock<Scratch> = OnceLock::new();

fuzz_target!(|data: &[u8]| {
    if data.len() < 3 {
        return;
    }
    let mode = data[0];
    let yaml_len = u16::from_le_bytes([data[1], data[2]]) as usize;
    let rest = &data[3..];
    let (yaml, mcap) = rest.split_at(yaml_len.min(rest.len()));
    let dir = SCRATCH.get_or_init(|| Scratch::new("bag_read")).fresh();
    let path: PathBuf = if mode & 1 == 0 {
        let p = dir.join("bag.mcap");
        std::fs::write(&p, mcap).expect("write to tmpfs");
        p
    } else {
        std::fs::write(dir.join("metadata.yaml"), yaml).expect("write to tmpfs");
        std::fs::write(dir.join("bag_0.mcap"), mcap).expect("write to tmpfs");
        dir.to_owned()
    };

    if let Ok(list) = topics(&path) {
        for t in &list {
            match t.type_name.as_str() {
                "leg_msgs/msg/LegJointAngles" => {
                    let _ = read_topic::<LegJointAngles>(&path, &t.topic);
                }
                "sensor_msgs/msg/JointState" => {
                    let _ = read_topic::<JointState>(&path, &t.topic);
                }
                "geometry_msgs/msg/PoseStamped" => {
                    if let Ok(m) = read_topic::<PoseStamped>(&path, &t.topic) {
                        if let Some(n) = t.message_count {
                            assert_eq!(
                                m.len() as u64,
                                n,
                                "{}: count disagrees with summary",
                                t.topic
                            );
                        }
                    }
                }
                _ => {}
            }
        }
    }
    let config = LegConfig::builtin();
    if let Ok(s) = read_tracking(&path, &config.tracking.bag_topics()) {
        let measurer = config.measurer().expect("built-in measurer");
        let _ = leg_dh::replay::run(&config, &measurer, [&s.pelvis, &s.femur, &s.tibia], |_| {});
    }
});
