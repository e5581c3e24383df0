//! ROS 2 parameter files (`NODE: ros__parameters: {...}`) and `-p name:=value`
//! overrides, read into the typed map by the schema: each YAML value is converted to the
//! type its parameter declares, never to the type its YAML shape suggests.
//!
//! Sections a node reads, later ones overriding earlier ones: `/**`, `/**/NAME`, `NAME`
//! and the fully qualified `/NS/NAME` (also written without the leading '/'). rcl reads
//! `NAME` only for a node in the root namespace; reading it in any namespace lets one
//! file serve `leg_dh` wherever it is launched, and a second leg gets its own `NAME`.

use std::path::Path;

use serde_yaml_ng::{Mapping, Value as Yaml};

use super::dump::params_file;
use super::error::ParamError;
use super::map::defaults;
use super::patient::LegConfig;
use super::schema::lookup;
use super::settings::{Params, Settings};
use super::value::{Type, Value};

/// The node's name and namespace, as remapped on the command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeId {
    /// `/` or `/a/b`.
    pub namespace: String,
    /// The node's name, without namespace.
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
    /// The fully qualified node name: `/name` or `/a/b/name`.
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

/// The deepest `{`/`[` nesting a parameter file can need: the top-level mapping, the
/// node's, `ros__parameters`' (level 0) and the sixteen levels below it, and a list
/// value. Checked by a scan before the YAML parser runs, because the parser's time
/// grows with the square of the flow nesting (a 680 KB file of nested `{a: ` took over
/// two minutes before failing).
pub const MAX_FILE_DEPTH: usize = MAX_DEPTH + 4;

/// Parameter files are text of a few kilobytes (config/default.yaml, every parameter
/// with its description, is about 10 KB); 1 MiB is a hundred times that, and bounds what
/// a file given by mistake (a bag, a device) costs to read and parse.
pub const MAX_FILE_BYTES: usize = 1 << 20;

/// The line and column (1-based) where `{`/`[` nesting first exceeds `limit`, if it does.
///
/// A scan, not a parser: brackets count only where a flow collection can start (at the
/// start of a line or after `: `, `- `, `? `, `,`, `[`, `{`, an anchor or a tag), and
/// never inside quoted scalars, comments or block scalars (`|`, `>`), so brackets in
/// string values do not count. It can over-count only on brackets opening plain
/// continuation lines of a multi-line scalar, which a parameter file does not have.
fn flow_depth_exceeds(text: &str, limit: usize) -> Option<(usize, usize)> {
    let b = text.as_bytes();
    let (mut i, mut line, mut line_start) = (0, 1, 0);
    let mut depth = 0usize;
    let mut node_start = true;
    // Indentation of the line a block scalar header is on; its content is more indented.
    let mut block_scalar: Option<usize> = None;
    let ws = |c: u8| c == b' ' || c == b'\t' || c == b'\r' || c == b'\n';
    let next_is_ws = |i: usize| b.get(i + 1).is_none_or(|c| ws(*c));
    while i < b.len() {
        let c = b[i];
        if c == b'\n' {
            line += 1;
            line_start = i + 1;
            node_start = true;
            i += 1;
            if let Some(indent) = block_scalar {
                // Skip content lines (more indented than the header's) and blank lines.
                loop {
                    let spaces = b[i..].iter().take_while(|c| **c == b' ').count();
                    let rest = &b[i + spaces..];
                    let blank = rest.first().is_none_or(|c| *c == b'\n' || *c == b'\r');
                    if rest.is_empty() || !(blank || spaces > indent) {
                        break;
                    }
                    match rest.iter().position(|c| *c == b'\n') {
                        Some(p) => {
                            i += spaces + p + 1;
                            line += 1;
                            line_start = i;
                        }
                        None => i = b.len(),
                    }
                }
                block_scalar = None;
            }
            continue;
        }
        if ws(c) {
            i += 1;
            continue;
        }
        let after_ws = i == line_start || b.get(i.wrapping_sub(1)).is_some_and(|p| ws(*p));
        match c {
            b'#' if after_ws => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'{' | b'[' if node_start => {
                depth += 1;
                if depth > limit {
                    return Some((line, text[line_start..i].chars().count() + 1));
                }
                node_start = true;
            }
            b'}' | b']' if depth > 0 => {
                depth -= 1;
                node_start = false;
            }
            b',' if depth > 0 => node_start = true,
            b':' | b'-' | b'?' if next_is_ws(i) => node_start = true,
            b'\'' | b'"' if node_start => {
                // Quoted scalar: '' escapes a single quote, \ escapes in double quotes.
                i += 1;
                while i < b.len() {
                    match b[i] {
                        b'\\' if c == b'"' => i += 1,
                        b'\n' => {
                            line += 1;
                            line_start = i + 1;
                        }
                        q if q == c => {
                            if c == b'\'' && b.get(i + 1) == Some(&b'\'') {
                                i += 1;
                            } else {
                                break;
                            }
                        }
                        _ => {}
                    }
                    i += 1;
                }
                node_start = false;
            }
            b'|' | b'>' if node_start && depth == 0 => {
                let indent = b[line_start..].iter().take_while(|c| **c == b' ').count();
                block_scalar = Some(indent);
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'&' | b'!' if node_start => {
                // An anchor or tag leaves the node to come still at its start.
                while i < b.len() && !ws(b[i]) {
                    i += 1;
                }
                continue;
            }
            _ => node_start = false,
        }
        i += 1;
    }
    None
}

/// The parameter entries of `text` for `node`, flattened to dotted names (YAML values).
pub fn file_entries(text: &str, node: &NodeId) -> Result<Vec<(String, Yaml)>, ParamError> {
    if text.len() > MAX_FILE_BYTES {
        return Err(ParamError::Malformed(format!(
            "{} bytes is larger than {MAX_FILE_BYTES}: a parameter file (config/default.yaml \
             is every parameter, about 10 KB) is far smaller",
            text.len()
        )));
    }
    if let Some((line, column)) = flow_depth_exceeds(text, MAX_FILE_DEPTH) {
        return Err(ParamError::Malformed(format!(
            "'{{'/'[' nested deeper than {MAX_FILE_DEPTH} levels at line {line}, column \
             {column}: a parameter file needs at most {MAX_FILE_DEPTH} (the top level, \
             the node, ros__parameters and the {MAX_DEPTH} levels below it, and a list)"
        )));
    }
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
        let mut entries = Vec::new();
        match section.get("ros__parameters") {
            Some(Yaml::Mapping(m)) => flatten("", &mut Vec::new(), m, 0, &mut entries)?,
            _ => return Err(ParamError::invalid(key, "has no 'ros__parameters' mapping")),
        }
        refuse_repeats(&key, &entries)?;
        out.extend(entries.into_iter().map(|e| (e.name, e.value)));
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

/// One parameter of a section: its dotted name, its value, and the keys it was written
/// under (`patient`, `femur_length` or `patient.femur_length`), for the error that
/// names both places of a parameter given twice.
struct Entry {
    name: String,
    value: Yaml,
    keys: Vec<String>,
}

fn flatten(
    prefix: &str,
    keys: &mut Vec<String>,
    m: &Mapping,
    depth: usize,
    out: &mut Vec<Entry>,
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
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        keys.push(k.clone());
        match v {
            Yaml::Mapping(inner) => flatten(&name, keys, inner, depth + 1, out)?,
            other => out.push(Entry {
                name,
                value: other.clone(),
                keys: keys.clone(),
            }),
        }
        keys.pop();
    }
    Ok(())
}

/// Where an entry was written, as YAML: `patient: {femur_length: …}`.
fn place(keys: &[String]) -> String {
    format!(
        "{}: …{}",
        keys.join(": {"),
        "}".repeat(keys.len().saturating_sub(1))
    )
}

/// Refuses a parameter written twice in one section. The YAML parser refuses a key
/// repeated in one mapping, but not one name spelled two ways (`patient: {femur_length}`
/// and `patient.femur_length`), where the later line would silently win.
fn refuse_repeats(section: &str, entries: &[Entry]) -> Result<(), ParamError> {
    let mut seen: std::collections::HashMap<&str, &Entry> =
        std::collections::HashMap::with_capacity(entries.len());
    for e in entries {
        if let Some(first) = seen.insert(&e.name, e) {
            return Err(ParamError::invalid(
                &e.name,
                format!(
                    "given twice in '{section}: ros__parameters:', as `{}` and as `{}`; \
                     give it once",
                    place(&first.keys),
                    place(&e.keys)
                ),
            ));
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
///
/// A file that sets the femur length, an override that turns `/tf` off, and every other
/// parameter at its default; a negative femur length is refused, naming the parameter:
///
/// ```
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// use leg_dh::params::{load, NodeId, Value};
///
/// let file = "leg_dh:\n  ros__parameters:\n    patient: {femur_length: 0.41}\n";
/// let overrides = [("publish_tf".to_owned(), "false".to_owned())];
/// let (map, settings) = load(&[file.to_owned()], &overrides, &NodeId::default())?;
/// assert_eq!(settings.config.femur_length, 0.41);
/// assert_eq!(map.get("patient.femur_length"), Some(&Value::Double(0.41)));
/// assert!(!settings.node.publish_tf);
/// // Untouched: the default tibia length of docs/model.md §8.
/// assert_eq!(settings.config.tibia_length, 0.372);
///
/// let bad = "leg_dh:\n  ros__parameters:\n    patient: {femur_length: -1.0}\n";
/// let Err(err) = load(&[bad.to_owned()], &[], &NodeId::default()) else {
///     return Err("a negative femur length is accepted".into());
/// };
/// assert_eq!(err.key(), Some("patient.femur_length"));
/// assert!(err.to_string().starts_with("patient.femur_length: "));
/// # Ok(())
/// # }
/// ```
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

/// Why a parameter file, or the settings it makes, could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}: {source}")]
    Io {
        /// The file, as given.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is larger than [`MAX_FILE_BYTES`].
    #[error(
        "config file {path} is larger than {limit} bytes: a parameter file (config/default.yaml \
         is every parameter, about 10 KB) is far smaller, so this is not one"
    )]
    TooLarge {
        /// The file, as given.
        path: String,
        /// [`MAX_FILE_BYTES`].
        limit: usize,
    },
    /// The file is not UTF-8 text.
    #[error("config file {path} is not UTF-8 text (invalid byte at offset {offset})")]
    NotUtf8 {
        /// The file, as given.
        path: String,
        /// Byte offset of the first invalid byte.
        offset: usize,
    },
    /// A parameter in the text is malformed or invalid.
    #[error(transparent)]
    Param(#[from] ParamError),
}

/// A parameter file's text, read no further than [`MAX_FILE_BYTES`] (so a
/// device, pipe or huge file given by mistake is refused rather than read whole).
pub fn read_params_file(path: &Path) -> Result<String, ConfigError> {
    use std::io::Read;
    let io = |source| ConfigError::Io {
        path: path.display().to_string(),
        source,
    };
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .map_err(io)?
        .take(MAX_FILE_BYTES as u64 + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() > MAX_FILE_BYTES {
        return Err(ConfigError::TooLarge {
            path: path.display().to_string(),
            limit: MAX_FILE_BYTES,
        });
    }
    String::from_utf8(bytes).map_err(|e| ConfigError::NotUtf8 {
        path: path.display().to_string(),
        offset: e.utf8_error().valid_up_to(),
    })
}

impl ConfigError {
    /// The offending parameter, when the error is about one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Param(e) => e.key(),
            ConfigError::Io { .. } | ConfigError::TooLarge { .. } | ConfigError::NotUtf8 { .. } => {
                None
            }
        }
    }
}

/// The patient as parameter files carry it.
impl LegConfig {
    /// The default patient (right leg, L4 = 0.453 m, L10 = 0.372 m), from the schema.
    pub fn builtin() -> Self {
        Settings::defaults().config
    }

    /// A parameter file (the `leg_dh` section) over the defaults.
    pub fn from_yaml_str(text: &str) -> Result<Self, ConfigError> {
        Ok(load(&[text.to_owned()], &[], &NodeId::default())?.1.config)
    }

    /// A parameter file read from `path` (the `leg_dh` section) over the defaults.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        Self::from_yaml_str(&read_params_file(path)?)
    }

    /// The whole configuration (and the node's defaults) as a parameter file, what
    /// `simulate` writes next to a bag. Reading it back gives the same config.
    pub fn to_params_yaml(&self) -> String {
        let mut s = Settings::defaults();
        s.config = self.clone();
        params_file(
            &s.to_params(),
            NODE_NAME,
            "leg_dh parameters (ROS 2 parameter file); SI units, REP 103.",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries(text: &str) -> Result<Vec<(String, Yaml)>, ParamError> {
        file_entries(text, &NodeId::default())
    }

    #[test]
    fn deep_flow_nesting_is_refused_before_parsing() {
        // Before the scan, this reached the YAML parser and failed with its recursion
        // limit; at 170,000 levels the parser took minutes to get there.
        let text = "{a: ".repeat(2000);
        let e = entries(&text).unwrap_err().to_string();
        assert!(
            e.contains("nested deeper than 20 levels at line 1, column 81"),
            "{e}"
        );
        let text = format!("leg_dh:\n  ros__parameters:\n    x: {}", "[".repeat(30));
        let e = entries(&text).unwrap_err().to_string();
        // Depth 21 is the 21st '[' at column 8 + 21 - 1 of line 3.
        assert!(e.contains("at line 3, column 28"), "{e}");
    }

    #[test]
    fn the_deepest_file_the_schema_allows_passes_the_scan() {
        // 17 mappings of names (levels 0..=16 of the flatten check) under the node, a
        // list at the end: read whole.
        let text = format!(
            "{{leg_dh: {{ros__parameters: {}{{x: [1]}}{}}}}}",
            "{a: ".repeat(16),
            "}".repeat(16)
        );
        assert_eq!(flow_depth_exceeds(&text, MAX_FILE_DEPTH), None);
        assert_eq!(flow_depth_exceeds(&text, MAX_FILE_DEPTH - 1), Some((1, 96)));
        let got = entries(&text).unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].0, format!("{}x", "a.".repeat(16)));
    }

    #[test]
    fn brackets_in_strings_comments_and_block_scalars_do_not_count() {
        let deep = "[".repeat(40);
        let text = format!(
            "leg_dh:\n  ros__parameters:\n    a: '{deep}'\n    b: \"{deep}\\\"{deep}\"\n    \
             # {deep}\n    c: x{deep}\n    d: |\n      {deep}\n\n      {deep}\n    e: 1 # {deep}\n"
        );
        assert_eq!(flow_depth_exceeds(&text, MAX_FILE_DEPTH), None, "{text}");
        // The same brackets as values do count.
        let text = format!("leg_dh:\n  ros__parameters:\n    d: |\n      x\n    e: {deep}\n");
        assert_eq!(flow_depth_exceeds(&text, MAX_FILE_DEPTH), Some((5, 28)));
    }

    #[test]
    fn oversized_text_is_refused() {
        let text = format!(
            "leg_dh:\n  ros__parameters: {{}}\n#{}\n",
            "x".repeat(MAX_FILE_BYTES)
        );
        let e = entries(&text).unwrap_err().to_string();
        assert!(e.contains("larger than 1048576"), "{e}");
    }
}
