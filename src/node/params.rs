//! The node's parameters: the model configuration of [`crate::config`] (same file, same
//! dotted names) plus the node-only ones below, as one flat map of dotted names, which
//! is what ROS 2 parameters are. Every change, at start-up (`--params-file`, `-p`) or
//! at run time (a parameter service set), goes through [`build`]: the whole map is
//! turned back into a parameter file and validated by [`LegConfig::from_yaml_str`], so a
//! value the model refuses is refused here with the same dotted name and reason, and
//! changes nothing.

use std::collections::BTreeMap;

use ros2_client::ParameterValue;
use serde_yaml_ng::{Mapping, Value};

use crate::config::{LegConfig, NODE_NAME};

/// The flat parameter map, dotted names → values, as the parameter services see it.
pub type Params = BTreeMap<String, ParameterValue>;

/// Topic names of the node's own endpoints (tracking topics live in `tracking.*`).
#[derive(Debug, Clone, PartialEq)]
pub struct Topics {
    pub desired_joint_angles: String,
    pub desired_joint_states: String,
    pub foot_target: String,
    pub model_error: String,
    pub joint_states: String,
    pub robot_description: String,
    pub diagnostics: String,
}

/// The node-only parameters (not in `config/default.yaml`; defaults here).
#[derive(Debug, Clone, PartialEq)]
pub struct NodeParams {
    pub topics: Topics,
    /// m: a command whose foot moves further than this from the last accepted target is
    /// refused.
    pub max_foot_step: f64,
    /// s: a body whose last pose arrived longer ago than this is stale.
    pub tracking_timeout: f64,
    /// Replace the commanded knee_sliding by the coupled s(knee_flexion).
    pub apply_coupling_to_commands: bool,
    /// s between periodic /diagnostics messages.
    pub diagnostics_period: f64,
}

impl Default for NodeParams {
    fn default() -> Self {
        Self {
            topics: Topics {
                desired_joint_angles: "/leg/desired_joint_angles".into(),
                desired_joint_states: "/leg/desired_joint_states".into(),
                foot_target: "/leg/foot_target".into(),
                model_error: "/leg/model_error".into(),
                joint_states: "/leg/joint_states".into(),
                robot_description: "/robot_description".into(),
                diagnostics: "/diagnostics".into(),
            },
            max_foot_step: 0.020,
            tracking_timeout: 0.050,
            apply_coupling_to_commands: false,
            diagnostics_period: 1.0,
        }
    }
}

/// Everything the node runs with, validated together.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub config: LegConfig,
    pub node: NodeParams,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("{key}: {reason}")]
    Invalid { key: String, reason: String },
    #[error("malformed parameter file: {0}")]
    Malformed(String),
}

fn invalid(key: &str, reason: impl Into<String>) -> ParamError {
    ParamError::Invalid {
        key: key.to_owned(),
        reason: reason.into(),
    }
}

const TOPIC_KEYS: [&str; 7] = [
    "topics.desired_joint_angles",
    "topics.desired_joint_states",
    "topics.foot_target",
    "topics.model_error",
    "topics.joint_states",
    "topics.robot_description",
    "topics.diagnostics",
];
const MAX_FOOT_STEP: &str = "max_foot_step";
const TRACKING_TIMEOUT: &str = "tracking_timeout";
const APPLY_COUPLING: &str = "coupling.apply_to_commands";
const DIAGNOSTICS_PERIOD: &str = "diagnostics_period";
const USE_SIM_TIME: &str = "use_sim_time";

fn is_node_key(key: &str) -> bool {
    TOPIC_KEYS.contains(&key)
        || [
            MAX_FOOT_STEP,
            TRACKING_TIMEOUT,
            APPLY_COUPLING,
            DIAGNOSTICS_PERIOD,
        ]
        .contains(&key)
}

/// Parameters that name endpoints: they are read once, at start-up (`-p`, `-r` or the
/// file); changing them at run time would need new endpoints, so a set is refused.
pub fn is_startup_only(key: &str) -> bool {
    key.starts_with("topics.") || (key.starts_with("tracking.") && key.ends_with("_topic"))
}

/// The file's parameters for this node (`/**`, `leg_dh`, `/leg_dh`, merged in that
/// order, as `config` does), flattened to dotted names.
fn file_params(text: &str) -> Result<BTreeMap<String, Value>, ParamError> {
    let doc: Value =
        serde_yaml_ng::from_str(text).map_err(|e| ParamError::Malformed(e.to_string()))?;
    let Value::Mapping(top) = doc else {
        return Err(ParamError::Malformed(format!(
            "expected '{NODE_NAME}: ros__parameters: ...' at the top level"
        )));
    };
    let mut flat = BTreeMap::new();
    let mut found = false;
    for node in ["/**", NODE_NAME, &format!("/{NODE_NAME}")] {
        let Some(section) = top.get(node) else {
            continue;
        };
        match section.get("ros__parameters") {
            Some(Value::Mapping(m)) => flatten("", m, &mut flat)?,
            _ => return Err(invalid(node, "has no 'ros__parameters' mapping")),
        }
        found = true;
    }
    if !found {
        return Err(ParamError::Malformed(format!(
            "no '{NODE_NAME}: ros__parameters:' section (nor '/**')"
        )));
    }
    Ok(flat)
}

fn flatten(prefix: &str, m: &Mapping, out: &mut BTreeMap<String, Value>) -> Result<(), ParamError> {
    for (k, v) in m {
        let key = match k {
            Value::String(s) => s.clone(),
            other => serde_yaml_ng::to_string(other)
                .map(|s| s.trim().to_owned())
                .map_err(|e| ParamError::Malformed(e.to_string()))?,
        };
        let key = if prefix.is_empty() {
            key
        } else {
            format!("{prefix}.{key}")
        };
        match v {
            Value::Mapping(inner) => flatten(&key, inner, out)?,
            other => {
                out.insert(key, other.clone());
            }
        }
    }
    Ok(())
}

fn unflatten(flat: &BTreeMap<String, Value>) -> Result<Mapping, ParamError> {
    let mut root = Mapping::new();
    for (key, value) in flat {
        let parts: Vec<&str> = key.split('.').collect();
        let mut node = &mut root;
        for (i, part) in parts.iter().enumerate() {
            let k = Value::String((*part).to_owned());
            if i + 1 == parts.len() {
                node.insert(k, value.clone());
                break;
            }
            let entry = node
                .entry(k)
                .or_insert_with(|| Value::Mapping(Mapping::new()));
            node = match entry {
                Value::Mapping(m) => m,
                _ => return Err(invalid(key, "is both a value and a group of parameters")),
            };
        }
    }
    Ok(root)
}

fn yaml_f64(key: &str, v: &Value) -> Result<f64, ParamError> {
    v.as_f64()
        .ok_or_else(|| invalid(key, format!("expected a number, got {}", show(v))))
}

fn show(v: &Value) -> String {
    serde_yaml_ng::to_string(v)
        .map(|s| s.trim().to_owned())
        .unwrap_or_else(|_| "?".into())
}

fn positive(key: &str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(
            key,
            format!("must be a positive finite number, got {v}"),
        ))
    }
}

fn topic_name(key: &str, v: &Value) -> Result<String, ParamError> {
    match v.as_str() {
        Some(s) if ros2_client::Name::parse(s).is_ok() => Ok(s.to_owned()),
        Some(s) => Err(invalid(key, format!("'{s}' is not a valid ROS topic name"))),
        None => Err(invalid(
            key,
            format!("expected a topic name, got {}", show(v)),
        )),
    }
}

/// Validates a complete or partial flat map (missing keys take their defaults).
pub fn build_from_yaml(flat: &BTreeMap<String, Value>) -> Result<Settings, ParamError> {
    let mut node = NodeParams::default();
    let mut rest = BTreeMap::new();
    for (key, value) in flat {
        if !is_node_key(key) {
            rest.insert(key.clone(), value.clone());
            continue;
        }
        let t = &mut node.topics;
        match key.as_str() {
            MAX_FOOT_STEP => node.max_foot_step = positive(key, yaml_f64(key, value)?)?,
            TRACKING_TIMEOUT => node.tracking_timeout = positive(key, yaml_f64(key, value)?)?,
            DIAGNOSTICS_PERIOD => node.diagnostics_period = positive(key, yaml_f64(key, value)?)?,
            APPLY_COUPLING => {
                node.apply_coupling_to_commands = value.as_bool().ok_or_else(|| {
                    invalid(key, format!("expected true or false, got {}", show(value)))
                })?
            }
            "topics.desired_joint_angles" => t.desired_joint_angles = topic_name(key, value)?,
            "topics.desired_joint_states" => t.desired_joint_states = topic_name(key, value)?,
            "topics.foot_target" => t.foot_target = topic_name(key, value)?,
            "topics.model_error" => t.model_error = topic_name(key, value)?,
            "topics.joint_states" => t.joint_states = topic_name(key, value)?,
            "topics.robot_description" => t.robot_description = topic_name(key, value)?,
            "topics.diagnostics" => t.diagnostics = topic_name(key, value)?,
            _ => {}
        }
    }
    let mut params = Mapping::new();
    params.insert("ros__parameters".into(), Value::Mapping(unflatten(&rest)?));
    let mut doc = Mapping::new();
    doc.insert(NODE_NAME.into(), Value::Mapping(params));
    let text = serde_yaml_ng::to_string(&Value::Mapping(doc))
        .map_err(|e| ParamError::Malformed(e.to_string()))?;
    let config = LegConfig::from_yaml_str(&text).map_err(|e| match e.key() {
        Some(k) => invalid(k, strip_key(&e.to_string(), k)),
        None => ParamError::Malformed(e.to_string()),
    })?;
    // The model must be buildable, not just well-formed (urdf and measurer use it).
    crate::measure::Measurer::new(&config).map_err(|e| invalid("patient", e.to_string()))?;
    crate::urdf::to_string(&config).map_err(|e| invalid("patient", e.to_string()))?;
    for (key, t) in [
        ("tracking.pelvis_topic", &config.tracking.pelvis_topic),
        ("tracking.femur_topic", &config.tracking.femur_topic),
        ("tracking.tibia_topic", &config.tracking.tibia_topic),
    ] {
        topic_name(key, &Value::String(t.clone()))?;
    }
    Ok(Settings { config, node })
}

fn strip_key(message: &str, key: &str) -> String {
    message
        .strip_prefix(&format!("{key}: "))
        .unwrap_or(message)
        .to_owned()
}

/// Start-up: parameter files in order, then `-p` overrides (values parsed as YAML).
pub fn load(files: &[String], overrides: &[(String, String)]) -> Result<Settings, ParamError> {
    let mut flat = BTreeMap::new();
    for text in files {
        flat.extend(file_params(text)?);
    }
    for (key, text) in overrides {
        let value: Value = serde_yaml_ng::from_str(text)
            .map_err(|e| invalid(key, format!("cannot parse value '{text}': {e}")))?;
        flat.insert(key.clone(), value);
    }
    sim_time(&mut flat)?;
    build_from_yaml(&flat)
}

/// `use_sim_time` (ros2-client's own parameter, so never in our map): `false`, as launch
/// files often write it, is what the node does anyway; `true` is refused, because
/// nothing in leg_dh runs on ROS time (outputs carry their input's stamp, staleness is
/// arrival time on a monotonic clock) and ros2-client's own sim clock subscribes
/// `/clock` with the wrong type, so its stamps would stay at zero.
fn sim_time(flat: &mut BTreeMap<String, Value>) -> Result<(), ParamError> {
    match flat.remove(USE_SIM_TIME) {
        None | Some(Value::Bool(false)) => Ok(()),
        Some(v) => Err(invalid(
            USE_SIM_TIME,
            format!(
                "{} is not supported: leg_dh stamps outputs with their input's stamp and judges \
                 staleness by arrival time, so it needs no ROS clock; leave it false",
                show(&v)
            ),
        )),
    }
}

/// The full parameter map of validated settings, every key with its ROS 2 type.
pub fn declared(settings: &Settings) -> Result<Params, ParamError> {
    let text = settings.config.to_params_yaml();
    let mut flat = file_params(&text)?;
    let n = &settings.node;
    let t = &n.topics;
    for (key, topic) in TOPIC_KEYS.iter().zip([
        &t.desired_joint_angles,
        &t.desired_joint_states,
        &t.foot_target,
        &t.model_error,
        &t.joint_states,
        &t.robot_description,
        &t.diagnostics,
    ]) {
        flat.insert((*key).to_owned(), Value::String(topic.clone()));
    }
    flat.insert(MAX_FOOT_STEP.into(), n.max_foot_step.into());
    flat.insert(TRACKING_TIMEOUT.into(), n.tracking_timeout.into());
    flat.insert(APPLY_COUPLING.into(), n.apply_coupling_to_commands.into());
    flat.insert(DIAGNOSTICS_PERIOD.into(), n.diagnostics_period.into());
    flat.iter()
        .map(|(k, v)| to_parameter(k, v).map(|p| (k.clone(), p)))
        .collect()
}

fn to_parameter(key: &str, v: &Value) -> Result<ParameterValue, ParamError> {
    let scalar = |v: &Value| -> Result<ParameterValue, ParamError> {
        Ok(match v {
            Value::Bool(b) => ParameterValue::Boolean(*b),
            Value::Number(n) if n.is_f64() => {
                ParameterValue::Double(n.as_f64().unwrap_or(f64::NAN))
            }
            Value::Number(n) => match n.as_i64() {
                Some(i) => ParameterValue::Integer(i),
                None => ParameterValue::Double(n.as_f64().unwrap_or(f64::NAN)),
            },
            Value::String(s) => ParameterValue::String(s.clone()),
            other => return Err(invalid(key, format!("unsupported value {}", show(other)))),
        })
    };
    match v {
        Value::Sequence(items) => {
            if items.iter().all(|i| i.is_string())
                && (!items.is_empty() || key.starts_with("procedures."))
            {
                Ok(ParameterValue::StringArray(
                    items
                        .iter()
                        .filter_map(|i| i.as_str().map(str::to_owned))
                        .collect(),
                ))
            } else if items.iter().all(|i| i.is_bool()) && !items.is_empty() {
                Ok(ParameterValue::BooleanArray(
                    items.iter().filter_map(Value::as_bool).collect(),
                ))
            } else if items.iter().all(|i| i.is_number()) {
                Ok(ParameterValue::DoubleArray(
                    items.iter().filter_map(Value::as_f64).collect(),
                ))
            } else {
                Err(invalid(key, "arrays must hold values of one type"))
            }
        }
        other => scalar(other),
    }
}

fn to_yaml(v: &ParameterValue) -> Value {
    let seq = |items: Vec<Value>| Value::Sequence(items);
    match v {
        ParameterValue::NotSet => Value::Null,
        ParameterValue::Boolean(b) => Value::Bool(*b),
        ParameterValue::Integer(i) => Value::Number((*i).into()),
        ParameterValue::Double(d) => Value::Number((*d).into()),
        ParameterValue::String(s) => Value::String(s.clone()),
        ParameterValue::ByteArray(b) => seq(b
            .iter()
            .map(|x| Value::Number((*x as u64).into()))
            .collect()),
        ParameterValue::BooleanArray(b) => seq(b.iter().map(|x| Value::Bool(*x)).collect()),
        ParameterValue::IntegerArray(a) => {
            seq(a.iter().map(|x| Value::Number((*x).into())).collect())
        }
        ParameterValue::DoubleArray(a) => {
            seq(a.iter().map(|x| Value::Number((*x).into())).collect())
        }
        ParameterValue::StringArray(a) => seq(a.iter().map(|x| Value::String(x.clone())).collect()),
    }
}

/// Validates `name := value` against the current map: the settings it would give, or
/// the reason it is refused (the map is not changed either way).
pub fn check_set(current: &Params, name: &str, value: &ParameterValue) -> Result<Settings, String> {
    let Some(old) = current.get(name) else {
        return Err(format!("{name}: no such parameter"));
    };
    if std::mem::discriminant(old) != std::mem::discriminant(value) {
        return Err(format!(
            "{name}: expected a value of type {:?}",
            old.to_parameter_type()
        ));
    }
    if old == value {
        return build(current).map_err(|e| e.to_string());
    }
    if is_startup_only(name) {
        return Err(format!(
            "{name}: topic names are read at start-up only (--params-file, -p or -r); restart the node to change it"
        ));
    }
    let mut next = current.clone();
    next.insert(name.to_owned(), value.clone());
    build(&next).map_err(|e| e.to_string())
}

/// Validates a flat parameter map.
pub fn build(params: &Params) -> Result<Settings, ParamError> {
    let flat: BTreeMap<String, Value> = params
        .iter()
        .map(|(k, v)| (k.clone(), to_yaml(v)))
        .collect();
    build_from_yaml(&flat)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_settings() -> Settings {
        load(&[crate::config::DEFAULT_YAML.to_owned()], &[]).unwrap()
    }

    #[test]
    fn use_sim_time_false_is_accepted_and_true_refused_with_the_reason() {
        let file = "leg_dh:\n  ros__parameters:\n    use_sim_time: false\n".to_owned();
        assert_eq!(load(&[file], &[]).unwrap(), default_settings());
        let e = load(&[], &[("use_sim_time".into(), "true".into())])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("use_sim_time") && e.contains("not supported"),
            "{e}"
        );
    }

    #[test]
    fn the_default_file_gives_the_builtin_config_and_node_defaults() {
        let s = default_settings();
        assert_eq!(s.config, LegConfig::builtin());
        assert_eq!(s.node, NodeParams::default());
        assert_eq!(load(&[], &[]).unwrap(), s);
    }

    #[test]
    fn declared_parameters_round_trip_with_their_types() {
        let s = default_settings();
        let p = declared(&s).unwrap();
        assert_eq!(p["patient.femur_length"], ParameterValue::Double(0.453));
        assert_eq!(p["patient.side"], ParameterValue::String("right".into()));
        assert_eq!(p["max_foot_step"], ParameterValue::Double(0.02));
        assert_eq!(
            p["coupling.apply_to_commands"],
            ParameterValue::Boolean(false)
        );
        assert!(
            matches!(p["procedures.full"], ParameterValue::StringArray(ref v) if v.len() == 10)
        );
        assert!(
            matches!(p["calibration.pelvis.hip_center"], ParameterValue::DoubleArray(ref v) if v.len() == 3)
        );
        assert_eq!(
            p["joint_limits.knee_gap.lower"],
            ParameterValue::Double(0.0)
        );
        assert_eq!(build(&p).unwrap(), s);
    }

    #[test]
    fn overrides_and_node_keys_in_the_file() {
        let file = "leg_dh:\n  ros__parameters:\n    max_foot_step: 1\n    coupling:\n      apply_to_commands: true\n    patient:\n      tibia_length: 0.4\n";
        let s = load(
            &[file.to_owned()],
            &[("patient.femur_length".into(), "0.46".into())],
        )
        .unwrap();
        assert_eq!(s.config.femur_length, 0.46);
        assert_eq!(s.config.tibia_length, 0.4);
        assert_eq!(s.node.max_foot_step, 1.0);
        assert!(s.node.apply_coupling_to_commands);
    }

    #[test]
    fn invalid_values_are_refused_naming_the_parameter() {
        let e = load(&[], &[("patient.femur_length".into(), "-1".into())]).unwrap_err();
        assert!(e.to_string().starts_with("patient.femur_length"), "{e}");
        let e = load(&[], &[("max_foot_step".into(), "0".into())]).unwrap_err();
        assert!(e.to_string().starts_with("max_foot_step:"), "{e}");
        let e = load(&[], &[("patient.femur_lenght".into(), "0.4".into())]).unwrap_err();
        assert!(e.to_string().contains("femur_lenght"), "{e}");
        let e = load(&[], &[("topics.foot_target".into(), "'bad topic'".into())]).unwrap_err();
        assert!(e.to_string().starts_with("topics.foot_target:"), "{e}");
    }

    #[test]
    fn check_set_refuses_without_changing_and_accepts_valid_changes() {
        let p = declared(&default_settings()).unwrap();
        let before = p.clone();
        let e = check_set(&p, "patient.femur_length", &ParameterValue::Double(-0.1)).unwrap_err();
        assert!(e.starts_with("patient.femur_length"), "{e}");
        let e = check_set(&p, "patient.femur_length", &ParameterValue::Integer(1)).unwrap_err();
        assert!(e.contains("type"), "{e}");
        let e = check_set(
            &p,
            "joint_limits.hip_flexion.lower",
            &ParameterValue::Double(0.1),
        )
        .unwrap_err();
        assert!(e.contains("joint_limits.hip_flexion"), "{e}");
        let e = check_set(
            &p,
            "topics.foot_target",
            &ParameterValue::String("/x".into()),
        )
        .unwrap_err();
        assert!(e.contains("start-up"), "{e}");
        assert!(check_set(&p, "nope", &ParameterValue::Double(1.0)).is_err());
        assert_eq!(p, before);
        let s = check_set(&p, "patient.femur_length", &ParameterValue::Double(0.5)).unwrap();
        assert_eq!(s.config.femur_length, 0.5);
        let s = check_set(
            &p,
            "procedure",
            &ParameterValue::String("knee_arthroscopy".into()),
        )
        .unwrap();
        assert_eq!(s.config.procedure, "knee_arthroscopy");
        assert!(check_set(&p, "procedure", &ParameterValue::String("nope".into())).is_err());
    }
}
