//! Every joint moves the knee, tibia top or foot in its anatomical sense, on both legs.
//! Expected directions are anatomy stated in W (x lateral for the right leg, y anterior,
//! z superior; the left leg is mirrored, so its lateral is −x), not the model's output.

use leg_dh::model::{Anatomical, Joint, Leg, LegFrames, Side};
use nalgebra::{Matrix3, Vector3};

const DELTA: f64 = 1e-4;

fn leg(side: Side) -> Leg {
    Leg::new(side, 0.453, 0.372).unwrap()
}

/// +1 if lateral is +x in W (right leg), −1 for the left leg.
fn lateral(side: Side) -> f64 {
    match side {
        Side::Right => 1.0,
        Side::Left => -1.0,
    }
}

struct Motion {
    knee: Vector3<f64>,
    tibia_top: Vector3<f64>,
    foot: Vector3<f64>,
    /// Small-angle rotation vector of the foot frame, in W.
    foot_spin: Vector3<f64>,
}

fn motion(side: Side, base: Anatomical, joint: Joint) -> Motion {
    let leg = leg(side);
    let mut moved = base;
    moved.set(joint, base.get(joint) + DELTA);
    let a: LegFrames = leg.frames(&leg.to_dh(&base));
    let b: LegFrames = leg.frames(&leg.to_dh(&moved));
    let w: Matrix3<f64> = b.foot().rotation.matrix() * a.foot().rotation.matrix().transpose();
    Motion {
        knee: b.knee() - a.knee(),
        tibia_top: b.tibia_top() - a.tibia_top(),
        foot: b.foot().translation.vector - a.foot().translation.vector,
        foot_spin: Vector3::new(
            w[(2, 1)] - w[(1, 2)],
            w[(0, 2)] - w[(2, 0)],
            w[(1, 0)] - w[(0, 1)],
        ) / 2.0,
    }
}

/// `v` points mostly along `dir` (cosine above 0.9) and is not negligibly small.
fn along(v: Vector3<f64>, dir: Vector3<f64>) -> bool {
    v.norm() > 1e-7 && v.dot(&dir) / v.norm() > 0.9
}

fn flexed_knee() -> Anatomical {
    let mut a = Anatomical::STRAIGHT;
    a.set(Joint::KneeFlexion, 90f64.to_radians());
    a
}

const SIDES: [Side; 2] = [Side::Right, Side::Left];
const UP: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);
const ANTERIOR: Vector3<f64> = Vector3::new(0.0, 1.0, 0.0);

fn medial(side: Side) -> Vector3<f64> {
    Vector3::new(-lateral(side), 0.0, 0.0)
}

#[test]
fn body_align_shifts_the_whole_leg_superiorly() {
    for side in SIDES {
        let m = motion(side, Anatomical::STRAIGHT, Joint::BodyAlign);
        assert!((m.knee - DELTA * UP).norm() < 1e-15, "{side:?}");
        assert!((m.foot - DELTA * UP).norm() < 1e-15, "{side:?}");
    }
}

#[test]
fn hip_flexion_brings_the_knee_forward() {
    for side in SIDES {
        let m = motion(side, Anatomical::STRAIGHT, Joint::HipFlexion);
        assert!(along(m.knee, ANTERIOR), "{side:?}: {}", m.knee);
        assert!((m.knee.norm() - 0.453 * DELTA).abs() < 1e-9);
    }
}

#[test]
fn hip_adduction_moves_the_knee_medially() {
    for side in SIDES {
        let m = motion(side, Anatomical::STRAIGHT, Joint::HipAdduction);
        assert!(along(m.knee, medial(side)), "{side:?}: {}", m.knee);
    }
}

#[test]
fn hip_internal_rotation_turns_the_flexed_shank_so_the_foot_goes_lateral() {
    for side in SIDES {
        // Knee flexed 90°: the shank points posteriorly; turning the femur internally
        // (its front toward the midline) swings the foot out.
        let m = motion(side, flexed_knee(), Joint::HipRotation);
        assert!(along(m.foot, -medial(side)), "{side:?}: {}", m.foot);
        assert!(m.knee.norm() < 1e-15, "the knee lies on the femoral axis");
        // With a straight knee the foot point stays put and the foot spins internally:
        // about +z for the right leg (front toward −x), about −z for the left.
        let s = motion(side, Anatomical::STRAIGHT, Joint::HipRotation);
        assert!(s.foot.norm() < 1e-15);
        assert!(
            along(s.foot_spin, lateral(side) * UP),
            "{side:?}: {}",
            s.foot_spin
        );
    }
}

#[test]
fn knee_flexion_moves_the_foot_backward() {
    for side in SIDES {
        let m = motion(side, Anatomical::STRAIGHT, Joint::KneeFlexion);
        assert!(along(m.foot, -ANTERIOR), "{side:?}: {}", m.foot);
        assert!(m.knee.norm() < 1e-15);
    }
}

#[test]
fn knee_sliding_translates_the_tibia_anteriorly() {
    for side in SIDES {
        let m = motion(side, Anatomical::STRAIGHT, Joint::KneeSliding);
        assert!(
            (m.tibia_top - DELTA * ANTERIOR).norm() < 1e-15,
            "{side:?}: {}",
            m.tibia_top
        );
        assert!((m.foot - DELTA * ANTERIOR).norm() < 1e-15);
        // On a flexed knee the tibia's front faces down-forward; still anterior to the tibia.
        let f = motion(side, flexed_knee(), Joint::KneeSliding);
        assert!(along(f.tibia_top, -UP), "{side:?}: {}", f.tibia_top);
    }
}

#[test]
fn knee_varus_angles_the_foot_medially() {
    for side in SIDES {
        let m = motion(side, Anatomical::STRAIGHT, Joint::KneeVarus);
        assert!(along(m.foot, medial(side)), "{side:?}: {}", m.foot);
        assert!(m.tibia_top.norm() < 1e-15);
    }
}

#[test]
fn knee_medial_translates_the_tibia_medially() {
    for side in SIDES {
        let m = motion(side, Anatomical::STRAIGHT, Joint::KneeMedial);
        assert!(
            (m.tibia_top - DELTA * medial(side)).norm() < 1e-15,
            "{side:?}: {}",
            m.tibia_top
        );
        assert!((m.foot - DELTA * medial(side)).norm() < 1e-15);
    }
}

#[test]
fn knee_gap_distracts_the_tibia_distally() {
    for side in SIDES {
        let m = motion(side, Anatomical::STRAIGHT, Joint::KneeGap);
        assert!(
            (m.tibia_top + DELTA * UP).norm() < 1e-15,
            "{side:?}: {}",
            m.tibia_top
        );
        assert!((m.foot + DELTA * UP).norm() < 1e-15);
    }
}

#[test]
fn knee_internal_rotation_spins_the_foot_about_the_tibia() {
    for side in SIDES {
        let m = motion(side, Anatomical::STRAIGHT, Joint::KneeRotation);
        assert!(
            m.foot.norm() < 1e-15,
            "the ankle center lies on the tibial axis"
        );
        assert!(
            along(m.foot_spin, lateral(side) * UP),
            "{side:?}: {}",
            m.foot_spin
        );
        assert!((m.foot_spin.norm() - DELTA).abs() < 1e-9);
        // Knee flexed 90°: the tibia points backward, so internal rotation (its front
        // toward the midline) is a spin about the posterior-pointing shank axis.
        let f = motion(side, flexed_knee(), Joint::KneeRotation);
        assert!(f.foot.norm() < 1e-15);
        let shank = -ANTERIOR;
        assert!(
            along(f.foot_spin, -lateral(side) * shank),
            "{side:?}: {}",
            f.foot_spin
        );
    }
}
