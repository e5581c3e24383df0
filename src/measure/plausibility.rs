//! What a tracked sample must look like to be measured at all: every body within the
//! workspace, and segment lengths the tracked bodies imply close to the configured ones.
//! A marker cluster that slipped on the bone, a body assigned to the wrong rigid-body
//! name, or a pose in the wrong unit breaks one of these; such a sample is refused whole,
//! so nothing downstream (the measured joints, the model error, /tf, the learner) sees it.
//!
//! The implied lengths, both from the configured CT calibration (docs/model.md §7):
//! - femur: hip center (pelvis body · `calibration.pelvis.hip_center`) to condyle center
//!   (femur body · `calibration.femur.condyle_center`), against `patient.femur_length`;
//! - tibia: condyle center (femur body) to ankle center (tibia body ·
//!   `calibration.tibia.ankle_center`), against `patient.tibia_length`. Tibia top to ankle
//!   center would be one body's two CT points, the same in every sample; measured from the
//!   femur's condyle center instead, the length catches a tibia cluster moved along the
//!   shank. The knee's own translations add to it: the gap directly (a few mm), the
//!   sliding and medial shift only to second order (a 27 mm sliding over a 0.39 m tibia
//!   adds 0.9 mm).

use nalgebra::Vector3;

/// The plausibility rules' thresholds (`tracking.workspace_radius`,
/// `tracking.max_length_mismatch`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plausibility {
    /// Largest distance (m) of a body's position from the tracking frame's origin.
    pub workspace_radius: f64,
    /// Largest difference (m) between an implied and the configured segment length.
    pub max_length_mismatch: f64,
}

impl Plausibility {
    /// Whether a body at `position` lies within the workspace. A non-finite position is
    /// left to the pose's own validation, which names it as such.
    pub fn within_workspace(&self, position: &[f64; 3]) -> bool {
        let r = Vector3::from(*position).norm();
        r.is_nan() || r <= self.workspace_radius
    }

    /// The first length rule `lengths` break, or `None`.
    pub fn check_lengths(&self, lengths: &SegmentLengths) -> Option<Implausible> {
        let over = |implied: f64, configured: f64| {
            let d = implied - configured;
            (d.is_nan() || d.abs() > self.max_length_mismatch).then_some(LengthMismatch {
                implied,
                configured,
                limit: self.max_length_mismatch,
            })
        };
        if let Some(m) = over(lengths.femur, lengths.femur_configured) {
            Some(Implausible::FemurLength(m))
        } else {
            over(lengths.tibia, lengths.tibia_configured).map(Implausible::TibiaLength)
        }
    }
}

/// The segment lengths one sample's bodies imply, and the configured ones (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentLengths {
    /// Femur length the bodies imply: hip center to condyle center (m).
    pub femur: f64,
    /// Tibia length the bodies imply: condyle center to ankle center (m).
    pub tibia: f64,
    /// Configured femur length, `patient.femur_length` (m).
    pub femur_configured: f64,
    /// Configured tibia length, `patient.tibia_length` (m).
    pub tibia_configured: f64,
}

/// A segment length the bodies imply that differs too much from the configured one (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LengthMismatch {
    /// The length the bodies imply (m).
    pub implied: f64,
    /// The configured length (m).
    pub configured: f64,
    /// The largest difference allowed, `tracking.max_length_mismatch` (m).
    pub limit: f64,
}

/// Why a sample was refused as implausible.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Implausible {
    /// The femur length the bodies imply does not match `patient.femur_length`.
    #[error(
        "femur length {:.1} mm (hip center to condyle center) differs from patient.femur_length \
         {:.1} mm by more than tracking.max_length_mismatch {:.1} mm: a pelvis or femur body \
         moved on the bone or is misassigned",
        1e3 * .0.implied, 1e3 * .0.configured, 1e3 * .0.limit
    )]
    FemurLength(LengthMismatch),
    /// The tibia length the bodies imply does not match `patient.tibia_length`.
    #[error(
        "tibia length {:.1} mm (condyle center to ankle center) differs from patient.tibia_length \
         {:.1} mm by more than tracking.max_length_mismatch {:.1} mm: a femur or tibia body \
         moved on the bone or is misassigned",
        1e3 * .0.implied, 1e3 * .0.configured, 1e3 * .0.limit
    )]
    TibiaLength(LengthMismatch),
}

impl Implausible {
    /// A key per rule, for counters and throttled logs (the message carries the numbers).
    pub fn kind(&self) -> &'static str {
        match self {
            Implausible::FemurLength(_) => "femur_length_mismatch",
            Implausible::TibiaLength(_) => "tibia_length_mismatch",
        }
    }

    /// The rule in words, without the sample's numbers: the same for every sample it
    /// refuses, so offline counts group by it.
    pub fn rule(&self) -> &'static str {
        match self {
            Implausible::FemurLength(_) => {
                "femur length (hip center to condyle center) off patient.femur_length by more than tracking.max_length_mismatch"
            }
            Implausible::TibiaLength(_) => {
                "tibia length (condyle center to ankle center) off patient.tibia_length by more than tracking.max_length_mismatch"
            }
        }
    }
}

/// What the workspace rule refuses a pose for (after the body's name).
pub const OUTSIDE_WORKSPACE: &str =
    "position farther than tracking.workspace_radius from the tracking frame's origin";

#[cfg(test)]
mod tests {
    use super::*;

    const RULES: Plausibility = Plausibility {
        workspace_radius: 5.0,
        max_length_mismatch: 0.015,
    };

    #[test]
    fn the_workspace_is_a_closed_ball_and_leaves_nan_to_validation() {
        assert!(RULES.within_workspace(&[3.0, 0.0, 4.0]));
        assert!(!RULES.within_workspace(&[3.0, 0.0, 4.001]));
        assert!(!RULES.within_workspace(&[1e300, 1e300, 0.0]));
        assert!(!RULES.within_workspace(&[f64::INFINITY, 0.0, 0.0]));
        assert!(RULES.within_workspace(&[f64::NAN, 0.0, 0.0]));
    }

    #[test]
    fn a_length_off_by_more_than_the_limit_is_named() {
        let l = |femur: f64, tibia: f64| SegmentLengths {
            femur,
            tibia,
            femur_configured: 0.453,
            tibia_configured: 0.372,
        };
        assert_eq!(
            RULES.check_lengths(&l(0.453 + 0.0149, 0.372 - 0.0149)),
            None
        );
        let e = RULES.check_lengths(&l(0.483, 0.372)).unwrap();
        assert_eq!(e.kind(), "femur_length_mismatch");
        assert!(
            e.to_string().starts_with("femur length 483.0 mm") && e.to_string().contains("453.0"),
            "{e}"
        );
        let e = RULES.check_lengths(&l(0.453, 0.342)).unwrap();
        assert_eq!(e.kind(), "tibia_length_mismatch");
        assert_eq!(
            RULES.check_lengths(&l(f64::NAN, 0.372)).map(|e| e.kind()),
            Some("femur_length_mismatch")
        );
    }
}
