//! `--ros-args` as rcl parses it, for the subset a launch file or a user passes to this
//! node: `--params-file FILE`, `-p name:=value`, `-r from:=to` (including `__node:=` and
//! `__ns:=`), and `--log-level` (accepted and ignored: `RUST_LOG` rules the stderr log).
//! ros2-client does not parse them, so the node does it here. Anything else is refused
//! with its position, so a typo never passes as "use the default".

use std::path::PathBuf;

use crate::params::schema::is_topic_name;
use crate::params::NodeId;

/// The parsed `--ros-args` sections (several sections accumulate, as in rcl).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `--params-file FILE`, in order (later files override earlier ones).
    pub params_files: Vec<PathBuf>,
    /// `-p name:=value`, value as written (parsed as YAML later).
    pub params: Vec<(String, String)>,
    /// `-r from:=to` topic remaps (not `__node`/`__ns`).
    pub remaps: Vec<(String, String)>,
    /// `-r __node:=NAME` (or `__name`): the node name.
    pub node_name: Option<String>,
    /// `-r __ns:=/NS`: the node namespace.
    pub namespace: Option<String>,
}

/// Why the node's arguments are refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArgsError {
    /// An argument this parser does not accept.
    #[error("argument {index} '{arg}': {reason}")]
    Bad {
        /// Index of the argument among the node's arguments (0-based; 0 for a bad `__node` or
        /// `__ns` value).
        index: usize,
        /// The argument as given.
        arg: String,
        /// Why it is refused.
        reason: String,
    },
}

fn split_assign(index: usize, arg: &str) -> Result<(String, String), ArgsError> {
    match arg.split_once(":=") {
        Some((k, v)) if !k.is_empty() => Ok((k.to_owned(), v.to_owned())),
        _ => Err(ArgsError::Bad {
            index,
            arg: arg.to_owned(),
            reason: "expected NAME:=VALUE".into(),
        }),
    }
}

impl RosArgs {
    /// Parses the node's arguments: every argument must be inside a `--ros-args`
    /// section (ended by `--` or the end), since the node takes no others.
    pub fn parse<S: AsRef<str>>(args: &[S]) -> Result<Self, ArgsError> {
        let mut out = RosArgs::default();
        let mut in_ros = false;
        let mut i = 0;
        let bad = |index: usize, arg: &str, reason: &str| ArgsError::Bad {
            index,
            arg: arg.to_owned(),
            reason: reason.to_owned(),
        };
        while i < args.len() {
            let arg = args[i].as_ref();
            let next = |i: usize| -> Result<&str, ArgsError> {
                args.get(i + 1)
                    .map(|a| a.as_ref())
                    .ok_or_else(|| bad(i, arg, "needs a value"))
            };
            match arg {
                "--ros-args" => in_ros = true,
                "--" => in_ros = false,
                _ if !in_ros => {
                    return Err(bad(i, arg, "not inside --ros-args (usage: leg_dh node --ros-args --params-file FILE [-p name:=value] [-r from:=to])"))
                }
                "--params-file" => {
                    out.params_files.push(PathBuf::from(next(i)?));
                    i += 1;
                }
                "-p" | "--param" => {
                    out.params.push(split_assign(i + 1, next(i)?)?);
                    i += 1;
                }
                "-r" | "--remap" => {
                    let (from, to) = split_assign(i + 1, next(i)?)?;
                    match from.as_str() {
                        "__node" | "__name" => out.node_name = Some(to),
                        "__ns" => out.namespace = Some(to),
                        _ => out.remaps.push((from, to)),
                    }
                    i += 1;
                }
                "--log-level" => i += 1,
                "--enable-rosout-logs" | "--disable-rosout-logs" | "--enable-stdout-logs"
                | "--disable-stdout-logs" | "--enable-external-lib-logs"
                | "--disable-external-lib-logs" => {}
                _ => return Err(bad(i, arg, "unknown ROS argument")),
            }
            i += 1;
        }
        Ok(out)
    }

    /// The node's name and namespace after `__node` and `__ns`.
    pub fn node_id(&self) -> Result<NodeId, ArgsError> {
        let bad = |arg: &str, reason: &str| ArgsError::Bad {
            index: 0,
            arg: arg.to_owned(),
            reason: reason.to_owned(),
        };
        let mut id = NodeId::default();
        if let Some(n) = &self.node_name {
            if n.is_empty() || n.contains('/') || !is_topic_name(n) {
                return Err(bad(&format!("__node:={n}"), "not a valid node name"));
            }
            id.name = n.clone();
        }
        if let Some(ns) = &self.namespace {
            let ns = format!("/{}", ns.trim_matches('/'));
            if ns != "/" && !is_topic_name(&ns) {
                return Err(bad(&format!("__ns:={ns}"), "not a valid namespace"));
            }
            id.namespace = ns;
        }
        Ok(id)
    }

    /// A topic name resolved in the node's namespace, after the remaps (both sides of a
    /// remap rule are resolved the same way, as rcl does).
    pub fn resolve(&self, node: &NodeId, topic: &str) -> String {
        let name = resolve(node, topic);
        self.remaps
            .iter()
            .rev()
            .find(|(from, _)| resolve(node, from) == name)
            .map(|(_, to)| resolve(node, to))
            .unwrap_or(name)
    }
}

/// `/abs` stays, `~/x` is under the node's own name, anything else is under its namespace.
pub fn resolve(node: &NodeId, topic: &str) -> String {
    if topic.starts_with('/') {
        topic.to_owned()
    } else if let Some(rest) = topic.strip_prefix("~/") {
        format!("{}/{rest}", node.fully_qualified())
    } else if node.namespace == "/" {
        format!("/{topic}")
    } else {
        format!("{}/{topic}", node.namespace)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_params_files_overrides_and_remaps() {
        let a = RosArgs::parse(&[
            "--ros-args",
            "--params-file",
            "a.yaml",
            "-p",
            "patient.femur_length:=0.46",
            "-r",
            "/leg/foot_target:=target",
            "-r",
            "__node:=leg2",
            "--",
            "--ros-args",
            "--log-level",
            "debug",
            "--param",
            "max_foot_step:=0.5",
        ])
        .unwrap();
        assert_eq!(a.params_files, [PathBuf::from("a.yaml")]);
        assert_eq!(
            a.params,
            [
                ("patient.femur_length".into(), "0.46".into()),
                ("max_foot_step".into(), "0.5".into())
            ]
        );
        assert_eq!(a.node_name.as_deref(), Some("leg2"));
        let id = a.node_id().unwrap();
        assert_eq!(id.fully_qualified(), "/leg2");
        assert_eq!(a.resolve(&id, "/leg/foot_target"), "/target");
        assert_eq!(a.resolve(&id, "leg/foot_target"), "/target");
        assert_eq!(a.resolve(&id, "leg/model_error"), "/leg/model_error");
        assert_eq!(a.resolve(&id, "~/x"), "/leg2/x");
    }

    #[test]
    fn a_namespace_moves_relative_names_only() {
        let a = RosArgs::parse(&[
            "--ros-args",
            "-r",
            "__ns:=/left_leg",
            "-r",
            "__node:=left_leg",
            "-r",
            "tracking/pelvis:=/tracking/pelvis",
        ])
        .unwrap();
        let id = a.node_id().unwrap();
        assert_eq!(id.fully_qualified(), "/left_leg/left_leg");
        assert_eq!(
            a.resolve(&id, "leg/foot_target"),
            "/left_leg/leg/foot_target"
        );
        assert_eq!(a.resolve(&id, "/diagnostics"), "/diagnostics");
        assert_eq!(a.resolve(&id, "tracking/pelvis"), "/tracking/pelvis");
        assert!(RosArgs::parse(&["--ros-args", "-r", "__node:=a/b"])
            .unwrap()
            .node_id()
            .is_err());
    }

    #[test]
    fn refuses_what_it_does_not_know() {
        assert!(RosArgs::parse(&["--params-file", "x"]).is_err());
        assert!(RosArgs::parse(&["--ros-args", "--params-file"]).is_err());
        assert!(RosArgs::parse(&["--ros-args", "-p", "novalue"]).is_err());
        assert!(RosArgs::parse(&["--ros-args", "-x"]).is_err());
        assert_eq!(RosArgs::parse::<&str>(&[]).unwrap(), RosArgs::default());
    }
}
