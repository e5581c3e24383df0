//! Measured versus model: tracked rigid-body poses → measured points and joint angles →
//! the DH model on those angles → knee and foot errors and the paper's bound.
//! Pure computation, like `model/`: no I/O, no allocation per sample.

pub mod angles;
mod landmarks;
pub mod markers;
pub mod pairing;
pub mod pipeline;
mod plausibility;
pub mod pose;
pub mod propagation;
pub mod radius;
mod sampler;
pub mod uncertainty;

pub use landmarks::CtLandmarks;
pub use markers::{MarkerBody, MarkerError};
pub use pairing::{Body, Paired, Pairer, SkipReason};
pub use pipeline::{Measurement, Measurer, MeasurerError};
pub use plausibility::{
    Implausible, LengthMismatch, Plausibility, SegmentLengths, OUTSIDE_WORKSPACE,
};
pub use pose::RigidPose;
pub use propagation::InputNoise;
pub use sampler::{
    Outcome, Sample, Sampler, TrackedPose, CLOCK_STEP_CONFIRM, MAX_FRAME_ID_LEN, MAX_QUEUED_BYTES,
    MAX_QUEUED_POSES,
};

/// Why a sample produced no measurement. Never a number in disguise.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeasureError {
    /// A position or orientation component is NaN or infinite.
    #[error("{body}: {field} is not finite")]
    NotFinite {
        /// The body whose pose it is (`pelvis`, `femur`, `tibia`).
        body: &'static str,
        /// The offending field (`position`, `orientation`).
        field: &'static str,
    },
    /// The orientation quaternion is not of unit norm within the tolerance.
    #[error("{body}: orientation quaternion has norm {norm}, not 1 (tolerance {tolerance})")]
    NonUnitQuaternion {
        /// The body whose pose it is.
        body: &'static str,
        /// The quaternion's norm.
        norm: f64,
        /// The accepted distance of the norm from 1 ([`pose::QUATERNION_TOLERANCE`]).
        tolerance: f64,
    },
    /// The points of a segment do not span a frame (coincident points, parallel axes).
    #[error("{segment}: degenerate geometry: {reason}")]
    Degenerate {
        /// The segment (`femur`, `tibia`).
        segment: &'static str,
        /// What is degenerate, in words.
        reason: String,
    },
}
