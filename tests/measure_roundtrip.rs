//! Angle extraction round-trips: known anatomical angles → rigid-body poses built here
//! from plain rotations (not the model) → the measurement → the same angles to 1e-9.

use leg_dh::measure::{CtLandmarks, RigidPose};
use leg_dh::model::{Anatomical, Joint, Side, JOINT_COUNT};
use leg_dh::params::LegConfig;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const L4: f64 = 0.453;
const L10: f64 = 0.372;

fn rx(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::x_axis(), a).matrix()
}
fn ry(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::y_axis(), a).matrix()
}
fn rz(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::z_axis(), a).matrix()
}

fn random_rotation(rng: &mut StdRng) -> Matrix3<f64> {
    let q = UnitQuaternion::from_euler_angles(
        rng.gen_range(-3.1..3.1),
        rng.gen_range(-1.5..1.5),
        rng.gen_range(-3.1..3.1),
    );
    q.to_rotation_matrix().into_inner()
}

fn random_vector(rng: &mut StdRng, scale: f64) -> Vector3<f64> {
    Vector3::new(
        rng.gen_range(-scale..scale),
        rng.gen_range(-scale..scale),
        rng.gen_range(-scale..scale),
    )
}

fn pose(rotation: Matrix3<f64>, position: Vector3<f64>) -> RigidPose {
    let q = UnitQuaternion::from_matrix(&rotation);
    RigidPose::from_parts("test", position.into(), [q.i, q.j, q.k, q.w]).unwrap()
}

struct Built {
    config: LegConfig,
    pelvis: RigidPose,
    femur: RigidPose,
    tibia: RigidPose,
}

/// Builds tracked poses and a matching exact calibration for anatomical `truth`.
fn build(truth: &Anatomical, side: Side, rng: &mut StdRng) -> Built {
    let g = |j: Joint| truth.get(j);
    // Right-leg segment geometry in W (x lateral, y anterior, z superior).
    let femur_w = rx(g(Joint::HipFlexion)) * ry(g(Joint::HipAdduction)) * rz(g(Joint::HipRotation));
    let knee_w = femur_w * Vector3::new(0.0, 0.0, -L4);
    let flexed = femur_w * rx(-g(Joint::KneeFlexion));
    let angled = flexed * ry(g(Joint::KneeVarus));
    let tibia_w = angled * rz(g(Joint::KneeRotation));
    let top_w = knee_w
        + flexed * Vector3::y() * g(Joint::KneeSliding)
        + angled * -Vector3::x() * g(Joint::KneeMedial)
        + angled * -Vector3::z() * g(Joint::KneeGap);
    let foot_w = top_w + tibia_w * Vector3::new(0.0, 0.0, -L10);
    // A left leg is the mirror image (x → −x); its frames stay proper rotations.
    let m = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0));
    let (femur_w, tibia_w, knee_w, top_w, foot_w, lateral_f, lateral_t) = match side {
        Side::Right => (
            femur_w,
            tibia_w,
            knee_w,
            top_w,
            foot_w,
            femur_w * Vector3::x(),
            tibia_w * Vector3::x(),
        ),
        Side::Left => (
            m * femur_w * m,
            m * tibia_w * m,
            m * knee_w,
            m * top_w,
            m * foot_w,
            m * femur_w * Vector3::x(),
            m * tibia_w * Vector3::x(),
        ),
    };
    // W somewhere in the tracking frame; rigid bodies at random offsets on their segments.
    let r_w = random_rotation(rng);
    let hip = random_vector(rng, 1.0);
    let to_t = |v: Vector3<f64>| hip + r_w * v;
    let (rp, tp) = (random_rotation(rng), random_vector(rng, 0.3) + hip);
    let (rf, tf) = (
        r_w * femur_w * random_rotation(rng),
        hip + r_w * femur_w * random_vector(rng, 0.1),
    );
    let (rt, tt) = (
        r_w * tibia_w * random_rotation(rng),
        to_t(top_w) + r_w * tibia_w * random_vector(rng, 0.1),
    );
    let local = |r: &Matrix3<f64>, t: &Vector3<f64>, p: Vector3<f64>| r.transpose() * (p - t);
    let calibration = CtLandmarks {
        hip_center: local(&rp, &tp, hip),
        pelvis_body_from_w: UnitQuaternion::from_matrix(&(rp.transpose() * r_w)),
        condyle_center: local(&rf, &tf, to_t(knee_w)),
        femur_ml_axis: rf.transpose() * r_w * lateral_f,
        tibia_top: local(&rt, &tt, to_t(top_w)),
        ankle_center: local(&rt, &tt, to_t(foot_w)),
        tibia_ml_axis: rt.transpose() * r_w * lateral_t,
    };
    let mut config = LegConfig::builtin();
    config.side = side;
    config.calibration = calibration;
    Built {
        config,
        pelvis: pose(rp, tp),
        femur: pose(rf, tf),
        tibia: pose(rt, tt),
    }
}

fn random_truth(rng: &mut StdRng) -> Anatomical {
    let d = f64::to_radians;
    let mut a = Anatomical::STRAIGHT;
    a.set(Joint::HipFlexion, rng.gen_range(d(-10.0)..d(120.0)));
    a.set(Joint::HipAdduction, rng.gen_range(d(-45.0)..d(30.0)));
    a.set(Joint::HipRotation, rng.gen_range(d(-40.0)..d(40.0)));
    a.set(Joint::KneeFlexion, rng.gen_range(d(-5.0)..d(140.0)));
    a.set(Joint::KneeSliding, rng.gen_range(-0.021..0.021));
    a.set(Joint::KneeVarus, rng.gen_range(d(-5.0)..d(5.0)));
    a.set(Joint::KneeMedial, rng.gen_range(-0.002..0.002));
    a.set(Joint::KneeGap, rng.gen_range(0.0..0.003));
    a.set(Joint::KneeRotation, rng.gen_range(d(-35.0)..d(30.0)));
    a
}

fn measure(truth: &Anatomical, side: Side, rng: &mut StdRng) -> leg_dh::measure::Measurement {
    let b = build(truth, side, rng);
    b.config
        .measurer()
        .unwrap()
        .measure(&b.pelvis, &b.femur, &b.tibia)
        .unwrap()
}

#[test]
fn angles_round_trip_over_random_poses_on_both_legs() {
    let mut rng = StdRng::seed_from_u64(42);
    let mut worst = 0.0f64;
    for i in 0..2000 {
        let side = if i % 2 == 0 { Side::Right } else { Side::Left };
        let truth = random_truth(&mut rng);
        let m = measure(&truth, side, &mut rng);
        for j in 0..JOINT_COUNT {
            let d = (m.angles.0[j] - truth.0[j]).abs();
            worst = worst.max(d);
            assert!(
                d < 1e-9,
                "{side:?} joint {}: {} vs {}",
                Joint::ALL[j],
                m.angles.0[j],
                truth.0[j]
            );
        }
        // CT lengths equal the true ones here, so the knee error is only rounding.
        assert!(m.knee_error_norm < 1e-9, "{}", m.knee_error_norm);
        assert!(m.out_of_limits.iter().all(|o| !o));
    }
    println!("worst angle/translation round-trip error: {worst:.2e}");
}

#[test]
fn paper_model_foot_error_is_the_knee_translation() {
    let mut rng = StdRng::seed_from_u64(7);
    for side in [Side::Right, Side::Left] {
        let mut truth = random_truth(&mut rng);
        truth.set(Joint::KneeMedial, 0.0);
        truth.set(Joint::KneeGap, 0.0);
        let m = measure(&truth, side, &mut rng);
        // Zero translations in the model: the foot misses by exactly the sliding.
        assert!((m.foot_error_norm - truth.get(Joint::KneeSliding).abs()).abs() < 1e-9);
    }
}

#[test]
fn each_joint_is_measured_with_its_sign() {
    let mut rng = StdRng::seed_from_u64(3);
    for side in [Side::Right, Side::Left] {
        for joint in Joint::ALL.iter().skip(1) {
            let mut truth = Anatomical::STRAIGHT;
            // Varus and knee rotation are measured on a flexed knee, as they occur.
            if matches!(
                joint,
                Joint::KneeVarus | Joint::KneeRotation | Joint::KneeSliding
            ) {
                truth.set(Joint::KneeFlexion, 0.8);
            }
            let value = if joint.unit() == "m" { 0.001 } else { 0.1 };
            truth.set(*joint, value);
            let m = measure(&truth, side, &mut rng);
            assert!(
                (m.angles.get(*joint) - value).abs() < 1e-9,
                "{side:?} {joint}: {}",
                m.angles.get(*joint)
            );
        }
    }
}

#[test]
fn out_of_limit_measurements_are_reported_and_flagged() {
    let mut rng = StdRng::seed_from_u64(5);
    let mut truth = Anatomical::STRAIGHT;
    truth.set(Joint::KneeFlexion, 150f64.to_radians());
    let m = measure(&truth, Side::Right, &mut rng);
    assert!((m.angles.get(Joint::KneeFlexion) - 150f64.to_radians()).abs() < 1e-9);
    assert!(m.out_of_limits[Joint::KneeFlexion.index()]);
    assert_eq!(m.out_of_limits.iter().filter(|o| **o).count(), 1);
}

#[test]
fn degenerate_tracking_is_an_error_not_a_number() {
    let mut rng = StdRng::seed_from_u64(9);
    let b = build(&Anatomical::STRAIGHT, Side::Right, &mut rng);
    let mut config = b.config.clone();
    // Femoral ML axis along the mechanical axis: no twist can be measured.
    let along = b.femur.rotation.transpose()
        * (b.pelvis.point(&config.calibration.hip_center)
            - b.femur.point(&config.calibration.condyle_center));
    config.calibration.femur_ml_axis = along;
    let err = config
        .measurer()
        .unwrap()
        .measure(&b.pelvis, &b.femur, &b.tibia)
        .unwrap_err();
    assert!(
        err.to_string().starts_with("femur: degenerate geometry"),
        "{err}"
    );
}

#[test]
fn coupled_model_foot_error_vanishes_when_sliding_follows_the_curve() {
    let mut rng = StdRng::seed_from_u64(11);
    let curve = leg_dh::model::SlidingCurve::new(
        &LegConfig::builtin().coupling.flexion_knots,
        &LegConfig::builtin().coupling.sliding_knots,
    )
    .unwrap();
    for side in [Side::Right, Side::Left] {
        for _ in 0..200 {
            let mut truth = random_truth(&mut rng);
            truth.set(
                Joint::KneeSliding,
                curve.eval(truth.get(Joint::KneeFlexion)),
            );
            truth.set(Joint::KneeMedial, 0.0);
            truth.set(Joint::KneeGap, 0.0);
            let m = measure(&truth, side, &mut rng);
            assert!(
                m.foot_error_coupled_norm < 1e-9,
                "{side:?}: {}",
                m.foot_error_coupled_norm
            );
            assert!(m.within_bound);
        }
    }
}

/// The least-squares rigid fit (Kabsch, by SVD) of markers `body` (body frame) to `seen`
/// ones (tracking frame), as a pose.
fn kabsch(body: &[Vector3<f64>], seen: &[Vector3<f64>]) -> RigidPose {
    let n = body.len() as f64;
    let cb = body.iter().sum::<Vector3<f64>>() / n;
    let cs = seen.iter().sum::<Vector3<f64>>() / n;
    let h: Matrix3<f64> = body
        .iter()
        .zip(seen)
        .map(|(b, s)| (b - cb) * (s - cs).transpose())
        .sum();
    let svd = h.svd(true, true);
    let (u, v) = (svd.u.unwrap(), svd.v_t.unwrap().transpose());
    let flip = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, (v * u.transpose()).determinant()));
    let r = v * flip * u.transpose();
    pose(r, cs - r * cb)
}

/// One standard normal per axis (Box–Muller).
fn normal3(rng: &mut StdRng) -> Vector3<f64> {
    Vector3::from_fn(|_, _| {
        let (a, b): (f64, f64) = (rng.gen(), rng.gen());
        (-2.0 * (1.0 - a).ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    })
}

/// The first-order covariance of the coupled foot error against a Monte-Carlo of the whole
/// measurement: noisy markers fitted by Kabsch for each body, noisy CT points and axes, a
/// noisy hip center and knee curves, each trial measured from scratch.
#[test]
fn the_foot_error_covariance_agrees_with_a_monte_carlo_of_the_measurement() {
    use leg_dh::measure::{InputNoise, MarkerBody};
    let tools = [
        [
            [0.0, 0.0, 0.0],
            [0.06, 0.0, 0.01],
            [0.0, 0.09, -0.005],
            [-0.03, 0.02, 0.07],
        ],
        [
            [0.0, 0.0, 0.0],
            [0.05, 0.01, 0.0],
            [0.01, 0.07, 0.01],
            [-0.02, 0.03, 0.06],
        ],
        [
            [0.0, 0.0, 0.0],
            [0.05, 0.0, -0.01],
            [0.0, 0.06, 0.0],
            [-0.03, -0.01, 0.05],
        ],
    ]
    .map(|t| t.map(Vector3::from));
    let noise = InputNoise {
        bodies: tools.map(|t| MarkerBody::new(&t).expect("a tool")),
        marker_sigma: 2e-4,
        landmark_sigma: 5e-4,
        axis_sigma: 1f64.to_radians(),
        hip_center_sigma: Vector3::new(1e-3, 0.5e-3, 1.5e-3),
        curve_sigma: [5e-4, 3e-4, 2e-4],
    };
    let mut rng = StdRng::seed_from_u64(40);
    let d = f64::to_radians;
    for (name, hip, knee) in [
        ("flexed", d(35.0), d(70.0)),
        ("near straight", d(3.0), d(2.0)),
    ] {
        let mut truth = Anatomical::STRAIGHT;
        truth.set(Joint::HipFlexion, hip);
        truth.set(Joint::HipAdduction, d(5.0));
        truth.set(Joint::KneeFlexion, knee);
        truth.set(Joint::KneeRotation, d(-8.0));
        let b = build(&truth, Side::Right, &mut rng);
        let poses = [&b.pelvis, &b.femur, &b.tibia];
        let predicted = b
            .config
            .measurer()
            .unwrap()
            .foot_error_covariance(poses, &noise)
            .unwrap();
        let trials = 20_000;
        let mut errors = Vec::with_capacity(trials);
        for _ in 0..trials {
            let fitted: Vec<RigidPose> = poses
                .iter()
                .zip(&tools)
                .map(|(p, tool)| {
                    let seen: Vec<_> = tool
                        .iter()
                        .map(|m| p.point(m) + normal3(&mut rng) * noise.marker_sigma)
                        .collect();
                    kabsch(tool, &seen)
                })
                .collect();
            let mut c = b.config.clone();
            let l = &mut c.calibration;
            let hip_extra = normal3(&mut rng).component_mul(&noise.hip_center_sigma);
            l.hip_center += normal3(&mut rng) * noise.landmark_sigma + hip_extra;
            l.condyle_center += normal3(&mut rng) * noise.landmark_sigma;
            l.tibia_top += normal3(&mut rng) * noise.landmark_sigma;
            l.ankle_center += normal3(&mut rng) * noise.landmark_sigma;
            // A small turn of each axis: ω × v with ω of σ per axis.
            l.femur_ml_axis += (normal3(&mut rng) * noise.axis_sigma).cross(&l.femur_ml_axis);
            l.tibia_ml_axis += (normal3(&mut rng) * noise.axis_sigma).cross(&l.tibia_ml_axis);
            // Each curve shifted as a whole: at any flexion it moves by that much.
            let shift = normal3(&mut rng);
            let k = &mut c.coupling;
            for (knots, i) in [
                (&mut k.sliding_knots, 0),
                (&mut k.medial_knots, 1),
                (&mut k.gap_knots, 2),
            ] {
                knots
                    .iter_mut()
                    .for_each(|y| *y += shift[i] * noise.curve_sigma[i]);
            }
            let m = c
                .measurer()
                .unwrap()
                .measure(&fitted[0], &fitted[1], &fitted[2])
                .unwrap();
            errors.push(m.foot_error_coupled);
        }
        let mean = errors.iter().sum::<Vector3<f64>>() / trials as f64;
        let sampled = errors
            .iter()
            .map(|e| (e - mean) * (e - mean).transpose())
            .sum::<Matrix3<f64>>()
            / (trials - 1) as f64;
        let rel = (sampled - predicted).norm() / predicted.norm();
        assert!(
            rel < 0.05,
            "{name}: {:.1} % off\nsampled {sampled}\npredicted {predicted}",
            rel * 100.0
        );
        // The error is millimetres, not microns: the sources are all there.
        assert!(predicted.trace().sqrt() > 1e-3, "{name}: {predicted}");
    }
}

/// A body's pose noise from its markers (`MarkerBody`) against a Monte-Carlo of Kabsch fits
/// of noisy markers: a target far from them (the foot from a tibia tool), one near them,
/// and the rotation.
#[test]
fn a_monte_carlo_of_kabsch_fits_agrees_with_the_pose_noise_of_the_markers() {
    use leg_dh::measure::MarkerBody;
    let markers = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.05, 0.0, 0.01),
        Vector3::new(0.0, 0.08, -0.005),
        Vector3::new(-0.03, 0.02, 0.06),
    ];
    let body = MarkerBody::new(&markers).unwrap();
    let sigma = 2e-4;
    let rot = UnitQuaternion::from_euler_angles(0.3, -0.5, 1.1).to_rotation_matrix();
    let t = Vector3::new(0.5, -0.2, 1.4);
    let mut rng = StdRng::seed_from_u64(20);
    for r in [
        Vector3::new(0.02, 0.03, -0.37),
        Vector3::new(0.01, 0.02, 0.01),
    ] {
        let truth = rot * r + t;
        let trials = 20_000;
        let (mut sum, mut turn) = (Matrix3::zeros(), Matrix3::zeros());
        for _ in 0..trials {
            let seen: Vec<_> = markers
                .iter()
                .map(|p| rot * p + t + normal3(&mut rng) * sigma)
                .collect();
            let fit = kabsch(&markers, &seen);
            let e = fit.point(&r) - truth;
            sum += e * e.transpose();
            // The rotation error as a small angle in the body frame.
            let a = Rotation3::from_matrix_unchecked(rot.matrix().transpose() * fit.rotation)
                .scaled_axis();
            turn += a * a.transpose();
        }
        let sampled = sum / trials as f64;
        let predicted = rot.matrix() * body.point_covariance(&r, sigma) * rot.matrix().transpose();
        let rel = (sampled - predicted).norm() / predicted.norm();
        assert!(
            rel < 0.05,
            "target {r:?}: {rel:.3} off\n{sampled}\n{predicted}"
        );
        let want = body.rotation_covariance(sigma);
        let rot_rel = (turn / trials as f64 - want).norm() / want.norm();
        assert!(rot_rel < 0.05, "rotation: {rot_rel:.3} off");
    }
}
