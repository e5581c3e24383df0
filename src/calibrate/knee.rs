//! Knee translations (`knee_sliding`, `knee_medial`, `knee_gap`) as functions of knee
//! flexion: knot values on the caller's flexion grid, fitted by penalised least squares
//! with the configured curve as the prior.
//!
//! With hat (linear) basis functions `φ_k` on the knots, `y(θ) = Σ y_k φ_k(θ)`, held flat
//! outside the knots as the model's curve is. Per curve, with `δ = y − p` the deviation
//! from the prior `p`, the fit minimises
//!
//! `Σ_i (y(θ_i) − s_i)² + (w/L) ∫ (δ² + L² δ'²) dθ`,
//!
//! the integral taken over the knots with the hat basis (trapezoid weights `h̄_k` for the
//! `δ²` term): `Σ_k w (h̄_k/L) δ_k² + Σ_k w (L/h_k) (δ_{k+1} − δ_k)²`. The penalty is the
//! precision of an Ornstein–Uhlenbeck prior on the deviation, correlation length
//! `L` = [`DECAY_LENGTH_DEG`], weight `w` in samples ([`DEFAULT_PRIOR_WEIGHT`]). Why both
//! terms: a ridge alone (`L² δ'²` absent) lets a knot that samples barely reach (an end
//! knot just past the data, with hat weights near 0) follow their noise amplified by
//! `1/φ`, and drops a knot that no sample reaches straight to the prior, a cliff of the
//! whole deviation within one knot step. With the difference term such a knot takes its
//! neighbours' deviation, and past the data the deviation fades smoothly: on knots without
//! data each row reads `μ(δ_{k−1} − 2δ_k + δ_{k+1}) = λ δ_k` (`λ = w h/L`, `μ = w L/h`, so
//! `cosh κ = 1 + h²/2L²`), hence `δ_k = δ_e cosh(κ(N − k))/cosh(κ(N − e))` from the last
//! knot `e` with data to the end knot `N`: the deviation decays as about `e^{−Δθ/L}`, never
//! overshoots the data's last value nor crosses the prior, and is down to 5 % three `L`
//! (45°) past the data (10 % where the grid ends there). Where data are, the penalty is
//! negligible: one sweep puts tens of samples' weight on a knot, the penalty a few, and a
//! recorded session hundreds.
//!
//! A knot is *data-determined* when its data weight `Σ_i φ_k(θ_i)²` reaches the penalty's
//! weight on it, `λ_k + μ_{k−1} + μ_k` (its own data then carry at least half of its
//! value); otherwise it is reported as prior-dominated ([`KneeEstimate::prior_only`]),
//! whatever its sample count. The normal matrix stays tridiagonal (each sample touches two
//! knots, the penalty couples neighbours); the three curves share it and differ only in
//! their right-hand sides.
//!
//! The model evaluates the fitted knots with a shape-preserving cubic (PCHIP,
//! [`crate::model::SlidingCurve`]), not the hat basis the fit assumes. For knots every
//! `h` = 5° ([`super::KNOT_STEP_DEG`]) that costs little. A smooth curve `f` differs from its
//! linear interpolant by at most `h²|f''|/8`, and the least-squares knot values sit
//! `h²f''/12` from `f` (the L2 projection of a quadratic on a uniform grid); PCHIP through
//! the same knots is as close to `f` as the linear interpolant or closer, to first order.
//! The sliding, ~27 mm over 120° like `a·θ²`, has `f''` = 2·0.027/(2.09 rad)² =
//! 0.0123 m/rad²: at 5°, `h²f''/8` = 0.012 mm and `h²f''/12` = 0.008 mm; at 10° (the step
//! a wide grid widens to) 0.047 and 0.031 mm, so the curve the model evaluates is within
//! about 0.08 mm of the one the fit describes (a test at 10° measures 0.042 mm, and
//! 0.031 mm for the hat basis itself), a fraction of the 0.5 mm the calibration is for.
//! Where the fade past the data turns the fitted curve (the prior rising more slowly than
//! the deviation fades), PCHIP flattens at the turning knot and bulges by up to ~0.1 mm in
//! the last interval of data (`tests/calibrate_knee.rs` measures it).

use super::CalibrationError;

/// Most knots a fit takes: every 5° across −5°…150° fits.
pub const MAX_KNOTS: usize = 32;

/// Prior weight `w`, in samples: the prior counts as `w` samples spread over each
/// [`DECAY_LENGTH_DEG`] of flexion, and ties neighbouring knots 5° apart with the weight of
/// `w L/h` = 3 samples (a knot's penalty weighs 6.3 samples). One sweep at 120 Hz puts
/// ~25 samples in each 5° interval (Σφ² ≈ 17 per knot), so inside the data the fit
/// follows the data; only knots the data barely reach take their values from the prior
/// and their neighbours.
pub const DEFAULT_PRIOR_WEIGHT: f64 = 1.0;

/// Correlation length `L` of the prior on the deviation from the configured curve (deg):
/// past the data the fitted deviation fades as about `e^{−Δθ/L}`. 15° keeps the fade of
/// a 6 mm deviation (the unseen patient's sliding against the default) at 0.4 mm/°, no
/// steeper than a knee's own sliding, and reaches the prior (to 5 %) 45° from the data.
pub const DECAY_LENGTH_DEG: f64 = 15.0;

/// Names of the three curves, in the order of every `[_; 3]` here.
const CURVES: [&str; 3] = ["knee_sliding", "knee_medial", "knee_gap"];

/// Accumulated normal equations of the three knee curves: constant size, O(1) per sample
/// (a binary search over at most [`MAX_KNOTS`] knots), no allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct KneeCurves {
    len: usize,
    knots: [f64; MAX_KNOTS],
    prior: [[f64; MAX_KNOTS]; 3],
    prior_weight: f64,
    /// Σ φφᵀ: its diagonal and first off-diagonal (`off[k]` couples knots k and k+1).
    diag: [f64; MAX_KNOTS],
    off: [f64; MAX_KNOTS],
    /// Per curve: Σ φ·(s − p(θ)) and Σ (s − p(θ))², `p(θ)` the prior's interpolant.
    rhs: [[f64; MAX_KNOTS]; 3],
    sq: [f64; 3],
    per_knot: [u64; MAX_KNOTS],
    per_interval: [u64; MAX_KNOTS],
    below: u64,
    above: u64,
    samples: u64,
    rejected: u64,
    /// Largest |sliding|, |medial|, |gap| a sample may have (m); beyond, an outlier.
    bounds: [f64; 3],
    gate: Option<Gate>,
    outliers: u64,
    lo: f64,
    hi: f64,
}

/// The curves new samples are judged against: a sample whose translations lie farther
/// than `radius` from them (at its flexion, where the data determined them) is an outlier.
#[derive(Debug, Clone, PartialEq)]
struct Gate {
    values: [[f64; MAX_KNOTS]; 3],
    determined: [bool; MAX_KNOTS],
    radius: f64,
}

/// The fitted curves and how much data stands behind them.
#[derive(Debug, Clone, PartialEq)]
pub struct KneeEstimate {
    /// Flexion knots (rad).
    pub knots: Vec<f64>,
    /// Fitted values at the knots (m): sliding, medial, gap.
    pub curves: [Vec<f64>; 3],
    /// The prior at the knots (m), same order.
    pub prior: [Vec<f64>; 3],
    /// Smallest and largest flexion sampled (rad); `None` without samples.
    pub coverage: Option<(f64, f64)>,
    /// Samples fitted (neither rejected nor outliers).
    pub samples: u64,
    /// Samples ignored for a non-finite value.
    pub rejected: u64,
    /// Samples refused as outliers: a translation beyond the bounds, or beyond the gate's
    /// radius from the gate's curves (see [`KneeCurves::set_gate`]).
    pub outliers: u64,
    /// Samples that weigh on each knot (inside its two neighbouring intervals, or beyond
    /// an end knot).
    pub per_knot_samples: Vec<u64>,
    /// Samples in each interval `[knots[k], knots[k + 1]]`.
    pub per_interval_samples: Vec<u64>,
    /// Samples below the first knot and above the last (they weigh on the end knot).
    pub outside: (u64, u64),
    /// RMS of the data about the fitted curve (m), per curve; 0 without samples.
    pub rms: [f64; 3],
    /// Per knot, the data weight Σφ² of its samples (a sample on the knot counts 1).
    pub data_weight: Vec<f64>,
    /// Prior-dominated knots: data weight below the penalty's weight on the knot, so their
    /// values come from the prior and the neighbouring knots' data, not from their own
    /// samples (if any).
    pub prior_only: Vec<bool>,
}

impl KneeEstimate {
    /// The covered flexion range, if it spans at least `min_span` (rad).
    pub fn require_coverage(&self, min_span: f64) -> Result<(f64, f64), CalibrationError> {
        let (from, to) = self.coverage.ok_or(CalibrationError::NoFlexion)?;
        if to - from >= min_span {
            Ok((from, to))
        } else {
            Err(CalibrationError::FlexionCoverage {
                from,
                to,
                need: min_span,
            })
        }
    }
}

impl KneeCurves {
    /// Knots: 2 to [`MAX_KNOTS`] flexions (rad), finite and strictly increasing. `prior`:
    /// the configured sliding, medial and gap curves at those knots (m).
    pub fn new(knots: &[f64], prior: [&[f64]; 3]) -> Result<Self, CalibrationError> {
        let len = knots.len();
        if !(2..=MAX_KNOTS).contains(&len) {
            return Err(CalibrationError::KnotCount {
                got: len,
                max: MAX_KNOTS,
            });
        }
        if knots.iter().any(|v| !v.is_finite()) || knots.windows(2).any(|w| w[1] <= w[0]) {
            return Err(CalibrationError::KnotsNotIncreasing);
        }
        let mut curves = [[0.0; MAX_KNOTS]; 3];
        for ((values, name), out) in prior.iter().zip(CURVES).zip(&mut curves) {
            if values.len() != len {
                return Err(CalibrationError::PriorLength {
                    curve: name,
                    got: values.len(),
                    need: len,
                });
            }
            if values.iter().any(|v| !v.is_finite()) {
                return Err(CalibrationError::PriorNotFinite { curve: name });
            }
            out[..len].copy_from_slice(values);
        }
        let mut grid = [0.0; MAX_KNOTS];
        grid[..len].copy_from_slice(knots);
        Ok(Self::empty(len, grid, curves, DEFAULT_PRIOR_WEIGHT))
    }

    /// No samples yet.
    fn empty(
        len: usize,
        knots: [f64; MAX_KNOTS],
        prior: [[f64; MAX_KNOTS]; 3],
        prior_weight: f64,
    ) -> Self {
        Self {
            len,
            knots,
            prior,
            prior_weight,
            diag: [0.0; MAX_KNOTS],
            off: [0.0; MAX_KNOTS],
            rhs: [[0.0; MAX_KNOTS]; 3],
            sq: [0.0; 3],
            per_knot: [0; MAX_KNOTS],
            per_interval: [0; MAX_KNOTS],
            below: 0,
            above: 0,
            samples: 0,
            rejected: 0,
            bounds: [f64::INFINITY; 3],
            gate: None,
            outliers: 0,
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    /// The prior's weight `w` in samples (default [`DEFAULT_PRIOR_WEIGHT`]).
    pub fn with_prior_weight(mut self, weight: f64) -> Result<Self, CalibrationError> {
        if !(weight.is_finite() && weight > 0.0) {
            return Err(CalibrationError::PriorWeight(weight));
        }
        self.prior_weight = weight;
        Ok(self)
    }

    /// The flexion knots (rad).
    pub fn knots(&self) -> &[f64] {
        &self.knots[..self.len]
    }

    /// The prior's weight `w`, in samples.
    pub fn prior_weight(&self) -> f64 {
        self.prior_weight
    }

    /// Largest |sliding|, |medial| and |gap| (m) a sample may have: what no curve the
    /// caller could use reaches. A sample beyond is an outlier. Default: no bound.
    pub fn with_bounds(mut self, bounds: [f64; 3]) -> Result<Self, CalibrationError> {
        if let Some(b) = bounds.iter().find(|b| b.is_nan() || **b <= 0.0) {
            return Err(CalibrationError::Bound(*b));
        }
        self.bounds = bounds;
        Ok(self)
    }

    /// From now on, a sample whose translations lie farther than `radius` (m, Euclidean
    /// over the three) from `reference`'s curves at its flexion is an outlier, counted
    /// and left out. Only where `reference`'s knots are data-determined: elsewhere its
    /// values are the prior's, which the patient may be far from. `reference` must be an
    /// estimate on these knots (otherwise, and for a radius that is not positive, the gate
    /// is cleared).
    pub fn set_gate(&mut self, reference: &KneeEstimate, radius: f64) {
        let m = self.len;
        if reference.knots[..] != self.knots[..m]
            || reference.prior_only.len() != m
            || reference.curves.iter().any(|c| c.len() != m)
            || radius.is_nan()
            || radius <= 0.0
        {
            self.gate = None;
            return;
        }
        let mut g = Gate {
            values: [[0.0; MAX_KNOTS]; 3],
            determined: [false; MAX_KNOTS],
            radius,
        };
        for (out, curve) in g.values.iter_mut().zip(&reference.curves) {
            out[..m].copy_from_slice(curve);
        }
        for (d, prior_only) in g.determined.iter_mut().zip(&reference.prior_only) {
            *d = !prior_only;
        }
        self.gate = Some(g);
    }

    /// No gate: every finite sample within the bounds is taken.
    pub fn clear_gate(&mut self) {
        self.gate = None;
    }

    /// Whether a gate is set (see [`set_gate`](Self::set_gate)).
    pub fn has_gate(&self) -> bool {
        self.gate.is_some()
    }

    /// Forgets every sample; knots, prior, weight, bounds and gate stay.
    pub fn reset(&mut self) {
        let (bounds, gate) = (self.bounds, self.gate.take());
        *self = Self::empty(self.len, self.knots, self.prior, self.prior_weight);
        self.bounds = bounds;
        self.gate = gate;
    }

    /// The two knots a sample at `flexion` weighs on and their hat weights; beyond an end
    /// knot the curve is flat, so the sample weighs on that knot alone.
    fn locate(&self, flexion: f64) -> (usize, f64, f64) {
        let last = self.len - 1;
        if flexion < self.knots[0] {
            (0, 1.0, 0.0)
        } else if flexion > self.knots[last] {
            (last - 1, 0.0, 1.0)
        } else {
            // Interval k holds knots[k] ≤ flexion ≤ knots[k + 1].
            let k = self.knots[1..last].partition_point(|&x| x <= flexion);
            let t = (flexion - self.knots[k]) / (self.knots[k + 1] - self.knots[k]);
            (k, 1.0 - t, t)
        }
    }

    /// Whether a located sample is an outlier: beyond the bounds, or beyond the gate.
    fn is_outlier(&self, (k, w0, w1): (usize, f64, f64), translations: &[f64; 3]) -> bool {
        if translations
            .iter()
            .zip(self.bounds)
            .any(|(t, b)| t.abs() > b)
        {
            return true;
        }
        let Some(g) = &self.gate else { return false };
        let determined = (w0 == 0.0 || g.determined[k]) && (w1 == 0.0 || g.determined[k + 1]);
        if !determined {
            return false;
        }
        let sq: f64 = translations
            .iter()
            .zip(&g.values)
            .map(|(t, v)| {
                let r = t - (w0 * v[k] + w1 * v[k + 1]);
                r * r
            })
            .sum();
        sq > g.radius * g.radius
    }

    /// Adds one sample: knee flexion (rad) and the measured sliding, medial and gap (m).
    /// A sample with a non-finite value is ignored and counted; an outlier (see
    /// [`with_bounds`](Self::with_bounds), [`set_gate`](Self::set_gate)) likewise.
    pub fn update(&mut self, flexion: f64, translations: [f64; 3]) {
        if !(flexion.is_finite() && translations.iter().all(|v| v.is_finite())) {
            self.rejected += 1;
            return;
        }
        let at = self.locate(flexion);
        if self.is_outlier(at, &translations) {
            self.outliers += 1;
            return;
        }
        let (k, w0, w1) = at;
        if flexion < self.knots[0] {
            self.below += 1;
        } else if flexion > self.knots[self.len - 1] {
            self.above += 1;
        } else {
            self.per_interval[k] += 1;
        }
        self.diag[k] += w0 * w0;
        self.diag[k + 1] += w1 * w1;
        self.off[k] += w0 * w1;
        self.per_knot[k] += u64::from(w0 > 0.0);
        self.per_knot[k + 1] += u64::from(w1 > 0.0);
        for ((s, prior), (rhs, sq)) in translations
            .iter()
            .zip(&self.prior)
            .zip(self.rhs.iter_mut().zip(&mut self.sq))
        {
            let r = s - (w0 * prior[k] + w1 * prior[k + 1]);
            rhs[k] += w0 * r;
            rhs[k + 1] += w1 * r;
            *sq += r * r;
        }
        self.samples += 1;
        self.lo = self.lo.min(flexion);
        self.hi = self.hi.max(flexion);
    }

    /// Samples fitted (neither rejected nor outliers).
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Samples ignored for a non-finite value.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Samples refused as outliers.
    pub fn outliers(&self) -> u64 {
        self.outliers
    }

    /// Smallest and largest flexion sampled (rad).
    pub fn coverage(&self) -> Option<(f64, f64)> {
        (self.samples > 0).then_some((self.lo, self.hi))
    }

    /// The penalty's ridge weight on each knot (`w h̄_k/L`) and difference weight on each
    /// interval (`w L/h_k`, the last entry 0).
    fn penalty(&self) -> ([f64; MAX_KNOTS], [f64; MAX_KNOTS]) {
        let m = self.len;
        let l = DECAY_LENGTH_DEG.to_radians();
        let w = self.prior_weight;
        let (mut ridge, mut link) = ([0.0; MAX_KNOTS], [0.0; MAX_KNOTS]);
        for k in 0..m - 1 {
            let h = self.knots[k + 1] - self.knots[k];
            link[k] = w * l / h;
            ridge[k] += 0.5 * w * h / l;
            ridge[k + 1] += 0.5 * w * h / l;
        }
        (ridge, link)
    }

    /// Solves the three fits (tridiagonal, Thomas algorithm: the matrix is symmetric
    /// positive definite, the ridge > 0, so no pivoting is needed).
    ///
    /// Noiseless samples of a known knee, fitted against an all-zero prior, give back its
    /// curves at the knots: a curve linear between the knots is one the hat basis holds
    /// exactly, and the prior's few samples of weight per knot move a knot that hundreds
    /// of samples weigh on by less than 0.01 mm.
    ///
    /// ```
    /// use leg_dh::calibrate::KneeCurves;
    ///
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// // Knots every 5° over 0…120°.
    /// let knots: Vec<f64> = (0..=24).map(|k| (5.0 * k as f64).to_radians()).collect();
    /// // The knee: a sliding rising evenly to 21 mm at 120°, a medial shift of 0 up to 60°
    /// // and then 2 mm per 60° (a kink on a knot), a constant 1 mm gap.
    /// let knee = |flexion: f64| {
    ///     let degrees = flexion.to_degrees();
    ///     [0.021 * degrees / 120.0, 0.002 * (degrees - 60.0).max(0.0) / 60.0, 0.001]
    /// };
    /// let zero = vec![0.0; knots.len()];
    /// let mut fit = KneeCurves::new(&knots, [&zero, &zero, &zero])?;
    /// let n = 60_000;
    /// for i in 0..=n {
    ///     let flexion = knots[24] * i as f64 / n as f64;
    ///     fit.update(flexion, knee(flexion));
    /// }
    /// let estimate = fit.estimate();
    /// assert_eq!(estimate.samples, 60_001);
    /// for (k, &flexion) in knots.iter().enumerate() {
    ///     for (curve, truth) in estimate.curves.iter().zip(knee(flexion)) {
    ///         // Within 0.01 mm of the truth at every knot.
    ///         assert!((curve[k] - truth).abs() < 1e-5, "knot {k}: {} vs {truth}", curve[k]);
    ///     }
    /// }
    /// // Every knot is determined by its own data, not by the prior.
    /// assert!(estimate.prior_only.iter().all(|p| !p));
    /// assert!(estimate.rms.iter().all(|r| *r < 1e-5));
    /// # Ok(())
    /// # }
    /// ```
    pub fn estimate(&self) -> KneeEstimate {
        let m = self.len;
        let (ridge, link) = self.penalty();
        // The normal matrix: data plus penalty.
        let mut diag = [0.0; MAX_KNOTS];
        let mut off = [0.0; MAX_KNOTS];
        let mut penalty_diag = [0.0; MAX_KNOTS];
        for k in 0..m {
            penalty_diag[k] = ridge[k] + link[k] + if k > 0 { link[k - 1] } else { 0.0 };
            diag[k] = self.diag[k] + penalty_diag[k];
            off[k] = self.off[k] - link[k];
        }
        // Forward elimination, shared by the three right-hand sides.
        let mut c = [0.0; MAX_KNOTS];
        let mut d = self.rhs;
        let mut den = diag[0];
        c[0] = off[0] / den;
        for rhs in &mut d {
            rhs[0] /= den;
        }
        for k in 1..m {
            den = diag[k] - off[k - 1] * c[k - 1];
            c[k] = if k + 1 < m { off[k] / den } else { 0.0 };
            for rhs in &mut d {
                rhs[k] = (rhs[k] - off[k - 1] * rhs[k - 1]) / den;
            }
        }
        // Back substitution: d becomes δ = y − p.
        for delta in &mut d {
            for k in (0..m - 1).rev() {
                delta[k] -= c[k] * delta[k + 1];
            }
        }

        let n = self.samples as f64;
        let mut rms = [0.0; 3];
        if self.samples > 0 {
            let fitted = rms.iter_mut().zip(&d).zip(&self.rhs).zip(self.sq);
            for (((out, delta), rhs), sq) in fitted {
                // Σ(r − φ·δ)² = Σr² − 2δ·Σφr + δᵀ(Σφφᵀ)δ.
                let mut quad = 0.0;
                let mut cross = 0.0;
                for k in 0..m {
                    cross += delta[k] * rhs[k];
                    quad += self.diag[k] * delta[k] * delta[k];
                    if k + 1 < m {
                        quad += 2.0 * self.off[k] * delta[k] * delta[k + 1];
                    }
                }
                *out = ((sq - 2.0 * cross + quad).max(0.0) / n).sqrt();
            }
        }

        let curves = [0, 1, 2].map(|i| {
            (0..m)
                .map(|k| self.prior[i][k] + d[i][k])
                .collect::<Vec<f64>>()
        });
        KneeEstimate {
            knots: self.knots().to_vec(),
            curves,
            prior: self.prior.map(|p| p[..m].to_vec()),
            coverage: self.coverage(),
            samples: self.samples,
            rejected: self.rejected,
            outliers: self.outliers,
            per_knot_samples: self.per_knot[..m].to_vec(),
            per_interval_samples: self.per_interval[..m - 1].to_vec(),
            outside: (self.below, self.above),
            rms,
            data_weight: self.diag[..m].to_vec(),
            prior_only: (0..m).map(|k| self.diag[k] < penalty_diag[k]).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn zeros() -> [&'static [f64]; 3] {
        [&[0.0; 3], &[0.0; 3], &[0.0; 3]]
    }

    #[test]
    fn refuses_bad_set_ups_naming_the_curve() {
        let e = KneeCurves::new(&[0.0], [&[0.0], &[0.0], &[0.0]]).unwrap_err();
        assert_eq!(e.to_string(), "knee knots: 1 given, need 2 to 32");
        let many = [0.0; 33];
        assert!(matches!(
            KneeCurves::new(&many, [&many, &many, &many]),
            Err(CalibrationError::KnotCount { got: 33, .. })
        ));
        assert_eq!(
            KneeCurves::new(&[0.0, 1.0, 1.0], zeros()).unwrap_err(),
            CalibrationError::KnotsNotIncreasing
        );
        let e = KneeCurves::new(&[0.0, 1.0, 2.0], [&[0.0; 3], &[0.0; 2], &[0.0; 3]]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "knee prior 'knee_medial': 2 values for 3 knots"
        );
        let e = KneeCurves::new(
            &[0.0, 1.0, 2.0],
            [&[0.0; 3], &[0.0; 3], &[0.0, f64::NAN, 0.0]],
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "knee prior 'knee_gap' is not finite");
        let curves = KneeCurves::new(&[0.0, 1.0, 2.0], zeros()).unwrap();
        assert!(curves.clone().with_prior_weight(0.0).is_err());
        assert!(curves.with_prior_weight(f64::NAN).is_err());
    }

    #[test]
    fn samples_beyond_the_ends_weigh_on_the_end_knot_and_reset_forgets() {
        // A weight that no longer counts against the data: the end knots take the data.
        let mut curves = KneeCurves::new(&[0.0, 1.0, 2.0], zeros())
            .unwrap()
            .with_prior_weight(1e-9)
            .unwrap();
        for _ in 0..10 {
            curves.update(-0.5, [0.001, 0.0, 0.0]);
            curves.update(2.5, [0.003, 0.0, 0.0]);
        }
        let e = curves.estimate();
        assert_eq!(e.outside, (10, 10));
        assert_eq!(e.per_knot_samples, vec![10, 0, 10]);
        assert_eq!(e.data_weight, vec![10.0, 0.0, 10.0]);
        assert_eq!(e.prior_only, vec![false, true, false]);
        assert!((e.curves[0][0] - 0.001).abs() < 1e-12);
        assert!((e.curves[0][2] - 0.003).abs() < 1e-12);
        // The middle knot has no data: its row is μ(δ0 − 2δ1 + δ2) = λδ1, λ/μ = h²/L²,
        // so δ1 is its neighbours' mean over 1 + h²/2L² (h = 1 rad), whatever the weight.
        let l = DECAY_LENGTH_DEG.to_radians();
        let want = 0.5 * (e.curves[0][0] + e.curves[0][2]) / (1.0 + 0.5 / (l * l));
        assert!((e.curves[0][1] - want).abs() < 1e-15, "{}", e.curves[0][1]);
        curves.reset();
        assert_eq!(curves.samples(), 0);
        assert_eq!(curves.coverage(), None);
        assert_eq!(curves.estimate().curves[0], vec![0.0; 3]);
    }

    #[test]
    fn outliers_beyond_the_bounds_or_the_gate_are_counted_and_left_out() {
        let mut curves = KneeCurves::new(&[0.0, 1.0, 2.0], zeros())
            .unwrap()
            .with_bounds([0.05, 0.02, 0.02])
            .unwrap();
        assert!(curves.clone().with_bounds([0.05, 0.0, 0.02]).is_err());
        // Beyond a bound: out, whatever the gate.
        curves.update(0.5, [0.0, 0.021, 0.0]);
        curves.update(0.5, [1e8, 0.0, 0.0]);
        assert_eq!((curves.samples(), curves.outliers()), (0, 2));
        // Data on knots 0 and 1 only (knot 2 stays prior-dominated), all at 1 mm.
        for _ in 0..100 {
            curves.update(0.0, [0.001, 0.0, 0.0]);
            curves.update(1.0, [0.001, 0.0, 0.0]);
        }
        let e = curves.estimate();
        assert_eq!(e.prior_only, vec![false, false, true]);
        curves.set_gate(&e, 0.002);
        assert!(curves.has_gate());
        let before = curves.samples();
        // Within 2 mm of the fit (≈ 1 mm) on the determined interval: taken.
        curves.update(0.5, [0.0025, 0.0, 0.0]);
        // 3 mm off in the medial translation: out.
        curves.update(0.5, [0.001, 0.003, 0.0]);
        // On the interval to the prior-dominated knot the gate does not judge.
        curves.update(1.5, [0.0, 0.0, 0.015]);
        assert_eq!(curves.samples(), before + 2);
        assert_eq!(curves.outliers(), 3);
        assert_eq!(curves.estimate().outliers, 3);
        // A reset forgets the samples and the count, keeps the bounds and the gate.
        curves.reset();
        curves.update(0.5, [0.01, 0.0, 0.0]);
        curves.update(0.5, [0.06, 0.0, 0.0]);
        assert_eq!((curves.samples(), curves.outliers()), (0, 2));
        // An estimate on other knots clears the gate rather than judge by it.
        let other = KneeCurves::new(&[0.0, 2.0], [&[0.0; 2], &[0.0; 2], &[0.0; 2]])
            .unwrap()
            .estimate();
        curves.set_gate(&other, 0.002);
        assert!(!curves.has_gate());
    }
}
