//! The ten canonical joints, in DH order, with the anatomical ↔ DH mapping `q = q0 + S ⊙ anat`.
//!
//! Users, config files, messages and the URDF all speak *anatomical* values (0 = straight
//! leg, positive in the named sense). The DH vector is an internal detail of the chain;
//! the two newtypes below keep the two from being mixed up by accident.

use std::f64::consts::FRAC_PI_2;
use std::fmt;

use super::dh::JointKind;

/// Number of joint variables (the paper's "9-DOF" leg has 10 DH links).
pub const JOINT_COUNT: usize = 10;

/// A canonical joint. The order of [`Joint::ALL`] is the DH order used everywhere.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Joint {
    /// Superior shift of the whole leg (m).
    BodyAlign,
    HipFlexion,
    HipAdduction,
    /// Internal rotation of the femur.
    HipRotation,
    KneeFlexion,
    /// Anterior tibial translation (m).
    KneeSliding,
    KneeVarus,
    /// Medial tibial translation (m).
    KneeMedial,
    /// Joint distraction (m).
    KneeGap,
    /// Internal rotation of the tibia.
    KneeRotation,
}

/// Canonical joint names, in DH order.
pub const JOINT_NAMES: [&str; JOINT_COUNT] = [
    "body_align",
    "hip_flexion",
    "hip_adduction",
    "hip_rotation",
    "knee_flexion",
    "knee_sliding",
    "knee_varus",
    "knee_medial",
    "knee_gap",
    "knee_rotation",
];

/// The straight-leg DH vector q0 (docs/model.md §3.1; the paper's printed 8th entry is θ8, not q8).
pub const STRAIGHT_LEG_DH: [f64; JOINT_COUNT] = [
    0.0, FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, -FRAC_PI_2,
];

/// S in `q = q0 + S ⊙ anat`: the sign of each anatomical sense along its DH axis.
pub const ANATOMICAL_SIGN: [f64; JOINT_COUNT] =
    [1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0, -1.0];

impl Joint {
    pub const ALL: [Joint; JOINT_COUNT] = [
        Joint::BodyAlign,
        Joint::HipFlexion,
        Joint::HipAdduction,
        Joint::HipRotation,
        Joint::KneeFlexion,
        Joint::KneeSliding,
        Joint::KneeVarus,
        Joint::KneeMedial,
        Joint::KneeGap,
        Joint::KneeRotation,
    ];

    /// Position in DH order (0-based: DH link i is index i−1).
    pub const fn index(self) -> usize {
        self as usize
    }

    pub const fn name(self) -> &'static str {
        JOINT_NAMES[self as usize]
    }

    pub fn from_name(name: &str) -> Option<Joint> {
        JOINT_NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| Joint::ALL[i])
    }

    pub const fn kind(self) -> JointKind {
        match self {
            Joint::BodyAlign | Joint::KneeSliding | Joint::KneeMedial | Joint::KneeGap => {
                JointKind::Prismatic
            }
            _ => JointKind::Revolute,
        }
    }

    /// SI unit of the joint's value, for messages.
    pub const fn unit(self) -> &'static str {
        match self.kind() {
            JointKind::Prismatic => "m",
            JointKind::Revolute => "rad",
        }
    }
}

impl fmt::Display for Joint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Anatomical joint values in canonical order: rad or m, 0 = straight leg.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Anatomical(pub [f64; JOINT_COUNT]);

/// Raw DH joint variables q1…q10 (θ for revolute links, d for prismatic ones).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhVariables(pub [f64; JOINT_COUNT]);

impl Anatomical {
    /// The straight leg: every anatomical value zero.
    pub const STRAIGHT: Anatomical = Anatomical([0.0; JOINT_COUNT]);

    pub fn get(&self, joint: Joint) -> f64 {
        self.0[joint.index()]
    }

    pub fn set(&mut self, joint: Joint, value: f64) {
        self.0[joint.index()] = value;
    }

    /// `q = q0 + S ⊙ anat`.
    pub fn to_dh(&self) -> DhVariables {
        let mut q = STRAIGHT_LEG_DH;
        for (i, qi) in q.iter_mut().enumerate() {
            *qi += ANATOMICAL_SIGN[i] * self.0[i];
        }
        DhVariables(q)
    }
}

impl DhVariables {
    pub const STRAIGHT: DhVariables = DhVariables(STRAIGHT_LEG_DH);

    /// `anat = S ⊙ (q − q0)` (S is its own inverse).
    pub fn to_anatomical(&self) -> Anatomical {
        let mut a = [0.0; JOINT_COUNT];
        for (i, ai) in a.iter_mut().enumerate() {
            *ai = ANATOMICAL_SIGN[i] * (self.0[i] - STRAIGHT_LEG_DH[i]);
        }
        Anatomical(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_in_dh_order() {
        for (i, joint) in Joint::ALL.iter().enumerate() {
            assert_eq!(joint.index(), i);
            assert_eq!(Joint::from_name(joint.name()), Some(*joint));
        }
        assert_eq!(Joint::from_name("knee_flex"), None);
    }

    #[test]
    fn prismatic_joints_are_links_1_6_8_9() {
        let prismatic: Vec<usize> = Joint::ALL
            .iter()
            .filter(|j| j.kind() == JointKind::Prismatic)
            .map(|j| j.index() + 1)
            .collect();
        assert_eq!(prismatic, vec![1, 6, 8, 9]);
    }

    #[test]
    fn straight_leg_maps_to_q0_and_back() {
        assert_eq!(Anatomical::STRAIGHT.to_dh(), DhVariables::STRAIGHT);
        let anat = Anatomical([0.01, 0.2, -0.1, 0.3, 1.0, 0.004, 0.05, -0.001, 0.002, -0.2]);
        let back = anat.to_dh().to_anatomical();
        for i in 0..JOINT_COUNT {
            assert!((back.0[i] - anat.0[i]).abs() < 1e-15);
        }
        // Hip internal rotation of +0.3 rad lowers q4 from π/2 (S4 = −1).
        assert!((anat.to_dh().0[3] - (FRAC_PI_2 - 0.3)).abs() < 1e-15);
    }
}
