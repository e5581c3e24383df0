//! The node's parameter services, without DDS: what `get`, `get_types`, `list`,
//! `describe`, `set` and `set_atomically` answer. The node serves these itself rather
//! than through ros2-client's parameter store, whose validator sees one value at a time
//! (so an atomic request could not be judged whole, and a refused one could leave
//! values behind) and whose descriptors carry no range or description.
//!
//! Every request goes through [`judge_request`]: all or nothing, duplicates refused,
//! read-only names refused, types and ranges from the schema. `SetParameters` judges
//! each of its parameters as its own request, in order, as rcl does.

use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::ListParametersResult;
use ros2_client::ParameterValue;

use super::messages::TriggerResponse;
use std::sync::Arc;

use super::model::{Description, NodeModel};
use crate::params::{self, judge_request, lookup, Params, Settings, Value};

/// ParameterType codes (rcl_interfaces/msg/ParameterType).
mod code {
    pub const NOT_SET: u8 = 0;
    pub const BOOL: u8 = 1;
    pub const DOUBLE: u8 = 3;
    pub const STRING: u8 = 4;
    pub const DOUBLE_ARRAY: u8 = 8;
    pub const STRING_ARRAY: u8 = 9;
}

/// `v` as ros2-client's parameter value.
pub fn to_ros(v: &Value) -> ParameterValue {
    match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Double(x) => ParameterValue::Double(*x),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::Doubles(xs) => ParameterValue::DoubleArray(xs.clone()),
        Value::Strings(ss) => ParameterValue::StringArray(ss.clone()),
    }
}

/// One named value as the parameter services and /parameter_events carry it.
pub fn to_raw(name: &str, v: &Value) -> raw::Parameter {
    raw::Parameter {
        name: name.to_owned(),
        value: to_ros(v).into(),
    }
}

/// A wire value as ours; types we never declare are refused by name.
pub fn from_ros(v: ParameterValue) -> Result<Value, String> {
    Ok(match v {
        ParameterValue::Boolean(b) => Value::Bool(b),
        ParameterValue::Double(x) => Value::Double(x),
        ParameterValue::String(s) => Value::String(s),
        ParameterValue::DoubleArray(xs) => Value::Doubles(xs),
        ParameterValue::StringArray(ss) => Value::Strings(ss),
        ParameterValue::NotSet => return Err("got no value (NOT_SET)".into()),
        ParameterValue::Integer(i) => return Err(format!("got an integer ({i})")),
        ParameterValue::ByteArray(_) => return Err("got a byte array".into()),
        ParameterValue::BooleanArray(_) => return Err("got a bool array".into()),
        ParameterValue::IntegerArray(_) => return Err("got an integer array".into()),
    })
}

fn type_code(v: &Value) -> u8 {
    match v {
        Value::Bool(_) => code::BOOL,
        Value::Double(_) => code::DOUBLE,
        Value::String(_) => code::STRING,
        Value::Doubles(_) => code::DOUBLE_ARRAY,
        Value::Strings(_) => code::STRING_ARRAY,
    }
}

/// Longest refusal reason (bytes) a reply, a log line or /rosout carries: a refused value is
/// described, never copied (`Value::describe`), and a name is cut here.
pub const MAX_REASON: usize = 1024;

/// `reason` cut to [`MAX_REASON`] bytes at a character boundary, saying so.
fn capped(mut reason: String) -> String {
    if reason.len() > MAX_REASON {
        let tail = format!("… ({} bytes in all)", reason.len());
        let mut cut = MAX_REASON - tail.len();
        while !reason.is_char_boundary(cut) {
            cut -= 1;
        }
        reason.truncate(cut);
        reason.push_str(&tail);
    }
    reason
}

fn result(r: Result<(), String>) -> raw::SetParametersResult {
    match r {
        Ok(()) => raw::SetParametersResult {
            successful: true,
            reason: String::new(),
        },
        Err(reason) => raw::SetParametersResult {
            successful: false,
            reason: capped(reason),
        },
    }
}

/// An accepted request: the new settings, the model built from them (the one build of
/// this set), and the values to announce.
#[derive(Debug)]
pub struct Accepted {
    /// The settings after the request.
    pub settings: Settings,
    /// What the settings run with, built once.
    pub model: NodeModel,
    /// The requested values that changed, to log and announce on /parameter_events.
    pub changed: Vec<(String, Value)>,
}

/// The node's parameters and the answers of its parameter services.
#[derive(Debug)]
pub struct ParamGate {
    current: Params,
    /// The URDF of the last accepted set, for the next set with the same leg.
    description: Option<Arc<Description>>,
}

impl ParamGate {
    /// A gate over the parameter map `current`.
    pub fn new(current: Params) -> Self {
        Self {
            current,
            description: None,
        }
    }

    /// The parameter map in effect.
    pub fn current(&self) -> &Params {
        &self.current
    }

    /// `GetParameters`: each name's value, `NOT_SET` for an unknown name.
    pub fn get(&self, names: &[String]) -> Vec<raw::ParameterValue> {
        names
            .iter()
            .map(|n| {
                self.current
                    .get(n)
                    .map_or(ParameterValue::NotSet, to_ros)
                    .into()
            })
            .collect()
    }

    /// `GetParameterTypes`: each name's type code (rcl_interfaces/msg/ParameterType), 0
    /// (`PARAMETER_NOT_SET`) for an unknown name.
    pub fn types(&self, names: &[String]) -> Vec<u8> {
        names
            .iter()
            .map(|n| self.current.get(n).map_or(code::NOT_SET, type_code))
            .collect()
    }

    /// `ListParameters` as rclcpp answers it: with no prefixes, names with fewer than
    /// `depth` dots (0: any); otherwise names equal to a prefix or under `prefix.`
    /// within `depth` further levels. `prefixes`: the namespaces of the listed names.
    pub fn list(&self, prefixes: &[String], depth: u64) -> ListParametersResult {
        let within = |rest: &str| depth == 0 || (rest.matches('.').count() as u64) < depth;
        let mut out = ListParametersResult {
            names: vec![],
            prefixes: vec![],
        };
        for name in self.current.keys() {
            let listed = if prefixes.is_empty() {
                within(name)
            } else {
                prefixes.iter().any(|p| {
                    name == p
                        || name
                            .strip_prefix(p.as_str())
                            .and_then(|r| r.strip_prefix('.'))
                            .is_some_and(within)
                })
            };
            if listed {
                out.names.push(name.clone());
                if let Some((ns, _)) = name.rsplit_once('.') {
                    if !out.prefixes.iter().any(|p| p == ns) {
                        out.prefixes.push(ns.to_owned());
                    }
                }
            }
        }
        out
    }

    /// `DescribeParameters`: each name's descriptor (type, description with its range,
    /// layer, read-only, floating-point range); an unknown name gets a `NOT_SET`
    /// descriptor described as "no such parameter".
    pub fn describe(&self, names: &[String]) -> Vec<raw::ParameterDescriptor> {
        names
            .iter()
            .map(|name| match (self.current.get(name), lookup(name)) {
                (Some(v), Some(spec)) => {
                    let c = params::constraint(&spec);
                    raw::ParameterDescriptor {
                        name: name.clone(),
                        r#type: type_code(v),
                        description: if c.is_empty() {
                            spec.description.clone()
                        } else {
                            format!("{} ({c})", spec.description)
                        },
                        additional_constraints: format!(
                            "layer: {}; a set is judged with the whole parameter map (joint \
                             limits contain 0, knots increasing and of equal length)",
                            spec.layer.name()
                        ),
                        read_only: spec.read_only,
                        dynamic_typing: false,
                        floating_point_range: spec
                            .kind
                            .range()
                            .map(|(from_value, to_value)| raw::FloatingPointRange {
                                from_value,
                                to_value,
                                step: 0.0,
                            })
                            .into_iter()
                            .collect(),
                        integer_range: vec![],
                    }
                }
                _ => raw::ParameterDescriptor {
                    name: name.clone(),
                    r#type: code::NOT_SET,
                    description: "no such parameter".into(),
                    additional_constraints: String::new(),
                    read_only: true,
                    dynamic_typing: false,
                    floating_point_range: vec![],
                    integer_range: vec![],
                },
            })
            .collect()
    }

    fn judge(&mut self, request: Vec<raw::Parameter>) -> Result<Option<Accepted>, String> {
        let mut typed = Vec::with_capacity(request.len());
        for p in request {
            let value = from_ros(ParameterValue::from(p.value)).map_err(|why| {
                let want = lookup(&p.name).map_or("a declared type", |s| s.kind.ty().name());
                format!("{}: expected {want}, {why}", p.name)
            })?;
            typed.push((p.name, value));
        }
        let (next, settings) = judge_request(&self.current, &typed).map_err(|e| e.to_string())?;
        if next == self.current {
            return Ok(None);
        }
        let model =
            NodeModel::build(&settings, self.description.as_ref()).map_err(|e| e.to_string())?;
        self.description = Some(Arc::clone(&model.description));
        let changed = typed
            .into_iter()
            .filter(|(n, v)| self.current.get(n) != Some(v))
            .collect();
        self.current = next;
        Ok(Some(Accepted {
            settings,
            model,
            changed,
        }))
    }

    /// `SetParameters`: each parameter its own request, in order. A name given twice
    /// refuses the whole request: which value was meant cannot be known.
    pub fn set(
        &mut self,
        request: Vec<raw::Parameter>,
    ) -> (Vec<raw::SetParametersResult>, Option<Accepted>) {
        if let Some(dup) = request
            .iter()
            .enumerate()
            .find(|(i, p)| request[..*i].iter().any(|q| q.name == p.name))
        {
            let why = format!("{}: named twice in one request (refused whole)", dup.1.name);
            return (
                request.iter().map(|_| result(Err(why.clone()))).collect(),
                None,
            );
        }
        let mut results = Vec::with_capacity(request.len());
        let mut last: Option<Accepted> = None;
        for p in request {
            match self.judge(vec![p]) {
                Ok(applied) => {
                    if let Some(a) = applied {
                        let mut changed = last.map(|l| l.changed).unwrap_or_default();
                        changed.extend(a.changed);
                        last = Some(Accepted { changed, ..a });
                    }
                    results.push(result(Ok(())));
                }
                Err(why) => results.push(result(Err(why))),
            }
        }
        (results, last)
    }

    /// `SetParametersAtomically`: all or nothing.
    pub fn set_atomically(
        &mut self,
        request: Vec<raw::Parameter>,
    ) -> (raw::SetParametersResult, Option<Accepted>) {
        match self.judge(request) {
            Ok(applied) => (result(Ok(())), applied),
            Err(why) => (result(Err(why)), None),
        }
    }
}

impl ParamGate {
    /// `~/apply_calibration`: the learned estimate (`request`, or why there is none) as one
    /// atomic request through the same judgement as any client's, so it shows on
    /// /parameter_events and in a dump. The reply says what was applied, or why not.
    pub fn apply_calibration(
        &mut self,
        request: Result<Vec<(String, Value)>, String>,
    ) -> (TriggerResponse, Option<Accepted>) {
        let request = match request {
            Ok(r) => r,
            Err(message) => {
                return (
                    TriggerResponse {
                        success: false,
                        message,
                    },
                    None,
                )
            }
        };
        let raw = request.iter().map(|(name, v)| to_raw(name, v)).collect();
        let (result, accepted) = self.set_atomically(raw);
        let message = if result.successful {
            let names: Vec<&str> = request.iter().map(|(n, _)| n.as_str()).collect();
            format!("applied: {}", names.join(", "))
        } else {
            result.reason
        };
        (
            TriggerResponse {
                success: result.successful,
                message,
            },
            accepted,
        )
    }
}

/// The one /parameter_events message of an accepted request, as rcl sends it.
pub fn parameter_event(
    stamp: ros2_client::builtin_interfaces::Time,
    node: String,
    accepted: &Accepted,
) -> raw::ParameterEvent {
    raw::ParameterEvent {
        stamp,
        node,
        new_parameters: Vec::new(),
        changed_parameters: accepted
            .changed
            .iter()
            .map(|(name, value)| to_raw(name, value))
            .collect(),
        deleted_parameters: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Joint;

    fn gate() -> ParamGate {
        ParamGate::new(params::defaults())
    }

    fn p(name: &str, v: ParameterValue) -> raw::Parameter {
        raw::Parameter {
            name: name.into(),
            value: v.into(),
        }
    }

    fn d(v: f64) -> ParameterValue {
        ParameterValue::Double(v)
    }

    /// (node models, legs) built on this thread so far.
    fn builds() -> (usize, usize) {
        (
            crate::node::model::BUILDS.with(|b| b.get()),
            crate::model::leg::BUILDS.with(|b| b.get()),
        )
    }

    #[test]
    fn an_accepted_set_is_judged_and_built_once() {
        use crate::node::core::Core;
        let mut g = gate();
        let mut core = Core::new(Settings::defaults(), "leg_dh").unwrap();
        for (name, value) in [("patient.femur_length", 0.46), ("max_foot_step", 0.011)] {
            let before = builds();
            let (r, a) = g.set_atomically(vec![p(name, d(value))]);
            assert!(r.successful, "{r:?}");
            core.apply(a.unwrap());
            // What the node then publishes from the model.
            assert!(core.urdf().contains("<robot"));
            assert!(core.static_tf().is_some());
            let after = builds();
            assert_eq!(
                (after.0 - before.0, after.1 - before.1),
                (1, 1),
                "{name}: one node model and one leg per accepted set"
            );
        }
        // A refused set builds nothing; one that changes nothing is not rebuilt.
        let before = builds();
        let (r, _) = g.set_atomically(vec![p("patient.femur_length", d(-1.0))]);
        assert!(!r.successful);
        let (r, a) = g.set_atomically(vec![p("max_foot_step", d(0.011))]);
        assert!(r.successful && a.is_none());
        assert_eq!(builds(), before);
    }

    #[test]
    fn a_set_that_leaves_the_leg_as_it_is_shares_its_urdf() {
        let mut g = gate();
        let mut last = None;
        for (name, value, same_leg) in [
            ("patient.femur_length", d(0.46), false),
            ("max_foot_step", d(0.011), true),
            (
                "calibration.femur.condyle_center",
                ParameterValue::DoubleArray(vec![0.0, 0.0, -0.46]),
                true,
            ),
            ("joint_limits.knee_flexion.upper", d(2.0), false),
            ("patient.side", ParameterValue::String("left".into()), false),
        ] {
            let (r, a) = g.set_atomically(vec![p(name, value)]);
            assert!(r.successful, "{name}: {r:?}");
            let model = a.unwrap().model;
            if let Some(prev) = &last {
                assert_eq!(Arc::ptr_eq(prev, &model.description), same_leg, "{name}");
            }
            // Shared or not, it is the URDF of the leg the settings describe.
            let fresh = NodeModel::new(&Settings::from_params(g.current()).unwrap()).unwrap();
            assert_eq!(*fresh.description, *model.description, "{name}");
            last = Some(model.description);
        }
    }

    #[test]
    fn apply_calibration_answers_what_it_applied_or_why_not() {
        let mut g = gate();
        let (r, a) = g.apply_calibration(Err("nothing learned".into()));
        assert_eq!(
            (r.success, r.message.as_str(), a.is_none()),
            (false, "nothing learned", true)
        );
        let hip = Value::Doubles(vec![0.001, 0.002, 0.003]);
        let (r, a) = g.apply_calibration(Ok(vec![(
            "calibration.pelvis.hip_center".into(),
            hip.clone(),
        )]));
        assert!(r.success, "{}", r.message);
        assert_eq!(r.message, "applied: calibration.pelvis.hip_center");
        assert_eq!(
            a.unwrap().changed,
            [("calibration.pelvis.hip_center".to_owned(), hip)]
        );
        // Out of range: refused with the gate's reason, nothing applied.
        let far = Value::Doubles(vec![5.0, 0.0, 0.0]);
        let (r, a) = g.apply_calibration(Ok(vec![("calibration.pelvis.hip_center".into(), far)]));
        assert!(!r.success && a.is_none());
        assert!(
            r.message.starts_with("calibration.pelvis.hip_center:"),
            "{}",
            r.message
        );
    }

    #[test]
    fn an_atomic_request_valid_only_as_a_whole_is_accepted_whole() {
        let mut g = gate();
        // A fourth coupling knot: either array alone has the wrong length.
        let flex = ParameterValue::DoubleArray(vec![0.0, 1.0, 1.5, 2.0]);
        let slide = ParameterValue::DoubleArray(vec![0.0, 0.01, 0.014, 0.02]);
        let (r, a) = g.set(vec![p("coupling.flexion_knots", flex.clone())]);
        assert!(!r[0].successful && a.is_none(), "{r:?}");
        let zeros = ParameterValue::DoubleArray(vec![0.0; 4]);
        let (r, _) = g.set_atomically(vec![
            p("coupling.flexion_knots", flex.clone()),
            p("coupling.sliding_knots", slide.clone()),
        ]);
        assert!(r.reason.contains("coupling.medial_knots"), "{r:?}");
        let (r, a) = g.set_atomically(vec![
            p("coupling.flexion_knots", flex),
            p("coupling.sliding_knots", slide),
            p("coupling.medial_knots", zeros.clone()),
            p("coupling.gap_knots", zeros),
        ]);
        assert!(r.successful, "{r:?}");
        let a = a.unwrap();
        assert_eq!(
            a.settings.config.coupling.flexion_knots,
            [0.0, 1.0, 1.5, 2.0]
        );
        assert_eq!(a.changed.len(), 4);
    }

    #[test]
    fn a_refused_request_changes_nothing_now_or_later() {
        let mut g = gate();
        let before = g.current().clone();
        let (r, a) = g.set_atomically(vec![
            p("max_foot_step", d(0.05)),
            p("no_such_parameter", d(1.0)),
        ]);
        assert!(!r.successful && a.is_none());
        assert!(r.reason.contains("no_such_parameter"), "{}", r.reason);
        assert_eq!(g.current(), &before);
        // The next, unrelated set applies only itself.
        let (r, a) = g.set(vec![p("diagnostics_period", d(2.0))]);
        assert!(r[0].successful);
        assert_eq!(a.unwrap().settings.node.limits.max_foot_step, 0.02);
        assert_eq!(g.current()["max_foot_step"], Value::Double(0.02));
    }

    #[test]
    fn a_name_twice_is_refused_whole() {
        let mut g = gate();
        let before = g.current().clone();
        let (r, a) = g.set(vec![
            p("max_foot_step", d(0.03)),
            p("max_foot_step", d(0.04)),
        ]);
        assert!(
            a.is_none()
                && r.iter()
                    .all(|r| !r.successful && r.reason.contains("twice"))
        );
        let (r, _) = g.set_atomically(vec![
            p("patient.femur_length", d(0.5)),
            p("patient.femur_length", d(-1.0)),
        ]);
        assert!(!r.successful && r.reason.contains("twice"), "{}", r.reason);
        let (r, _) = g.set_atomically(vec![
            p("patient.femur_length", d(0.5)),
            p("patient.femur_length", d(0.5)),
        ]);
        assert!(!r.successful);
        assert_eq!(g.current(), &before);
    }

    #[test]
    fn values_that_defeat_a_safety_rule_are_refused_with_the_range() {
        let mut g = gate();
        for (name, v) in [
            ("max_foot_step", 1e300),
            ("uncertainty.k_c", 1e300),
            ("diagnostics_period", 1e-6),
            ("diagnostics_period", 1e-12),
            ("tracking_timeout", 1e-300),
            ("tracking_timeout", 1e20),
            ("joint_limits.knee_flexion.upper", 1e300),
            ("patient.femur_length", 1e300),
            ("max_foot_speed", f64::INFINITY),
            ("max_foot_rotation_step", f64::NAN),
        ] {
            let (r, a) = g.set(vec![p(name, d(v))]);
            assert!(!r[0].successful && a.is_none(), "{name} = {v}");
            assert!(
                r[0].reason.starts_with(name) && r[0].reason.contains("outside"),
                "{}",
                r[0].reason
            );
        }
        let (r, _) = g.set(vec![p(
            "calibration.pelvis.hip_center",
            ParameterValue::DoubleArray(vec![1e300, 0.0, 0.0]),
        )]);
        assert!(!r[0].successful);
        assert_eq!(g.current(), &params::defaults());
    }

    #[test]
    fn a_refused_value_is_described_never_copied() {
        let mut g = gate();
        let big = "x".repeat(1 << 20);
        let cases = [
            (
                p(
                    "max_foot_step",
                    ParameterValue::StringArray(vec!["a".into(); 20_000]),
                ),
                "a string array of 20000 elements",
            ),
            (
                p("procedure", ParameterValue::String(big.clone())),
                "a string of 1048576 bytes is not a procedure name",
            ),
            (
                p(
                    "coupling.flexion_knots",
                    ParameterValue::StringArray(vec![big.clone()]),
                ),
                "a string array of 1 elements",
            ),
            (p(&big, d(0.1)), " bytes in all)"),
        ];
        for (param, says) in cases {
            let (r, a) = g.set(vec![param]);
            assert!(a.is_none());
            assert!(!r[0].successful);
            assert!(
                r[0].reason.len() <= MAX_REASON,
                "{} bytes",
                r[0].reason.len()
            );
            assert!(r[0].reason.contains(says), "{}", r[0].reason);
        }
        // A short value is still named as it is.
        let (r, _) = g.set(vec![p("procedure", ParameterValue::String("nope".into()))]);
        assert!(r[0].reason.contains("'nope'"), "{}", r[0].reason);
    }

    #[test]
    fn wrong_types_and_read_only_names_are_refused() {
        let mut g = gate();
        for v in [
            ParameterValue::Integer(1),
            ParameterValue::String("x".into()),
            ParameterValue::Boolean(true),
            ParameterValue::DoubleArray(vec![0.01]),
            ParameterValue::NotSet,
        ] {
            let (r, _) = g.set(vec![p("max_foot_step", v)]);
            assert!(
                !r[0].successful && r[0].reason.contains("expected a double"),
                "{}",
                r[0].reason
            );
        }
        let (r, _) = g.set(vec![p(
            "topics.foot_target",
            ParameterValue::String("/x".into()),
        )]);
        assert!(r[0].reason.contains("read-only"), "{}", r[0].reason);
        let (r, _) = g.set(vec![p("use_sim_time", ParameterValue::Boolean(true))]);
        assert!(!r[0].successful);
    }

    #[test]
    fn a_joint_range_moved_past_its_old_bound_needs_one_request() {
        let mut g = gate();
        let lo = "joint_limits.knee_flexion.lower";
        let (r, a) = g.set_atomically(vec![p(lo, d(-0.1))]);
        assert!(r.successful);
        let k = a.unwrap().settings.config.limits.get(Joint::KneeFlexion);
        assert_eq!(k.lower, -0.1);
        // Lower above 0 leaves the straight leg outside: refused with the joint named.
        let (r, _) = g.set(vec![p(lo, d(0.1))]);
        assert!(
            r[0].reason.contains("joint_limits.knee_flexion"),
            "{}",
            r[0].reason
        );
    }

    #[test]
    fn descriptors_carry_the_range_description_and_read_only() {
        let g = gate();
        let d = g.describe(&["max_foot_step".into(), "topics.tf".into(), "nope".into()]);
        assert_eq!(d[0].floating_point_range.len(), 1);
        assert_eq!(d[0].floating_point_range[0].from_value, 0.0001);
        assert_eq!(d[0].floating_point_range[0].to_value, 0.1);
        assert!(d[0].description.contains('m') && !d[0].read_only);
        assert!(d[1].read_only);
        assert_eq!(d[2].r#type, code::NOT_SET);
    }

    #[test]
    fn list_follows_rclcpp() {
        let g = gate();
        let all = g.list(&[], 0);
        assert_eq!(all.names.len(), g.current().len());
        let top = g.list(&[], 1);
        assert!(top.names.iter().all(|n| !n.contains('.')));
        assert!(top.names.contains(&"max_foot_step".to_owned()));
        let pat = g.list(&["patient".into()], 0);
        assert_eq!(pat.names.len(), 3);
        assert_eq!(pat.prefixes, ["patient"]);
    }
}
