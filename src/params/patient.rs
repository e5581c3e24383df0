//! The patient the model, the measurement and the CLI run with: the leg, its limits and
//! procedures, the CT calibration, the knee curves and where tracking arrives. It is the
//! model half of [`Settings`], read through the one schema like every other parameter, so
//! a file may give only some keys and the rest keep their defaults. Every error names the
//! parameter (dotted, as `ros2 param` shows it) and the reason.

use std::collections::BTreeMap;

use nalgebra::{UnitQuaternion, Vector3};

use super::error::ParamError;
use crate::measure::uncertainty::UncertaintyInputs;
use crate::measure::{CtLandmarks, Measurer, MeasurerError, Plausibility};
use crate::model::{
    Joint, JointLimits, KneeCoupling, Leg, LegError, Limit, Procedure, Side, JOINT_COUNT,
};

/// The validated configuration. Construct it through [`LegConfig::builtin`],
/// [`LegConfig::from_yaml_str`], [`LegConfig::from_file`] or [`Settings`](super::Settings).
#[derive(Debug, Clone, PartialEq)]
pub struct LegConfig {
    /// Which leg: right, or the mirror-image left (docs/model.md §1).
    pub side: Side,
    /// Femur length L4 from the CT: hip center to the center of the femoral condyles (m).
    pub femur_length: f64,
    /// Tibia length L10 from the CT: top of the tibia to the ankle center (m).
    pub tibia_length: f64,
    /// Joint limits, per joint (rad for revolute joints, m for prismatic ones).
    pub limits: JointLimits,
    /// The configured procedures, by name: which joints each one moves.
    pub procedures: BTreeMap<String, Procedure>,
    /// The procedure used when a command names none.
    pub procedure: String,
    /// The CT calibration of the three tracked rigid bodies.
    pub calibration: CtLandmarks,
    /// The inputs of the paper's uncertainty bound.
    pub uncertainty: UncertaintyInputs,
    /// The knee coupling curves' knots.
    pub coupling: CouplingKnots,
    /// Where tracking arrives and how it is paired and judged.
    pub tracking: TrackingConfig,
}

/// The knee translations as functions of flexion: knots of shape-preserving cubics
/// (rad → m), one flexion grid for the three.
#[derive(Debug, Clone, PartialEq)]
pub struct CouplingKnots {
    /// Knee flexion at the knots, strictly increasing (rad).
    pub flexion_knots: Vec<f64>,
    /// Knee sliding (anterior tibial translation) at the flexion knots (m).
    pub sliding_knots: Vec<f64>,
    /// Medial tibial translation at the flexion knots (m).
    pub medial_knots: Vec<f64>,
    /// Knee distraction (gap) at the flexion knots (m).
    pub gap_knots: Vec<f64>,
}

/// Where the tracked rigid bodies arrive and how their stamps are paired.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingConfig {
    /// Topic names, relative (to the node's namespace) or absolute.
    pub pelvis_topic: String,
    /// Femur rigid body's topic (`geometry_msgs/msg/PoseStamped`).
    pub femur_topic: String,
    /// Tibia rigid body's topic (`geometry_msgs/msg/PoseStamped`).
    pub tibia_topic: String,
    /// Largest stamp difference (s) between the three bodies of one sample.
    pub pairing_tolerance: f64,
    /// Largest distance (m) of a tracked body from the tracking frame's origin.
    pub workspace_radius: f64,
    /// Largest difference (m) between a segment length the tracked bodies imply and the
    /// configured one.
    pub max_length_mismatch: f64,
}

impl TrackingConfig {
    /// The rules a tracked sample must pass to be measured.
    pub fn plausibility(&self) -> Plausibility {
        Plausibility {
            workspace_radius: self.workspace_radius,
            max_length_mismatch: self.max_length_mismatch,
        }
    }
}

fn invalid(key: impl Into<String>, reason: impl Into<String>) -> ParamError {
    ParamError::invalid(key, reason)
}

/// The procedure `name` of `procedures`; "" selects `default`.
pub fn procedure_named<'a>(
    procedures: &'a BTreeMap<String, Procedure>,
    default: &str,
    name: &str,
) -> Result<&'a Procedure, String> {
    let name = if name.is_empty() { default } else { name };
    procedures.get(name).ok_or_else(|| {
        format!(
            "unknown procedure '{name}' (configured: {})",
            procedures.keys().cloned().collect::<Vec<_>>().join(", ")
        )
    })
}

impl LegConfig {
    /// Every slot unset: only a start for [`Settings::from_params`], which fills all.
    pub(crate) fn blank() -> Self {
        let nan3 = Vector3::repeat(f64::NAN);
        Self {
            side: Side::Right,
            femur_length: f64::NAN,
            tibia_length: f64::NAN,
            limits: JointLimits(
                [Limit {
                    lower: f64::NAN,
                    upper: f64::NAN,
                }; JOINT_COUNT],
            ),
            procedures: BTreeMap::new(),
            procedure: String::new(),
            calibration: CtLandmarks {
                hip_center: nan3,
                pelvis_body_from_w: UnitQuaternion::identity(),
                condyle_center: nan3,
                femur_ml_axis: nan3,
                tibia_top: nan3,
                ankle_center: nan3,
                tibia_ml_axis: nan3,
            },
            uncertainty: UncertaintyInputs {
                phi: f64::NAN,
                k_c: f64::NAN,
                k_xz: f64::NAN,
                k_ts_max: f64::NAN,
            },
            coupling: CouplingKnots {
                flexion_knots: Vec::new(),
                sliding_knots: Vec::new(),
                medial_knots: Vec::new(),
                gap_knots: Vec::new(),
            },
            tracking: TrackingConfig {
                pelvis_topic: String::new(),
                femur_topic: String::new(),
                tibia_topic: String::new(),
                pairing_tolerance: f64::NAN,
                workspace_radius: f64::NAN,
                max_length_mismatch: f64::NAN,
            },
        }
    }

    /// The leg this configuration describes.
    pub fn leg(&self) -> Result<Leg, LegError> {
        Leg::new(self.side, self.femur_length, self.tibia_length)
    }

    /// The knee translations as curves of knee flexion.
    pub fn knee_coupling(&self) -> Result<KneeCoupling, crate::model::coupling::CouplingError> {
        let k = &self.coupling;
        KneeCoupling::new(
            &k.flexion_knots,
            [&k.sliding_knots, &k.medial_knots, &k.gap_knots],
        )
    }

    /// The measurement pipeline of this patient.
    pub fn measurer(&self) -> Result<Measurer, MeasurerError> {
        Measurer::new(
            self.side,
            self.femur_length,
            self.tibia_length,
            &self.calibration,
            &self.limits,
            self.knee_coupling()?,
            &self.uncertainty,
        )
    }

    /// A procedure by name; `None` or "" selects the configured default.
    pub fn procedure(&self, name: Option<&str>) -> Result<&Procedure, ParamError> {
        procedure_named(&self.procedures, &self.procedure, name.unwrap_or_default())
            .map_err(|why| invalid("procedure", why))
    }

    /// What the schema cannot check one value at a time.
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        for joint in Joint::ALL {
            let Limit { lower, upper } = self.limits.get(joint);
            let key = format!("joint_limits.{joint}");
            if lower > upper {
                return Err(invalid(
                    key,
                    format!("inverted limit: lower {lower} is above upper {upper}"),
                ));
            }
            if !(lower <= 0.0 && 0.0 <= upper) {
                return Err(invalid(
                    key,
                    format!(
                        "the straight leg (0) must lie inside the limit [{lower}, {upper}]: \
                         it is the start pose and the value of a locked joint"
                    ),
                ));
            }
        }
        self.procedure(None)?;
        let c = &self.calibration;
        for (key, v) in [
            ("calibration.femur.ml_axis", c.femur_ml_axis),
            ("calibration.tibia.ml_axis", c.tibia_ml_axis),
        ] {
            if v.norm() < 1e-3 {
                return Err(invalid(
                    key,
                    "is (nearly) a zero vector: it must point lateral",
                ));
            }
        }
        if (c.ankle_center - c.tibia_top).norm() < 1e-3 {
            return Err(invalid(
                "calibration.tibia.ankle_center",
                "coincides with tibia_top: the tibial mechanical axis is undefined",
            ));
        }
        let k = &self.coupling;
        for (key, knots) in [
            ("coupling.sliding_knots", &k.sliding_knots),
            ("coupling.medial_knots", &k.medial_knots),
            ("coupling.gap_knots", &k.gap_knots),
        ] {
            if knots.len() != k.flexion_knots.len() {
                return Err(invalid(
                    key,
                    format!(
                        "needs one value per coupling.flexion_knots entry ({}), got {}",
                        k.flexion_knots.len(),
                        knots.len()
                    ),
                ));
            }
        }
        if k.flexion_knots.windows(2).any(|w| w[1] <= w[0]) {
            return Err(invalid(
                "coupling.flexion_knots",
                "must be strictly increasing",
            ));
        }
        // What is checked here is all a model build can refuse (lengths and knots by the
        // schema, the rest above): the node's model is then built once, and the fuzz
        // target `config_yaml` builds every accepted configuration.
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_is_the_default_patient() {
        let c = LegConfig::builtin();
        assert_eq!(c.side, Side::Right);
        assert_eq!(c.femur_length, 0.453);
        assert_eq!(c.tibia_length, 0.372);
        assert_eq!(c.procedure, "full");
        assert_eq!(c.procedure(None).unwrap().free, [true; JOINT_COUNT]);
        let hip = c.limits.get(Joint::HipFlexion);
        // Hip extension 10° (docs/model.md §10), flexion 120° (AAOS).
        assert!((hip.lower.to_degrees() + 10.0).abs() < 1e-12);
        assert!((hip.upper.to_degrees() - 120.0).abs() < 1e-12);
    }

    #[test]
    fn params_yaml_round_trips() {
        let mut c = LegConfig::builtin();
        c.femur_length = 0.4531;
        c.side = Side::Left;
        c.calibration.condyle_center = Vector3::new(0.01, -0.02, -0.45);
        c.calibration.pelvis_body_from_w = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
        c.coupling.sliding_knots = vec![0.0, 0.01, 0.02];
        let text = c.to_params_yaml();
        let back = LegConfig::from_yaml_str(&text).unwrap();
        assert_eq!(back.femur_length, c.femur_length);
        assert_eq!(back.side, c.side);
        assert_eq!(back.limits, c.limits);
        assert_eq!(back.procedures, c.procedures);
        assert_eq!(back.coupling, c.coupling);
        assert_eq!(back.tracking, c.tracking);
        assert_eq!(
            back.calibration.condyle_center,
            c.calibration.condyle_center
        );
        let angle = back
            .calibration
            .pelvis_body_from_w
            .angle_to(&c.calibration.pelvis_body_from_w);
        assert!(angle < 1e-12);
    }

    #[test]
    fn knee_arthroscopy_frees_the_papers_links() {
        let c = LegConfig::builtin();
        let p = c.procedure(Some("knee_arthroscopy")).unwrap();
        let free: Vec<usize> = (0..JOINT_COUNT)
            .filter(|i| p.free[*i])
            .map(|i| i + 1)
            .collect();
        assert_eq!(free, vec![1, 2, 3, 5, 7, 8, 10]);
    }
}
