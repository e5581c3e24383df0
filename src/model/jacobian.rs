//! Geometric Jacobians of the knee and foot points with respect to the ten DH variables.
//!
//! Rows 0–2 are the linear velocity of the point in W, rows 3–5 the angular velocity of
//! the frame in W (the convention of Pinocchio's `LOCAL_WORLD_ALIGNED` and of `k`).
//! Built from the frames of one FK pass: column i uses the axis z of frame i−1.

use nalgebra::{SMatrix, Vector3};

use super::dh::JointKind;
use super::joints::{DhVariables, ANATOMICAL_SIGN, JOINT_COUNT};
use super::leg::{Leg, LegFrames, Side, FOOT_FRAME, KNEE_FRAME};

/// 6 × 10: [linear; angular] per joint.
pub type Jacobian = SMatrix<f64, 6, JOINT_COUNT>;

impl Leg {
    /// Jacobian of the origin of frame `point_frame` (1…10), from precomputed frames.
    /// Joints beyond `point_frame` do not move it and get zero columns.
    pub fn jacobian_from_frames(&self, frames: &LegFrames, point_frame: usize) -> Jacobian {
        let mut j = Jacobian::zeros();
        let n = point_frame.min(JOINT_COUNT);
        let p = frames.frames[n].translation.vector;
        // The mirrored chain turns each revolute joint the other way about its z axis
        // (M·Rz(θ)·M = Rz(−θ)); prismatic joints still slide along +z.
        let revolute_sign = match self.side() {
            Side::Right => 1.0,
            Side::Left => -1.0,
        };
        for (i, link) in self.links().iter().enumerate().take(n) {
            let frame = &frames.frames[i];
            let z: Vector3<f64> = frame.rotation.matrix().column(2).into_owned();
            match link.kind {
                JointKind::Revolute => {
                    let axis = z * revolute_sign;
                    let v = axis.cross(&(p - frame.translation.vector));
                    j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
                    j.fixed_view_mut::<3, 1>(3, i).copy_from(&axis);
                }
                JointKind::Prismatic => {
                    j.fixed_view_mut::<3, 1>(0, i).copy_from(&z);
                }
            }
        }
        j
    }

    /// Jacobian of the foot (ankle centre, frame 10) with respect to the DH variables.
    pub fn foot_jacobian(&self, q: &DhVariables) -> Jacobian {
        let frames = self.frames(q);
        self.jacobian_from_frames(&frames, FOOT_FRAME)
    }

    /// Jacobian of the knee (condyle centre, frame 4) with respect to the DH variables.
    pub fn knee_jacobian(&self, q: &DhVariables) -> Jacobian {
        let frames = self.frames(q);
        self.jacobian_from_frames(&frames, KNEE_FRAME)
    }
}

/// The same Jacobian with respect to the anatomical values: `J_anat = J_dh · diag(S)`.
pub fn to_anatomical(j: &Jacobian) -> Jacobian {
    let mut out = *j;
    for (i, s) in ANATOMICAL_SIGN.iter().enumerate() {
        out.column_mut(i).scale_mut(*s);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::leg::Side;
    use nalgebra::Matrix3;
    use proptest::prelude::*;

    /// Central finite difference of FK: position by subtraction, orientation by the
    /// axial vector of (R(q+h) − R(q−h))·R(q)ᵀ / 2h.
    fn numeric(leg: &Leg, q: &DhVariables, frame: usize) -> Jacobian {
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
            let q = crate::model::Anatomical(anat).to_dh();
            for (analytic, frame) in [(leg.foot_jacobian(&q), FOOT_FRAME), (leg.knee_jacobian(&q), KNEE_FRAME)] {
                let fd = numeric(&leg, &q, frame);
                let err = (analytic - fd).abs().max();
                prop_assert!(err < 1e-7, "frame {} side {:?}: err {}", frame, side, err);
            }
        }
    }

    #[test]
    fn anatomical_jacobian_flips_hip_and_tibial_rotation_columns() {
        let leg = Leg::new(Side::Right, 0.453, 0.372).unwrap();
        let q =
            crate::model::Anatomical([0.0, 0.3, 0.1, 0.2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.1]).to_dh();
        let j = leg.foot_jacobian(&q);
        let ja = to_anatomical(&j);
        assert_eq!(ja.column(3), -j.column(3));
        assert_eq!(ja.column(9), -j.column(9));
        assert_eq!(ja.column(4), j.column(4));
    }
}
