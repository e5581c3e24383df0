//! A bag the replay cannot use is refused with an error that names the topic.

use leg_dh::params::LegConfig;

#[path = "common/session.rs"]
mod simulated;

fn session(tag: &str) -> (std::path::PathBuf, LegConfig) {
    let dir = std::env::temp_dir().join(format!("leg_dh_replay_err_{tag}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (bag, yaml) = simulated::simulated(&dir);
    (bag, LegConfig::from_file(&yaml).unwrap())
}

fn replay_error(bag: &std::path::Path, config: &LegConfig) -> String {
    let out = bag.with_extension("out");
    let err = leg_dh::cli::replay::run(bag, config, &out, false)
        .err()
        .expect("replay should fail");
    format!("{err:#}")
}

#[test]
fn missing_topic_is_named() {
    let (bag, mut config) = session("missing");
    config.tracking.femur_topic = "/tracking/thigh".into();
    let e = replay_error(&bag, &config);
    assert!(e.contains("/tracking/thigh"), "{e}");
}

#[test]
fn wrong_message_type_is_named() {
    let (bag, mut config) = session("type");
    config.tracking.pelvis_topic = "/ground_truth/knee".into();
    let e = replay_error(&bag, &config);
    assert!(
        e.contains("/ground_truth/knee") && e.contains("PointStamped"),
        "{e}"
    );
}

#[test]
fn truncated_bag_is_refused() {
    let (bag, config) = session("trunc");
    let bytes = std::fs::read(&bag).unwrap();
    std::fs::write(&bag, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let e = replay_error(&bag, &config);
    assert!(e.contains("s.mcap"), "{e}");
}
