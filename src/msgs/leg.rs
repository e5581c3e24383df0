//! `leg_msgs`: the leg-specific messages (`msg/msg/*.msg`).

use serde::{Deserialize, Serialize};

use super::common::{Header, Point, Vector3};
use super::ros_message;
use crate::model::{Anatomical, Joint, JOINT_NAMES};

/// `leg_msgs/msg/LegJointAngles`: anatomical values (rad, m), 0 = straight leg.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LegJointAngles {
    pub header: Header,
    pub body_align: f64,
    pub hip_flexion: f64,
    pub hip_adduction: f64,
    pub hip_rotation: f64,
    pub knee_flexion: f64,
    pub knee_sliding: f64,
    pub knee_varus: f64,
    pub knee_medial: f64,
    pub knee_gap: f64,
    pub knee_rotation: f64,
    #[serde(deserialize_with = "super::cdr::strict_string")]
    pub procedure: String,
}
ros_message!(
    LegJointAngles,
    "leg_msgs/msg/LegJointAngles",
    [
        ("header", "std_msgs/Header"),
        ("body_align", "float64"),
        ("hip_flexion", "float64"),
        ("hip_adduction", "float64"),
        ("hip_rotation", "float64"),
        ("knee_flexion", "float64"),
        ("knee_sliding", "float64"),
        ("knee_varus", "float64"),
        ("knee_medial", "float64"),
        ("knee_gap", "float64"),
        ("knee_rotation", "float64"),
        ("procedure", "string"),
    ]
);

impl LegJointAngles {
    /// The joint values in canonical (DH) order.
    pub fn anatomical(&self) -> Anatomical {
        Anatomical([
            self.body_align,
            self.hip_flexion,
            self.hip_adduction,
            self.hip_rotation,
            self.knee_flexion,
            self.knee_sliding,
            self.knee_varus,
            self.knee_medial,
            self.knee_gap,
            self.knee_rotation,
        ])
    }

    pub fn from_anatomical(header: Header, a: &Anatomical, procedure: String) -> Self {
        Self {
            header,
            body_align: a.get(Joint::BodyAlign),
            hip_flexion: a.get(Joint::HipFlexion),
            hip_adduction: a.get(Joint::HipAdduction),
            hip_rotation: a.get(Joint::HipRotation),
            knee_flexion: a.get(Joint::KneeFlexion),
            knee_sliding: a.get(Joint::KneeSliding),
            knee_varus: a.get(Joint::KneeVarus),
            knee_medial: a.get(Joint::KneeMedial),
            knee_gap: a.get(Joint::KneeGap),
            knee_rotation: a.get(Joint::KneeRotation),
            procedure,
        }
    }
}

/// `leg_msgs/msg/ModelError`: the DH model driven by the measured angles versus the
/// tracked leg, in the tracking frame (m).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelError {
    pub header: Header,
    pub knee_measured: Point,
    pub knee_model: Point,
    pub foot_measured: Point,
    pub foot_model: Point,
    pub knee_error: Vector3,
    pub foot_error: Vector3,
    pub foot_error_coupled: Vector3,
    pub knee_error_norm: f64,
    pub foot_error_norm: f64,
    pub foot_error_coupled_norm: f64,
    pub uncertainty_bound: f64,
    pub within_bound: bool,
    pub measured_angles: LegJointAngles,
    pub out_of_limits: Vec<String>,
}
ros_message!(
    ModelError,
    "leg_msgs/msg/ModelError",
    [
        ("header", "std_msgs/Header"),
        ("knee_measured", "geometry_msgs/Point"),
        ("knee_model", "geometry_msgs/Point"),
        ("foot_measured", "geometry_msgs/Point"),
        ("foot_model", "geometry_msgs/Point"),
        ("knee_error", "geometry_msgs/Vector3"),
        ("foot_error", "geometry_msgs/Vector3"),
        ("foot_error_coupled", "geometry_msgs/Vector3"),
        ("knee_error_norm", "float64"),
        ("foot_error_norm", "float64"),
        ("foot_error_coupled_norm", "float64"),
        ("uncertainty_bound", "float64"),
        ("within_bound", "bool"),
        ("measured_angles", "LegJointAngles"),
        ("out_of_limits", "string[]"),
    ]
);

impl ModelError {
    /// The message for one measured sample.
    pub fn from_measurement(header: Header, m: &crate::measure::Measurement) -> Self {
        let out_of_limits = JOINT_NAMES
            .iter()
            .zip(m.out_of_limits)
            .filter(|(_, out)| *out)
            .map(|(n, _)| (*n).to_owned())
            .collect();
        Self {
            measured_angles: LegJointAngles::from_anatomical(
                header.clone(),
                &m.angles,
                String::new(),
            ),
            header,
            knee_measured: m.knee_measured.into(),
            knee_model: m.knee_model.into(),
            foot_measured: m.foot_measured.into(),
            foot_model: m.foot_model.into(),
            knee_error: m.knee_error.into(),
            foot_error: m.foot_error.into(),
            foot_error_coupled: m.foot_error_coupled.into(),
            knee_error_norm: m.knee_error_norm,
            foot_error_norm: m.foot_error_norm,
            foot_error_coupled_norm: m.foot_error_coupled_norm,
            uncertainty_bound: m.uncertainty_bound,
            within_bound: m.within_bound,
            out_of_limits,
        }
    }

    /// The coupled model's error, and whether it is within the bound, from another
    /// measurement of the same sample (the learned model's).
    pub fn set_coupled(&mut self, m: &crate::measure::Measurement) {
        self.foot_error_coupled = m.foot_error_coupled.into();
        self.foot_error_coupled_norm = m.foot_error_coupled_norm;
        self.within_bound = m.within_bound;
    }
}

/// `leg_msgs/msg/KneeCalibration`: what the node is learning of the patient's knee and
/// hip centre (see `msg/msg/KneeCalibration.msg`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KneeCalibration {
    pub header: Header,
    pub samples: u64,
    pub flexion_knots: Vec<f64>,
    pub sliding_knots: Vec<f64>,
    pub medial_knots: Vec<f64>,
    pub gap_knots: Vec<f64>,
    pub knot_samples: Vec<u64>,
    pub prior_only: Vec<bool>,
    pub flexion_covered_min: f64,
    pub flexion_covered_max: f64,
    pub sliding_rms: f64,
    pub medial_rms: f64,
    pub gap_rms: f64,
    pub hip_center_valid: bool,
    pub hip_center: Point,
    pub hip_rms_residual: f64,
    pub hip_range_of_motion: f64,
    pub outliers: u64,
    pub applicable: bool,
    pub status: String,
}
ros_message!(
    KneeCalibration,
    "leg_msgs/msg/KneeCalibration",
    [
        ("header", "std_msgs/Header"),
        ("samples", "uint64"),
        ("flexion_knots", "float64[]"),
        ("sliding_knots", "float64[]"),
        ("medial_knots", "float64[]"),
        ("gap_knots", "float64[]"),
        ("knot_samples", "uint64[]"),
        ("prior_only", "bool[]"),
        ("flexion_covered_min", "float64"),
        ("flexion_covered_max", "float64"),
        ("sliding_rms", "float64"),
        ("medial_rms", "float64"),
        ("gap_rms", "float64"),
        ("hip_center_valid", "bool"),
        ("hip_center", "geometry_msgs/Point"),
        ("hip_rms_residual", "float64"),
        ("hip_range_of_motion", "float64"),
        ("outliers", "uint64"),
        ("applicable", "bool"),
        ("status", "string"),
    ]
);
