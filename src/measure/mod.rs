//! Measured versus model: tracked rigid-body poses → measured points and joint angles →
//! the DH model on those angles → knee and foot errors and the paper's bound.
//! Pure computation, like `model/`: no I/O, no allocation per sample.

pub mod angles;
mod landmarks;
pub mod pairing;
pub mod pipeline;
mod plausibility;
pub mod pose;
mod sampler;
pub mod uncertainty;

pub use landmarks::CtLandmarks;
pub use pairing::{Body, Paired, Pairer, SkipReason};
pub use pipeline::{Measurement, Measurer, MeasurerError};
pub use plausibility::{
    Implausible, LengthMismatch, Plausibility, SegmentLengths, OUTSIDE_WORKSPACE,
};
pub use pose::RigidPose;
pub use sampler::{
    Outcome, Sample, Sampler, TrackedPose, CLOCK_STEP_CONFIRM, MAX_FRAME_ID_LEN, MAX_QUEUED_BYTES,
    MAX_QUEUED_POSES,
};

/// Why a sample produced no measurement. Never a number in disguise.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeasureError {
    #[error("{body}: {field} is not finite")]
    NotFinite {
        body: &'static str,
        field: &'static str,
    },
    #[error("{body}: orientation quaternion has norm {norm}, not 1 (tolerance {tolerance})")]
    NonUnitQuaternion {
        body: &'static str,
        norm: f64,
        tolerance: f64,
    },
    #[error("{segment}: degenerate geometry: {reason}")]
    Degenerate {
        segment: &'static str,
        reason: String,
    },
}
