//! The `--ros-args` command-line section, as `ros2 run`, `ros2 launch` and our launcher pass it.
//!
//! Supported: `-r/--remap FROM:=TO` (including `__node:=` and `__ns:=`), `-p/--param NAME:=VALUE`,
//! `--params-file FILE`, `--log-level LEVEL` (accepted, logging is configured by `RUST_LOG`).
//! Arguments outside `--ros-args ... [--]` are kept for the program.

use std::path::PathBuf;

use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum RosArgsError {
    #[error("`{flag}` needs a value")]
    MissingValue { flag: String },
    #[error("`{0}` is not of the form NAME:=VALUE")]
    NotAnAssignment(String),
    #[error("unknown ROS argument `{0}` (supported: -r/--remap, -p/--param, --params-file, --log-level)")]
    Unknown(String),
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `-r __node:=NAME`
    pub node_name: Option<String>,
    /// `-r __ns:=/NAMESPACE`
    pub namespace: Option<String>,
    /// `-r FROM:=TO` in the order given (the first matching rule wins, as in rcl).
    pub remaps: Vec<(String, String)>,
    /// `--params-file FILE`, later files override earlier ones.
    pub params_files: Vec<PathBuf>,
    /// `-p NAME:=VALUE`, applied after the files; VALUE is read as a YAML scalar.
    pub params: Vec<(String, String)>,
    /// Everything that is not inside a `--ros-args` section.
    pub program_args: Vec<String>,
}

fn split_assignment(s: &str) -> Result<(String, String), RosArgsError> {
    match s.split_once(":=") {
        Some((a, b)) if !a.is_empty() => Ok((a.to_string(), b.to_string())),
        _ => Err(RosArgsError::NotAnAssignment(s.to_string())),
    }
}

impl RosArgs {
    /// Parses the arguments after the program name.
    pub fn parse<I, S>(args: I) -> Result<Self, RosArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut out = RosArgs::default();
        let mut it = args.into_iter().map(Into::into);
        let mut in_ros = false;
        while let Some(arg) = it.next() {
            if !in_ros {
                if arg == "--ros-args" {
                    in_ros = true;
                } else {
                    out.program_args.push(arg);
                }
                continue;
            }
            let mut value = |flag: &str| {
                it.next().ok_or_else(|| RosArgsError::MissingValue {
                    flag: flag.to_string(),
                })
            };
            match arg.as_str() {
                "--" => in_ros = false,
                "--ros-args" => {}
                "-r" | "--remap" => {
                    let (from, to) = split_assignment(&value(&arg)?)?;
                    match from.as_str() {
                        "__node" | "__name" => out.node_name = Some(to),
                        "__ns" => out.namespace = Some(to),
                        _ => out.remaps.push((from, to)),
                    }
                }
                "-p" | "--param" => out.params.push(split_assignment(&value(&arg)?)?),
                "--params-file" => out.params_files.push(PathBuf::from(value(&arg)?)),
                "--log-level" => {
                    value(&arg)?;
                }
                other => return Err(RosArgsError::Unknown(other.to_string())),
            }
        }
        Ok(out)
    }

    /// The node's fully qualified name (`/ns/name`), `default_name` unless `__node:=` renames it.
    pub fn node_fqn(&self, default_name: &str) -> String {
        let name = self.node_name.as_deref().unwrap_or(default_name);
        qualify(name, self.namespace.as_deref().unwrap_or("/"), name)
    }

    /// The process's own arguments.
    pub fn from_env() -> Result<Self, RosArgsError> {
        Self::parse(std::env::args().skip(1))
    }
}

/// Resolves a topic or service name to its fully qualified form, as rcl does:
/// `/abs` stays, `~/x` goes under the node (`/ns/node/x`), `rel` goes under the namespace (`/ns/rel`).
pub fn qualify(name: &str, namespace: &str, node_name: &str) -> String {
    let ns = namespace.trim_end_matches('/');
    if name.starts_with('/') {
        name.to_string()
    } else if let Some(rest) = name.strip_prefix("~/") {
        format!("{ns}/{node_name}/{rest}")
    } else if name == "~" {
        format!("{ns}/{node_name}")
    } else {
        format!("{ns}/{name}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_launcher_command_line() {
        let a = RosArgs::parse([
            "--verbose",
            "--ros-args",
            "-r",
            "__node:=exec",
            "-r",
            "__ns:=/cell",
            "--params-file",
            "/tmp/p.yaml",
            "-r",
            "pick_pose:=/goal",
            "-p",
            "speed:=0.5",
            "--",
            "tail",
        ])
        .unwrap();
        assert_eq!(a.node_name.as_deref(), Some("exec"));
        assert_eq!(a.namespace.as_deref(), Some("/cell"));
        assert_eq!(a.params_files, vec![PathBuf::from("/tmp/p.yaml")]);
        assert_eq!(a.remaps, vec![("pick_pose".into(), "/goal".into())]);
        assert_eq!(a.params, vec![("speed".into(), "0.5".into())]);
        assert_eq!(
            a.program_args,
            vec!["--verbose".to_string(), "tail".to_string()]
        );
    }

    #[test]
    fn rejects_malformed_ros_arguments() {
        assert_eq!(
            RosArgs::parse(["--ros-args", "-r"]),
            Err(RosArgsError::MissingValue { flag: "-r".into() })
        );
        assert_eq!(
            RosArgs::parse(["--ros-args", "-p", "speed=3"]),
            Err(RosArgsError::NotAnAssignment("speed=3".into()))
        );
        assert!(matches!(
            RosArgs::parse(["--ros-args", "--frobnicate"]),
            Err(RosArgsError::Unknown(_))
        ));
    }

    #[test]
    fn qualifies_names_like_rcl() {
        assert_eq!(qualify("/clock", "/", "n"), "/clock");
        assert_eq!(qualify("~/pick_pose", "/", "exec"), "/exec/pick_pose");
        assert_eq!(
            qualify("joint_states", "/cell", "exec"),
            "/cell/joint_states"
        );
        assert_eq!(qualify("~/x", "/cell/", "exec"), "/cell/exec/x");
    }
}
