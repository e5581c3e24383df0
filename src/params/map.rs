//! The flat parameter map and [`Settings`], each way. [`Settings::from_params`] is the one
//! place a map becomes settings: each value is checked by its [`Spec`](super::Spec)
//! alone, then the whole is checked together (limits around the straight leg, knots).

use super::error::ParamError;
use super::patient::LegConfig;
use super::schema::{lookup, procedure_spec, schema, DEFAULT_PROCEDURES, PROCEDURES};
use super::settings::{NodeParams, Params, Settings};
use super::value::Value;
use crate::model::{Joint, Procedure, JOINT_COUNT};

/// The default parameter map: every entry of the schema and the default procedures.
pub fn defaults() -> Params {
    let mut p: Params = schema()
        .iter()
        .map(|(s, v)| (s.name.clone(), v.clone()))
        .collect();
    for (name, joints, _) in DEFAULT_PROCEDURES {
        p.insert(
            format!("{PROCEDURES}.{name}"),
            Value::Strings(joints.iter().map(|j| j.name().to_owned()).collect()),
        );
    }
    p
}

impl Settings {
    /// The built-in default patient and node.
    pub fn defaults() -> Self {
        // The defaults are a complete, valid map (tested), so this cannot fail.
        Self::from_params(&defaults()).unwrap_or_else(|e| panic!("default parameters: {e}"))
    }

    /// Settings from a complete map (see [`defaults`]); every value is checked alone, then
    /// the whole together. The error names the parameter and the reason.
    pub fn from_params(params: &Params) -> Result<Self, ParamError> {
        let mut s = Settings {
            config: LegConfig::blank(),
            node: NodeParams::default(),
        };
        for (name, value) in params {
            let spec = lookup(name)
                .ok_or_else(|| ParamError::invalid(name.as_str(), "no such parameter"))?;
            spec.check(value)
                .map_err(|r| ParamError::invalid(name.as_str(), r))?;
            if let Some(p) = name
                .strip_prefix(PROCEDURES)
                .and_then(|r| r.strip_prefix('.'))
            {
                let Value::Strings(joints) = value else {
                    continue;
                };
                let mut free = [false; JOINT_COUNT];
                for j in joints.iter().filter_map(|j| Joint::from_name(j)) {
                    free[j.index()] = true;
                }
                s.config.procedures.insert(
                    p.to_owned(),
                    Procedure {
                        name: p.to_owned(),
                        free,
                    },
                );
                continue;
            }
            spec.put(&mut s, value.clone())
                .map_err(|r| ParamError::invalid(name.as_str(), r))?;
        }
        for (spec, _) in schema() {
            if !params.contains_key(&spec.name) {
                return Err(ParamError::invalid(spec.name.as_str(), "missing"));
            }
        }
        s.config.validate()?;
        Ok(s)
    }

    /// The complete parameter map of these settings.
    pub fn to_params(&self) -> Params {
        let mut p: Params = schema()
            .iter()
            .map(|(spec, _)| (spec.name.clone(), spec.get(self)))
            .collect();
        for (name, proc) in &self.config.procedures {
            p.insert(
                procedure_spec(name).name,
                Value::Strings(
                    Joint::ALL
                        .iter()
                        .filter(|j| proc.is_free(**j))
                        .map(|j| j.name().to_owned())
                        .collect(),
                ),
            );
        }
        p
    }
}

/// A run-time request, judged whole: every name known, named once, writable, of its type
/// and in its range, and the resulting map valid together. `Ok` gives the new map and
/// settings; `Err` the first reason, and nothing changes.
pub fn judge_request(
    current: &Params,
    request: &[(String, Value)],
) -> Result<(Params, Settings), ParamError> {
    let mut next = current.clone();
    for (i, (name, value)) in request.iter().enumerate() {
        if request[..i].iter().any(|(n, _)| n == name) {
            return Err(ParamError::invalid(
                name.as_str(),
                "named twice in one request (refused whole)",
            ));
        }
        let Some(old) = current.get(name) else {
            return Err(ParamError::invalid(name.as_str(), "no such parameter"));
        };
        let spec =
            lookup(name).ok_or_else(|| ParamError::invalid(name.as_str(), "no such parameter"))?;
        spec.check(value)
            .map_err(|r| ParamError::invalid(name.as_str(), r))?;
        if spec.read_only && old != value {
            return Err(ParamError::invalid(
                name.as_str(),
                "is read-only: it is read at start-up only (--params-file, -p or -r); restart the node to change it",
            ));
        }
        next.insert(name.clone(), value.clone());
    }
    let settings = Settings::from_params(&next).map_err(|e| named_for(e, request))?;
    Ok((next, settings))
}

/// A whole-map rule names what it checks (`joint_limits.knee_flexion`, `patient`); the
/// reply to a request names the requested parameter it refuses, so a client can tell
/// which of its values was wrong: the one the rule's name is the family of, else the
/// only one requested.
fn named_for(e: ParamError, request: &[(String, Value)]) -> ParamError {
    let Some(key) = e.key() else { return e };
    if request.iter().any(|(n, _)| n == key) {
        return e;
    }
    let in_family = |n: &String| {
        n.strip_prefix(key)
            .is_some_and(|rest| rest.starts_with('.'))
    };
    let named = match request.iter().find(|(n, _)| in_family(n)) {
        Some((n, _)) => Some(n),
        None if request.len() == 1 => Some(&request[0].0),
        None => None,
    };
    match named {
        Some(n) => ParamError::invalid(n.as_str(), e.to_string()),
        None => e,
    }
}
