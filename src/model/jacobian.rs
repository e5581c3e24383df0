//! Geometric Jacobians of the knee and foot points with respect to the ten DH variables.
//!
//! Rows 0–2 are the linear velocity of the point in W, rows 3–5 the angular velocity of
//! the frame in W (the convention of Pinocchio's `LOCAL_WORLD_ALIGNED` and of `k`).
//! Built from the frames of one FK pass: column i uses the axis z of frame i−1.

use nalgebra::{SMatrix, Vector3};

use super::dh::JointKind;
use super::joints::{DhVariables, JOINT_COUNT};
use super::leg::{Frame, Leg, LegFrames, FOOT_FRAME, KNEE_FRAME};

/// 6 × 10: [linear; angular] per joint.
pub type Jacobian = SMatrix<f64, 6, JOINT_COUNT>;

impl Leg {
    /// Jacobian of the origin of `point` with respect to this side's DH variables, from
    /// precomputed frames. Joints beyond `point` do not move it and get zero columns.
    pub fn jacobian_from_frames(&self, frames: &LegFrames, point: Frame) -> Jacobian {
        let mut j = Jacobian::zeros();
        let n = point.index();
        let p = frames.frames[n].translation.vector;
        for (i, link) in self.links().iter().enumerate().take(n) {
            let frame = &frames.frames[i];
            let z: Vector3<f64> = frame.rotation.matrix().column(2).into_owned();
            match link.kind {
                JointKind::Revolute => {
                    let v = z.cross(&(p - frame.translation.vector));
                    j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
                    j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
                }
                JointKind::Prismatic => {
                    j.fixed_view_mut::<3, 1>(0, i).copy_from(&z);
                }
            }
        }
        j
    }

    /// Jacobian of the foot (ankle center, frame 10) with respect to the DH variables.
    ///
    /// Its linear rows are the derivative of the foot position, so each column matches a
    /// central finite difference of forward kinematics; at the straight leg the hip-flexion
    /// column is (0, L4 + L10, 0): the foot swings anteriorly (+y of W) at the leg's length.
    ///
    /// ```
    /// use leg_dh::model::{Anatomical, Leg, Side, JOINT_COUNT};
    /// use nalgebra::Vector3;
    ///
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let leg = Leg::new(Side::Right, 0.453, 0.372)?;
    /// let straight = leg.to_dh(&Anatomical::STRAIGHT);
    /// let j = leg.foot_jacobian(&straight);
    /// assert!((j.fixed_view::<3, 1>(0, 1) - Vector3::new(0.0, 0.825, 0.0)).norm() < 1e-12);
    /// // Body alignment slides the whole leg along z of W.
    /// assert!((j.fixed_view::<3, 1>(0, 0) - Vector3::z()).norm() < 1e-12);
    ///
    /// let q = leg.to_dh(&Anatomical([0.01, 0.4, 0.1, -0.2, 1.1, 0.005, 0.05, 0.001, 0.002, 0.3]));
    /// let j = leg.foot_jacobian(&q);
    /// let h = 1e-6;
    /// for i in 0..JOINT_COUNT {
    ///     let (mut plus, mut minus) = (q, q);
    ///     plus.0[i] += h;
    ///     minus.0[i] -= h;
    ///     let fd = (leg.foot_pose(&plus).translation.vector
    ///         - leg.foot_pose(&minus).translation.vector)
    ///         / (2.0 * h);
    ///     assert!((j.fixed_view::<3, 1>(0, i) - fd).norm() < 1e-8, "column {i}");
    /// }
    /// # Ok(())
    /// # }
    /// ```
    pub fn foot_jacobian(&self, q: &DhVariables) -> Jacobian {
        let frames = self.frames(q);
        self.jacobian_from_frames(&frames, FOOT_FRAME)
    }

    /// Jacobian of the knee (condyle center, frame 4) with respect to the DH variables.
    pub fn knee_jacobian(&self, q: &DhVariables) -> Jacobian {
        let frames = self.frames(q);
        self.jacobian_from_frames(&frames, KNEE_FRAME)
    }

    /// The same Jacobian with respect to the anatomical values: `J_anat = J_dh · diag(S)`
    /// with this side's signs S.
    pub fn to_anatomical_jacobian(&self, j: &Jacobian) -> Jacobian {
        let mut out = *j;
        for (i, row) in self.table().rows.iter().enumerate() {
            out.column_mut(i).scale_mut(row.sign);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Side;
    use nalgebra::Matrix3;
    use proptest::prelude::*;

    /// Central finite difference of FK: position by subtraction, orientation by the
    /// axial vector of (R(q+h) − R(q−h))·R(q)ᵀ / 2h.
    fn numeric(leg: &Leg, q: &DhVariables, frame: Frame) -> Jacobian {
        let h = 1e-6;
        let mut j = Jacobian::zeros();
        let r0: Matrix3<f64> = *leg.frame(q, frame).rotation.matrix();
        for i in 0..JOINT_COUNT {
            let (mut qp, mut qm) = (*q, *q);
            qp.0[i] += h;
            qm.0[i] -= h;
            let tp = leg.frame(&qp, frame);
            let tm = leg.frame(&qm, frame);
            let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            let w = (tp.rotation.matrix() - tm.rotation.matrix()) / (2.0 * h) * r0.transpose();
            let omega = Vector3::new(
                w[(2, 1)] - w[(1, 2)],
                w[(0, 2)] - w[(2, 0)],
                w[(1, 0)] - w[(0, 1)],
            ) / 2.0;
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&omega);
        }
        j
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(500))]
        #[test]
        fn jacobian_matches_central_finite_difference(
            a in proptest::array::uniform10(-1.5f64..1.5), left in any::<bool>()
        ) {
            let side = if left { Side::Left } else { Side::Right };
            let leg = Leg::new(side, 0.453, 0.372).unwrap();
            let mut anat = a;
            for i in [0, 5, 7, 8] { anat[i] *= 0.03; } // translations in metres
            let q = leg.to_dh(&crate::model::Anatomical(anat));
            for (analytic, frame) in [(leg.foot_jacobian(&q), FOOT_FRAME), (leg.knee_jacobian(&q), KNEE_FRAME)] {
                let fd = numeric(&leg, &q, frame);
                let err = (analytic - fd).abs().max();
                prop_assert!(err < 1e-7, "frame {:?} side {:?}: err {}", frame, side, err);
            }
        }
    }

    #[test]
    fn anatomical_jacobian_flips_hip_and_tibial_rotation_columns() {
        let leg = Leg::new(Side::Right, 0.453, 0.372).unwrap();
        let q = leg.to_dh(&crate::model::Anatomical([
            0.0, 0.3, 0.1, 0.2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.1,
        ]));
        let j = leg.foot_jacobian(&q);
        let ja = leg.to_anatomical_jacobian(&j);
        assert_eq!(ja.column(3), -j.column(3));
        assert_eq!(ja.column(9), -j.column(9));
        assert_eq!(ja.column(4), j.column(4));
    }

    /// The anatomical Jacobian of the left leg is the mirror of the right one's: the same
    /// anatomical motion moves the foot the mirrored way (M = diag(−1, 1, 1); angular
    /// velocity is a pseudovector, so it mirrors as −M·ω).
    #[test]
    fn anatomical_jacobians_of_the_two_sides_are_mirror_images() {
        let a =
            crate::model::Anatomical([0.01, 0.3, 0.1, 0.2, 1.0, 0.004, 0.05, 0.001, 0.002, 0.1]);
        let right = Leg::new(Side::Right, 0.453, 0.372).unwrap();
        let left = Leg::new(Side::Left, 0.453, 0.372).unwrap();
        let jr = right.to_anatomical_jacobian(&right.foot_jacobian(&right.to_dh(&a)));
        let jl = left.to_anatomical_jacobian(&left.foot_jacobian(&left.to_dh(&a)));
        let m = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0));
        for i in 0..JOINT_COUNT {
            let v = m * jr.fixed_view::<3, 1>(0, i);
            let w = -(m * jr.fixed_view::<3, 1>(3, i));
            assert!(
                (jl.fixed_view::<3, 1>(0, i) - v).norm() < 1e-14,
                "column {i}"
            );
            assert!(
                (jl.fixed_view::<3, 1>(3, i) - w).norm() < 1e-14,
                "column {i}"
            );
        }
    }
}
