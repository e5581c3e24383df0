//! Hip center by SCoRE (Ehrig et al. 2006, "A survey of formal methods for determining
//! the center of rotation of ball joints"): the point fixed in both the pelvis and the
//! femur rigid bodies, by linear least squares over the two bodies' poses.
//!
//! Each sample is taken in the pelvis body's frame: `R = R_pᵀ R_f` and
//! `t = R_pᵀ (t_f − t_p)`, the femur's pose relative to the pelvis. The residual
//! `R_p c_p + t_p − (R_f c_f + t_f)` rotated by `R_pᵀ` keeps its length and becomes
//! `c_p − R c_f − t`, so the whole problem lives in a handful of sums: `Σ R`, `Σ t`,
//! `Σ Rᵀ t`, `Σ |t|²` and the count. The normal matrix is `[[n I, −Σ R], [−Σ Rᵀ, n I]]`.
//!
//! Conditioning: `t` is a difference of positions, so where the tracker's origin lies
//! (1–2 m away) never enters. What is left is the size of `t` against the residual: the
//! RMS residual comes from the accumulated quadratic form `Σ|b|² − 2xᵀAᵀb + xᵀAᵀAx`,
//! whose terms cancel to the residual's size. Accumulating `b = t − t₀` (relative to the
//! first sample's femur position, i.e. solving for `c_p − t₀`) makes `|b|` the distance
//! the femur body travelled rather than its distance from the pelvis body, which keeps
//! the cancellation floor near `√ε·|b|` ≈ 1e-9 m.

use std::cmp::Ordering;

use nalgebra::{Matrix3, Matrix6, SymmetricEigen, Vector3, Vector6};

use super::CalibrationError;
use crate::measure::RigidPose;

/// What [`HipCenter::estimate`] demands of the motion before it answers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HipCriteria {
    /// Fewest pose pairs [`HipCenter::estimate`] answers from (at least 3 in any case).
    pub min_samples: u64,
    /// Largest femur rotation relative to the pelvis from the first sample's (rad).
    pub min_range: f64,
    /// Smallest ratio of the normal matrix's smallest to largest eigenvalue. For small
    /// motions it is about `(s₂² + s₃²)/4`, `s₂`, `s₃` the RMS rotations about the second
    /// and third principal axes (rad, [`HipEstimate::rotation_spread`]): the default 1e-4
    /// asks for about 1.1° of motion off the main axis.
    pub min_condition: f64,
    /// RMS distance between the two bodies' estimates of the center (m): above it the
    /// poses do not describe a ball joint between these bodies.
    pub max_rms_residual: f64,
    /// Standard error of the center in the pelvis frame along its worst direction (m),
    /// from the residual and the normal matrix.
    pub max_std_error: f64,
}

impl Default for HipCriteria {
    fn default() -> Self {
        Self {
            min_samples: 30,
            min_range: 15f64.to_radians(),
            min_condition: 1e-4,
            max_rms_residual: 3e-3,
            max_std_error: 0.25e-3,
        }
    }
}

/// A hip center the motion determined, and how well.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HipEstimate {
    /// The center in the pelvis body's frame (m): `calibration.pelvis.hip_center`.
    pub in_pelvis: Vector3<f64>,
    /// The center in the femur body's frame (m).
    pub in_femur: Vector3<f64>,
    /// RMS over samples of the distance between the two bodies' points (m).
    pub rms_residual: f64,
    /// Largest femur rotation relative to the pelvis from the first sample's (rad).
    pub range_of_motion: f64,
    /// RMS rotation about the three principal axes of the motion, largest first (rad):
    /// how many independent axes were exercised.
    pub rotation_spread: [f64; 3],
    /// Smallest over largest eigenvalue of the normal matrix.
    pub condition: f64,
    /// Standard error of `in_pelvis` along its worst direction (m).
    pub std_error: f64,
    /// Pose pairs the estimate is from.
    pub samples: u64,
}

/// SCoRE accumulator: constant size, O(1) per sample, no allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct HipCenter {
    criteria: HipCriteria,
    samples: u64,
    rejected: u64,
    /// The first sample's relative pose: reference for the motion and the translations.
    r0: Matrix3<f64>,
    t0: Vector3<f64>,
    sum_r: Matrix3<f64>,
    sum_b: Vector3<f64>,
    sum_rtb: Vector3<f64>,
    sum_bb: f64,
    max_angle: f64,
    sum_w: Vector3<f64>,
    sum_ww: Matrix3<f64>,
}

impl Default for HipCenter {
    fn default() -> Self {
        Self::new()
    }
}

impl HipCenter {
    /// An empty accumulator with the default [`HipCriteria`].
    pub fn new() -> Self {
        Self::with_criteria(HipCriteria::default())
    }

    /// An empty accumulator with `criteria`.
    pub fn with_criteria(criteria: HipCriteria) -> Self {
        Self {
            criteria,
            samples: 0,
            rejected: 0,
            r0: Matrix3::identity(),
            t0: Vector3::zeros(),
            sum_r: Matrix3::zeros(),
            sum_b: Vector3::zeros(),
            sum_rtb: Vector3::zeros(),
            sum_bb: 0.0,
            max_angle: 0.0,
            sum_w: Vector3::zeros(),
            sum_ww: Matrix3::zeros(),
        }
    }

    /// What [`estimate`](Self::estimate) demands.
    pub fn criteria(&self) -> &HipCriteria {
        &self.criteria
    }

    /// Forgets every sample; the criteria stay.
    pub fn reset(&mut self) {
        *self = Self::with_criteria(self.criteria);
    }

    /// Adds one pair of simultaneous poses in one tracking frame. A pair with a
    /// non-finite value is ignored and counted in [`Self::rejected`]: one would poison
    /// the sums for good.
    pub fn update(&mut self, pelvis: &RigidPose, femur: &RigidPose) {
        let r = pelvis.rotation.tr_mul(&femur.rotation);
        let t = pelvis.rotation.tr_mul(&(femur.position - pelvis.position));
        if !(r.iter().all(|v| v.is_finite()) && t.iter().all(|v| v.is_finite())) {
            self.rejected += 1;
            return;
        }
        if self.samples == 0 {
            self.r0 = r;
            self.t0 = t;
        }
        let b = t - self.t0;
        self.sum_r += r;
        self.sum_b += b;
        self.sum_rtb += r.tr_mul(&b);
        self.sum_bb += b.norm_squared();
        let (angle, w) = rotation_vector(&self.r0.tr_mul(&r));
        self.max_angle = self.max_angle.max(angle);
        self.sum_w += w;
        self.sum_ww += w * w.transpose();
        self.samples += 1;
    }

    /// Pose pairs accumulated (non-finite ones excluded).
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Pairs ignored for a non-finite value.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Largest femur rotation relative to the pelvis from the first sample's (rad).
    pub fn range_of_motion(&self) -> f64 {
        self.max_angle
    }

    /// RMS rotation about the motion's three principal axes, largest first (rad): the
    /// spread of the rotation vectors from the first sample's, about their mean.
    pub fn rotation_spread(&self) -> [f64; 3] {
        if self.samples == 0 {
            return [0.0; 3];
        }
        let n = self.samples as f64;
        let mean = self.sum_w / n;
        let cov = self.sum_ww / n - mean * mean.transpose();
        let mut ev: [f64; 3] = SymmetricEigen::new(cov).eigenvalues.into();
        ev.sort_by(|a, b| b.total_cmp(a));
        ev.map(|v| v.max(0.0).sqrt())
    }

    /// The center, or why the motion does not determine it. Checks in order: sample
    /// count, range of motion, conditioning (more than one axis), residual, standard
    /// error; the first that fails is the answer.
    pub fn estimate(&self) -> Result<HipEstimate, CalibrationError> {
        let c = &self.criteria;
        // Three samples at least: 3n equations against 6 unknowns, and a residual.
        let need = c.min_samples.max(3);
        if self.samples < need {
            return Err(CalibrationError::TooFewSamples {
                got: self.samples,
                need,
            });
        }
        if short_of(self.max_angle, c.min_range) {
            return Err(CalibrationError::HipRange {
                moved: self.max_angle,
                need: c.min_range,
            });
        }
        // Normal equations divided by n, so their entries are O(1).
        let n = self.samples as f64;
        let mean_r = self.sum_r / n;
        let mut h = Matrix6::identity();
        h.fixed_view_mut::<3, 3>(0, 3).copy_from(&-mean_r);
        h.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&-mean_r.transpose());
        let mut g = Vector6::zeros();
        g.fixed_rows_mut::<3>(0).copy_from(&(self.sum_b / n));
        g.fixed_rows_mut::<3>(3).copy_from(&(-self.sum_rtb / n));

        let eig = SymmetricEigen::new(h);
        let lo = eig.eigenvalues.min();
        let hi = eig.eigenvalues.max();
        let condition = lo / hi;
        if short_of(condition, c.min_condition) {
            return Err(CalibrationError::SingleAxis {
                second_axis: self.rotation_spread()[1],
                condition,
                need: c.min_condition,
            });
        }
        let inv = eig.eigenvectors
            * Matrix6::from_diagonal(&eig.eigenvalues.map(|l| 1.0 / l))
            * eig.eigenvectors.transpose();
        let x = inv * g;
        let ssr = (self.sum_bb - n * (2.0 * x.dot(&g) - x.dot(&(h * x)))).max(0.0);
        let rms_residual = (ssr / n).sqrt();
        if exceeds(rms_residual, c.max_rms_residual) {
            return Err(CalibrationError::Residual {
                rms: rms_residual,
                max: c.max_rms_residual,
            });
        }
        // Covariance σ̂²·(AᵀA)⁻¹ = σ̂²/n · inv, σ̂² over 3n − 6 degrees of freedom.
        let sigma2 = ssr / (3.0 * n - 6.0);
        let pelvis_block: Matrix3<f64> = inv.fixed_view::<3, 3>(0, 0).into_owned();
        let worst = SymmetricEigen::new(pelvis_block).eigenvalues.max();
        let std_error = (sigma2 / n * worst).max(0.0).sqrt();
        if exceeds(std_error, c.max_std_error) {
            return Err(CalibrationError::PoorlyDetermined {
                std_error,
                max: c.max_std_error,
            });
        }
        let in_pelvis = self.t0 + x.fixed_rows::<3>(0);
        let in_femur = x.fixed_rows::<3>(3).into_owned();
        Ok(HipEstimate {
            in_pelvis,
            in_femur,
            rms_residual,
            range_of_motion: self.max_angle,
            rotation_spread: self.rotation_spread(),
            condition,
            std_error,
            samples: self.samples,
        })
    }
}

/// `value < need`, or either is NaN: a NaN figure or criterion refuses, never passes.
fn short_of(value: f64, need: f64) -> bool {
    !matches!(
        value.partial_cmp(&need),
        Some(Ordering::Greater | Ordering::Equal)
    )
}

/// `value > max`, or either is NaN.
fn exceeds(value: f64, max: f64) -> bool {
    !matches!(
        value.partial_cmp(&max),
        Some(Ordering::Less | Ordering::Equal)
    )
}

/// Angle (rad, in [0, π]) and rotation vector of a rotation matrix. The angle comes from
/// `atan2(sin, cos)`, accurate at every angle (an `acos` of the trace loses half the
/// digits near 0 and can see a cosine above 1). The axis, from the skew part, fades
/// near π; a hip never turns that far.
fn rotation_vector(m: &Matrix3<f64>) -> (f64, Vector3<f64>) {
    let v = 0.5
        * Vector3::new(
            m[(2, 1)] - m[(1, 2)],
            m[(0, 2)] - m[(2, 0)],
            m[(1, 0)] - m[(0, 1)],
        );
    let sin = v.norm();
    let cos = 0.5 * (m.trace() - 1.0);
    let angle = sin.atan2(cos);
    if sin > 0.0 {
        (angle, v * (angle / sin))
    } else {
        (angle, Vector3::zeros())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn rotation_vector_matches_axis_angle() {
        let w = Vector3::new(0.3, -0.2, 0.5);
        let (angle, got) = rotation_vector(Rotation3::new(w).matrix());
        assert!((angle - w.norm()).abs() < 1e-15);
        assert!((got - w).norm() < 1e-15);
        assert_eq!(
            rotation_vector(&Matrix3::identity()),
            (0.0, Vector3::zeros())
        );
    }
}
