//! The ten canonical joints, in DH order. Their anatomical ↔ DH mapping `q = q0 + S ⊙ anat`
//! is per side, in the leg table (src/model/table.rs).
//!
//! Users, config files, messages and the URDF all speak *anatomical* values (0 = straight
//! leg, positive in the named sense). The DH vector is an internal detail of the chain;
//! the two newtypes below keep the two from being mixed up by accident.

use std::fmt;

use super::dh::JointKind;

use super::table::LegTable;
pub use super::table::JOINT_COUNT;

/// A canonical joint. The order of [`Joint::ALL`] is the DH order used everywhere.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Joint {
    /// Superior shift of the whole leg (m).
    BodyAlign,
    /// Hip flexion: the knee moves anteriorly (rad).
    HipFlexion,
    /// Hip adduction: the knee moves medially (rad).
    HipAdduction,
    /// Internal rotation of the femur.
    HipRotation,
    /// Knee flexion: the foot moves posteriorly (rad).
    KneeFlexion,
    /// Anterior tibial translation (m).
    KneeSliding,
    /// Knee varus: the foot angles medially (rad).
    KneeVarus,
    /// Medial tibial translation (m).
    KneeMedial,
    /// Joint distraction (m).
    KneeGap,
    /// Internal rotation of the tibia.
    KneeRotation,
}

/// Canonical joint names, in DH order (the rows of the leg table, src/model/table.rs).
pub const JOINT_NAMES: [&str; JOINT_COUNT] = super::table::names();

impl Joint {
    /// Every joint, in DH order (link 1 first).
    ///
    /// ```
    /// use leg_dh::model::{Joint, JointKind, JOINT_COUNT, JOINT_NAMES};
    ///
    /// // docs/model.md §3.1: ten links, body alignment first, tibial rotation last.
    /// assert_eq!(JOINT_COUNT, 10);
    /// assert_eq!(Joint::ALL[0].name(), "body_align");
    /// assert_eq!(JOINT_NAMES[9], "knee_rotation");
    /// assert_eq!(Joint::from_name("knee_flexion"), Some(Joint::KneeFlexion));
    /// // Links 1, 6, 8 and 9 translate (m); the other six rotate (rad).
    /// let prismatic: Vec<usize> = Joint::ALL
    ///     .iter()
    ///     .filter(|j| j.kind() == JointKind::Prismatic)
    ///     .map(|j| j.index() + 1)
    ///     .collect();
    /// assert_eq!(prismatic, [1, 6, 8, 9]);
    /// assert_eq!(Joint::KneeGap.unit(), "m");
    /// assert_eq!(Joint::HipFlexion.unit(), "rad");
    /// ```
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

    /// The canonical name, e.g. `"knee_flexion"` (the row's name in the leg table).
    pub const fn name(self) -> &'static str {
        JOINT_NAMES[self as usize]
    }

    /// The joint of a canonical name; `None` for any other string (case-sensitive).
    pub fn from_name(name: &str) -> Option<Joint> {
        JOINT_NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| Joint::ALL[i])
    }

    /// The kind of the joint's DH link (the same on both sides).
    pub const fn kind(self) -> JointKind {
        super::table::RIGHT.rows[self as usize].kind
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

    /// The value of `joint` (rad or m).
    pub fn get(&self, joint: Joint) -> f64 {
        self.0[joint.index()]
    }

    /// Sets the value of `joint` (rad or m).
    pub fn set(&mut self, joint: Joint, value: f64) {
        self.0[joint.index()] = value;
    }
}

/// The anatomical ↔ DH mapping of a table (docs/model.md §4).
impl LegTable {
    /// `q = q0 + S ⊙ anat`.
    #[inline]
    pub fn to_dh(&self, anat: &Anatomical) -> DhVariables {
        DhVariables(std::array::from_fn(|i| {
            self.rows[i].q0 + self.rows[i].sign * anat.0[i]
        }))
    }

    /// `anat = S ⊙ (q − q0)` (S is its own inverse).
    #[inline]
    pub fn to_anatomical(&self, q: &DhVariables) -> Anatomical {
        Anatomical(std::array::from_fn(|i| {
            self.rows[i].sign * (q.0[i] - self.rows[i].q0)
        }))
    }

    /// The straight leg's DH vector q0.
    pub fn straight(&self) -> DhVariables {
        DhVariables(std::array::from_fn(|i| self.rows[i].q0))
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
    fn each_variant_indexes_the_table_row_of_its_name() {
        for joint in Joint::ALL {
            let snake: String = format!("{joint:?}")
                .chars()
                .enumerate()
                .flat_map(|(i, c)| {
                    let sep = (i > 0 && c.is_uppercase()).then_some('_');
                    sep.into_iter().chain(c.to_lowercase())
                })
                .collect();
            assert_eq!(snake, joint.name());
        }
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
}
