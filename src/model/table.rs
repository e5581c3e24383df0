//! The leg as one DH table per side (docs/model.md §3, §4): every row holds its link's
//! kind and fixed parameters, the anatomical mapping `q = q0 + S·anat`, the canonical
//! joint name and the default limits. FK, the Jacobian, the joint kinds and names, the
//! URDF and the measurement's side handling all read from here.
//!
//! The right leg is [`RIGHT`]. The left leg is its image through the sagittal plane
//! (x → −x in W), and that image of a standard DH link is again one:
//! `M·A(θ, d, a, α)·M = A(−θ, d, −a, α)` with `M = diag(−1, 1, 1, 1)` (docs/model.md §3.2).
//! So [`LegTable::mirrored`] negates θ (for a revolute row: q0 and S) and a, and the left
//! chain is computed as its own table, never by mirroring the right one's result.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::dh::JointKind;

/// Number of joint variables (the paper's "9-DOF" leg has 10 DH links).
pub const JOINT_COUNT: usize = 10;

/// Which leg. A left leg is the mirror image of a right one through the sagittal plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The right leg, the table of `docs/model.md` §3.1.
    Right,
    /// The left leg, the mirrored table of `docs/model.md` §3.2.
    Left,
}

impl Side {
    /// `"right"` or `"left"`, as config files and messages spell it.
    pub fn name(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
        }
    }
}

/// The CT length a row's d is, if any (the femur for link 4, the tibia for link 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Segment {
    /// Link 4's d carries the femur length L4.
    Femur,
    /// Link 10's d carries the tibia length L10.
    Tibia,
}

/// The default anatomical range of a joint (rad or m) and the bound no configured limit
/// may pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DefaultLimit {
    /// The default lower limit (rad or m).
    pub lower: f64,
    /// The default upper limit (rad or m).
    pub upper: f64,
    /// The widest range a `joint_limits.*` parameter may set: the joint's normal human
    /// range of motion with a margin (docs/model.md §10), so no run-time set can allow a
    /// motion that injures (a knee hyperextended by 180°, a tibia dislocated by 5 cm).
    pub bound: Bound,
    /// Where the range comes from.
    pub note: &'static str,
}

/// The widest range either limit of a joint may be set to (rad or m), and why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The least value a limit may be set to (rad or m).
    pub lower: f64,
    /// The greatest value a limit may be set to (rad or m).
    pub upper: f64,
    /// The norms and margin the bound comes from.
    pub note: &'static str,
}

/// One link of the chain and the joint that drives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// The canonical joint name.
    pub name: &'static str,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// θ of a prismatic link (a revolute link's θ is its variable).
    pub theta: f64,
    /// d of a revolute link besides its segment length (a prismatic link's d is its
    /// variable).
    pub d: f64,
    /// The CT length added to d.
    pub segment: Option<Segment>,
    /// a, m (0 in every row of this chain).
    pub a: f64,
    /// α, rad.
    pub alpha: f64,
    /// The DH variable of the straight leg.
    pub q0: f64,
    /// The sign of the anatomical sense along the link's z axis: `q = q0 + S·anat`.
    pub sign: f64,
    /// The default limit and its bound (`docs/model.md` §10).
    pub limit: DefaultLimit,
}

/// The ten rows of one side, in DH order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegTable {
    /// The side the table is for.
    pub side: Side,
    /// The rows, link 1 first.
    pub rows: [Row; JOINT_COUNT],
}

const fn deg(x: f64) -> f64 {
    x * PI / 180.0
}

const fn revolute(
    name: &'static str,
    d: f64,
    segment: Option<Segment>,
    alpha: f64,
    q0: f64,
    sign: f64,
    limit: DefaultLimit,
) -> Row {
    Row {
        name,
        kind: JointKind::Revolute,
        theta: 0.0,
        d,
        segment,
        a: 0.0,
        alpha,
        q0,
        sign,
        limit,
    }
}

/// A revolute joint's limits, given in degrees: (lower, upper, note) and its bound.
const fn degrees(limit: (f64, f64, &'static str), bound: (f64, f64, &'static str)) -> DefaultLimit {
    metres(
        deg(limit.0),
        deg(limit.1),
        limit.2,
        (deg(bound.0), deg(bound.1), bound.2),
    )
}

const fn prismatic(name: &'static str, theta: f64, alpha: f64, limit: DefaultLimit) -> Row {
    Row {
        name,
        kind: JointKind::Prismatic,
        theta,
        d: 0.0,
        segment: None,
        a: 0.0,
        alpha,
        q0: 0.0,
        sign: 1.0,
        limit,
    }
}

const fn metres(
    lower: f64,
    upper: f64,
    note: &'static str,
    bound: (f64, f64, &'static str),
) -> DefaultLimit {
    DefaultLimit {
        lower,
        upper,
        bound: Bound {
            lower: bound.0,
            upper: bound.1,
            note: bound.2,
        },
        note,
    }
}

const H: f64 = FRAC_PI_2;

// A revolute bound is the joint's normal range of motion with a margin (docs/model.md
// §10): the normal range is the smallest figure the cited norms give for that motion
// (AAOS 1965; the means of Boone & Azen 1979 and Roaas & Andersson 1982; Kapandji or
// Markolf et al. 1976 where those give none), and the margin 10 deg, or 5 deg where only
// ligaments stop the joint (knee hyperextension, varus-valgus, tibial rotation), which
// past it tear. Each row's note names its figures.

/// The right leg (docs/model.md §3.1, §4).
pub const RIGHT: LegTable = LegTable {
    side: Side::Right,
    rows: [
        prismatic(
            "body_align",
            H,
            H,
            metres(
                -0.05,
                0.05,
                "superior shift of the whole leg (set-up offset)",
                (
                    -0.1,
                    0.1,
                    "twice the default: a set-up offset, not a motion",
                ),
            ),
        ),
        revolute(
            "hip_flexion",
            0.0,
            None,
            H,
            H,
            1.0,
            degrees(
                (
                    -10.0,
                    120.0,
                    "-10 deg (extension) .. 120 deg; extension Kapandji 10-20 deg active, \
                     flexion AAOS 120 deg",
                ),
                (
                    -(9.0 + 10.0),
                    120.0 + 10.0,
                    "extension 9 deg (Roaas & Andersson) and flexion 120 deg (AAOS) + 10 deg",
                ),
            ),
        ),
        revolute(
            "hip_adduction",
            0.0,
            None,
            -H,
            H,
            1.0,
            degrees(
                (-45.0, 30.0, "-45 deg (abduction) .. 30 deg; AAOS norms"),
                (
                    -(39.0 + 10.0),
                    27.0 + 10.0,
                    "abduction 39 deg (Roaas & Andersson) and adduction 27 deg (Boone & \
                     Azen) + 10 deg",
                ),
            ),
        ),
        revolute(
            "hip_rotation",
            0.0,
            Some(Segment::Femur),
            -H,
            H,
            -1.0,
            degrees(
                (
                    -40.0,
                    40.0,
                    "-40 deg (external) .. 40 deg (internal); Roaas & Andersson 34 +- 7, \
                     33 +- 8 deg",
                ),
                (
                    -(34.0 + 10.0),
                    33.0 + 10.0,
                    "external 34 deg and internal 33 deg (Roaas & Andersson) + 10 deg",
                ),
            ),
        ),
        revolute(
            "knee_flexion",
            0.0,
            None,
            -H,
            H,
            1.0,
            degrees(
                (
                    -5.0,
                    140.0,
                    "-5 deg (hyperextension) .. 140 deg; Kapandji 140 deg active with the \
                     hip flexed (120 deg with it extended, 160 deg passive); \
                     hyperextension Boone & Azen 1 +- 2 deg",
                ),
                (
                    -(1.0 + 5.0),
                    135.0 + 10.0,
                    "hyperextension 1 deg (Boone & Azen) + 5 deg (ligaments), inside \
                     AAOS's and Beighton's 10 deg; flexion 135 deg (AAOS) + 10 deg",
                ),
            ),
        ),
        prismatic(
            "knee_sliding",
            0.0,
            0.0,
            metres(
                -0.021,
                0.021,
                "anterior tibial translation; paper max 21 mm",
                (-0.03, 0.03, "the paper's 21 mm + 9 mm"),
            ),
        ),
        revolute(
            "knee_varus",
            0.0,
            None,
            H,
            0.0,
            1.0,
            degrees(
                (
                    -5.0,
                    5.0,
                    "+-5 deg; in-vivo laxity 2-4 deg near extension (Markolf et al. 1976), \
                     more in flexion",
                ),
                (
                    -(4.0 + 5.0),
                    4.0 + 5.0,
                    "laxity 4 deg (Markolf et al. 1976) + 5 deg (ligaments); fixed, \
                     though laxity depends on flexion",
                ),
            ),
        ),
        prismatic(
            "knee_medial",
            -H,
            H,
            metres(
                -0.002,
                0.002,
                "medial tibial translation; magnitude assumed",
                (-0.01, 0.01, "5 times the default; 1 cm"),
            ),
        ),
        prismatic(
            "knee_gap",
            0.0,
            0.0,
            metres(
                0.0,
                0.003,
                "distraction; magnitude approximate",
                (0.0, 0.01, "distraction only, at most 1 cm"),
            ),
        ),
        revolute(
            "knee_rotation",
            0.0,
            Some(Segment::Tibia),
            0.0,
            -H,
            -1.0,
            degrees(
                (
                    -35.0,
                    30.0,
                    "-35 deg (external) .. 30 deg (internal); Kapandji ~0 at full \
                     extension, 40 and 30 deg at 90 deg flexion",
                ),
                (
                    -(40.0 + 5.0),
                    30.0 + 5.0,
                    "40 and 30 deg at 90 deg flexion (Kapandji) + 5 deg (ligaments); \
                     fixed, though rotation depends on flexion",
                ),
            ),
        ),
    ],
};

/// The left leg: [`RIGHT`] through the mirror rule.
pub const LEFT: LegTable = RIGHT.mirrored();

impl LegTable {
    /// The table of `side`: [`RIGHT`] or [`LEFT`].
    pub const fn of(side: Side) -> &'static LegTable {
        match side {
            Side::Right => &RIGHT,
            Side::Left => &LEFT,
        }
    }

    /// The other side's table: `M·A(θ, d, a, α)·M = A(−θ, d, −a, α)` for every row. A
    /// revolute row's θ is `q0 + S·anat`, so its q0 and S change sign; a prismatic row's
    /// fixed θ does. Names and anatomical limits are the same on both sides.
    pub const fn mirrored(&self) -> LegTable {
        let mut rows = self.rows;
        let mut i = 0;
        while i < JOINT_COUNT {
            let r = &mut rows[i];
            r.a = -r.a;
            match r.kind {
                JointKind::Revolute => {
                    r.q0 = -r.q0;
                    r.sign = -r.sign;
                }
                JointKind::Prismatic => r.theta = -r.theta,
            }
            i += 1;
        }
        LegTable {
            side: match self.side {
                Side::Right => Side::Left,
                Side::Left => Side::Right,
            },
            rows,
        }
    }

    /// A vector in W of this side as the right leg's formulas see it: the identity for
    /// the right leg, the sagittal mirror (x → −x) for the left. The angle extraction
    /// (docs/model.md §6) is written for a right leg.
    #[inline]
    pub fn as_right(&self, v: Vector3<f64>) -> Vector3<f64> {
        match self.side {
            Side::Right => v,
            Side::Left => Vector3::new(-v.x, v.y, v.z),
        }
    }
}

/// The canonical joint names in DH order, from the table.
pub const fn names() -> [&'static str; JOINT_COUNT] {
    let mut out = [""; JOINT_COUNT];
    let mut i = 0;
    while i < JOINT_COUNT {
        out[i] = RIGHT.rows[i].name;
        i += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Anatomical;

    #[test]
    fn mirroring_twice_is_the_identity_and_keeps_names_and_limits() {
        assert_eq!(LEFT.mirrored(), RIGHT);
        for (r, l) in RIGHT.rows.iter().zip(LEFT.rows.iter()) {
            assert_eq!(
                (r.name, r.kind, r.limit, r.d, r.alpha),
                (l.name, l.kind, l.limit, l.d, l.alpha)
            );
        }
    }

    #[test]
    fn every_default_limit_lies_inside_its_bound_around_the_straight_leg() {
        for r in RIGHT.rows {
            let l = r.limit;
            let b = l.bound;
            assert!(
                b.lower <= l.lower && l.lower <= 0.0 && 0.0 <= l.upper && l.upper <= b.upper,
                "{}: default [{}, {}], bound [{}, {}]",
                r.name,
                l.lower,
                l.upper,
                b.lower,
                b.upper
            );
            // Narrower than a half turn either way: a rotational limit never reaches the
            // opposite pose.
            assert!(b.lower > -PI && b.upper < PI, "{}", r.name);
            assert!(!b.note.is_empty(), "{}", r.name);
        }
    }

    #[test]
    fn straight_leg_maps_to_q0_and_back_on_both_sides() {
        for t in [&RIGHT, &LEFT] {
            assert_eq!(t.to_dh(&Anatomical::STRAIGHT), t.straight());
            let anat = Anatomical([0.01, 0.2, -0.1, 0.3, 1.0, 0.004, 0.05, -0.001, 0.002, -0.2]);
            let back = t.to_anatomical(&t.to_dh(&anat));
            for i in 0..JOINT_COUNT {
                assert!((back.0[i] - anat.0[i]).abs() < 1e-15);
            }
        }
        // Hip internal rotation of +0.3 rad lowers the right leg's q4 from π/2 (S4 = −1)
        // and raises the left leg's from −π/2.
        let mut a = Anatomical::STRAIGHT;
        a.0[3] = 0.3;
        assert!((RIGHT.to_dh(&a).0[3] - (H - 0.3)).abs() < 1e-15);
        assert!((LEFT.to_dh(&a).0[3] - (-H + 0.3)).abs() < 1e-15);
    }
}
