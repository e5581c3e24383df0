//! Knee sliding as a function of flexion (docs/model.md §9).
//!
//! A monotone piecewise-cubic Hermite interpolant (Fritsch–Carlson slopes, the PCHIP of
//! MATLAB and SciPy): it passes through the knots, never overshoots them (a sliding curve
//! that rose past 21 mm between knots would be anatomy nobody measured), and is held
//! flat outside the knot range.

use super::joints::{Anatomical, Joint};

/// Knots that cannot make a curve.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CouplingError {
    #[error("flexion and sliding knots need the same length, at least 2 (got {0} and {1})")]
    /// The flexion and translation knots differ in number, or are fewer than 2 (the two counts).
    Length(usize, usize),
    #[error("flexion knots must be finite and strictly increasing")]
    /// A flexion knot is not finite, or the knots do not strictly increase.
    NotIncreasing,
    #[error("translation knots must be finite")]
    /// A translation knot is not finite.
    NotFinite,
}

/// One knee translation (m) as a PCHIP curve of knee flexion (rad), flat outside its
/// knots (`docs/model.md` §9). Despite the name it serves all three translations.
#[derive(Debug, Clone, PartialEq)]
pub struct SlidingCurve {
    x: Vec<f64>,
    y: Vec<f64>,
    slope: Vec<f64>,
}

impl SlidingCurve {
    /// Builds the curve; knots are (flexion rad, anterior sliding m).
    pub fn new(flexion: &[f64], sliding: &[f64]) -> Result<Self, CouplingError> {
        let n = flexion.len();
        if n != sliding.len() || n < 2 {
            return Err(CouplingError::Length(n, sliding.len()));
        }
        if flexion.iter().any(|v| !v.is_finite()) || flexion.windows(2).any(|w| w[1] <= w[0]) {
            return Err(CouplingError::NotIncreasing);
        }
        if sliding.iter().any(|v| !v.is_finite()) {
            return Err(CouplingError::NotFinite);
        }
        let h: Vec<f64> = flexion.windows(2).map(|w| w[1] - w[0]).collect();
        let delta: Vec<f64> = (0..n - 1)
            .map(|k| (sliding[k + 1] - sliding[k]) / h[k])
            .collect();
        let mut slope = vec![0.0; n];
        if n == 2 {
            slope = vec![delta[0]; 2];
        } else {
            for k in 1..n - 1 {
                if delta[k - 1] * delta[k] > 0.0 {
                    let w1 = 2.0 * h[k] + h[k - 1];
                    let w2 = h[k] + 2.0 * h[k - 1];
                    slope[k] = (w1 + w2) / (w1 / delta[k - 1] + w2 / delta[k]);
                }
            }
            slope[0] = end_slope(h[0], h[1], delta[0], delta[1]);
            slope[n - 1] = end_slope(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
        }
        Ok(Self {
            x: flexion.to_vec(),
            y: sliding.to_vec(),
            slope,
        })
    }

    /// Sliding (m) at knee flexion `flexion` (rad); flat outside the knots.
    ///
    /// ```
    /// use leg_dh::model::SlidingCurve;
    ///
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// // The default sliding knots of docs/model.md §9: 0 mm at 0°, 14.5 mm at 86.6°,
    /// // 21 mm at 120°.
    /// let knots = [0.0, 86.6f64.to_radians(), 120f64.to_radians()];
    /// let curve = SlidingCurve::new(&knots, &[0.0, 0.0145, 0.021])?;
    /// assert!(curve.eval(knots[1]) == 0.0145 && curve.eval(knots[2]) == 0.021);
    /// // Flat outside the knots, and never past them in between.
    /// assert_eq!(curve.eval(-0.2), 0.0);
    /// assert_eq!(curve.eval(2.5), 0.021);
    /// assert!((0..=100).all(|k| {
    ///     let s = curve.eval(knots[2] * k as f64 / 100.0);
    ///     (0.0..=0.021).contains(&s)
    /// }));
    /// // Two knots make the straight line through them.
    /// let line = SlidingCurve::new(&[0.0, 1.0], &[0.0, 0.01])?;
    /// assert!((line.eval(0.25) - 0.0025).abs() < 1e-15);
    /// # Ok(())
    /// # }
    /// ```
    pub fn eval(&self, flexion: f64) -> f64 {
        let n = self.x.len();
        if flexion <= self.x[0] {
            return self.y[0];
        }
        if flexion >= self.x[n - 1] {
            return self.y[n - 1];
        }
        // A handful of knots: a linear scan beats a binary search and allocates nothing.
        let k = self
            .x
            .windows(2)
            .position(|w| flexion < w[1])
            .unwrap_or(n - 2);
        let h = self.x[k + 1] - self.x[k];
        let t = (flexion - self.x[k]) / h;
        let (t2, t3) = (t * t, t * t * t);
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + t;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        h00 * self.y[k]
            + h10 * h * self.slope[k]
            + h01 * self.y[k + 1]
            + h11 * h * self.slope[k + 1]
    }
}

/// The three knee translations (sliding, medial, gap; m) as curves of knee flexion on one
/// knot grid, each a shape-preserving cubic flat outside the knots. All-zero medial and
/// gap knots give the paper's coupling, sliding only.
#[derive(Debug, Clone, PartialEq)]
pub struct KneeCoupling {
    /// Anterior tibial translation (`knee_sliding`), m.
    pub sliding: SlidingCurve,
    /// Medial tibial translation (`knee_medial`), m.
    pub medial: SlidingCurve,
    /// Distraction (`knee_gap`), m.
    pub gap: SlidingCurve,
}

impl KneeCoupling {
    /// The three curves on one grid of flexion knots (rad), from the sliding, medial and gap
    /// knot values (m) in that order; each must have as many knots as `flexion`.
    pub fn new(flexion: &[f64], translations: [&[f64]; 3]) -> Result<Self, CouplingError> {
        let [s, m, g] = translations;
        Ok(Self {
            sliding: SlidingCurve::new(flexion, s)?,
            medial: SlidingCurve::new(flexion, m)?,
            gap: SlidingCurve::new(flexion, g)?,
        })
    }

    /// (sliding, medial, gap) at `flexion` (rad).
    ///
    /// ```
    /// use leg_dh::model::{Anatomical, Joint, KneeCoupling};
    ///
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let flexion = [0.0, 0.8, 1.6];
    /// let coupling = KneeCoupling::new(
    ///     &flexion,
    ///     [&[0.0, 0.010, 0.020], &[0.0, -0.001, 0.001], &[0.0, 0.0005, 0.001]],
    /// )?;
    /// // Each curve passes through its knots.
    /// assert_eq!(coupling.eval(0.8), [0.010, -0.001, 0.0005]);
    /// assert_eq!(coupling.eval(1.6), [0.020, 0.001, 0.001]);
    ///
    /// // `apply` sets the three translations from the knee flexion, nothing else.
    /// let mut a = Anatomical::STRAIGHT;
    /// a.set(Joint::KneeFlexion, 0.8);
    /// a.set(Joint::HipFlexion, 0.3);
    /// let coupled = coupling.apply(&a);
    /// assert_eq!(coupled.get(Joint::KneeSliding), 0.010);
    /// assert_eq!(coupled.get(Joint::KneeMedial), -0.001);
    /// assert_eq!(coupled.get(Joint::HipFlexion), 0.3);
    /// # Ok(())
    /// # }
    /// ```
    pub fn eval(&self, flexion: f64) -> [f64; 3] {
        [
            self.sliding.eval(flexion),
            self.medial.eval(flexion),
            self.gap.eval(flexion),
        ]
    }

    /// `anat` with its knee translations replaced by the curves at its knee flexion.
    pub fn apply(&self, anat: &Anatomical) -> Anatomical {
        let [s, m, g] = self.eval(anat.get(Joint::KneeFlexion));
        let mut out = *anat;
        out.set(Joint::KneeSliding, s);
        out.set(Joint::KneeMedial, m);
        out.set(Joint::KneeGap, g);
        out
    }
}

/// The shape-preserving three-point end slope (as SciPy's `PchipInterpolator`).
fn end_slope(h0: f64, h1: f64, d0: f64, d1: f64) -> f64 {
    let m = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
    if m.signum() != d0.signum() || d0 == 0.0 {
        0.0
    } else if d0.signum() != d1.signum() && m.abs() > 3.0 * d0.abs() {
        3.0 * d0
    } else {
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_curve() -> SlidingCurve {
        SlidingCurve::new(
            &[0.0, 86.6f64.to_radians(), 120f64.to_radians()],
            &[0.0, 0.0145, 0.021],
        )
        .unwrap()
    }

    #[test]
    fn passes_through_the_knots_and_is_flat_outside() {
        let c = default_curve();
        assert_eq!(c.eval(0.0), 0.0);
        assert!((c.eval(86.6f64.to_radians()) - 0.0145).abs() < 1e-15);
        assert!((c.eval(120f64.to_radians()) - 0.021).abs() < 1e-15);
        assert_eq!(c.eval(-0.1), 0.0);
        assert_eq!(c.eval(2.4), 0.021);
    }

    #[test]
    fn is_monotone_and_stays_within_the_knot_values() {
        let c = default_curve();
        let mut last = f64::NEG_INFINITY;
        for i in 0..=2000 {
            let f = -0.2 + 2.6 * i as f64 / 2000.0;
            let s = c.eval(f);
            assert!(s >= last - 1e-18, "not monotone at {f}");
            assert!((0.0..=0.021).contains(&s));
            last = s;
        }
    }

    #[test]
    fn reproduces_linear_data_exactly() {
        let c = SlidingCurve::new(&[0.0, 0.5, 1.5, 2.0], &[0.0, 0.005, 0.015, 0.02]).unwrap();
        for f in [0.1, 0.7, 1.2, 1.9] {
            assert!((c.eval(f) - 0.01 * f).abs() < 1e-15);
        }
    }

    #[test]
    fn is_continuously_differentiable_at_an_interior_knot() {
        let c = default_curve();
        let k = 86.6f64.to_radians();
        let h = 1e-6;
        let left = (c.eval(k) - c.eval(k - h)) / h;
        let right = (c.eval(k + h) - c.eval(k)) / h;
        assert!((left - right).abs() < 1e-5, "{left} vs {right}");
    }

    #[test]
    fn flat_segment_has_zero_slopes_at_a_plateau() {
        // Fritsch–Carlson: where data stop rising, the curve must not overshoot.
        let c = SlidingCurve::new(&[0.0, 1.0, 2.0, 3.0], &[0.0, 0.01, 0.01, 0.02]).unwrap();
        for i in 0..=100 {
            let f = 1.0 + i as f64 / 100.0;
            assert!((c.eval(f) - 0.01).abs() < 1e-15);
        }
    }

    #[test]
    fn rejects_bad_knots() {
        assert!(SlidingCurve::new(&[0.0], &[0.0]).is_err());
        assert!(SlidingCurve::new(&[0.0, 1.0], &[0.0]).is_err());
        assert!(SlidingCurve::new(&[0.0, 0.0], &[0.0, 0.1]).is_err());
        assert!(SlidingCurve::new(&[0.0, 1.0], &[0.0, f64::NAN]).is_err());
    }
}
