//! Patients the defaults do not describe: the unseen patient's ground truth follows the
//! curves written out here by hand, its parameter file carries the configured CT
//! hip-center error, its hip moves enough for a functional hip center, and the default
//! curve is several millimetres wrong for it.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use leg_dh::bag::{read_topic, JointState, PointStamped};
use leg_dh::params::LegConfig;
use leg_dh::sim::motion::FlexionCurve;
use leg_dh::sim::{
    simulate, Patient, Preset, Session, SimError, SimOptions, JOINT_STATES_TOPIC, KNEE_TOPIC,
    TIBIA_TOP_TOPIC,
};
use nalgebra::{Point3, Vector3};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("leg_dh_patient_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn unseen(duration: f64) -> SimOptions {
    SimOptions {
        duration,
        ..Preset::Unseen.options()
    }
}

/// (1 − cos(π·x))/2 on x clamped to [0, 1].
fn raised_cosine(x: f64) -> f64 {
    0.5 * (1.0 - (PI * x.clamp(0.0, 1.0)).cos())
}

/// The unseen patient's curves (m) at flexion `f` (rad), as documented.
fn sliding(f: f64) -> f64 {
    0.027 * raised_cosine(f / 105f64.to_radians())
}
fn medial(f: f64) -> f64 {
    0.0015 * raised_cosine((f - 15f64.to_radians()) / 95f64.to_radians())
}
fn gap(f: f64) -> f64 {
    0.001 + 0.001 * raised_cosine(f / 120f64.to_radians())
}

fn ground_truth(bag: &Path) -> Vec<[f64; 10]> {
    read_topic::<JointState>(bag, JOINT_STATES_TOPIC)
        .unwrap()
        .into_iter()
        .map(|m| m.message.position.try_into().unwrap())
        .collect()
}

#[test]
fn curves_hit_hand_derived_values() {
    let k = Patient::unseen().knee;
    let deg = |d: f64| d.to_radians();
    // Half-way up a raised cosine is half its rise; beyond its end it is flat.
    for (curve, f, want) in [
        (k.sliding, -5.0, 0.0),
        (k.sliding, 0.0, 0.0),
        (k.sliding, 52.5, 0.0135),
        (k.sliding, 105.0, 0.027),
        (k.sliding, 120.0, 0.027),
        (k.medial, 10.0, 0.0),
        (k.medial, 62.5, 0.00075),
        (k.medial, 110.0, 0.0015),
        (k.gap, -5.0, 0.001),
        (k.gap, 60.0, 0.0015),
        (k.gap, 120.0, 0.002),
    ] {
        assert!((curve.at(deg(f)) - want).abs() < 1e-12, "{curve:?} at {f}°");
    }
    // (1 − cos 60°)/2 = 1/4 a third of the way up.
    assert!((k.sliding.at(deg(35.0)) - 0.027 / 4.0).abs() < 1e-12);
    assert_eq!(
        Patient::default().knee.sliding,
        FlexionCurve::DefaultSliding
    );
}

#[test]
fn unseen_ground_truth_follows_its_curves() {
    let dir = tmp("truth");
    let bag = dir.join("session.mcap");
    // Zero drift: the ground truth is the curves alone.
    let mut options = unseen(12.0);
    options.patient.knee.medial_drift = 0.0;
    options.patient.knee.gap_drift = 0.0;
    simulate(options, &bag).unwrap();
    let truth = ground_truth(&bag);
    assert_eq!(truth.len(), 1440);
    let (mut peak, mut max_medial, mut min_gap) = (0.0f64, 0.0f64, f64::INFINITY);
    let mut covered = (f64::INFINITY, f64::NEG_INFINITY);
    for q in &truth {
        let f = q[4];
        assert!(
            (q[5] - sliding(f)).abs() < 1e-12,
            "sliding at {}°",
            f.to_degrees()
        );
        assert!(
            (q[7] - medial(f)).abs() < 1e-12,
            "medial at {}°",
            f.to_degrees()
        );
        assert!((q[8] - gap(f)).abs() < 1e-12, "gap at {}°", f.to_degrees());
        peak = peak.max(q[5]);
        max_medial = max_medial.max(q[7]);
        min_gap = min_gap.min(q[8]);
        covered = (covered.0.min(f), covered.1.max(f));
    }
    assert!(covered.0.to_degrees() < -4.9 && covered.1.to_degrees() > 119.9);
    assert!(peak >= 0.025, "peak sliding {peak}");
    assert!((peak - 0.027).abs() < 1e-12);
    assert!(max_medial > 1.4e-3 && min_gap >= 1e-3 - 1e-12);

    // The ground-truth points agree with the joint states: |P − K| is the length of
    // the three knee translations (sliding along the flexed tibia's y, medial and gap
    // in its x–z plane after varus).
    let knee = read_topic::<PointStamped>(&bag, KNEE_TOPIC).unwrap();
    let top = read_topic::<PointStamped>(&bag, TIBIA_TOP_TOPIC).unwrap();
    for ((k, p), q) in knee.iter().zip(&top).zip(&truth) {
        let (k, p) = (&k.message.point, &p.message.point);
        let d = Vector3::new(p.x - k.x, p.y - k.y, p.z - k.z).norm();
        let want = (q[5] * q[5] + q[7] * q[7] + q[8] * q[8]).sqrt();
        assert!((d - want).abs() < 1e-9, "|P − K| {d} vs {want}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn unseen_drift_rides_on_the_curves() {
    let session = Session::new(unseen(60.0)).unwrap();
    let (mut medial_span, mut gap_span) = ((0.0f64, 0.0f64), (0.0f64, 0.0f64));
    for s in session.samples() {
        let q = s.truth.joints;
        let dm = q[7] - medial(q[4]);
        let dg = q[8] - gap(q[4]);
        medial_span = (medial_span.0.min(dm), medial_span.1.max(dm));
        gap_span = (gap_span.0.min(dg), gap_span.1.max(dg));
        assert_eq!(
            q[5],
            Patient::unseen().knee.sliding.at(q[4]),
            "no drift on sliding"
        );
        // Inside the default limits: medial ±2 mm, gap 0 … 3 mm.
        assert!(q[7].abs() <= 2e-3 && (0.0..=3e-3).contains(&q[8]), "{q:?}");
    }
    // ±0.3 mm and 0 … 0.6 mm, nearly reached over six drift periods.
    assert!(medial_span.0 >= -0.3e-3 - 1e-12 && medial_span.1 <= 0.3e-3 + 1e-12);
    assert!(
        medial_span.0 < -0.29e-3 && medial_span.1 > 0.29e-3,
        "{medial_span:?}"
    );
    assert!(gap_span.0 >= -1e-12 && gap_span.1 <= 0.6e-3 + 1e-12);
    assert!(gap_span.0 < 0.01e-3 && gap_span.1 > 0.59e-3, "{gap_span:?}");
}

/// The hip center in the pelvis body's frame where the truth has it, from the
/// noise-free pelvis pose and W's origin of one instant.
fn true_hip_in_pelvis(session: &Session, t: f64) -> (Vector3<f64>, nalgebra::Rotation3<f64>) {
    let truth = session.truth(t);
    let pelvis = truth.bodies[0];
    let h = Point3::from(truth.model_frame.translation.vector);
    let local = pelvis.inverse_transform_point(&h).coords;
    // Body axes → W axes.
    let to_w = (truth.model_frame.rotation.inverse() * pelvis.rotation).to_rotation_matrix();
    (local, to_w)
}

#[test]
fn parameter_file_carries_the_hip_center_error() {
    let dir = tmp("hip");
    let bag = dir.join("session.mcap");
    simulate(unseen(1.0), &bag).unwrap();
    let yaml = std::fs::read_to_string(dir.join("session.yaml")).unwrap();
    assert!(
        yaml.contains("# Patient: true knee_sliding 0 mm + 27 mm raised-cosine ramp"),
        "{yaml}"
    );
    assert!(
        yaml.contains("CT hip-center error (3, -4, 2) mm in W (5.39 mm)"),
        "{yaml}"
    );
    let config = LegConfig::from_file(&dir.join("session.yaml")).unwrap();
    assert!((config.femur_length - 0.4784).abs() < 1e-12);
    assert!((config.tibia_length - 0.3914).abs() < 1e-12);
    let session = Session::new(unseen(1.0)).unwrap();
    for t in [0.0, 0.37, 0.9] {
        let (local, to_w) = true_hip_in_pelvis(&session, t);
        let error = to_w * (config.calibration.hip_center - local);
        assert!(
            (error - Vector3::new(0.003, -0.004, 0.002)).norm() < 1e-9,
            "error {error:?} at {t} s"
        );
        assert!((error.norm() - 29f64.sqrt() * 1e-3).abs() < 1e-9);
    }
    // Only the hip center moves: every other landmark keeps its small CT error.
    let mut small = unseen(1.0);
    small.patient.hip_center_error = None;
    let small = Session::new(small).unwrap();
    let (a, b) = (small.config().calibration, config.calibration);
    assert_eq!(a.condyle_center, b.condyle_center);
    assert_eq!(a.ankle_center, b.ankle_center);
    assert_eq!(a.tibia_top, b.tibia_top);
    let (local, _) = true_hip_in_pelvis(&small, 0.0);
    let e = (a.hip_center - local).norm();
    assert!(
        (0.2e-3 - 1e-9..=0.3e-3 + 1e-9).contains(&e),
        "small hip error {e}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// SCoRE needs ≥ 15° of hip motion in at least two axes; the default motion gives
/// 60°, 20° and 30° over a full session and keeps two axes above 15° in every 20 s.
#[test]
fn hip_moves_enough_for_a_functional_hip_center() {
    let session = Session::new(unseen(214.8)).unwrap();
    let range = |from: f64, to: f64| {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        let mut t = from;
        while t <= to {
            let q = session.truth(t).joints;
            for a in 0..3 {
                lo[a] = lo[a].min(q[1 + a]);
                hi[a] = hi[a].max(q[1 + a]);
            }
            t += 0.05;
        }
        [0, 1, 2].map(|a| (hi[a] - lo[a]).to_degrees())
    };
    let first_half = range(0.0, 107.4);
    for (r, want) in first_half.iter().zip([60.0, 20.0, 30.0]) {
        assert!(*r > want - 0.1, "first half: {first_half:?}");
    }
    for start in (0..195).step_by(5) {
        let r = range(start as f64, start as f64 + 20.0);
        assert!(
            r.iter().filter(|d| **d >= 15.0).count() >= 2,
            "{start}–{} s: {r:?}",
            start + 20
        );
    }
}

#[test]
fn default_curve_misses_the_unseen_patients_foot() {
    let dir = tmp("replay");
    let bag = dir.join("session.mcap");
    simulate(unseen(20.0), &bag).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_leg_dh"))
        .arg("replay")
        .arg(&bag)
        .arg("--config")
        .arg(dir.join("session.yaml"))
        .arg("--out")
        .arg(dir.join("out"))
        .arg("--no-plots")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap())
            .unwrap();
    let coupled = &summary["errors"]["foot_error_coupled_norm"];
    let (max, median) = (
        coupled["max"].as_f64().unwrap(),
        coupled["median"].as_f64().unwrap(),
    );
    eprintln!("coupled foot error max {max}, median {median}");
    // The default session stays under 2 mm (session_figures); this one is far off.
    assert!(
        max > 8e-3 && median > 3e-3,
        "coupled foot error max {max}, median {median}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

fn cli(args: &[&str], bag: &Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_leg_dh"))
        .arg("simulate")
        .args(args)
        .arg("--out")
        .arg(bag)
        .output()
        .unwrap()
}

#[test]
fn cli_patient_options() {
    let dir = tmp("cli");
    let bag = dir.join("session.mcap");
    let out = cli(&["--patient", "unseen", "--duration", "0.5"], &bag);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = String::from_utf8(out.stdout).unwrap();
    assert!(line.contains("of the unseen patient"), "{line}");
    let config = LegConfig::from_file(&dir.join("session.yaml")).unwrap();
    let session = Session::new(unseen(0.5)).unwrap();
    let want = session.config().calibration;
    assert_eq!(config.calibration.hip_center, want.hip_center);
    assert_eq!(config.calibration.condyle_center, want.condyle_center);
    assert_eq!(config.femur_length, session.config().femur_length);

    // Overrides: lengths and the hip-center error, negative values included.
    let out = cli(
        &[
            "--patient",
            "unseen",
            "--duration",
            "0.5",
            "--femur-length",
            "0.5",
            "--hip-center-error-mm",
            "-1,0.5,6",
        ],
        &bag,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let config = LegConfig::from_file(&dir.join("session.yaml")).unwrap();
    assert!((config.femur_length - 0.5004).abs() < 1e-12);
    assert!((config.tibia_length - 0.3914).abs() < 1e-12);
    let mut o = unseen(0.5);
    o.femur_length = 0.5;
    let (local, to_w) = true_hip_in_pelvis(&Session::new(o).unwrap(), 0.0);
    let e = to_w * (config.calibration.hip_center - local);
    assert!(
        (e - Vector3::new(-0.001, 0.0005, 0.006)).norm() < 1e-9,
        "{e:?}"
    );

    for (args, want) in [
        (
            &["--patient", "nobody"][..],
            "invalid value 'nobody' for '--patient",
        ),
        (
            &["--hip-center-error-mm", "1,2"],
            "expected three millimetre values",
        ),
        (&["--hip-center-error-mm", "1,2,x"], "\"x\""),
        (
            &["--hip-center-error-mm", "0,0,200"],
            "--hip-center-error-mm: must be finite and at most 100 mm",
        ),
        (
            &["--femur-length", "-0.4"],
            "--femur-length: must be a positive length",
        ),
    ] {
        let out = cli(args, &bag);
        assert!(!out.status.success(), "{args:?} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_patients_are_refused_by_name() {
    let err = |f: &dyn Fn(&mut Patient)| {
        let mut o = unseen(1.0);
        f(&mut o.patient);
        match Session::new(o) {
            Err(SimError::InvalidOption { name, .. }) => name,
            other => panic!("expected an invalid option, got {other:?}"),
        }
    };
    assert_eq!(
        err(&|p| p.hip_center_error = Some(Vector3::new(f64::NAN, 0.0, 0.0))),
        "hip_center_error"
    );
    assert_eq!(err(&|p| p.knee.gap_drift = -1e-3), "gap_drift");
    assert_eq!(
        err(&|p| {
            p.knee.sliding = FlexionCurve::Ramp {
                base: 0.0,
                rise: 0.02,
                from: 1.0,
                to: 0.5,
            }
        }),
        "sliding"
    );
    assert_eq!("unseen".parse::<Preset>(), Ok(Preset::Unseen));
    assert!("Unseen".parse::<Preset>().is_err());
}
