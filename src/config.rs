//! The parameter file: `leg_dh: ros__parameters: {...}`, the same file the ROS 2 node
//! loads. A user's file may give only some keys; every other key takes its value from
//! the embedded `config/default.yaml`. Every error names the parameter (dotted, as
//! `ros2 param` shows it) and the reason, and a refused file changes nothing.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::Deserialize;
use serde_yaml_ng::Value;

use crate::model::{
    Joint, JointLimits, Leg, LegError, Limit, Procedure, Side, JOINT_COUNT, JOINT_NAMES,
};

/// `config/default.yaml`, compiled in so every command runs without a config file.
pub const DEFAULT_YAML: &str = include_str!("../config/default.yaml");

/// The node name whose section is read (ROS 2 also applies `/**` to every node).
pub const NODE_NAME: &str = "leg_dh";

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("malformed config: {0}")]
    Malformed(String),
    #[error("{key}: {reason}")]
    Invalid { key: String, reason: String },
}

impl ConfigError {
    fn invalid(key: impl Into<String>, reason: impl Into<String>) -> Self {
        ConfigError::Invalid {
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// The offending parameter, when the error is about one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Invalid { key, .. } => Some(key),
            _ => None,
        }
    }
}

/// The validated configuration. Construct it only through [`LegConfig::builtin`],
/// [`LegConfig::from_yaml_str`] or [`LegConfig::from_file`].
#[derive(Debug, Clone, PartialEq)]
pub struct LegConfig {
    pub side: Side,
    pub femur_length: f64,
    pub tibia_length: f64,
    pub limits: JointLimits,
    pub procedures: BTreeMap<String, Procedure>,
    /// The procedure used when a command names none.
    pub procedure: String,
    pub calibration: Calibration,
    pub uncertainty: UncertaintyInputs,
    pub coupling: CouplingKnots,
    pub tracking: TrackingConfig,
}

/// CT calibration of the three rigid bodies; every point in its own body's frame (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    pub hip_center: Vector3<f64>,
    /// W's axes expressed in the pelvis body's frame.
    pub model_frame_orientation: UnitQuaternion<f64>,
    pub condyle_center: Vector3<f64>,
    /// Femoral medio-lateral axis, pointing lateral (unit).
    pub femur_ml_axis: Vector3<f64>,
    pub tibia_top: Vector3<f64>,
    pub ankle_center: Vector3<f64>,
    /// Tibial medio-lateral axis, pointing lateral (unit).
    pub tibia_ml_axis: Vector3<f64>,
}

/// Inputs of the paper's uncertainty bound (SPEC eqs 5–12), SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UncertaintyInputs {
    pub phi: f64,
    pub k_c: f64,
    pub k_xz: f64,
    pub k_ts_max: f64,
}

/// Knee sliding as a function of flexion: knots of a monotone cubic (rad → m).
#[derive(Debug, Clone, PartialEq)]
pub struct CouplingKnots {
    pub flexion_knots: Vec<f64>,
    pub sliding_knots: Vec<f64>,
}

/// Where the tracked rigid bodies arrive and how their stamps are paired.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingConfig {
    pub pelvis_topic: String,
    pub femur_topic: String,
    pub tibia_topic: String,
    /// Largest stamp difference (s) between the three bodies of one sample.
    pub pairing_tolerance: f64,
}

/// Quaternions further than this from unit norm are refused rather than normalised.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

// The file's shape: every key optional so a partial file merges onto the defaults;
// unknown keys are refused so a typo never passes as "use the default".
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParams {
    patient: Option<RawPatient>,
    joint_limits: Option<BTreeMap<String, RawLimit>>,
    procedure: Option<String>,
    procedures: Option<BTreeMap<String, Vec<String>>>,
    calibration: Option<RawCalibration>,
    uncertainty: Option<RawUncertainty>,
    coupling: Option<RawCoupling>,
    tracking: Option<RawTracking>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCalibration {
    pelvis: Option<RawPelvis>,
    femur: Option<RawFemur>,
    tibia: Option<RawTibia>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPelvis {
    hip_center: Option<[f64; 3]>,
    model_frame_orientation: Option<[f64; 4]>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFemur {
    condyle_center: Option<[f64; 3]>,
    ml_axis: Option<[f64; 3]>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTibia {
    tibia_top: Option<[f64; 3]>,
    ankle_center: Option<[f64; 3]>,
    ml_axis: Option<[f64; 3]>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawUncertainty {
    phi: Option<f64>,
    k_c: Option<f64>,
    k_xz: Option<f64>,
    k_ts_max: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCoupling {
    flexion_knots: Option<Vec<f64>>,
    sliding_knots: Option<Vec<f64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTracking {
    pelvis_topic: Option<String>,
    femur_topic: Option<String>,
    tibia_topic: Option<String>,
    pairing_tolerance: Option<f64>,
}

fn set<T>(slot: &mut T, value: Option<T>) {
    if let Some(v) = value {
        *slot = v;
    }
}

fn set_vec(slot: &mut Vector3<f64>, value: Option<[f64; 3]>) {
    if let Some(v) = value {
        *slot = Vector3::from(v);
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPatient {
    side: Option<Side>,
    femur_length: Option<f64>,
    tibia_length: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLimit {
    lower: Option<f64>,
    upper: Option<f64>,
}

impl LegConfig {
    /// The embedded default patient (right leg, L4 = 0.453 m, L10 = 0.372 m).
    pub fn builtin() -> Self {
        Self::parse_onto(None, DEFAULT_YAML)
            .expect("embedded config/default.yaml is complete and valid (tested)")
    }

    /// A parameter file merged onto the built-in defaults.
    pub fn from_yaml_str(text: &str) -> Result<Self, ConfigError> {
        Self::parse_onto(Some(Self::builtin()), text)
    }

    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_yaml_str(&text)
    }

    /// The whole configuration as a parameter file, in the shape of `config/default.yaml`
    /// (what `simulate` writes next to a bag). Reading it back gives the same config.
    pub fn to_params_yaml(&self) -> String {
        let v3 = |v: &Vector3<f64>| vec![v.x, v.y, v.z];
        let q = self.calibration.model_frame_orientation.quaternion();
        let limits: BTreeMap<&str, serde_json::Value> = Joint::ALL
            .iter()
            .map(|j| {
                let l = self.limits.get(*j);
                (
                    j.name(),
                    serde_json::json!({"lower": l.lower, "upper": l.upper}),
                )
            })
            .collect();
        let procedures: BTreeMap<&str, Vec<&str>> = self
            .procedures
            .iter()
            .map(|(name, p)| {
                let free = Joint::ALL
                    .iter()
                    .filter(|j| p.is_free(**j))
                    .map(|j| j.name())
                    .collect();
                (name.as_str(), free)
            })
            .collect();
        let c = &self.calibration;
        let params = serde_json::json!({
            "patient": {"side": self.side.name(), "femur_length": self.femur_length, "tibia_length": self.tibia_length},
            "joint_limits": limits,
            "procedure": self.procedure,
            "procedures": procedures,
            "calibration": {
                "pelvis": {"hip_center": v3(&c.hip_center), "model_frame_orientation": [q.i, q.j, q.k, q.w]},
                "femur": {"condyle_center": v3(&c.condyle_center), "ml_axis": v3(&c.femur_ml_axis)},
                "tibia": {"tibia_top": v3(&c.tibia_top), "ankle_center": v3(&c.ankle_center), "ml_axis": v3(&c.tibia_ml_axis)},
            },
            "uncertainty": {"phi": self.uncertainty.phi, "k_c": self.uncertainty.k_c, "k_xz": self.uncertainty.k_xz, "k_ts_max": self.uncertainty.k_ts_max},
            "coupling": {"flexion_knots": self.coupling.flexion_knots, "sliding_knots": self.coupling.sliding_knots},
            "tracking": {
                "pelvis_topic": self.tracking.pelvis_topic, "femur_topic": self.tracking.femur_topic,
                "tibia_topic": self.tracking.tibia_topic, "pairing_tolerance": self.tracking.pairing_tolerance,
            },
        });
        let doc = serde_json::json!({ NODE_NAME: { "ros__parameters": params } });
        // serde_json values always serialise to YAML; an empty string cannot happen.
        serde_yaml_ng::to_string(&doc).unwrap_or_default()
    }

    /// The leg this configuration describes.
    pub fn leg(&self) -> Result<Leg, LegError> {
        Leg::new(self.side, self.femur_length, self.tibia_length)
    }

    /// A procedure by name; `None` or "" selects the configured default.
    pub fn procedure(&self, name: Option<&str>) -> Result<&Procedure, ConfigError> {
        let name = match name {
            Some(n) if !n.is_empty() => n,
            _ => self.procedure.as_str(),
        };
        self.procedures.get(name).ok_or_else(|| {
            ConfigError::invalid(
                "procedure",
                format!(
                    "unknown procedure '{name}' (configured: {})",
                    self.procedures
                        .keys()
                        .cloned()
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })
    }

    fn parse_onto(base: Option<Self>, text: &str) -> Result<Self, ConfigError> {
        let raw = parse_raw(text)?;
        let mut cfg = match base {
            Some(b) => b,
            // The embedded default must give every key itself; this blank is only its start.
            None => Self {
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
                calibration: Calibration {
                    hip_center: Vector3::repeat(f64::NAN),
                    model_frame_orientation: UnitQuaternion::identity(),
                    condyle_center: Vector3::repeat(f64::NAN),
                    femur_ml_axis: Vector3::repeat(f64::NAN),
                    tibia_top: Vector3::repeat(f64::NAN),
                    ankle_center: Vector3::repeat(f64::NAN),
                    tibia_ml_axis: Vector3::repeat(f64::NAN),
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
                },
                tracking: TrackingConfig {
                    pelvis_topic: String::new(),
                    femur_topic: String::new(),
                    tibia_topic: String::new(),
                    pairing_tolerance: f64::NAN,
                },
            },
        };
        cfg.apply(raw)?;
        cfg.validate()?;
        Ok(cfg)
    }

    fn apply(&mut self, raw: RawParams) -> Result<(), ConfigError> {
        if let Some(p) = raw.patient {
            if let Some(side) = p.side {
                self.side = side;
            }
            if let Some(v) = p.femur_length {
                self.femur_length = v;
            }
            if let Some(v) = p.tibia_length {
                self.tibia_length = v;
            }
        }
        for (name, limit) in raw.joint_limits.unwrap_or_default() {
            let joint = known_joint(&format!("joint_limits.{name}"), &name)?;
            let slot = &mut self.limits.0[joint.index()];
            if let Some(v) = limit.lower {
                slot.lower = v;
            }
            if let Some(v) = limit.upper {
                slot.upper = v;
            }
        }
        for (name, joints) in raw.procedures.unwrap_or_default() {
            let key = format!("procedures.{name}");
            let mut free = [false; JOINT_COUNT];
            for j in &joints {
                let joint = known_joint(&key, j)?;
                if free[joint.index()] {
                    return Err(ConfigError::invalid(
                        key,
                        format!("joint '{j}' is listed twice"),
                    ));
                }
                free[joint.index()] = true;
            }
            self.procedures
                .insert(name.clone(), Procedure { name, free });
        }
        if let Some(p) = raw.procedure {
            self.procedure = p;
        }
        let c = raw.calibration.unwrap_or_default();
        let cal = &mut self.calibration;
        let pelvis = c.pelvis.unwrap_or_default();
        set_vec(&mut cal.hip_center, pelvis.hip_center);
        if let Some([x, y, z, w]) = pelvis.model_frame_orientation {
            cal.model_frame_orientation = unit_quaternion(
                "calibration.pelvis.model_frame_orientation",
                Quaternion::new(w, x, y, z),
            )?;
        }
        let femur = c.femur.unwrap_or_default();
        set_vec(&mut cal.condyle_center, femur.condyle_center);
        set_vec(&mut cal.femur_ml_axis, femur.ml_axis);
        let tibia = c.tibia.unwrap_or_default();
        set_vec(&mut cal.tibia_top, tibia.tibia_top);
        set_vec(&mut cal.ankle_center, tibia.ankle_center);
        set_vec(&mut cal.tibia_ml_axis, tibia.ml_axis);
        let u = raw.uncertainty.unwrap_or_default();
        set(&mut self.uncertainty.phi, u.phi);
        set(&mut self.uncertainty.k_c, u.k_c);
        set(&mut self.uncertainty.k_xz, u.k_xz);
        set(&mut self.uncertainty.k_ts_max, u.k_ts_max);
        let k = raw.coupling.unwrap_or_default();
        set(&mut self.coupling.flexion_knots, k.flexion_knots);
        set(&mut self.coupling.sliding_knots, k.sliding_knots);
        let t = raw.tracking.unwrap_or_default();
        set(&mut self.tracking.pelvis_topic, t.pelvis_topic);
        set(&mut self.tracking.femur_topic, t.femur_topic);
        set(&mut self.tracking.tibia_topic, t.tibia_topic);
        set(&mut self.tracking.pairing_tolerance, t.pairing_tolerance);
        Ok(())
    }

    fn validate(&self) -> Result<(), ConfigError> {
        for (key, v) in [
            ("patient.femur_length", self.femur_length),
            ("patient.tibia_length", self.tibia_length),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::invalid(
                    key,
                    format!("must be a positive length in metres, got {v}"),
                ));
            }
        }
        for joint in Joint::ALL {
            let Limit { lower, upper } = self.limits.get(joint);
            let key = format!("joint_limits.{joint}");
            if !(lower.is_finite() && upper.is_finite()) {
                return Err(ConfigError::invalid(
                    key,
                    format!("lower and upper must be finite numbers, got [{lower}, {upper}]"),
                ));
            }
            if lower > upper {
                return Err(ConfigError::invalid(
                    key,
                    format!("inverted limit: lower {lower} is above upper {upper}"),
                ));
            }
            if !(lower <= 0.0 && 0.0 <= upper) {
                return Err(ConfigError::invalid(
                    key,
                    format!(
                        "the straight leg (0) must lie inside the limit [{lower}, {upper}]: \
                         it is the start pose and the value of a locked joint"
                    ),
                ));
            }
        }
        self.procedure(None)?;
        self.validate_measurement_inputs()
    }

    fn validate_measurement_inputs(&self) -> Result<(), ConfigError> {
        let c = &self.calibration;
        for (key, v) in [
            ("calibration.pelvis.hip_center", c.hip_center),
            ("calibration.femur.condyle_center", c.condyle_center),
            ("calibration.femur.ml_axis", c.femur_ml_axis),
            ("calibration.tibia.tibia_top", c.tibia_top),
            ("calibration.tibia.ankle_center", c.ankle_center),
            ("calibration.tibia.ml_axis", c.tibia_ml_axis),
        ] {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(ConfigError::invalid(
                    key,
                    format!("must be 3 finite numbers, got {:?}", v.as_slice()),
                ));
            }
        }
        for (key, v) in [
            ("calibration.femur.ml_axis", c.femur_ml_axis),
            ("calibration.tibia.ml_axis", c.tibia_ml_axis),
        ] {
            if v.norm() < 1e-9 {
                return Err(ConfigError::invalid(
                    key,
                    "is a zero vector: it must point lateral",
                ));
            }
        }
        if (c.ankle_center - c.tibia_top).norm() < 1e-3 {
            return Err(ConfigError::invalid(
                "calibration.tibia.ankle_center",
                "coincides with tibia_top: the tibial mechanical axis is undefined",
            ));
        }
        let u = &self.uncertainty;
        for (key, v) in [
            ("uncertainty.phi", u.phi),
            ("uncertainty.k_c", u.k_c),
            ("uncertainty.k_xz", u.k_xz),
            ("uncertainty.k_ts_max", u.k_ts_max),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::invalid(
                    key,
                    format!("must be a finite, non-negative number, got {v}"),
                ));
            }
        }
        let k = &self.coupling;
        if k.flexion_knots.len() != k.sliding_knots.len() || k.flexion_knots.len() < 2 {
            return Err(ConfigError::invalid(
                "coupling",
                format!(
                    "flexion_knots and sliding_knots need the same length, at least 2 (got {} and {})",
                    k.flexion_knots.len(),
                    k.sliding_knots.len()
                ),
            ));
        }
        for (key, knots) in [
            ("coupling.flexion_knots", &k.flexion_knots),
            ("coupling.sliding_knots", &k.sliding_knots),
        ] {
            if let Some(v) = knots.iter().find(|v| !v.is_finite()) {
                return Err(ConfigError::invalid(
                    key,
                    format!("must be finite numbers, got {v}"),
                ));
            }
        }
        if k.flexion_knots.windows(2).any(|w| w[1] <= w[0]) {
            return Err(ConfigError::invalid(
                "coupling.flexion_knots",
                "must be strictly increasing",
            ));
        }
        let rising = k.sliding_knots.windows(2).all(|w| w[1] >= w[0]);
        let falling = k.sliding_knots.windows(2).all(|w| w[1] <= w[0]);
        if !(rising || falling) {
            return Err(ConfigError::invalid(
                "coupling.sliding_knots",
                "must be monotone (the curve is a monotone cubic)",
            ));
        }
        let t = &self.tracking;
        for (key, topic) in [
            ("tracking.pelvis_topic", &t.pelvis_topic),
            ("tracking.femur_topic", &t.femur_topic),
            ("tracking.tibia_topic", &t.tibia_topic),
        ] {
            if !topic.starts_with('/') || topic.len() < 2 || topic.contains(char::is_whitespace) {
                return Err(ConfigError::invalid(
                    key,
                    format!("'{topic}' is not an absolute ROS topic name"),
                ));
            }
        }
        if !(t.pairing_tolerance.is_finite() && t.pairing_tolerance >= 0.0) {
            return Err(ConfigError::invalid(
                "tracking.pairing_tolerance",
                format!(
                    "must be a finite, non-negative time in seconds, got {}",
                    t.pairing_tolerance
                ),
            ));
        }
        Ok(())
    }
}

/// A unit quaternion from a config value; refused if its norm is off by more than
/// [`QUATERNION_NORM_TOLERANCE`] (a typo, not rounding), normalised otherwise.
fn unit_quaternion(key: &str, q: Quaternion<f64>) -> Result<UnitQuaternion<f64>, ConfigError> {
    let n = q.norm();
    if !n.is_finite() || (n - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(ConfigError::invalid(
            key,
            format!("must be a unit quaternion [qx, qy, qz, qw], its norm is {n}"),
        ));
    }
    Ok(UnitQuaternion::from_quaternion(q))
}

fn known_joint(key: &str, name: &str) -> Result<Joint, ConfigError> {
    Joint::from_name(name).ok_or_else(|| {
        ConfigError::invalid(
            key,
            format!(
                "unknown joint name '{name}' (expected one of {})",
                JOINT_NAMES.join(", ")
            ),
        )
    })
}

/// Finds the `ros__parameters` of this node (`/**` first, then `leg_dh` or `/leg_dh`,
/// later sections overriding earlier ones, as ROS 2 applies them) and reads its shape.
fn parse_raw(text: &str) -> Result<RawParams, ConfigError> {
    let doc: Value =
        serde_yaml_ng::from_str(text).map_err(|e| ConfigError::Malformed(e.to_string()))?;
    let Value::Mapping(top) = doc else {
        return Err(ConfigError::Malformed(format!(
            "expected a mapping '{NODE_NAME}: ros__parameters: ...' at the top level"
        )));
    };
    let mut merged = serde_yaml_ng::Mapping::new();
    let mut found = false;
    for node in ["/**", NODE_NAME, &format!("/{NODE_NAME}")] {
        let Some(section) = top.get(node) else {
            continue;
        };
        let params = section
            .get("ros__parameters")
            .ok_or_else(|| ConfigError::invalid(node, "has no 'ros__parameters' mapping"))?;
        let Value::Mapping(params) = params else {
            return Err(ConfigError::invalid(
                format!("{node}.ros__parameters"),
                "must be a mapping",
            ));
        };
        deep_merge(&mut merged, params);
        found = true;
    }
    if !found {
        return Err(ConfigError::Malformed(format!(
            "no '{NODE_NAME}: ros__parameters:' section (nor '/**')"
        )));
    }
    serde_path_to_error::deserialize(Value::Mapping(merged)).map_err(|e| {
        let key = e.path().to_string();
        ConfigError::invalid(key, e.into_inner().to_string())
    })
}

fn deep_merge(into: &mut serde_yaml_ng::Mapping, from: &serde_yaml_ng::Mapping) {
    for (k, v) in from {
        match (into.get_mut(k), v) {
            (Some(Value::Mapping(a)), Value::Mapping(b)) => deep_merge(a, b),
            _ => {
                into.insert(k.clone(), v.clone());
            }
        }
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
        assert!((hip.lower.to_degrees() + 20.0).abs() < 1e-12);
        assert!((hip.upper.to_degrees() - 120.0).abs() < 1e-12);
    }

    #[test]
    fn params_yaml_round_trips() {
        let mut c = LegConfig::builtin();
        c.femur_length = 0.4531;
        c.side = Side::Left;
        c.calibration.condyle_center = Vector3::new(0.01, -0.02, -0.45);
        c.calibration.model_frame_orientation = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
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
            .model_frame_orientation
            .angle_to(&c.calibration.model_frame_orientation);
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
