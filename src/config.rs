//! The parameter file: `leg_dh: ros__parameters: {...}`, the same file the ROS 2 node
//! loads. A user's file may give only some keys; every other key takes its value from
//! the embedded `config/default.yaml`. Every error names the parameter (dotted, as
//! `ros2 param` shows it) and the reason, and a refused file changes nothing.

use std::collections::BTreeMap;
use std::path::Path;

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
}

// The file's shape: every key optional so a partial file merges onto the defaults;
// unknown keys are refused so a typo never passes as "use the default".
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParams {
    patient: Option<RawPatient>,
    joint_limits: Option<BTreeMap<String, RawLimit>>,
    procedure: Option<String>,
    procedures: Option<BTreeMap<String, Vec<String>>>,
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
        Ok(())
    }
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
