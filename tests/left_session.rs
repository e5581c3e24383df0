//! A left leg is the mirror image of a right one. A simulated right-leg session, mirrored
//! through the tracker's y–z plane (a sagittal mirror and a rigid motion), with its
//! calibration mirrored the same way and `side: left`, must replay to the same error norms
//! and anatomical angles, row for row: nothing in the physics tells the two apart. The
//! left model is its own table (src/model/table.rs), so this checks that table and the
//! pipeline's side handling against the symmetry, not against the right-leg code.

use std::path::PathBuf;

use leg_dh::bag::{read_tracking, TimedPose};
use leg_dh::model::{Side, JOINT_COUNT};
use leg_dh::params::LegConfig;
use leg_dh::replay;
use leg_dh::sim::{simulate, SimOptions};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// The mirror, in the tracker frame and in every body frame alike.
fn m() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0))
}

/// A pose (R, p) seen in the mirror: (M·R·M, M·p). M·R·M is a proper rotation, and a
/// point fixed in the body at b is at M·b in the mirrored body.
fn mirrored(pose: &TimedPose) -> TimedPose {
    let [x, y, z, w] = pose.orientation;
    let r = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)).to_rotation_matrix();
    let r = m() * r.matrix() * m();
    let q = UnitQuaternion::from_matrix(&r);
    let p = m() * Vector3::from(pose.position);
    TimedPose {
        position: p.into(),
        orientation: [q.i, q.j, q.k, q.w],
        ..pose.clone()
    }
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("leg_dh_left_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn a_mirrored_right_session_replays_as_the_same_left_leg_row_for_row() {
    let dir = tmp("session");
    let bag = dir.join("right.mcap");
    let options = SimOptions {
        seed: 7,
        duration: 20.0,
        ..SimOptions::default()
    };
    let report = simulate(options, &bag).unwrap();
    let right = LegConfig::from_file(&report.config).unwrap();
    assert_eq!(right.side, Side::Right);
    let s = read_tracking(&bag, &right.tracking.bag_topics()).unwrap();

    let mut left = right.clone();
    left.side = Side::Left;
    let c = &mut left.calibration;
    // Body-frame points and the lateral axes mirror as vectors. W's axes in the pelvis
    // body, M·R·M_W: the body is mirrored (M on the left) and W keeps its physical,
    // right-handed axes (x to the patient's right, so M_W = M on the right).
    for v in [
        &mut c.hip_center,
        &mut c.condyle_center,
        &mut c.tibia_top,
        &mut c.ankle_center,
        &mut c.femur_ml_axis,
        &mut c.tibia_ml_axis,
    ] {
        *v = m() * *v;
    }
    let r = m() * c.pelvis_body_from_w.to_rotation_matrix().matrix() * m();
    c.pelvis_body_from_w = UnitQuaternion::from_matrix(&r);

    let mirror_all = |v: &[TimedPose]| v.iter().map(mirrored).collect::<Vec<_>>();
    let (lp, lf, lt) = (
        mirror_all(&s.pelvis),
        mirror_all(&s.femur),
        mirror_all(&s.tibia),
    );

    let r_run = replay::run(
        &right,
        &right.measurer().unwrap(),
        [&s.pelvis, &s.femur, &s.tibia],
        |_| {},
    );
    let l_run = replay::run(&left, &left.measurer().unwrap(), [&lp, &lf, &lt], |_| {});
    assert!(r_run.rows.len() > 2000, "{} rows", r_run.rows.len());
    assert_eq!(r_run.rows.len(), l_run.rows.len());
    assert_eq!(r_run.counts, l_run.counts);

    let mut worst = 0.0f64;
    for (a, b) in r_run.rows.iter().zip(&l_run.rows) {
        assert_eq!(a.stamp_ns, b.stamp_ns);
        let (a, b) = (&a.m, &b.m);
        for (x, y) in [
            (a.knee_error_norm, b.knee_error_norm),
            (a.foot_error_norm, b.foot_error_norm),
            (a.foot_error_coupled_norm, b.foot_error_coupled_norm),
        ] {
            worst = worst.max((x - y).abs());
        }
        for i in 0..JOINT_COUNT {
            worst = worst.max((a.angles.0[i] - b.angles.0[i]).abs());
        }
        assert_eq!(a.within_bound, b.within_bound);
        assert_eq!(a.out_of_limits, b.out_of_limits);
        // The model's own points are the mirror images too.
        assert!((m() * a.foot_model - b.foot_model).norm() < 1e-9);
        assert!((m() * a.knee_model - b.knee_model).norm() < 1e-9);
    }
    assert!(worst < 1e-9, "largest difference {worst:e}");
    // Not a trivial session: the errors it compares are millimetres, not zeros.
    let mean_foot =
        r_run.rows.iter().map(|r| r.m.foot_error_norm).sum::<f64>() / r_run.rows.len() as f64;
    assert!(mean_foot > 1e-3, "mean foot error {mean_foot} m");
}
