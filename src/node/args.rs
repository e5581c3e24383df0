//! `--ros-args` as rcl parses it, for the subset a launch file or a user passes to this
//! node: `--params-file FILE`, `-p name:=value`, `-r from:=to` (including `__node:=` and
//! `__ns:=`), and `--log-level` (accepted and ignored: `RUST_LOG` rules the stderr log).
//! ros2-client does not parse them, so the node does it here. Anything else is refused
//! with its position, so a typo never passes as "use the default".

use std::path::PathBuf;

/// The parsed `--ros-args` sections (several sections accumulate, as in rcl).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    pub params_files: Vec<PathBuf>,
    /// `-p name:=value`, value as written (parsed as YAML later).
    pub params: Vec<(String, String)>,
    /// `-r from:=to` topic remaps (not `__node`/`__ns`).
    pub remaps: Vec<(String, String)>,
    pub node_name: Option<String>,
    pub namespace: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArgsError {
    #[error("argument {index} '{arg}': {reason}")]
    Bad {
        index: usize,
        arg: String,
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

    /// A topic name after the remaps (names compared fully qualified in namespace `/`).
    pub fn remap(&self, topic: &str) -> String {
        let absolute = |t: &str| {
            if t.starts_with('/') {
                t.to_owned()
            } else {
                format!("/{t}")
            }
        };
        let name = absolute(topic);
        self.remaps
            .iter()
            .rev()
            .find(|(from, _)| absolute(from) == name)
            .map(|(_, to)| absolute(to))
            .unwrap_or(name)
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
        assert_eq!(a.remap("/leg/foot_target"), "/target");
        assert_eq!(a.remap("leg/foot_target"), "/target");
        assert_eq!(a.remap("/leg/model_error"), "/leg/model_error");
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
