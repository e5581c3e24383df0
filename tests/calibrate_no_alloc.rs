//! The calibration estimators allocate nothing per sample (and the hip estimate nothing at
//! all): a counting allocator watches this thread while they take 10,000 samples. Their
//! memory is their fixed size.

#[path = "common/counting.rs"]
mod counting;
use counting::allocations;
use leg_dh::calibrate::{HipCenter, KneeCurves, MAX_KNOTS};
use leg_dh::measure::RigidPose;
use nalgebra::{Rotation3, Vector3};

#[test]
fn hip_center_updates_and_estimate_do_not_allocate() {
    let in_pelvis = Vector3::new(0.03, -0.08, 0.12);
    let in_femur = Vector3::new(-0.05, 0.02, 0.2);
    let mut hip = HipCenter::new();
    let before = allocations();
    let start = std::time::Instant::now();
    for i in 0..10_000 {
        let t = i as f64 * 0.01;
        let r_p = Rotation3::new(Vector3::new(0.02 * t.sin(), 0.01, 0.5));
        let t_p = Vector3::new(1.2, -0.8, 1.7 + 0.003 * t.cos());
        let r_f = r_p * Rotation3::new(Vector3::new(0.5 * t.sin(), 0.2 * (0.7 * t).cos(), 0.3));
        let t_f = r_p * in_pelvis + t_p - r_f * in_femur;
        hip.update(
            &RigidPose {
                rotation: r_p.into_inner(),
                position: t_p,
            },
            &RigidPose {
                rotation: r_f.into_inner(),
                position: t_f,
            },
        );
    }
    let elapsed = start.elapsed();
    let estimate = hip.estimate();
    let after = allocations();
    eprintln!(
        "hip: {:.0} ns per sample (with pose set-up)",
        elapsed.as_nanos() as f64 / 1e4
    );
    let estimate = estimate.unwrap();
    assert!((estimate.in_pelvis - in_pelvis).norm() < 1e-9);
    // The counter does see this thread's allocations.
    let boxed = std::hint::black_box(Box::new(estimate.rms_residual));
    assert!(allocations() > after && boxed.is_finite());
    assert_eq!(
        after - before,
        0,
        "allocations in 10,000 hip updates and an estimate"
    );
    assert!(std::mem::size_of::<HipCenter>() < 512);
}

#[test]
fn knee_curve_updates_do_not_allocate() {
    let knots: Vec<f64> = (0..15)
        .map(|k| (-5.0 + 10.0 * k as f64).to_radians())
        .collect();
    let prior = vec![0.0; knots.len()];
    let mut curves = KneeCurves::new(&knots, [&prior, &prior, &prior]).unwrap();
    let before = allocations();
    let start = std::time::Instant::now();
    for i in 0..10_000 {
        // Beyond both ends too, and a rejected sample now and then.
        let f = -0.2 + 2.8 * (i as f64 * 0.37).sin().abs();
        let gap = if i % 1000 == 0 { f64::NAN } else { 0.001 };
        curves.update(f, [0.01 * f, 0.0005, gap]);
    }
    let elapsed = start.elapsed();
    let after = allocations();
    eprintln!("knee: {:.0} ns per sample", elapsed.as_nanos() as f64 / 1e4);
    assert_eq!(after - before, 0, "allocations in 10,000 knee updates");
    assert_eq!((curves.samples(), curves.rejected()), (9_990, 10));
    assert!(curves.estimate().rms[1] < 1e-6);
    // Fixed arrays for at most MAX_KNOTS knots: normal matrix, priors, sums, counts.
    assert!(std::mem::size_of::<KneeCurves>() < 16 * 8 * MAX_KNOTS);
}

#[test]
fn gated_knee_curve_updates_do_not_allocate() {
    let knots: Vec<f64> = (0..15)
        .map(|k| (-5.0 + 10.0 * k as f64).to_radians())
        .collect();
    let prior = vec![0.0; knots.len()];
    let mut curves = KneeCurves::new(&knots, [&prior, &prior, &prior])
        .unwrap()
        .with_bounds([0.05, 0.02, 0.02])
        .unwrap();
    for i in 0..2_000 {
        let f = 2.4 * (i as f64 * 0.37).sin().abs();
        curves.update(f, [0.01 * f, 0.0005, 0.001]);
    }
    let reference = curves.estimate();
    let before = allocations();
    curves.set_gate(&reference, 0.005);
    for i in 0..10_000 {
        // Every tenth an outlier: 20 mm off, or 1e8 m.
        let f = 2.4 * (i as f64 * 0.37).sin().abs();
        let off = match i % 20 {
            0 => 0.02,
            10 => 1e8,
            _ => 0.0,
        };
        curves.update(f, [0.01 * f + off, 0.0005, 0.001]);
    }
    let after = allocations();
    assert_eq!(
        after - before,
        0,
        "allocations in a gate and 10,000 gated updates"
    );
    assert_eq!(
        (curves.samples(), curves.outliers()),
        (2_000 + 9_000, 1_000)
    );
}
