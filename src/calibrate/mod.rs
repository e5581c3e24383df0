//! Self-calibration from tracking: estimators fed one measured sample at a time.
//!
//! Pure computation like `model/` and `measure/`: no I/O, no ROS. Every `update` is O(1),
//! keeps its state in fixed-size arrays and allocates nothing, so the same code serves an
//! offline pass over a bag and live learning in the node. The estimates are solved on
//! demand from the accumulated normal equations.
//!
//! - [`HipCentre`] (SCoRE, Ehrig et al. 2006) assumes the hip is a ball joint: one point
//!   fixed in both the pelvis and the femur rigid bodies, both bodies rigid on the bone
//!   (no soft-tissue artefact), both poses in one tracking frame, and position noise that
//!   is small, unbiased and the same in every direction. The pelvis may move. The motion
//!   must turn the femur about at least two axes, or the centre is undetermined along the
//!   single axis; [`HipCentre::estimate`] refuses such motion rather than guess.

mod score;

pub use score::{HipCentre, HipCriteria, HipEstimate};

/// Why an estimate was refused or an estimator could not be set up. The message names
/// what is missing, in the user's units (degrees, millimetres).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    #[error("hip centre: {got} samples (SCoRE needs ≥ {need})")]
    TooFewSamples { got: u64, need: u64 },
    #[error("hip moved {}° (SCoRE needs ≥ {}°)", deg(*.moved), deg(*.need))]
    HipRange { moved: f64, need: f64 },
    #[error(
        "hip rotated about one axis only (second axis {}° RMS, condition {condition:.1e} < \
         {need:.0e}): the centre is undetermined along that axis; abduct or rotate the hip too",
        deg(*.second_axis)
    )]
    SingleAxis {
        /// RMS rotation about the second principal axis (rad).
        second_axis: f64,
        condition: f64,
        need: f64,
    },
    #[error(
        "hip poses do not fit a ball joint: RMS residual {:.2} mm (≤ {:.2} mm expected); \
         are these the pelvis and femur bodies?",
        1e3 * .rms, 1e3 * .max
    )]
    Residual { rms: f64, max: f64 },
    #[error(
        "hip centre determined to ±{:.2} mm only (needs ≤ {:.2} mm): more motion, in more directions",
        1e3 * .std_error, 1e3 * .max
    )]
    PoorlyDetermined { std_error: f64, max: f64 },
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
        assert_eq!(deg(-1e-9), "0");
    }
}
