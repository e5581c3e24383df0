//! ROS 2 parameter files (`NODE: ros__parameters: {...}`) and `-p name:=value`
//! overrides, read into the typed map by the schema: each YAML value is converted to the
//! type its parameter declares, never to the type its YAML shape suggests.
//!
//! Sections a node reads, later ones overriding earlier ones: `/**`, `/**/NAME`, `NAME`
//! and the fully qualified `/NS/NAME` (also written without the leading '/'). rcl reads
//! `NAME` only for a node in the root namespace; reading it in any namespace lets one
//! file serve `leg_dh` wherever it is launched, and a second leg gets its own `NAME`.

use serde_yaml_ng::{Mapping, Value as Yaml};

use super::schema::lookup;
use super::settings::{defaults, ParamError, Params, Settings};
use super::value::{Type, Value};

/// The node's name and namespace, as remapped on the command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeId {
    /// `/` or `/a/b`.
    pub namespace: String,
    pub name: String,
}

/// The node's default name (and the params file's usual top-level key).
pub const NODE_NAME: &str = "leg_dh";

impl Default for NodeId {
    fn default() -> Self {
        Self {
            namespace: "/".into(),
            name: NODE_NAME.into(),
        }
    }
}

impl NodeId {
    pub fn fully_qualified(&self) -> String {
        if self.namespace == "/" {
            format!("/{}", self.name)
        } else {
            format!("{}/{}", self.namespace.trim_end_matches('/'), self.name)
        }
    }

    /// The file keys this node reads, in the order they apply.
    fn sections(&self) -> Vec<String> {
        let fq = self.fully_qualified();
        let mut keys = vec![
            "/**".to_owned(),
            format!("/**/{}", self.name),
            self.name.clone(),
            fq.trim_start_matches('/').to_owned(),
            fq,
        ];
        keys.dedup();
        keys
    }
}

/// Nesting deeper than this is not a parameter file (a hostile or broken one).
const MAX_DEPTH: usize = 16;

/// The parameter entries of `text` for `node`, flattened to dotted names (YAML values).
pub fn file_entries(text: &str, node: &NodeId) -> Result<Vec<(String, Yaml)>, ParamError> {
    let doc: Yaml =
        serde_yaml_ng::from_str(text).map_err(|e| ParamError::Malformed(e.to_string()))?;
    let Yaml::Mapping(top) = doc else {
        return Err(ParamError::Malformed(format!(
            "expected '{}: ros__parameters: ...' at the top level",
            node.name
        )));
    };
    let mut out = Vec::new();
    let mut found = false;
    for key in node.sections() {
        let Some(section) = top.get(key.as_str()) else {
            continue;
        };
        match section.get("ros__parameters") {
            Some(Yaml::Mapping(m)) => flatten("", m, 0, &mut out)?,
            _ => return Err(ParamError::invalid(key, "has no 'ros__parameters' mapping")),
        }
        found = true;
    }
    if !found {
        return Err(ParamError::Malformed(format!(
            "no '{}: ros__parameters:' section for node {} (sections read: {})",
            node.name,
            node.fully_qualified(),
            node.sections().join(", ")
        )));
    }
    Ok(out)
}

fn flatten(
    prefix: &str,
    m: &Mapping,
    depth: usize,
    out: &mut Vec<(String, Yaml)>,
) -> Result<(), ParamError> {
    if depth > MAX_DEPTH {
        return Err(ParamError::Malformed(format!(
            "'{prefix}' is nested deeper than {MAX_DEPTH} levels"
        )));
    }
    for (k, v) in m {
        let Yaml::String(k) = k else {
            return Err(ParamError::Malformed(format!(
                "a key under '{prefix}' is not a string"
            )));
        };
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Yaml::Mapping(inner) => flatten(&key, inner, depth + 1, out)?,
            other => out.push((key, other.clone())),
        }
    }
    Ok(())
}

fn show(v: &Yaml) -> String {
    serde_yaml_ng::to_string(v)
        .map(|s| s.trim().to_owned())
        .unwrap_or_else(|_| "?".into())
}

/// A YAML value as the type `ty` (a whole number is accepted for a double, as written
/// in files by hand).
pub fn typed(ty: Type, v: &Yaml) -> Result<Value, String> {
    let number = |v: &Yaml| v.as_f64().filter(|_| v.is_number());
    let bad = || format!("expected {}, got {}", ty.name(), show(v));
    match ty {
        Type::Bool => v.as_bool().map(Value::Bool).ok_or_else(bad),
        Type::Double => number(v).map(Value::Double).ok_or_else(bad),
        Type::String => v
            .as_str()
            .map(|s| Value::String(s.to_owned()))
            .ok_or_else(bad),
        Type::Doubles => v
            .as_sequence()
            .and_then(|s| s.iter().map(number).collect::<Option<Vec<_>>>())
            .map(Value::Doubles)
            .ok_or_else(bad),
        Type::Strings => v
            .as_sequence()
            .and_then(|s| {
                s.iter()
                    .map(|i| i.as_str().map(str::to_owned))
                    .collect::<Option<Vec<_>>>()
            })
            .map(Value::Strings)
            .ok_or_else(bad),
    }
}

/// One entry onto the map: known name, its type, checked alone.
fn put(map: &mut Params, key: &str, v: Value) -> Result<(), ParamError> {
    let spec = lookup(key).ok_or_else(|| ParamError::invalid(key, "no such parameter"))?;
    spec.check(&v).map_err(|r| ParamError::invalid(key, r))?;
    map.insert(key.to_owned(), v);
    Ok(())
}

fn spec_type(key: &str) -> Result<Type, ParamError> {
    lookup(key)
        .map(|s| s.kind.ty())
        .ok_or_else(|| ParamError::invalid(key, "no such parameter"))
}

/// Start-up: the defaults, then each params file in order, then the `-p` overrides
/// (values written as YAML, as rcl reads them). The map and its settings.
pub fn load(
    files: &[String],
    overrides: &[(String, String)],
    node: &NodeId,
) -> Result<(Params, Settings), ParamError> {
    let mut map = defaults();
    for text in files {
        for (key, v) in file_entries(text, node)? {
            let value = typed(spec_type(&key)?, &v).map_err(|r| ParamError::invalid(&key, r))?;
            put(&mut map, &key, value)?;
        }
    }
    for (key, text) in overrides {
        let ty = spec_type(key)?;
        let value = match serde_yaml_ng::from_str::<Yaml>(text) {
            Ok(v) => match typed(ty, &v) {
                Ok(value) => value,
                // A string parameter takes the text as written (`-p frame_prefix:=`).
                Err(_) if ty == Type::String => Value::String(text.clone()),
                Err(r) => return Err(ParamError::invalid(key, r)),
            },
            Err(_) if ty == Type::String => Value::String(text.clone()),
            Err(e) => {
                return Err(ParamError::invalid(
                    key,
                    format!("cannot parse value '{text}': {e}"),
                ))
            }
        };
        put(&mut map, key, value)?;
    }
    let settings = Settings::from_params(&map)?;
    Ok((map, settings))
}
