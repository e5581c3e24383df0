//! FK, the Jacobian and the URDF link transforms allocate nothing per call: a counting
//! allocator watches this thread while they run 1,000 times.

#[path = "common/counting.rs"]
mod counting;
use counting::allocations;

#[test]
fn kinematics_calls_do_not_allocate() {
    let leg = leg_dh::model::Leg::new(leg_dh::model::Side::Left, 0.453, 0.372).unwrap();
    let mut frames = leg_dh::model::LegFrames::default();
    let mut q = leg.to_dh(&leg_dh::model::Anatomical([
        0.01, 0.4, 0.1, -0.2, 1.2, 0.01, 0.05, 0.001, 0.002, 0.3,
    ]));
    let before = allocations();
    let mut sink = 0.0;
    for i in 0..1000 {
        q.0[1] += 1e-4 * i as f64;
        leg.forward_kinematics(&q, &mut frames);
        sink += frames.foot().translation.x;
        sink += leg.foot_pose(&q).translation.y;
        sink += leg.knee_position(&q).z;
        sink += leg.foot_jacobian(&q)[(0, 1)];
    }
    let after = allocations();
    assert!(sink.is_finite());
    // The counter does see this thread's allocations.
    let boxed = std::hint::black_box(Box::new(sink));
    assert!(allocations() > after && boxed.is_finite());
    assert_eq!(
        after - before,
        0,
        "allocations during 1,000 FK + Jacobian calls"
    );
}

#[test]
fn link_tree_transforms_do_not_allocate() {
    let leg = leg_dh::model::Leg::new(leg_dh::model::Side::Left, 0.453, 0.372).unwrap();
    let limits = leg_dh::params::LegConfig::builtin().limits;
    let tree = leg_dh::urdf::LinkTree::new(&leg, &limits);
    let mut anat =
        leg_dh::model::Anatomical([0.01, 0.4, 0.1, -0.2, 1.2, 0.01, 0.05, 0.001, 0.002, 0.3]);
    let before = allocations();
    let mut sink = 0.0;
    for i in 0..1000 {
        anat.0[4] += 1e-4 * i as f64;
        tree.moving(&anat, |parent, child, t| {
            sink += t.translation.z + (parent.len() + child.len()) as f64;
        });
        for (_, _, t) in tree.fixed() {
            sink += t.translation.x;
        }
    }
    let after = allocations();
    assert!(sink.is_finite());
    assert_eq!(
        after - before,
        0,
        "allocations during 1,000 link-tree passes"
    );
}

#[test]
fn the_command_gate_does_not_allocate() {
    // A 1 kHz stream at the speed limit for 2 s: the window history grows to its largest
    // on the way, in the buffer allocated when the gate was made.
    use leg_dh::model::{pelvis_from_w, Anatomical, Joint};
    use leg_dh::node::commands::{CommandGate, CommandModel, Placement};
    use std::time::{Duration, Instant};
    let config = leg_dh::params::LegConfig::builtin();
    let limits = leg_dh::params::Settings::defaults().node.limits;
    let m = CommandModel::new(
        &config,
        config.leg().unwrap(),
        config.knee_coupling().unwrap(),
        limits,
        false,
    );
    let place = Placement {
        frame_from_w: pelvis_from_w(),
        measured_foot: None,
    };
    let mut g = CommandGate::new();
    let t0 = Instant::now();
    let dtheta = limits.max_foot_speed * 1e-3 / 0.372;
    let before = allocations();
    let (mut sent, mut most) = (0, 0);
    for k in 0..2000u32 {
        // Up for a second, then back down.
        let mut a = Anatomical::STRAIGHT;
        a.set(Joint::KneeFlexion, dtheta * f64::from(k.min(2000 - k)));
        let at = t0 + Duration::from_millis(u64::from(k));
        if let Ok(acc) = g.check(&m, a, "", &place, at) {
            g.commit(&m, &acc, at);
            sent += 1;
        }
        most = most.max(g.window_len());
    }
    let after = allocations();
    assert!(
        sent == 2000 && most > 30,
        "{sent} sent, at most {most} binding"
    );
    assert_eq!(after - before, 0, "allocations during 2,000 command checks");
}

#[test]
fn the_foot_error_covariance_does_not_allocate() {
    use leg_dh::measure::{InputNoise, MarkerBody, RigidPose};
    let m = leg_dh::params::LegConfig::builtin().measurer().unwrap();
    let tool = [
        nalgebra::Vector3::new(0.0, 0.0, 0.0),
        nalgebra::Vector3::new(0.06, 0.0, 0.01),
        nalgebra::Vector3::new(0.0, 0.09, -0.005),
    ];
    let body = MarkerBody::new(&tool).unwrap();
    let noise = InputNoise {
        bodies: [body.clone(), body.clone(), body],
        marker_sigma: 1e-4,
        landmark_sigma: 5e-4,
        axis_sigma: 0.01,
        hip_center_sigma: nalgebra::Vector3::repeat(1e-3),
        curve_sigma: [5e-4; 3],
    };
    // The default calibration's bodies at a knee flexed by a quarter turn.
    let q = std::f64::consts::FRAC_1_SQRT_2;
    let pelvis = RigidPose::from_parts("pelvis", [0.0; 3], [0.0, 0.0, 0.0, 1.0]).unwrap();
    let femur = RigidPose::from_parts("femur", [0.0; 3], [0.0, 0.0, 0.0, 1.0]).unwrap();
    let tibia = RigidPose::from_parts("tibia", [0.0, 0.0, -0.453], [-q, 0.0, 0.0, q]).unwrap();
    let before = allocations();
    let mut sink = 0.0;
    for _ in 0..1000 {
        sink += m
            .foot_error_covariance([&pelvis, &femur, &tibia], &noise)
            .unwrap()
            .trace();
    }
    let after = allocations();
    assert!(sink.is_finite() && sink > 0.0);
    assert_eq!(after - before, 0, "allocations during 1,000 covariances");
}
