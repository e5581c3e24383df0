//! The leg as the 10-link DH chain of docs/model.md §3: one immutable [`Leg`] per patient,
//! built from its side's table (src/model/table.rs), and forward kinematics into a
//! reusable [`LegFrames`] so a 1 kHz caller allocates nothing.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Vector3};

use super::dh::DhLink;
use super::joints::{Anatomical, DhVariables, JOINT_COUNT};
use super::table::{LegTable, Segment, Side};

/// A DH frame of the chain: 0 (W) … 10 (the foot). Only in range by construction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame(usize);

impl Frame {
    /// Frame `n`, or `None` past the foot (n > 10).
    pub const fn new(n: usize) -> Option<Frame> {
        if n <= JOINT_COUNT {
            Some(Frame(n))
        } else {
            None
        }
    }

    /// The frame's number, 0 (W) … 10 (foot).
    pub const fn index(self) -> usize {
        self.0
    }
}

/// The frames of the points of interest (docs/model.md §5). The knee (femoral condyle
/// center): origin of DH frame 4.
pub const KNEE_FRAME: Frame = Frame(4);
/// The tibia top: origin of DH frame 9.
pub const TIBIA_TOP_FRAME: Frame = Frame(9);
/// The foot (ankle center): DH frame 10.
pub const FOOT_FRAME: Frame = Frame(JOINT_COUNT);

#[derive(Debug, thiserror::Error, PartialEq)]
/// A leg that cannot be built.
pub enum LegError {
    /// A segment length is zero, negative or not finite.
    #[error("{name} must be a positive, finite length in metres, got {value}")]
    InvalidLength {
        /// `femur_length` or `tibia_length`.
        name: &'static str,
        /// The value given, m.
        value: f64,
    },
}

/// A patient's leg: its side's table with the CT segment lengths, as DH links.
#[derive(Debug, Clone, PartialEq)]
pub struct Leg {
    table: &'static LegTable,
    femur_length: f64,
    tibia_length: f64,
    links: [DhLink; JOINT_COUNT],
}

/// The pose in W of every DH frame 0…10 (frame 0 is W itself).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegFrames {
    /// `frames[i]` is the pose of DH frame i in W (metres, rotation matrices).
    pub frames: [IsometryMatrix3<f64>; JOINT_COUNT + 1],
}

impl Default for LegFrames {
    fn default() -> Self {
        Self {
            frames: [IsometryMatrix3::identity(); JOINT_COUNT + 1],
        }
    }
}

impl LegFrames {
    /// The pose of `frame` in W.
    pub fn get(&self, frame: Frame) -> &IsometryMatrix3<f64> {
        &self.frames[frame.0]
    }

    /// The knee (femoral condyle center, origin of frame 4) in W, m.
    pub fn knee(&self) -> Vector3<f64> {
        self.get(KNEE_FRAME).translation.vector
    }

    /// The tibia top (origin of frame 9) in W, m.
    pub fn tibia_top(&self) -> Vector3<f64> {
        self.get(TIBIA_TOP_FRAME).translation.vector
    }

    /// The pose of the foot (ankle center, frame 10) in W.
    pub fn foot(&self) -> &IsometryMatrix3<f64> {
        self.get(FOOT_FRAME)
    }
}

/// The pose of W (hip center, x lateral-right, y anterior, z superior) in the REP 103
/// pelvis frame (x anterior, y left, z up): `pelvis_from_w = Rz(−π/2)`, the same for both
/// sides because W keeps its physical axes and the left leg is mirrored inside it.
pub fn pelvis_from_w() -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(
        Translation3::identity(),
        Rotation3::from_axis_angle(&Vector3::z_axis(), -FRAC_PI_2),
    )
}

#[cfg(test)]
thread_local! {
    /// Legs built on this thread, for the tests that a parameter set builds one.
    pub(crate) static BUILDS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

impl Leg {
    /// The DH links of `side`'s table (docs/model.md §3.1) with the CT lengths (L4 femur,
    /// L10 tibia).
    pub fn new(side: Side, femur_length: f64, tibia_length: f64) -> Result<Self, LegError> {
        Self::from_table(LegTable::of(side), femur_length, tibia_length)
    }

    /// The links of any table, e.g. a modified one in a test.
    pub fn from_table(
        table: &'static LegTable,
        femur_length: f64,
        tibia_length: f64,
    ) -> Result<Self, LegError> {
        for (name, value) in [
            ("femur_length", femur_length),
            ("tibia_length", tibia_length),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(LegError::InvalidLength { name, value });
            }
        }
        #[cfg(test)]
        BUILDS.with(|b| b.set(b.get() + 1));
        let links = table.rows.map(|r| {
            let d = r.d
                + match r.segment {
                    Some(Segment::Femur) => femur_length,
                    Some(Segment::Tibia) => tibia_length,
                    None => 0.0,
                };
            DhLink::new(r.kind, r.theta, d, r.a, r.alpha)
        });
        Ok(Self {
            table,
            femur_length,
            tibia_length,
            links,
        })
    }

    /// Which leg this is.
    pub fn side(&self) -> Side {
        self.table.side
    }

    /// The side's DH table the links were built from.
    pub fn table(&self) -> &'static LegTable {
        self.table
    }

    /// L4, the femur length (hip center → femoral condyle center), m.
    pub fn femur_length(&self) -> f64 {
        self.femur_length
    }

    /// L10, the tibia length (tibia top → ankle center), m.
    pub fn tibia_length(&self) -> f64 {
        self.tibia_length
    }

    /// The DH links of this side, segment lengths filled in.
    pub fn links(&self) -> &[DhLink; JOINT_COUNT] {
        &self.links
    }

    /// `q = q0 + S ⊙ anat` of this side.
    #[inline]
    pub fn to_dh(&self, anat: &Anatomical) -> DhVariables {
        self.table.to_dh(anat)
    }

    /// `anat = S ⊙ (q − q0)` of this side.
    #[inline]
    pub fn to_anatomical(&self, q: &DhVariables) -> Anatomical {
        self.table.to_anatomical(q)
    }

    /// Every frame 0…10 in W for DH variables `q`, written into `out`.
    ///
    /// The straight leg hangs along −z of W, which is also −z of the REP 103 `pelvis`
    /// frame; 30° of hip flexion alone swings the foot forward to
    /// (L4 + L10)·(sin 30°, 0, −cos 30°) in `pelvis` (`docs/model.md` §1 and §5):
    ///
    /// ```
    /// use leg_dh::model::{pelvis_from_w, Anatomical, Joint, Leg, LegFrames, Side};
    /// use nalgebra::{Matrix3, Point3, Vector3};
    ///
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let (l4, l10) = (0.453, 0.372);
    /// let leg = Leg::new(Side::Right, l4, l10)?;
    /// let mut frames = LegFrames::default();
    /// let in_pelvis = |p: Vector3<f64>| pelvis_from_w().transform_point(&Point3::from(p)).coords;
    ///
    /// leg.forward_kinematics(&leg.to_dh(&Anatomical::STRAIGHT), &mut frames);
    /// let foot = in_pelvis(frames.foot().translation.vector);
    /// assert!((foot - Vector3::new(0.0, 0.0, -(l4 + l10))).norm() < 1e-15);
    /// assert!((frames.knee() - Vector3::new(0.0, 0.0, -l4)).norm() < 1e-15);
    /// // The foot frame's rotation at the straight leg is diag(1, −1, −1) in W.
    /// let expected = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    /// assert!((frames.foot().rotation.matrix() - expected).abs().max() < 1e-15);
    ///
    /// let mut flexed = Anatomical::STRAIGHT;
    /// flexed.set(Joint::HipFlexion, 30f64.to_radians());
    /// leg.forward_kinematics(&leg.to_dh(&flexed), &mut frames);
    /// let foot = in_pelvis(frames.foot().translation.vector);
    /// // 0.825 m · sin 30° = 0.4125 m anterior (+x of pelvis), 0.825 m · cos 30° down.
    /// assert!((foot - Vector3::new(0.4125, 0.0, -0.825 * 30f64.to_radians().cos())).norm() < 1e-12);
    /// // The knee, in W (y anterior): (0, 0.453 · sin 30°, −0.453 · cos 30°).
    /// assert!((frames.knee() - Vector3::new(0.0, 0.2265, -0.453 * 0.75f64.sqrt())).norm() < 1e-12);
    /// # Ok(())
    /// # }
    /// ```
    pub fn forward_kinematics(&self, q: &DhVariables, out: &mut LegFrames) {
        let mut t = IsometryMatrix3::identity();
        out.frames[0] = t;
        let trig: [(f64, f64, f64); JOINT_COUNT] =
            std::array::from_fn(|i| self.links[i].sin_cos_d(q.0[i]));
        for (i, link) in self.links.iter().enumerate() {
            t = link.post_multiply_with(&t, trig[i]);
            out.frames[i + 1] = t;
        }
    }

    /// Convenience wrapper returning fresh frames (on the stack).
    pub fn frames(&self, q: &DhVariables) -> LegFrames {
        let mut out = LegFrames::default();
        self.forward_kinematics(q, &mut out);
        out
    }

    /// Pose of `frame` in W, multiplying only the links up to it.
    pub fn frame(&self, q: &DhVariables, frame: Frame) -> IsometryMatrix3<f64> {
        match frame {
            KNEE_FRAME => self.product::<{ KNEE_FRAME.index() }>(q),
            FOOT_FRAME => self.product::<{ FOOT_FRAME.index() }>(q),
            Frame(n) => {
                let mut t = IsometryMatrix3::identity();
                for (i, link) in self.links.iter().enumerate().take(n) {
                    t = link.post_multiply(&t, q.0[i]);
                }
                t
            }
        }
    }

    /// `A_1·…·A_N` with a compile-time length, so the loop unrolls: the trigonometry
    /// first, then the product chain.
    #[inline]
    fn product<const N: usize>(&self, q: &DhVariables) -> IsometryMatrix3<f64> {
        let trig: [(f64, f64, f64); N] = std::array::from_fn(|i| self.links[i].sin_cos_d(q.0[i]));
        let mut t = IsometryMatrix3::identity();
        for (link, trig) in self.links.iter().zip(trig) {
            t = link.post_multiply_with(&t, trig);
        }
        t
    }

    /// Pose of the foot (ankle center, DH frame 10) in W.
    pub fn foot_pose(&self, q: &DhVariables) -> IsometryMatrix3<f64> {
        self.frame(q, FOOT_FRAME)
    }

    /// Knee (femoral condyle center, origin of frame 4) in W; depends on q1–q4 only.
    pub fn knee_position(&self, q: &DhVariables) -> Vector3<f64> {
        self.frame(q, KNEE_FRAME).translation.vector
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::dh::{rot_x, rot_z};
    use crate::model::joints::Joint;
    use nalgebra::Matrix3;
    use proptest::prelude::*;

    const L4: f64 = 0.453;
    const L10: f64 = 0.372;

    fn right() -> Leg {
        Leg::new(Side::Right, L4, L10).unwrap()
    }

    fn rot_y(angle: f64) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::y_axis(), angle)
    }

    #[test]
    fn straight_leg_hand_values() {
        let f = right().frames(&right().table().straight());
        assert!((f.knee() - Vector3::new(0.0, 0.0, -L4)).norm() < 1e-15);
        assert!((f.tibia_top() - Vector3::new(0.0, 0.0, -L4)).norm() < 1e-15);
        assert!((f.foot().translation.vector - Vector3::new(0.0, 0.0, -(L4 + L10))).norm() < 1e-15);
        let expected = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
        assert!((f.foot().rotation.matrix() - expected).abs().max() < 1e-15);
    }

    #[test]
    fn left_straight_leg_is_the_same_and_foot_rotation_mirrors() {
        let left = Leg::new(Side::Left, L4, L10).unwrap();
        let f = left.frames(&left.table().straight());
        assert!((f.foot().translation.vector - Vector3::new(0.0, 0.0, -(L4 + L10))).norm() < 1e-15);
        let expected = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
        assert!((f.foot().rotation.matrix() - expected).abs().max() < 1e-15);
    }

    #[test]
    fn rejects_non_positive_or_non_finite_lengths() {
        for (l4, l10, name) in [
            (0.0, L10, "femur_length"),
            (-0.4, L10, "femur_length"),
            (f64::NAN, L10, "femur_length"),
            (L4, 0.0, "tibia_length"),
            (L4, f64::INFINITY, "tibia_length"),
        ] {
            let err = Leg::new(Side::Right, l4, l10).unwrap_err();
            assert!(
                matches!(err, LegError::InvalidLength { name: n, .. } if n == name),
                "{err}"
            );
            assert!(err.to_string().contains(name));
        }
    }

    /// The closed forms of docs/model.md §5, right leg, knee translations zero.
    fn closed_form(q: &[f64; JOINT_COUNT]) -> (Vector3<f64>, Vector3<f64>) {
        let theta = q[1] - FRAC_PI_2;
        let psi = q[2] - FRAC_PI_2;
        let gamma = FRAC_PI_2 - q[3];
        let kappa = q[4] - FRAC_PI_2;
        let beta = q[6];
        let knee = Vector3::new(
            -L4 * psi.sin(),
            L4 * theta.sin() * psi.cos(),
            q[0] - L4 * theta.cos() * psi.cos(),
        );
        let shank = Vector3::new(
            -beta.sin(),
            -kappa.sin() * beta.cos(),
            -kappa.cos() * beta.cos(),
        );
        let foot = Vector3::new(0.0, 0.0, q[0])
            + rot_x(theta)
                * rot_y(psi)
                * rot_z(gamma)
                * (Vector3::new(0.0, 0.0, -L4) + L10 * shank);
        (knee, foot)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        #[test]
        fn fk_matches_spec_closed_forms(
            q1 in -0.05f64..0.05, q2 in -1.0f64..3.5, q3 in 0.5f64..2.5, q4 in 0.5f64..2.5,
            q5 in 1.4f64..4.2, q7 in -0.3f64..0.3, q10 in -2.5f64..-0.5,
        ) {
            let q = [q1, q2, q3, q4, q5, 0.0, q7, 0.0, 0.0, q10];
            let (knee, foot) = closed_form(&q);
            let f = right().frames(&DhVariables(q));
            prop_assert!((f.knee() - knee).norm() < 1e-12);
            prop_assert!((f.foot().translation.vector - foot).norm() < 1e-12);
            prop_assert!((right().knee_position(&DhVariables(q)) - knee).norm() < 1e-15);
        }

        #[test]
        fn left_leg_is_the_mirror_of_the_right(
            a in proptest::array::uniform10(-0.5f64..0.5)
        ) {
            // Each side through its own table: the left one is derived by the mirror
            // rule, and checked here against the mirror M·T·M of the right leg's frames.
            let left = Leg::new(Side::Left, L4, L10).unwrap();
            let r = right().frames(&right().to_dh(&Anatomical(a)));
            let l = left.frames(&left.to_dh(&Anatomical(a)));
            for i in 0..=JOINT_COUNT {
                let m = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0));
                let expect_r = m * r.frames[i].rotation.matrix() * m;
                let expect_p = m * r.frames[i].translation.vector;
                prop_assert!((l.frames[i].rotation.matrix() - expect_r).abs().max() < 1e-15);
                prop_assert!((l.frames[i].translation.vector - expect_p).norm() < 1e-15);
                prop_assert!((l.frames[i].rotation.matrix().determinant() - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn foot_pose_and_frames_agree() {
        let a = Anatomical([0.01, 0.4, 0.1, -0.2, 1.2, 0.01, 0.05, 0.001, 0.002, 0.3]);
        for side in [Side::Right, Side::Left] {
            let leg = Leg::new(side, L4, L10).unwrap();
            let q = leg.to_dh(&a);
            let f = leg.frames(&q);
            let d = (leg.foot_pose(&q).to_homogeneous() - f.foot().to_homogeneous())
                .abs()
                .max();
            assert!(d < 1e-15);
        }
    }

    #[test]
    fn knee_depends_on_hip_joints_only() {
        let a = Anatomical([0.01, 0.4, 0.1, -0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let mut b = a;
        for j in &Joint::ALL[4..] {
            b.set(*j, 0.01);
        }
        let leg = right();
        assert!(
            (leg.knee_position(&leg.to_dh(&a)) - leg.knee_position(&leg.to_dh(&b))).norm() < 1e-15
        );
    }
}
