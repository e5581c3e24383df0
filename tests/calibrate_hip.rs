//! SCoRE hip center against closed forms: exact ball-joint poses give the center in both
//! frames, hinge and small motions are refused by name, noise stays within the
//! least-squares covariance, and the simulated session gives its true center.

use leg_dh::calibrate::{CalibrationError, HipCenter, HipEstimate};
use leg_dh::measure::RigidPose;
use nalgebra::{Matrix3, Matrix6, Rotation3, SymmetricEigen, Unit, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const DEG: f64 = std::f64::consts::PI / 180.0;

fn random_axis(rng: &mut StdRng) -> Unit<Vector3<f64>> {
    loop {
        let v = Vector3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        );
        if (0.1..=1.0).contains(&v.norm()) {
            return Unit::new_normalize(v);
        }
    }
}

fn random_rotation(rng: &mut StdRng, max_angle: f64) -> Rotation3<f64> {
    let axis = random_axis(rng);
    Rotation3::from_axis_angle(&axis, rng.gen_range(0.0..=max_angle))
}

fn pose(rotation: Rotation3<f64>, position: Vector3<f64>) -> RigidPose {
    RigidPose {
        rotation: rotation.into_inner(),
        position,
    }
}

/// A pure ball joint: the pelvis body wobbles on the table 1–2 m from the tracker's
/// origin, the femur turns relative to it, and both bodies carry the center at fixed
/// points of their own frames.
struct BallJoint {
    in_pelvis: Vector3<f64>,
    in_femur: Vector3<f64>,
    pelvis_axes: Rotation3<f64>,
    pelvis_origin: Vector3<f64>,
    femur_rest: Rotation3<f64>,
}

impl BallJoint {
    fn new(rng: &mut StdRng) -> Self {
        Self {
            in_pelvis: Vector3::new(0.031, -0.083, 0.118),
            in_femur: Vector3::new(-0.052, 0.024, 0.207),
            pelvis_axes: random_rotation(rng, std::f64::consts::PI),
            pelvis_origin: Vector3::new(1.21, -0.84, 1.73),
            femur_rest: random_rotation(rng, std::f64::consts::PI),
        }
    }

    /// Exact poses for a femur rotation `relative` (in the pelvis frame).
    fn poses(&self, rng: &mut StdRng, relative: Rotation3<f64>) -> (RigidPose, RigidPose) {
        let r_p = self.pelvis_axes * random_rotation(rng, 3.0 * DEG);
        let t_p = self.pelvis_origin
            + Vector3::new(
                rng.gen_range(-0.005..0.005),
                rng.gen_range(-0.005..0.005),
                rng.gen_range(-0.005..0.005),
            );
        let r_f = r_p * relative * self.femur_rest;
        let center = r_p * self.in_pelvis + t_p;
        let t_f = center - r_f * self.in_femur;
        (pose(r_p, t_p), pose(r_f, t_f))
    }

    /// `n` poses with the femur turned up to `max_angle` about random axes.
    fn sweep(&self, rng: &mut StdRng, n: usize, max_angle: f64) -> Vec<(RigidPose, RigidPose)> {
        (0..n)
            .map(|_| {
                let relative = random_rotation(rng, max_angle);
                self.poses(rng, relative)
            })
            .collect()
    }
}

fn fit(poses: &[(RigidPose, RigidPose)]) -> Result<HipEstimate, CalibrationError> {
    let mut hip = HipCenter::new();
    for (pelvis, femur) in poses {
        hip.update(pelvis, femur);
    }
    hip.estimate()
}

fn shifted(poses: &[(RigidPose, RigidPose)], by: Vector3<f64>) -> Vec<(RigidPose, RigidPose)> {
    let shift = |p: &RigidPose| RigidPose {
        rotation: p.rotation,
        position: p.position + by,
    };
    poses.iter().map(|(p, f)| (shift(p), shift(f))).collect()
}

#[test]
fn exact_ball_joint_gives_the_center_in_both_frames_wherever_the_tracker_is() {
    let mut rng = StdRng::seed_from_u64(1);
    let joint = BallJoint::new(&mut rng);
    let poses = joint.sweep(&mut rng, 200, 30.0 * DEG);
    // The tracker's origin 2 m or 100 m away changes nothing: only differences of
    // positions enter.
    for by in [
        Vector3::zeros(),
        Vector3::new(2.0, -1.0, 0.5),
        Vector3::new(100.0, 0.0, -100.0),
    ] {
        let e = fit(&shifted(&poses, by)).unwrap();
        assert!((e.in_pelvis - joint.in_pelvis).norm() < 1e-9, "{by}: {e:?}");
        assert!((e.in_femur - joint.in_femur).norm() < 1e-9, "{by}: {e:?}");
        assert!(e.rms_residual < 1e-8, "{by}: {}", e.rms_residual);
        assert!(e.std_error < 1e-8, "{by}: {}", e.std_error);
        assert_eq!(e.samples, 200);
        // Random axes: three axes exercised, about equally.
        assert!(e.rotation_spread[2] > 0.5 * e.rotation_spread[0], "{e:?}");
        assert!(e.range_of_motion > 30.0 * DEG && e.range_of_motion <= 60.0 * DEG);
        assert!(e.condition > 1e-3 && e.condition <= 1.0);
    }
}

#[test]
fn hinge_motion_is_refused_the_center_is_undetermined_along_its_axis() {
    let mut rng = StdRng::seed_from_u64(2);
    let joint = BallJoint::new(&mut rng);
    let axis = random_axis(&mut rng);
    let hinge = |rng: &mut StdRng, wobble: f64| -> Vec<(RigidPose, RigidPose)> {
        (0..300)
            .map(|_| {
                let flex =
                    Rotation3::from_axis_angle(&axis, rng.gen_range(-10.0 * DEG..50.0 * DEG));
                let relative = random_rotation(rng, wobble) * flex;
                joint.poses(rng, relative)
            })
            .collect()
    };
    // A pure hinge, and one with a 0.2° wobble off its axis: both refused.
    for wobble in [0.0, 0.2 * DEG] {
        let err = fit(&hinge(&mut rng, wobble)).unwrap_err();
        let CalibrationError::SingleAxis {
            second_axis,
            condition,
            need,
        } = err
        else {
            panic!("{err:?}")
        };
        assert!(second_axis <= wobble + 1e-6, "{second_axis}");
        assert!(condition < need);
        let msg = err.to_string();
        assert!(
            msg.starts_with("hip rotated about one axis only (second axis 0")
                && msg.contains("undetermined along that axis"),
            "{msg}"
        );
    }
    // Five degrees off the axis determine it.
    let e = fit(&hinge(&mut rng, 5.0 * DEG)).unwrap();
    assert!((e.in_pelvis - joint.in_pelvis).norm() < 1e-9, "{e:?}");
}

#[test]
fn a_four_degree_motion_is_refused_with_the_degrees() {
    let mut rng = StdRng::seed_from_u64(3);
    let joint = BallJoint::new(&mut rng);
    let mut poses = vec![joint.poses(&mut rng, Rotation3::identity())];
    poses.extend(joint.sweep(&mut rng, 98, 4.0 * DEG));
    let exactly_four = Rotation3::from_axis_angle(&random_axis(&mut rng), 4.0 * DEG);
    poses.push(joint.poses(&mut rng, exactly_four));
    let err = fit(&poses).unwrap_err();
    assert_eq!(err.to_string(), "hip moved 4° (SCoRE needs ≥ 15°)");
    let CalibrationError::HipRange { moved, .. } = err else {
        panic!("{err:?}")
    };
    assert!((moved - 4.0 * DEG).abs() < 1e-12);
}

#[test]
fn too_few_samples_are_refused_and_non_finite_poses_ignored() {
    let mut rng = StdRng::seed_from_u64(4);
    let joint = BallJoint::new(&mut rng);
    let mut hip = HipCenter::new();
    for (p, f) in joint.sweep(&mut rng, 10, 30.0 * DEG) {
        hip.update(&p, &f);
    }
    let (p, mut f) = joint.poses(&mut rng, Rotation3::identity());
    f.position.x = f64::NAN;
    hip.update(&p, &f);
    assert_eq!((hip.samples(), hip.rejected()), (10, 1));
    assert_eq!(
        hip.estimate().unwrap_err().to_string(),
        "hip center: 10 samples (SCoRE needs ≥ 30)"
    );
    hip.reset();
    assert_eq!((hip.samples(), hip.rejected()), (0, 0));
}

#[test]
fn poses_that_are_no_ball_joint_are_refused() {
    let mut rng = StdRng::seed_from_u64(5);
    let joint = BallJoint::new(&mut rng);
    // The femur's point wanders by 5 mm: not a joint center of these two bodies.
    let poses: Vec<_> = joint
        .sweep(&mut rng, 500, 30.0 * DEG)
        .into_iter()
        .map(|(p, mut f)| {
            f.position += Vector3::new(
                rng.gen_range(-0.008..0.008),
                rng.gen_range(-0.008..0.008),
                rng.gen_range(-0.008..0.008),
            );
            (p, f)
        })
        .collect();
    let err = fit(&poses).unwrap_err();
    assert!(matches!(err, CalibrationError::Residual { .. }), "{err:?}");
    let CalibrationError::Residual { rms, max } = err else {
        panic!("{err:?}")
    };
    assert!(rms > 2.0 * max, "{rms}");
    assert!(
        err.to_string()
            .starts_with("hip poses do not fit a ball joint: RMS residual "),
        "{err}"
    );

    // 1 mm of noise over 40 samples: a point known to ±1 mm is not given out.
    let poses: Vec<_> = joint
        .sweep(&mut rng, 40, 20.0 * DEG)
        .into_iter()
        .map(|(p, mut f)| {
            f.position += Vector3::new(
                rng.gen_range(-0.0017..0.0017),
                rng.gen_range(-0.0017..0.0017),
                rng.gen_range(-0.0017..0.0017),
            );
            (p, f)
        })
        .collect();
    let err = fit(&poses).unwrap_err();
    assert!(
        matches!(err, CalibrationError::PoorlyDetermined { .. }),
        "{err:?}"
    );
    assert!(
        err.to_string().starts_with("hip center determined to ±"),
        "{err}"
    );
}

/// Position noise σ on both bodies makes `b = R_pᵀ(t_f − t_p)` carry iid noise of
/// variance 2σ² per coordinate (rotation keeps isotropic noise isotropic), so the LS
/// error of `c_p` is Gaussian with covariance 2σ²·[(AᵀA)⁻¹]_pp. The test computes AᵀA
/// from the exact poses itself and allows 5 times the expected error length
/// √(2σ² tr[(AᵀA)⁻¹]_pp); the reported residual and standard error must match the
/// noise they came from.
#[test]
fn noise_of_a_tenth_of_a_millimetre_stays_within_the_least_squares_covariance() {
    let sigma = 0.1e-3;
    let mut rng = StdRng::seed_from_u64(6);
    let joint = BallJoint::new(&mut rng);
    let exact = joint.sweep(&mut rng, 2000, 25.0 * DEG);
    let mut hip = HipCenter::new();
    let mut normal = Matrix6::<f64>::zeros();
    for (p, f) in &exact {
        let r: Matrix3<f64> = p.rotation.transpose() * f.rotation;
        let mut a_t_a = Matrix6::identity();
        a_t_a.fixed_view_mut::<3, 3>(0, 3).copy_from(&-r);
        a_t_a
            .fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&-r.transpose());
        normal += a_t_a;
        let noisy = |pose: &RigidPose, rng: &mut StdRng| RigidPose {
            rotation: pose.rotation,
            position: pose.position + Vector3::from_fn(|_, _| sigma * gaussian(rng)),
        };
        hip.update(&noisy(p, &mut rng), &noisy(f, &mut rng));
    }
    let e = hip.estimate().unwrap();
    let inv = normal.try_inverse().unwrap();
    let pelvis_block = inv.fixed_view::<3, 3>(0, 0).into_owned();
    let expected = (2.0 * sigma * sigma * pelvis_block.trace()).sqrt();
    let error = (e.in_pelvis - joint.in_pelvis).norm();
    eprintln!("center error {error:.2e} m, expected length {expected:.2e} m, {e:?}");
    assert!(error < 5.0 * expected, "{error} vs {expected}");
    assert!(
        (e.in_femur - joint.in_femur).norm()
            < 5.0 * (2.0 * sigma * sigma * inv.fixed_view::<3, 3>(3, 3).trace()).sqrt()
    );
    // E|residual|² = 3·2σ² less the 6 fitted parameters' share.
    let n = exact.len() as f64;
    let rms = (6.0 * sigma * sigma * (3.0 * n - 6.0) / (3.0 * n)).sqrt();
    assert!(
        (e.rms_residual / rms - 1.0).abs() < 0.05,
        "{} vs {rms}",
        e.rms_residual
    );
    let worst = SymmetricEigen::new(pelvis_block).eigenvalues.max();
    let std_error = (2.0 * sigma * sigma * worst).sqrt();
    assert!(
        (e.std_error / std_error - 1.0).abs() < 0.05,
        "{} vs {std_error}",
        e.std_error
    );
}

fn gaussian(rng: &mut StdRng) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The simulated session's tracked poses (marker noise 0.05 mm, 0.01°; the pelvis moving
/// on the table): SCoRE on its first half finds the true hip center far inside the
/// 0.5 mm the calibration needs, closer than the CT value (0.2–0.3 mm off).
#[test]
fn simulated_session_first_half_gives_the_true_hip_center() {
    use leg_dh::sim::{Session, SimOptions};
    let session = Session::new(SimOptions::default()).unwrap();
    let half = session.len() / 2;
    let as_pose = |iso: &nalgebra::Isometry3<f64>| RigidPose {
        rotation: iso.rotation.to_rotation_matrix().into_inner(),
        position: iso.translation.vector,
    };
    let mut hip = HipCenter::new();
    let mut truth = None;
    for s in session.samples().take(half) {
        let [pelvis, femur, _] = &s.tracked;
        hip.update(&as_pose(pelvis), &as_pose(femur));
        // W's origin is the hip center; in the exact pelvis body's frame it is fixed.
        truth.get_or_insert_with(|| {
            s.truth.bodies[0]
                .inverse_transform_point(&s.truth.model_frame.translation.vector.into())
        });
    }
    let truth = truth.unwrap().coords;
    let e = hip.estimate().unwrap();
    let ct = session.config().calibration.hip_center;
    let (error, ct_error) = ((e.in_pelvis - truth).norm(), (ct - truth).norm());
    eprintln!(
        "SCoRE error {:.4} mm, CT error {:.4} mm, {e:?}",
        1e3 * error,
        1e3 * ct_error
    );
    assert!(
        error < 0.05e-3 && error < ct_error,
        "{error} vs CT {ct_error}"
    );
    assert!(e.std_error < 0.01e-3);
}
