//! `calibrate` on a patient the defaults do not describe (the simulator's `unseen`
//! patient: a sliding curve peaking at 27 mm, medial and gap offsets, a CT hip centre
//! 5.39 mm off): fitted on the first half of a session, checked against the simulator's
//! truth, and replayed on the second half.

use std::f64::consts::PI;
use std::path::PathBuf;

use leg_dh::cli::calibrate::{run, Options};
use leg_dh::config::LegConfig;
use leg_dh::model::SlidingCurve;
use leg_dh::sim::{simulate, Preset, Session, SimOptions};
use nalgebra::{Point3, Vector3};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("leg_dh_cal_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn unseen() -> SimOptions {
    SimOptions {
        duration: 120.0,
        ..Preset::Unseen.options()
    }
}

/// The unseen patient's true sliding (m): a 27 mm raised-cosine ramp over 0..105°.
fn true_sliding(f: f64) -> f64 {
    let x = (f / 105f64.to_radians()).clamp(0.0, 1.0);
    0.027 * 0.5 * (1.0 - (PI * x).cos())
}

/// The true hip centre in the pelvis body's frame, from the simulator's noise-free poses.
fn true_hip_in_pelvis(session: &Session) -> Vector3<f64> {
    let truth = session.truth(0.0);
    let h = Point3::from(truth.model_frame.translation.vector);
    truth.bodies[0].inverse_transform_point(&h).coords
}

#[test]
fn the_first_half_calibrates_the_patient_and_the_second_half_confirms_it() {
    let dir = tmp("unseen");
    let bag = dir.join("session.mcap");
    simulate(unseen(), &bag).unwrap();
    let ct = dir.join("session.yaml");
    let out = dir.join("patient.yaml");
    let options = Options {
        bag: bag.clone(),
        config: ct.clone(),
        out: out.clone(),
        from: None,
        to: Some(60.0),
        plots: Some(dir.join("plots")),
    };
    let mut report = Vec::new();
    let c = run(&options, &mut report).unwrap();
    let report = String::from_utf8(report).unwrap();
    assert!(report.contains("hip centre (SCoRE)"), "{report}");
    assert!(dir.join("plots/knee_translations.svg").is_file());

    // The hip centre within 0.5 mm of the truth; the CT one was 5.39 mm off.
    let truth = true_hip_in_pelvis(&Session::new(unseen()).unwrap());
    let ct_config = LegConfig::from_file(&ct).unwrap();
    assert!((ct_config.calibration.hip_center - truth).norm() > 5e-3);
    let fitted = LegConfig::from_file(&out).unwrap();
    let e = (fitted.calibration.hip_center - truth).norm();
    assert!(e < 0.5e-3, "hip centre {:.3} mm from the truth", e * 1e3);

    // The sliding curve within 0.5 mm of the truth across the covered flexion.
    let k = &fitted.coupling;
    let curve = SlidingCurve::new(&k.flexion_knots, &k.sliding_knots).unwrap();
    let (lo, hi) = c.coverage;
    assert!(lo < 0.0 && hi > 115f64.to_radians(), "{lo} {hi}");
    let mut worst = 0.0f64;
    for i in 0..=200 {
        let f = lo + (hi - lo) * f64::from(i) / 200.0;
        worst = worst.max((curve.eval(f) - true_sliding(f)).abs());
    }
    assert!(
        worst < 0.5e-3,
        "sliding {:.3} mm from the truth",
        worst * 1e3
    );

    // The written file is complete: every parameter, loadable as it is.
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("# leg_dh parameters calibrated by `leg_dh calibrate`"));
    assert!(text.contains("max_foot_step:") && text.contains("medial_knots:"));

    // The second half replayed: the calibrated file keeps the coupled foot error under
    // 1.5 mm at every sample, where the CT file with the default curve is millimetres off.
    let second = |config: &LegConfig| {
        let streams = leg_dh::bag::read_tracking(&bag, &config.tracking.bag_topics()).unwrap();
        let r = leg_dh::replay::run(
            config,
            &config.measurer().unwrap(),
            [&streams.pelvis, &streams.femur, &streams.tibia],
            |_| {},
        );
        let t0 = r.rows[0].t;
        r.rows
            .iter()
            .filter(|row| row.t - t0 >= 60.0)
            .map(|row| row.m.foot_error_coupled_norm)
            .fold(0.0f64, f64::max)
    };
    let calibrated = second(&fitted);
    let default = second(&ct_config);
    assert!(
        calibrated < 1.5e-3,
        "calibrated: {:.3} mm",
        calibrated * 1e3
    );
    assert!(default > 5e-3, "default curve: {:.3} mm", default * 1e3);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn too_little_motion_is_refused_naming_what_is_missing() {
    let dir = tmp("short");
    let bag = dir.join("session.mcap");
    // 3 s: the knee flexes only part of its first cycle.
    simulate(
        SimOptions {
            duration: 3.0,
            ..Preset::Unseen.options()
        },
        &bag,
    )
    .unwrap();
    let options = Options {
        bag,
        config: dir.join("session.yaml"),
        out: dir.join("patient.yaml"),
        from: None,
        to: None,
        plots: None,
    };
    let e = format!("{:#}", run(&options, std::io::sink()).err().unwrap());
    assert!(
        e.contains("SCoRE needs") || e.contains("flexion covered"),
        "{e}"
    );
    assert!(
        !dir.join("patient.yaml").exists(),
        "a refused fit writes nothing"
    );
    std::fs::remove_dir_all(dir).unwrap();
}
