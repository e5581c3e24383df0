//! `leg_msgs`: the leg-specific messages (`msg/msg/*.msg`).

use serde::{Deserialize, Serialize};

use super::common::{Header, Point, Vector3};
use super::ros_message;
use crate::model::{Anatomical, Joint, JOINT_NAMES};

/// `leg_msgs/msg/LegJointAngles`: anatomical values (rad, m), 0 = straight leg.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LegJointAngles {
    /// Stamp of the pose; frame W (the hip center) or empty.
    pub header: Header,
    /// m, superior shift of the whole leg (link 1).
    pub body_align: f64,
    /// rad, hip flexion (link 2).
    pub hip_flexion: f64,
    /// rad, hip adduction (link 3).
    pub hip_adduction: f64,
    /// rad, hip internal rotation (link 4).
    pub hip_rotation: f64,
    /// rad, knee flexion (link 5).
    pub knee_flexion: f64,
    /// m, anterior tibial translation (link 6).
    pub knee_sliding: f64,
    /// rad, knee varus (link 7).
    pub knee_varus: f64,
    /// m, medial tibial translation (link 8).
    pub knee_medial: f64,
    /// m, knee distraction (link 9).
    pub knee_gap: f64,
    /// rad, tibial internal rotation (link 10).
    pub knee_rotation: f64,
    #[serde(deserialize_with = "super::cdr::strict_string")]
    /// The procedure the values are for (its locked joints must be 0); empty = the configured one.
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

    /// The message of anatomical values `a` (canonical order), with `header` and `procedure`.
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
    /// Stamp of the tracking sample; frame_id the tracking frame.
    pub header: Header,
    /// m, the knee (femoral condyle center) as tracked.
    pub knee_measured: Point,
    /// m, the knee as the model puts it.
    pub knee_model: Point,
    /// m, the foot (ankle center) as tracked.
    pub foot_measured: Point,
    /// m, the foot as the model puts it.
    pub foot_model: Point,
    /// m, `knee_model − knee_measured`.
    pub knee_error: Vector3,
    /// m, `foot_model − foot_measured`.
    pub foot_error: Vector3,
    /// m, the coupled model's foot (knee translations from the coupling curves) − `foot_measured`.
    pub foot_error_coupled: Vector3,
    /// m, `|knee_error|`.
    pub knee_error_norm: f64,
    /// m, `|foot_error|`.
    pub foot_error_norm: f64,
    /// m, `|foot_error_coupled|`.
    pub foot_error_coupled_norm: f64,
    /// m, e_max: the model's foot uncertainty bound (`docs/model.md` §8).
    pub uncertainty_bound: f64,
    /// `foot_error_coupled_norm <= uncertainty_bound`.
    pub within_bound: bool,
    /// The measured joint values the model was driven with, out-of-limit ones as measured.
    pub measured_angles: LegJointAngles,
    /// Canonical names of the measured joints outside their configured limits.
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
/// hip center (see `msg/msg/KneeCalibration.msg`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KneeCalibration {
    /// Stamp of the estimate; frame_id empty (knots are joint values).
    pub header: Header,
    /// Tracking samples learned from since learning (re)started.
    pub samples: u64,
    /// rad, knee-flexion knots of the three curves.
    pub flexion_knots: Vec<f64>,
    /// m, anterior tibial translation at each knot.
    pub sliding_knots: Vec<f64>,
    /// m, medial tibial translation at each knot.
    pub medial_knots: Vec<f64>,
    /// m, knee distraction at each knot.
    pub gap_knots: Vec<f64>,
    /// Samples nearest each knot since the knee curves started under the current hip center.
    pub knot_samples: Vec<u64>,
    /// True where the data weigh less than the prior: the knot mostly keeps the configured curve.
    pub prior_only: Vec<bool>,
    /// rad, the least knee flexion learned from.
    pub flexion_covered_min: f64,
    /// rad, the greatest knee flexion learned from.
    pub flexion_covered_max: f64,
    /// m, RMS residual of the fitted sliding.
    pub sliding_rms: f64,
    /// m, RMS residual of the fitted medial translation.
    pub medial_rms: f64,
    /// m, RMS residual of the fitted gap.
    pub gap_rms: f64,
    /// False while the hip motion cannot determine the hip center.
    pub hip_center_valid: bool,
    /// m, the SCoRE hip center in the pelvis body's frame.
    pub hip_center: Point,
    /// m, RMS residual of the SCoRE fit.
    pub hip_rms_residual: f64,
    /// rad, the hip's range of motion the hip center was fitted from.
    pub hip_range_of_motion: f64,
    /// Samples the knee curves refused as outliers since they (re)started.
    pub outliers: u64,
    /// True when `~/apply_calibration` would be accepted.
    pub applicable: bool,
    /// Empty when applicable; else why not.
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
