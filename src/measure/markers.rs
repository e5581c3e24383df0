//! How well a tracked rigid body's pose is known, from its marker geometry alone.
//!
//! An optical tracker fits a body's pose to its markers. With N markers at `p_j` (body
//! frame), independent isotropic marker noise of σ per axis and a least-squares fit, to
//! first order (Fitzpatrick, West & Maurer, IEEE TMI 1998):
//!
//! - the markers' centroid is off by the mean marker error: covariance `σ²/N · I`;
//! - the rotation is off by a small angle vector `δθ` with covariance `σ²·Λ⁻¹`, where
//!   `Λ = Σⱼ (‖qⱼ‖² I − qⱼ qⱼᵀ)` and `qⱼ = pⱼ − centroid`;
//! - the two are uncorrelated (the `qⱼ` sum to zero), so a point `r` of the body is off
//!   with covariance `Σ(r) = σ²/N · I + [d]× σ²Λ⁻¹ [d]×ᵀ`, `d = r − centroid`.
//!
//! The trace of `Σ(r)` is Fitzpatrick's target registration error,
//! `⟨TRE²⟩ = (3σ²/N)·(1 + ⅓ Σₖ dₖ²/fₖ²)`. All covariances here are in the body's frame; a
//! pose `R` turns one into the tracking frame as `R Σ Rᵀ`. The first-order picture holds
//! while σ is small beside the markers' spread (sub-millimetre noise on a tool of
//! centimetres); it says nothing of a marker occluded or swapped, or of a cluster that
//! slipped on the bone.

use nalgebra::{Matrix3, Vector3};

/// Why a marker set cannot give a pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MarkerError {
    /// Fewer than three markers.
    #[error("needs at least 3 markers, got {0}")]
    TooFew(usize),
    /// A coordinate is NaN or infinite.
    #[error("marker {0} is not finite")]
    NotFinite(usize),
    /// The markers (nearly) lie on one line: the rotation about it is not determined.
    #[error(
        "the markers are (nearly) collinear: their spread about some axis is {spread_mm:.3} mm \
         (at least {min_mm} mm is needed to fix a rotation)"
    )]
    Collinear {
        /// The RMS distance (mm) of the markers from their best-fitting line.
        spread_mm: f64,
        /// The least spread accepted (mm).
        min_mm: f64,
    },
}

/// The least RMS distance of the markers from any axis through their centroid (m): below
/// it the rotation about that axis is fixed by less than a millimetre of spread.
pub const MIN_SPREAD: f64 = 1e-3;

/// A rigid body's markers, as the pose-noise model needs them.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerBody {
    /// The markers' centroid in the body frame (m).
    centroid: Vector3<f64>,
    /// `Λ⁻¹` (m⁻²) of the markers about their centroid, body frame.
    lambda_inv: Matrix3<f64>,
    /// The number of markers.
    count: usize,
}

impl MarkerBody {
    /// The body with markers at `markers` (body frame, m).
    pub fn new(markers: &[Vector3<f64>]) -> Result<Self, MarkerError> {
        if markers.len() < 3 {
            return Err(MarkerError::TooFew(markers.len()));
        }
        if let Some(i) = markers
            .iter()
            .position(|p| !p.iter().all(|x| x.is_finite()))
        {
            return Err(MarkerError::NotFinite(i));
        }
        let count = markers.len();
        let centroid = markers.iter().sum::<Vector3<f64>>() / count as f64;
        let lambda: Matrix3<f64> = markers
            .iter()
            .map(|p| {
                let q = p - centroid;
                Matrix3::identity() * q.norm_squared() - q * q.transpose()
            })
            .sum();
        // Λ's smallest eigenvalue is N times the squared RMS distance from the axis about
        // which the markers are least spread.
        let smallest = lambda.symmetric_eigenvalues().min().max(0.0);
        let spread = (smallest / count as f64).sqrt();
        let lambda_inv = lambda
            .try_inverse()
            .filter(|_| spread >= MIN_SPREAD)
            .ok_or(MarkerError::Collinear {
                spread_mm: spread * 1e3,
                min_mm: MIN_SPREAD * 1e3,
            })?;
        Ok(Self {
            centroid,
            lambda_inv,
            count,
        })
    }

    /// The markers' centroid (body frame, m).
    pub fn centroid(&self) -> Vector3<f64> {
        self.centroid
    }

    /// The number of markers.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The covariance (rad²) of the fitted rotation's small-angle error, body frame, for
    /// marker noise `sigma` (m, per axis).
    pub fn rotation_covariance(&self, sigma: f64) -> Matrix3<f64> {
        self.lambda_inv * (sigma * sigma)
    }

    /// The covariance (m², body frame) of the fitted position of the body's point `r`
    /// (body frame, m), for marker noise `sigma` (m, per axis).
    pub fn point_covariance(&self, r: &Vector3<f64>, sigma: f64) -> Matrix3<f64> {
        let d = (r - self.centroid).cross_matrix();
        let s2 = sigma * sigma;
        Matrix3::identity() * (s2 / self.count as f64) + d * self.lambda_inv * d.transpose() * s2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A generic 4-marker tool: markers 5–8 cm from its origin, not coplanar.
    fn tool() -> Vec<Vector3<f64>> {
        vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.05, 0.0, 0.01),
            Vector3::new(0.0, 0.08, -0.005),
            Vector3::new(-0.03, 0.02, 0.06),
        ]
    }

    /// Fitzpatrick's `⟨TRE²⟩ = (3σ²/N)(1 + ⅓ Σₖ dₖ²/fₖ²)` in the markers' principal axes:
    /// dₖ the target's distance from axis k, fₖ the markers' RMS distance from it.
    fn fitzpatrick(markers: &[Vector3<f64>], r: &Vector3<f64>, sigma: f64) -> f64 {
        let n = markers.len() as f64;
        let c = markers.iter().sum::<Vector3<f64>>() / n;
        let scatter: Matrix3<f64> = markers.iter().map(|p| (p - c) * (p - c).transpose()).sum();
        let axes = scatter.symmetric_eigen().eigenvectors;
        let off_axis = |v: &Vector3<f64>, k: usize| {
            let a = axes.column(k);
            (v - a * a.dot(v)).norm_squared()
        };
        let sum: f64 = (0..3)
            .map(|k| {
                let f2 = markers.iter().map(|p| off_axis(&(p - c), k)).sum::<f64>() / n;
                off_axis(&(r - c), k) / f2
            })
            .sum();
        3.0 * sigma * sigma / n * (1.0 + sum / 3.0)
    }

    #[test]
    fn the_trace_is_fitzpatricks_target_registration_error() {
        let body = MarkerBody::new(&tool()).unwrap();
        let sigma = 1e-4;
        for r in [
            Vector3::new(0.0, 0.0, -0.4),
            Vector3::new(0.1, -0.2, 0.3),
            body.centroid(),
        ] {
            let want = fitzpatrick(&tool(), &r, sigma);
            let got = body.point_covariance(&r, sigma).trace();
            assert!((got - want).abs() <= 1e-12 * want, "{got} against {want}");
        }
        // At the centroid only the mean marker error is left: 3σ²/N.
        let at_c = body.point_covariance(&body.centroid(), sigma).trace();
        assert!((at_c - 3.0 * sigma * sigma / 4.0).abs() < 1e-20);
    }

    #[test]
    fn too_few_collinear_or_non_finite_markers_are_refused() {
        let m = tool();
        assert_eq!(MarkerBody::new(&m[..2]), Err(MarkerError::TooFew(2)));
        let mut nan = m.clone();
        nan[2].y = f64::NAN;
        assert_eq!(MarkerBody::new(&nan), Err(MarkerError::NotFinite(2)));
        let line: Vec<_> = (0..4)
            .map(|i| Vector3::new(0.03 * i as f64, 0.0, 0.0))
            .collect();
        assert!(matches!(
            MarkerBody::new(&line),
            Err(MarkerError::Collinear { .. })
        ));
        // Half a millimetre off the line is still too little to fix the roll.
        let mut nearly = line.clone();
        nearly[1].y = 0.0005;
        let e = MarkerBody::new(&nearly).unwrap_err().to_string();
        assert!(e.contains("collinear"), "{e}");
    }
}
