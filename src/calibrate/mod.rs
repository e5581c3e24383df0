//! Self-calibration from tracking: estimators fed one measured sample at a time.
//!
//! Pure computation like `model/` and `measure/`: no I/O, no ROS. Every `update` is O(1),
//! keeps its state in fixed-size arrays and allocates nothing, so the same code serves an
//! offline pass over a bag and live learning in the node. The estimates are solved on
//! demand from the accumulated normal equations.
//!
//! - [`HipCenter`] (SCoRE, Ehrig et al. 2006) assumes the hip is a ball joint: one point
//!   fixed in both the pelvis and the femur rigid bodies, both bodies rigid on the bone
//!   (no soft-tissue artefact), both poses in one tracking frame, and position noise that
//!   is small, unbiased and the same in every direction. The pelvis may move. The motion
//!   must turn the femur about at least two axes, or the center is undetermined along the
//!   single axis; [`HipCenter::estimate`] refuses such motion rather than guess.
//! - [`KneeCurves`] assumes each knee translation (sliding, medial, gap) is a function of
//!   knee flexion alone, piecewise linear between the caller's knots and flat outside
//!   them, and that the configured curve is a fair guess where no data fall: there the
//!   fit's deviation from it fades smoothly to zero within a few [`DECAY_LENGTH_DEG`],
//!   and knots the data do not determine are reported as prior-dominated.

mod knee;
pub mod plots;
mod score;

pub use knee::{KneeCurves, KneeEstimate, DECAY_LENGTH_DEG, DEFAULT_PRIOR_WEIGHT, MAX_KNOTS};

/// Knot spacing of the fitted curves: close enough to follow a knee's sliding (the
/// hat-basis bias h²f''/12 is 0.03 mm for a 27 mm sliding at 5°), far enough apart that
/// each knot sees hundreds of samples in a minute of sweeps.
pub const KNOT_STEP_DEG: f64 = 5.0;

/// Knots every [`KNOT_STEP_DEG`] from below `lo` to above `hi` (rad), within ±π and at
/// most [`MAX_KNOTS`] (the step widens if need be).
pub fn knot_grid(lo: f64, hi: f64) -> Vec<f64> {
    let mut step = KNOT_STEP_DEG.to_radians();
    let (lo, hi) = (lo.max(-std::f64::consts::PI), hi.min(std::f64::consts::PI));
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return vec![0.0, step];
    }
    while ((hi / step).ceil() - (lo / step).floor()) as usize + 1 > MAX_KNOTS {
        step *= 2.0;
    }
    let first = (lo / step).floor() as i64;
    let last = (hi / step).ceil() as i64;
    (first..=last)
        .map(|k| k as f64 * step)
        .filter(|x| x.abs() <= std::f64::consts::PI)
        .collect()
}
pub use score::{HipCenter, HipCriteria, HipEstimate};

/// Why an estimate was refused or an estimator could not be set up. The message names
/// what is missing, in the user's units (degrees, millimetres).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Too few pelvis–femur pose pairs for SCoRE.
    #[error("hip center: {got} samples (SCoRE needs ≥ {need})")]
    TooFewSamples {
        /// Samples accumulated.
        got: u64,
        /// Samples needed.
        need: u64,
    },
    /// The femur turned too little relative to the pelvis.
    #[error("hip moved {}° (SCoRE needs ≥ {}°)", deg(*.moved), deg(*.need))]
    HipRange {
        /// The hip's range of motion (rad).
        moved: f64,
        /// The least range accepted (rad).
        need: f64,
    },
    /// The hip turned about one axis only, which leaves the center free along it.
    #[error(
        "hip rotated about one axis only (second axis {}° RMS, condition {condition:.1e} < \
         {need:.0e}): the center is undetermined along that axis; abduct or rotate the hip too",
        deg(*.second_axis)
    )]
    SingleAxis {
        /// RMS rotation about the second principal axis (rad).
        second_axis: f64,
        /// Smallest over largest eigenvalue of the SCoRE normal matrix.
        condition: f64,
        /// The least condition accepted.
        need: f64,
    },
    /// The poses do not fit one point fixed in both bodies.
    #[error(
        "hip poses do not fit a ball joint: RMS residual {:.2} mm (≤ {:.2} mm expected); \
         are these the pelvis and femur bodies?",
        1e3 * .rms, 1e3 * .max
    )]
    Residual {
        /// RMS distance between the two bodies' estimates of the center (m).
        rms: f64,
        /// The largest RMS accepted (m).
        max: f64,
    },
    /// The center's standard error is too large.
    #[error(
        "hip center determined to ±{:.2} mm only (needs ≤ {:.2} mm): more motion, in more directions",
        1e3 * .std_error, 1e3 * .max
    )]
    PoorlyDetermined {
        /// Standard error of the center along its worst direction (m).
        std_error: f64,
        /// The largest standard error accepted (m).
        max: f64,
    },
    /// Fewer than 2 or more than [`MAX_KNOTS`] knee knots.
    #[error("knee knots: {got} given, need 2 to {max}")]
    KnotCount {
        /// Knots given.
        got: usize,
        /// The most allowed.
        max: usize,
    },
    /// A knee knot is not finite, or the knots do not strictly increase.
    #[error("knee knots must be finite and strictly increasing")]
    KnotsNotIncreasing,
    /// A prior curve has another number of values than there are knots.
    #[error("knee prior '{curve}': {got} values for {need} knots")]
    PriorLength {
        /// The curve (`knee_sliding`, `knee_medial` or `knee_gap`).
        curve: &'static str,
        /// Values given.
        got: usize,
        /// Knots (values needed).
        need: usize,
    },
    /// A prior curve has a non-finite value.
    #[error("knee prior '{curve}' is not finite")]
    PriorNotFinite {
        /// The curve (`knee_sliding`, `knee_medial` or `knee_gap`).
        curve: &'static str,
    },
    /// The prior weight (samples) is not finite and positive.
    #[error("knee prior weight must be finite and > 0 (got {0})")]
    PriorWeight(f64),
    /// A translation bound (m) is not positive.
    #[error("knee translation bound must be > 0 m (got {0})")]
    Bound(f64),
    /// The knee curves have no samples.
    #[error("no knee flexion samples")]
    NoFlexion,
    /// The samples span too little knee flexion.
    #[error(
        "flexion covered {}–{}° only (needs a span of ≥ {}°)",
        deg(*.from), deg(*.to), deg(*.need)
    )]
    FlexionCoverage {
        /// The least flexion sampled (rad).
        from: f64,
        /// The greatest flexion sampled (rad).
        to: f64,
        /// The span needed (rad).
        need: f64,
    },
}

/// Radians as degrees for a message: one decimal, none when it is zero ("15", "4.2").
fn deg(rad: f64) -> String {
    let s = format!("{:.1}", rad.to_degrees());
    match s.strip_suffix(".0") {
        Some("-0") => "0".to_owned(),
        Some(whole) => whole.to_owned(),
        None => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_give_degrees_without_noise_digits() {
        let e = CalibrationError::HipRange {
            moved: 4f64.to_radians(),
            need: 15f64.to_radians(),
        };
        assert_eq!(e.to_string(), "hip moved 4° (SCoRE needs ≥ 15°)");
        let e = CalibrationError::FlexionCoverage {
            from: 30f64.to_radians(),
            to: 70.3f64.to_radians(),
            need: 90f64.to_radians(),
        };
        assert_eq!(
            e.to_string(),
            "flexion covered 30–70.3° only (needs a span of ≥ 90°)"
        );
        assert_eq!(deg(-1e-9), "0");
    }
}
