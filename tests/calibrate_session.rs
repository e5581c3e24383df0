//! `calibrate` on a patient the defaults do not describe (the simulator's `unseen`
//! patient: a sliding curve peaking at 27 mm, medial and gap offsets, a CT hip center
//! 5.39 mm off): fitted on the first half of a session, checked against the simulator's
//! truth, and replayed on the second half.

use std::f64::consts::PI;
use std::path::PathBuf;

use std::collections::HashSet;
use std::path::Path;

use leg_dh::bag::{read_topic, BagWriter, PoseStamped};
use leg_dh::cli::calibrate::{run, Fit, Options};
use leg_dh::model::{Joint, SlidingCurve};
use leg_dh::params::LegConfig;
use leg_dh::sim::{simulate, Preset, Session, SimOptions};
use nalgebra::{Point3, Vector3};

const TOPICS: [&str; 3] = ["/tracking/pelvis", "/tracking/femur", "/tracking/tibia"];

/// `calibrate` over `bag` (the simulator's CT file beside it) into `out`: what was fitted
/// and what it printed.
fn calibrate(
    bag: &Path,
    config: &Path,
    out: &Path,
    from: Option<f64>,
    to: Option<f64>,
) -> anyhow::Result<(Fit, String)> {
    let options = Options {
        bag: bag.to_owned(),
        config: config.to_owned(),
        out: out.to_owned(),
        from,
        to,
        plots: None,
    };
    let mut report = Vec::new();
    let c = run(&options, &mut report)?;
    Ok((c, String::from_utf8(report).unwrap()))
}

/// A copy of `bag`'s tracking topics, each pose passed through `edit` (`None` drops it).
fn rewrite(
    bag: &Path,
    out: &Path,
    mut edit: impl FnMut(usize, PoseStamped) -> Option<PoseStamped>,
) {
    let mut w = BagWriter::create(out).unwrap();
    for (b, topic) in TOPICS.iter().enumerate() {
        let t = w.add_topic::<PoseStamped>(topic).unwrap();
        for m in read_topic::<PoseStamped>(bag, topic).unwrap() {
            if let Some(message) = edit(b, m.message) {
                w.write(t, m.log_time_ns, &message).unwrap();
            }
        }
    }
    w.finish().unwrap();
}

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

/// The true hip center in the pelvis body's frame, from the simulator's noise-free poses.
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
    assert!(report.contains("hip center (SCoRE)"), "{report}");
    // Every pose of the simulated session pairs and measures, and the report says so.
    assert!(
        report.contains(
            "skipped: 0 samples refused; 0 poses unpaired (pelvis 0, femur 0, tibia 0); \
             0 poses out of order (pelvis 0, femur 0, tibia 0)\n"
        ),
        "{report}"
    );
    assert!(dir.join("plots/knee_translations.svg").is_file());

    // The hip center within 0.5 mm of the truth; the CT one was 5.39 mm off.
    let truth = true_hip_in_pelvis(&Session::new(unseen()).unwrap());
    let ct_config = LegConfig::from_file(&ct).unwrap();
    assert!((ct_config.calibration.hip_center - truth).norm() > 5e-3);
    let fitted = LegConfig::from_file(&out).unwrap();
    let e = (fitted.calibration.hip_center - truth).norm();
    assert!(e < 0.5e-3, "hip center {:.3} mm from the truth", e * 1e3);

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
    // The knot grid rounds outward to −10° and 125°: only samples a hair inside their
    // neighbours reach them (hat weight ≤ 0.02), so they are named as prior-dominated,
    // and past the data the curve keeps the data's value (the true sliding is flat
    // beyond 105°) instead of dropping to the prior's 21 mm, nor following noise below.
    let (first, last) = (k.flexion_knots[0], *k.flexion_knots.last().unwrap());
    assert!(
        (first.to_degrees() + 10.0).abs() < 1e-9 && (last.to_degrees() - 125.0).abs() < 1e-9,
        "{first} {last}"
    );
    let named = "prior-dominated knots (their own data outweighed by the prior and their \
                 neighbours, deg): -10, 125\n";
    assert!(report.contains(named), "{report}");
    for (row, knot) in [("     -10.0", 0), ("     125.0", k.flexion_knots.len() - 1)] {
        let line = report.lines().find(|l| l.starts_with(row)).unwrap();
        assert!(line.ends_with("(prior-dominated)"), "{line}");
        assert!(c.knee.prior_only[knot], "{knot}");
        assert!(c.knee.data_weight[knot] < 0.1, "{:?}", c.knee.data_weight);
    }
    assert_eq!(c.knee.prior_only.iter().filter(|p| **p).count(), 2);
    for (from, to) in [(hi, 125f64.to_radians()), (-10f64.to_radians(), lo)] {
        for i in 0..=50 {
            let f = from + (to - from) * f64::from(i) / 50.0;
            let e = (curve.eval(f) - true_sliding(f)).abs();
            assert!(
                e < 0.5e-3,
                "sliding at {:.1}°, past the data: {:.3} mm from the truth",
                f.to_degrees(),
                e * 1e3
            );
        }
    }

    // The written file is complete: every parameter, loadable as it is.
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("# leg_dh parameters calibrated by `leg_dh calibrate`"));
    assert!(text.contains(&format!("\n# {named}")), "{text}");
    assert!(text.contains("\n# skipped: 0 samples refused;"), "{text}");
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
fn too_little_hip_motion_is_refused_naming_the_range() {
    let dir = tmp("short");
    let bag = dir.join("session.mcap");
    // 3 s: the hip turns a few degrees only.
    simulate(
        SimOptions {
            duration: 3.0,
            ..Preset::Unseen.options()
        },
        &bag,
    )
    .unwrap();
    let out = dir.join("patient.yaml");
    let e = match calibrate(&bag, &dir.join("session.yaml"), &out, None, None) {
        Err(e) => format!("{e:#}"),
        Ok(_) => panic!("3 s calibrated"),
    };
    let moved: f64 = e
        .strip_prefix("hip center (SCoRE): hip moved ")
        .and_then(|r| r.strip_suffix("° (SCoRE needs ≥ 15°)"))
        .unwrap_or_else(|| panic!("{e}"))
        .parse()
        .unwrap();
    assert!(moved > 1.0 && moved < 15.0, "{e}");
    assert!(!out.exists(), "a refused fit writes nothing");
    std::fs::remove_dir_all(dir).unwrap();
}

/// The whole session's hip motion, but only the samples flexed 20–60°: SCoRE succeeds, and
/// the knee curves are refused for their coverage.
#[test]
fn too_little_flexion_is_refused_naming_the_range_covered() {
    let dir = tmp("flexion");
    let full = dir.join("session.mcap");
    simulate(unseen(), &full).unwrap();
    let ct = dir.join("session.yaml");
    let config = LegConfig::from_file(&ct).unwrap();
    let streams = leg_dh::bag::read_tracking(&full, &config.tracking.bag_topics()).unwrap();
    let r = leg_dh::replay::run(
        &config,
        &config.measurer().unwrap(),
        [&streams.pelvis, &streams.femur, &streams.tibia],
        |_| {},
    );
    let keep: HashSet<i64> = r
        .rows
        .iter()
        .filter(|row| (20.0..=60.0).contains(&row.m.angles.get(Joint::KneeFlexion).to_degrees()))
        .map(|row| row.stamp_ns)
        .collect();
    assert!(keep.len() > 2000, "{}", keep.len());
    let bag = dir.join("part.mcap");
    rewrite(&full, &bag, |_, m| {
        let stamp =
            i64::from(m.header.stamp.sec) * 1_000_000_000 + i64::from(m.header.stamp.nanosec);
        keep.contains(&stamp).then_some(m)
    });
    let out = dir.join("patient.yaml");
    let e = match calibrate(&bag, &ct, &out, None, None) {
        Err(e) => format!("{e:#}"),
        Ok(_) => panic!("20–60° calibrated"),
    };
    // Measured with the fitted hip center, the flexions move by a fraction of a degree.
    let range = e
        .strip_prefix("flexion covered ")
        .and_then(|r| r.strip_suffix("° only (needs a span of ≥ 60°)"))
        .unwrap_or_else(|| panic!("{e}"));
    let (from, to) = range.split_once('–').unwrap();
    let (from, to): (f64, f64) = (from.parse().unwrap(), to.parse().unwrap());
    assert!((from - 20.0).abs() < 1.0 && (to - 60.0).abs() < 1.0, "{e}");
    assert!(!out.exists(), "a refused fit writes nothing");
    std::fs::remove_dir_all(dir).unwrap();
}

/// One femur pose in 40 in another frame: those samples are refused, and the printed
/// table and the file's header count them under the pipeline's reason, naming the frames.
#[test]
fn samples_with_a_body_in_another_frame_are_counted_by_reason() {
    let dir = tmp("frames");
    let full = dir.join("session.mcap");
    simulate(unseen(), &full).unwrap();
    let bag = dir.join("frames.mcap");
    let mut moved = 0;
    let mut femur = 0usize;
    rewrite(&full, &bag, |b, mut m| {
        if b == 1 {
            // The window below keeps the first 60 s: 7200 samples at 120 Hz.
            if femur.is_multiple_of(40) && femur < 7200 {
                m.header.frame_id = "optitrack".into();
                moved += 1;
            }
            femur += 1;
        }
        Some(m)
    });
    assert_eq!(moved, 180);
    let out = dir.join("patient.yaml");
    let (c, report) = calibrate(&bag, &dir.join("session.yaml"), &out, None, Some(60.0)).unwrap();
    let line = "  refused 180: frame_id: the bodies of one sample are in different frames \
                (pelvis 'tracking', femur 'optitrack', tibia 'tracking')\n";
    assert!(
        report.contains("skipped: 180 samples refused; 0 poses unpaired"),
        "{report}"
    );
    assert!(report.contains(line), "{report}");
    assert_eq!(c.samples, 7200 - 180);
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains(&format!("\n# {line}")), "{text}");

    // Every femur pose in the other frame: nothing to fit, and the refusal says why.
    let bag = dir.join("all.mcap");
    rewrite(&full, &bag, |b, mut m| {
        if b == 1 {
            m.header.frame_id = "optitrack".into();
        }
        Some(m)
    });
    let out = dir.join("none.yaml");
    let e = match calibrate(&bag, &dir.join("session.yaml"), &out, None, None) {
        Err(e) => format!("{e:#}"),
        Ok(_) => panic!("calibrated without a sample"),
    };
    assert!(
        e.starts_with("no measurable sample in the bag (14400 samples refused;")
            && e.contains("refused 14400: frame_id: the bodies of one sample are in different frames (pelvis 'tracking', femur 'optitrack', tibia 'tracking')"),
        "{e}"
    );
    assert!(!out.exists());
    std::fs::remove_dir_all(dir).unwrap();
}

/// A rosbag2 directory holding the same recording gives the same parameter file (but for
/// the header line naming the input).
#[test]
fn a_rosbag2_directory_calibrates_as_its_mcap_file() {
    let dir = tmp("rosbag2");
    let file = dir.join("session.mcap");
    simulate(unseen(), &file).unwrap();
    let ct = dir.join("session.yaml");
    let bag = dir.join("recording");
    std::fs::create_dir(&bag).unwrap();
    std::fs::copy(&file, bag.join("recording_0.mcap")).unwrap();
    std::fs::write(
        bag.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  \
         relative_file_paths:\n    - recording_0.mcap\n",
    )
    .unwrap();
    let (from_file, from_dir) = (dir.join("file.yaml"), dir.join("dir.yaml"));
    let (_, a) = calibrate(&file, &ct, &from_file, None, Some(60.0)).unwrap();
    let (_, b) = calibrate(&bag, &ct, &from_dir, None, Some(60.0)).unwrap();
    assert_eq!(
        a.replace(from_file.to_str().unwrap(), "OUT"),
        b.replace(from_dir.to_str().unwrap(), "OUT")
    );
    let body = |p: &Path| {
        let text = std::fs::read_to_string(p).unwrap();
        let (first, rest) = text.split_once('\n').unwrap();
        assert!(
            first.starts_with("# leg_dh parameters calibrated"),
            "{first}"
        );
        rest.to_owned()
    };
    assert_eq!(body(&from_file), body(&from_dir));
    std::fs::remove_dir_all(dir).unwrap();
}

/// `--from`/`--to` choose what is fitted: samples at i/120 s from the first, so
/// 30.004 ≤ i/120 < 90.004 keeps i = 3601..=10800, 7200 of the session's 14,400.
#[test]
fn from_and_to_fit_the_samples_of_the_window_only() {
    let dir = tmp("window");
    let bag = dir.join("session.mcap");
    simulate(unseen(), &bag).unwrap();
    let ct = dir.join("session.yaml");
    let (c, report) =
        calibrate(&bag, &ct, &dir.join("p.yaml"), Some(30.004), Some(90.004)).unwrap();
    assert_eq!(
        read_topic::<PoseStamped>(&bag, TOPICS[0]).unwrap().len(),
        14_400
    );
    assert_eq!((c.samples, c.hip.samples), (7200, 7200));
    assert!(report.contains("knee curves: 7200 samples,"), "{report}");
    let text = std::fs::read_to_string(dir.join("p.yaml")).unwrap();
    assert!(text.contains("\n# knee curves: 7200 samples,"), "{text}");
    // Without the window, every sample.
    let (all, _) = calibrate(&bag, &ct, &dir.join("all.yaml"), None, None).unwrap();
    assert_eq!(all.samples, 14_400);
    std::fs::remove_dir_all(dir).unwrap();
}
