//! The simulated session: its bag reads back, it is deterministic per seed, its ground
//! truth is the leg the issue describes, and its calibration agrees with its poses.

use std::path::PathBuf;

use leg_dh::bag::{read_topic, read_tracking, topics, JointState, PointStamped};
use leg_dh::params::LegConfig;
use leg_dh::sim::geometry::leg_pose;
use leg_dh::sim::motion::{true_sliding, LOCKED_BELOW};
use leg_dh::sim::{
    config_path, simulate, Session, SimError, SimOptions, FOOT_TOPIC, JOINT_STATES_TOPIC,
    KNEE_TOPIC, MAX_STAMP_NS, TIBIA_TOP_TOPIC, TRACKING_FRAME,
};
use nalgebra::Vector3;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("leg_dh_sim_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn short(seed: u64, duration: f64) -> SimOptions {
    SimOptions {
        seed,
        duration,
        ..SimOptions::default()
    }
}

#[test]
fn bag_reads_back_with_counts_types_and_shared_stamps() {
    let dir = tmp("readback");
    let bag = dir.join("session.mcap");
    let report = simulate(short(1, 5.0), &bag).unwrap();
    assert_eq!(report.samples, 600);
    assert_eq!(report.config, dir.join("session.yaml"));

    let config = LegConfig::from_file(&report.config).unwrap();
    let s = read_tracking(&bag, &config.tracking.bag_topics()).unwrap();
    assert_eq!(
        (s.pelvis.len(), s.femur.len(), s.tibia.len()),
        (600, 600, 600)
    );
    let info = topics(&bag).unwrap();
    let ty = |t: &str| {
        info.iter()
            .find(|i| i.topic == t)
            .map(|i| (i.type_name.as_str(), i.message_count))
    };
    for t in ["/tracking/pelvis", "/tracking/femur", "/tracking/tibia"] {
        assert_eq!(ty(t), Some(("geometry_msgs/msg/PoseStamped", Some(600))));
    }
    assert_eq!(
        ty(JOINT_STATES_TOPIC),
        Some(("sensor_msgs/msg/JointState", Some(600)))
    );
    for t in [KNEE_TOPIC, FOOT_TOPIC, TIBIA_TOP_TOPIC] {
        assert_eq!(ty(t), Some(("geometry_msgs/msg/PointStamped", Some(600))));
    }

    let joints = read_topic::<JointState>(&bag, JOINT_STATES_TOPIC).unwrap();
    let knee = read_topic::<PointStamped>(&bag, KNEE_TOPIC).unwrap();
    assert_eq!(joints[0].message.name, leg_dh::model::JOINT_NAMES);
    for i in 0..600 {
        let stamp = s.pelvis[i].stamp_ns;
        assert_eq!(
            stamp,
            1_700_000_000_000_000_000 + (i as f64 * 1e9 / 120.0).round() as i64
        );
        assert_eq!(s.pelvis[i].log_time_ns as i64, stamp);
        assert_eq!(s.femur[i].stamp_ns, stamp);
        assert_eq!(s.tibia[i].stamp_ns, stamp);
        assert_eq!(joints[i].message.header.stamp_ns(), stamp);
        assert_eq!(knee[i].message.header.stamp_ns(), stamp);
        assert_eq!(knee[i].message.header.frame_id, TRACKING_FRAME);
        assert_eq!(s.tibia[i].frame_id, TRACKING_FRAME);
        assert_eq!(joints[i].message.position.len(), 10);
        assert_eq!(joints[i].message.position[0], 0.0);
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn same_seed_same_bytes_other_seed_other_patient() {
    let dir = tmp("determinism");
    let a = dir.join("a.mcap");
    let b = dir.join("b.mcap");
    let c = dir.join("c.mcap");
    simulate(short(7, 2.0), &a).unwrap();
    simulate(short(7, 2.0), &b).unwrap();
    simulate(short(8, 2.0), &c).unwrap();
    let read = |p: &PathBuf| std::fs::read(p).unwrap();
    assert_eq!(read(&a), read(&b));
    assert_eq!(
        read(&config_path(&a)),
        read(&config_path(&b)).replace_name("b", "a")
    );
    assert_ne!(read(&a), read(&c));
    // A longer session keeps the same patient and the same first samples.
    let s2 = Session::new(short(7, 2.0)).unwrap();
    let s9 = Session::new(short(7, 9.0)).unwrap();
    assert_eq!(s2.config(), s9.config());
    assert_eq!(s2.samples().nth(100), s9.samples().nth(100));
    std::fs::remove_dir_all(dir).unwrap();
}

/// The parameter-file header names the bag; compare the rest.
trait ReplaceName {
    fn replace_name(self, from: &str, to: &str) -> Vec<u8>;
}

impl ReplaceName for Vec<u8> {
    fn replace_name(self, from: &str, to: &str) -> Vec<u8> {
        String::from_utf8(self)
            .unwrap()
            .replacen(&format!("{from}.mcap"), &format!("{to}.mcap"), 1)
            .into_bytes()
    }
}

#[test]
fn ground_truth_is_the_described_leg() {
    let (l4, l10) = (0.453, 0.372);
    let straight = leg_pose(&[0.0; 10], l4, l10);
    assert!((straight.foot - Vector3::new(0.0, 0.0, -(l4 + l10))).norm() < 1e-12);
    assert!((straight.knee - Vector3::new(0.0, 0.0, -l4)).norm() < 1e-12);
    assert!((true_sliding(86.6f64.to_radians()) - 0.0145).abs() < 0.5e-3);
    assert!((true_sliding(120f64.to_radians()) - 0.021).abs() < 0.5e-3);

    let session = Session::new(short(2, 60.0)).unwrap();
    let mut min_flex = f64::INFINITY;
    let mut max_flex = f64::NEG_INFINITY;
    for s in session.samples() {
        let q = s.truth.joints;
        min_flex = min_flex.min(q[4]);
        max_flex = max_flex.max(q[4]);
        if q[4] < LOCKED_BELOW {
            assert_eq!(q[6], 0.0, "varus at flexion {}", q[4].to_degrees());
            assert_eq!(q[9], 0.0, "rotation at flexion {}", q[4].to_degrees());
        }
        assert_eq!(q[5], true_sliding(q[4]));
        // Segment lengths: |K − H| = L4 and |F − P| = L10 in the tracking frame.
        let h = s.truth.model_frame.translation.vector;
        assert!(((s.truth.knee - h).norm() - l4).abs() < 1e-12);
        assert!(((s.truth.foot - s.truth.tibia_top).norm() - l10).abs() < 1e-12);
        // The tibia top is the knee moved by the knee translations only (≤ ~21 mm).
        let gap = (s.truth.tibia_top - s.truth.knee).norm();
        let q_norm = (q[5] * q[5] + q[7] * q[7] + q[8] * q[8]).sqrt();
        assert!((gap - q_norm).abs() < 1e-12);
    }
    assert!(min_flex.to_degrees() < -4.9 && max_flex.to_degrees() > 119.9);
}

/// Tracked poses and the CT calibration put each landmark where the truth has it, to
/// within the CT error and the marker noise.
#[test]
fn calibration_agrees_with_the_tracked_poses() {
    let session = Session::new(short(3, 20.0)).unwrap();
    let c = session.config().calibration;
    assert!((session.config().femur_length - 0.4534).abs() < 1e-12);
    assert!((session.config().tibia_length - 0.3724).abs() < 1e-12);
    let mut worst = [0.0f64; 6];
    for s in session.samples().step_by(7) {
        let [pelvis, femur, tibia] = s.tracked;
        let h = s.truth.model_frame.translation.vector;
        let errs = [
            (pelvis * nalgebra::Point3::from(c.hip_center)).coords - h,
            (femur * nalgebra::Point3::from(c.condyle_center)).coords - s.truth.knee,
            (tibia * nalgebra::Point3::from(c.tibia_top)).coords - s.truth.tibia_top,
            (tibia * nalgebra::Point3::from(c.ankle_center)).coords - s.truth.foot,
        ];
        for (w, e) in worst.iter_mut().zip(errs) {
            *w = w.max(e.norm());
        }
        // W's axes and the lateral axes, to a fraction of a degree.
        let w_axes = pelvis.rotation * c.pelvis_body_from_w;
        worst[4] = worst[4].max(w_axes.angle_to(&s.truth.model_frame.rotation).to_degrees());
        let lateral = s.truth.model_frame.rotation * (s.truth.leg.femur * Vector3::x());
        let ml = femur.rotation * c.femur_ml_axis;
        worst[5] = worst[5].max(ml.angle(&lateral).to_degrees());
    }
    for w in &worst[..4] {
        assert!(*w > 0.1e-3 && *w < 0.6e-3, "landmark error {w} m");
    }
    assert!(worst[4] < 0.3 && worst[5] < 0.3, "{worst:?}");
}

/// The knee error the measurement will see, computed here without the model: the
/// model knee lies on the measured hip→knee line at the CT length, so its error is
/// | L4_CT − |K_measured − H_measured| |. The paper reports 0.38–0.45 mm.
#[test]
fn knee_error_median_is_near_the_papers() {
    let session = Session::new(short(1, 60.0)).unwrap();
    let c = session.config().calibration;
    let l4 = session.config().femur_length;
    let mut errors: Vec<f64> = session
        .samples()
        .map(|s| {
            let [pelvis, femur, _] = s.tracked;
            let h = pelvis * nalgebra::Point3::from(c.hip_center);
            let k = femur * nalgebra::Point3::from(c.condyle_center);
            (l4 - (k - h).norm()).abs()
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    assert!(
        (0.2e-3..0.6e-3).contains(&median),
        "knee error median {:.3} mm",
        median * 1e3
    );
}

#[test]
fn parameter_file_reads_back_as_the_session_config() {
    let dir = tmp("config");
    let bag = dir.join("s.mcap");
    simulate(short(4, 0.5), &bag).unwrap();
    let read = LegConfig::from_file(&dir.join("s.yaml")).unwrap();
    let session = Session::new(short(4, 0.5)).unwrap();
    let want = session.config();
    assert_eq!(read.femur_length, want.femur_length);
    assert_eq!(
        read.calibration.condyle_center,
        want.calibration.condyle_center
    );
    assert_eq!(
        read.calibration.tibia_ml_axis,
        want.calibration.tibia_ml_axis
    );
    assert!(
        read.calibration
            .pelvis_body_from_w
            .angle_to(&want.calibration.pelvis_body_from_w)
            < 1e-12
    );
    assert_eq!(read.tracking, want.tracking);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_options_are_refused_by_name() {
    let err = |o: SimOptions| match Session::new(o) {
        Err(SimError::InvalidOption { name, .. }) => name,
        other => panic!("expected an invalid option, got {other:?}"),
    };
    assert_eq!(err(short(1, 0.0)), "duration");
    assert_eq!(err(short(1, f64::NAN)), "duration");
    assert_eq!(
        err(SimOptions {
            rate: -1.0,
            ..SimOptions::default()
        }),
        "rate"
    );
    assert_eq!(
        err(SimOptions {
            femur_length: 0.0,
            ..SimOptions::default()
        }),
        "femur_length"
    );
    let dir = tmp("badout");
    let out = dir.join("session.yaml");
    assert!(matches!(
        simulate(short(1, 0.1), &out),
        Err(SimError::InvalidOption { name: "out", .. })
    ));
    std::fs::remove_dir_all(dir).unwrap();
}

/// `cargo test --release --test sim_session -- --ignored --nocapture`: the default
/// session's simulate and read timings.
#[test]
#[ignore]
fn default_session_timings() {
    let dir = tmp("timing");
    let bag = dir.join("session.mcap");
    let t = std::time::Instant::now();
    let report = simulate(SimOptions::default(), &bag).unwrap();
    let simulate_s = t.elapsed().as_secs_f64();
    assert_eq!(report.samples, 25_776);
    let config = LegConfig::from_file(&report.config).unwrap();
    let t = std::time::Instant::now();
    let s = read_tracking(&bag, &config.tracking.bag_topics()).unwrap();
    let read_s = t.elapsed().as_secs_f64();
    assert_eq!(s.femur.len(), 25_776);
    eprintln!(
        "simulate {simulate_s:.3} s, read_tracking {read_s:.3} s, bag {} bytes",
        std::fs::metadata(&bag).unwrap().len()
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn cli_writes_the_bag_and_its_config_and_names_bad_options() {
    let dir = tmp("cli");
    let bag = dir.join("session.mcap");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_leg_dh"))
        .args([
            "simulate",
            "--seed",
            "5",
            "--duration",
            "1",
            "--rate",
            "100",
            "--out",
        ])
        .arg(&bag)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = String::from_utf8(out.stdout).unwrap();
    assert!(
        line.starts_with("simulated 100 samples (1 s at 100 Hz, seed 5)"),
        "{line}"
    );
    assert_eq!(line.lines().count(), 1);
    assert!(bag.is_file() && dir.join("session.yaml").is_file());

    let out = std::process::Command::new(env!("CARGO_BIN_EXE_leg_dh"))
        .args(["simulate", "--duration", "-3", "--out"])
        .arg(&bag)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--duration: must be a positive number of seconds"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn stamps_strictly_increase_up_to_the_fastest_rate() {
    let fastest = SimOptions {
        rate: 1e6,
        duration: 0.01,
        ..SimOptions::default()
    };
    let s = Session::new(fastest).unwrap();
    assert_eq!(s.len(), 10_000);
    assert!((1..s.len()).all(|i| s.stamp_ns(i) - s.stamp_ns(i - 1) == 1000));
    let err = |o: SimOptions| match Session::new(o) {
        Err(SimError::InvalidOption { name, .. }) => name,
        other => panic!("expected an invalid option, got {other:?}"),
    };
    assert_eq!(
        err(SimOptions {
            rate: 1.000001e6,
            duration: 0.01,
            ..SimOptions::default()
        }),
        "rate"
    );
    // A ROS 2 header's int32 seconds end at MAX_STAMP_NS: one sample there is fine, a
    // second one a second later is not.
    let late = |duration| SimOptions {
        rate: 1.0,
        duration,
        start_ns: MAX_STAMP_NS - 500_000_000,
        ..SimOptions::default()
    };
    assert_eq!(Session::new(late(1.0)).unwrap().len(), 1);
    assert_eq!(err(late(2.0)), "duration");
    assert_eq!(
        err(SimOptions {
            start_ns: MAX_STAMP_NS + 1,
            duration: 1.0,
            rate: 1.0,
            ..SimOptions::default()
        }),
        "duration"
    );
    let dir = tmp("rate");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_leg_dh"))
        .args([
            "simulate",
            "--rate",
            "2000000",
            "--duration",
            "0.001",
            "--out",
        ])
        .arg(dir.join("s.mcap"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--rate: 2000000 Hz is above 1000000 Hz"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

fn fnv(h: &mut u64, v: u64) {
    for b in v.to_le_bytes() {
        *h ^= b as u64;
        *h = h.wrapping_mul(0x100000001b3);
    }
}

/// The default patient's sessions are the ones every figure and README number comes
/// from: FNV-1a checksums of every sample's stamp, truth and tracked poses and of the CT
/// calibration, bit for bit, for seeds 1 and 3 over 2 s.
#[test]
fn default_sessions_are_bit_for_bit_the_reference() {
    for (seed, samples, config) in [
        (1, 0x50f2f7f0ad8fa76a_u64, 0x1035b975784b9003_u64),
        (3, 0x812d3ad052f99bce, 0x3a13872198f0e0e4),
    ] {
        let s = Session::new(short(seed, 2.0)).unwrap();
        let mut h = 0xcbf29ce484222325u64;
        for x in s.samples() {
            fnv(&mut h, x.stamp_ns as u64);
            for v in x.truth.joints {
                fnv(&mut h, v.to_bits());
            }
            for p in [x.truth.knee, x.truth.tibia_top, x.truth.foot] {
                for v in p.iter() {
                    fnv(&mut h, v.to_bits());
                }
            }
            for b in x.tracked.iter().chain(x.truth.bodies.iter()) {
                for v in b.translation.vector.iter() {
                    fnv(&mut h, v.to_bits());
                }
                for v in b.rotation.coords.iter() {
                    fnv(&mut h, v.to_bits());
                }
            }
        }
        let c = s.config();
        let mut hc = 0xcbf29ce484222325u64;
        fnv(&mut hc, c.femur_length.to_bits());
        fnv(&mut hc, c.tibia_length.to_bits());
        let k = &c.calibration;
        for p in [
            k.hip_center,
            k.condyle_center,
            k.femur_ml_axis,
            k.tibia_top,
            k.ankle_center,
            k.tibia_ml_axis,
        ] {
            for v in p.iter() {
                fnv(&mut hc, v.to_bits());
            }
        }
        for v in k.pelvis_body_from_w.coords.iter() {
            fnv(&mut hc, v.to_bits());
        }
        assert_eq!((h, hc), (samples, config), "seed {seed}");
    }
    // One sample in the clear (seed 1, sample 100: 3.4° of flexion, the default sliding curve).
    let q = Session::new(short(1, 2.0))
        .unwrap()
        .samples()
        .nth(100)
        .unwrap()
        .truth
        .joints;
    assert_eq!(q[4], 0.05887715102475122);
    assert_eq!(q[5], 0.0005012540749764537);
    assert_eq!(q[7], -0.00016993314321873046);
    assert_eq!(q[8], 3.8706470862660824e-10);
}
