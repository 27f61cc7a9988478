//! From a resolved launch plan to the command line, environment and parameter file of each node.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::launch_file::{LaunchPlan, NodeSpec, Program};
use serde_yaml::{Mapping, Value};

/// Where programs come from.
#[derive(Debug, Clone, PartialEq)]
pub struct ProgramEnv {
    /// Rust node binaries: `AFFGRASP_BIN_DIR`, else the launcher's own directory.
    pub bin_dir: PathBuf,
    /// The Python interpreter: `AFFGRASP_PYTHON`, else `python3` (looked up on `PATH`).
    pub python: PathBuf,
}

impl ProgramEnv {
    pub fn from_env() -> Result<ProgramEnv, String> {
        let bin_dir = match std::env::var_os("AFFGRASP_BIN_DIR") {
            Some(d) if !d.is_empty() => PathBuf::from(d),
            _ => {
                let exe = std::env::current_exe()
                    .map_err(|e| format!("cannot find the launcher's own executable: {e}"))?;
                exe.parent()
                    .map(Path::to_path_buf)
                    .ok_or_else(|| format!("{} has no directory", exe.display()))?
            }
        };
        let python = match std::env::var_os("AFFGRASP_PYTHON") {
            Some(p) if !p.is_empty() => PathBuf::from(p),
            _ => PathBuf::from("python3"),
        };
        let python = find_on_path(&python, std::env::var_os("PATH").as_deref()).unwrap_or(python);
        Ok(ProgramEnv { bin_dir, python })
    }
}

/// `name` itself when it has a `/`, else the first executable `name` in the `PATH` directories.
pub fn find_on_path(name: &Path, path: Option<&std::ffi::OsStr>) -> Option<PathBuf> {
    if name.components().count() > 1 {
        return Some(name.to_path_buf());
    }
    std::env::split_paths(path?)
        .map(|d| d.join(name))
        .find(|p| is_executable(p))
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p)
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}

/// How one node is started.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandLine {
    pub node: String,
    pub program: PathBuf,
    pub args: Vec<String>,
    /// Set on top of the launcher's own environment.
    pub env: BTreeMap<String, String>,
    /// Where the parameters go, with the file's text; `None` when the node has no parameters.
    pub params_file: Option<(PathBuf, String)>,
    /// For Python nodes, the module (checked before anything starts).
    pub python_module: Option<String>,
}

impl CommandLine {
    /// The environment additions and the command, shell-quoted, then the parameter file.
    pub fn display(&self) -> String {
        let mut parts: Vec<String> = self
            .env
            .iter()
            .map(|(k, v)| format!("{k}={}", shell_quote(v)))
            .collect();
        parts.push(shell_quote(&self.program.to_string_lossy()));
        parts.extend(self.args.iter().map(|a| shell_quote(a)));
        let mut s = format!("{}: {}", self.node, parts.join(" "));
        if let Some((path, text)) = &self.params_file {
            s.push_str(&format!("\n  # {}:", path.display()));
            for line in text.lines() {
                s.push_str(&format!("\n  {line}"));
            }
        }
        s
    }
}

/// Quotes `s` for a POSIX shell when it needs it.
pub fn shell_quote(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./:=@%+,~".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// The ROS parameter file of a node (`/ns/name: {ros__parameters: {...}}`), or `None` if it has
/// no parameters.
pub fn params_file_text(spec: &NodeSpec) -> Option<String> {
    if spec.parameters.is_empty() {
        return None;
    }
    let mut body = Mapping::new();
    body.insert(
        Value::from("ros__parameters"),
        Value::Mapping(spec.parameters.clone()),
    );
    let mut top = Mapping::new();
    top.insert(
        Value::from(spec.fully_qualified_name()),
        Value::Mapping(body),
    );
    // A mapping of strings to plain YAML values always serialises.
    serde_yaml::to_string(&top).ok()
}

pub fn program_path(spec: &NodeSpec, env: &ProgramEnv) -> PathBuf {
    match &spec.program {
        Program::Rust { executable } => env.bin_dir.join(executable),
        Program::Python { .. } => env.python.clone(),
    }
}

/// `<program> [args] --ros-args -r __node:=<name> [-r __ns:=<ns>] [--params-file F] [-r from:=to ...]`
pub fn command_line(spec: &NodeSpec, env: &ProgramEnv, params_dir: &Path) -> CommandLine {
    let mut args = Vec::new();
    let mut python_module = None;
    if let Program::Python { module } = &spec.program {
        args.push("-m".to_string());
        args.push(module.clone());
        python_module = Some(module.clone());
    }
    args.extend(spec.args.iter().cloned());
    args.push("--ros-args".into());
    args.push("-r".into());
    args.push(format!("__node:={}", spec.name));
    if let Some(ns) = &spec.namespace {
        args.push("-r".into());
        args.push(format!("__ns:={ns}"));
    }
    let params_file = params_file_text(spec).map(|text| {
        let path = params_dir.join(format!("{}.yaml", spec.name));
        args.push("--params-file".into());
        args.push(path.to_string_lossy().into_owned());
        (path, text)
    });
    for (from, to) in &spec.remappings {
        args.push("-r".into());
        args.push(format!("{from}:={to}"));
    }
    let mut node_env = spec.environment.clone();
    if python_module.is_some() {
        // Python buffers stdout when it is a pipe; the launcher wants each line as it comes.
        node_env
            .entry("PYTHONUNBUFFERED".into())
            .or_insert_with(|| "1".into());
    }
    CommandLine {
        node: spec.name.clone(),
        program: program_path(spec, env),
        args,
        env: node_env,
        params_file,
        python_module,
    }
}

pub fn command_lines(plan: &LaunchPlan, env: &ProgramEnv, params_dir: &Path) -> Vec<CommandLine> {
    plan.nodes
        .iter()
        .map(|n| command_line(n, env, params_dir))
        .collect()
}

/// Every program must exist before anything starts (Python modules are checked at start, by
/// the interpreter, in [`crate::launch`]).
pub fn check_programs(commands: &[CommandLine]) -> Result<(), String> {
    let missing: Vec<String> = commands
        .iter()
        .filter(|c| !is_executable(&c.program))
        .map(|c| match &c.python_module {
            Some(_) => format!(
                "node `{}`: python interpreter {} not found or not executable (set AFFGRASP_PYTHON)",
                c.node,
                c.program.display()
            ),
            None => format!(
                "node `{}`: executable {} not found or not executable (build it, or set AFFGRASP_BIN_DIR)",
                c.node,
                c.program.display()
            ),
        })
        .collect();
    if missing.is_empty() {
        Ok(())
    } else {
        Err(missing.join("\n"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(program: Program) -> NodeSpec {
        let mut parameters = Mapping::new();
        parameters.insert("rate".into(), Value::from(15.0));
        parameters.insert("label".into(), Value::from("15"));
        NodeSpec {
            name: "sim_bridge".into(),
            namespace: Some("/cell".into()),
            program,
            required: true,
            shutdown_on_exit: false,
            wait_for_graph: true,
            respawn_delay_s: None,
            parameters,
            remappings: vec![("~/pick_pose".into(), "/goal".into())],
            environment: BTreeMap::from([("MUJOCO_GL".into(), "osmesa".into())]),
            args: vec!["--fast".into()],
            source: PathBuf::from("/l/x.yaml"),
        }
    }

    fn env() -> ProgramEnv {
        ProgramEnv {
            bin_dir: "/bin_dir".into(),
            python: "/venv/bin/python".into(),
        }
    }

    #[test]
    fn python_command_line() {
        let c = command_line(
            &spec(Program::Python {
                module: "sim_bridge".into(),
            }),
            &env(),
            Path::new("/p"),
        );
        assert_eq!(c.program, PathBuf::from("/venv/bin/python"));
        assert_eq!(
            c.args,
            [
                "-m",
                "sim_bridge",
                "--fast",
                "--ros-args",
                "-r",
                "__node:=sim_bridge",
                "-r",
                "__ns:=/cell",
                "--params-file",
                "/p/sim_bridge.yaml",
                "-r",
                "~/pick_pose:=/goal"
            ]
        );
        assert_eq!(c.env["PYTHONUNBUFFERED"], "1");
        assert_eq!(c.env["MUJOCO_GL"], "osmesa");
        let (path, text) = c.params_file.clone().unwrap();
        assert_eq!(path, PathBuf::from("/p/sim_bridge.yaml"));
        let back: Value = serde_yaml::from_str(&text).unwrap();
        assert_eq!(
            back["/cell/sim_bridge"]["ros__parameters"]["rate"],
            Value::from(15.0)
        );
        assert_eq!(
            back["/cell/sim_bridge"]["ros__parameters"]["label"],
            Value::from("15")
        );
        let shown = c.display();
        assert!(
            shown.starts_with(
                "sim_bridge: MUJOCO_GL=osmesa PYTHONUNBUFFERED=1 /venv/bin/python -m sim_bridge"
            ),
            "{shown}"
        );
        assert!(shown.contains("rate: 15.0"), "{shown}");
    }

    #[test]
    fn rust_command_line_and_the_params_file_reads_back() {
        let mut s = spec(Program::Rust {
            executable: "detector".into(),
        });
        s.namespace = None;
        let c = command_line(&s, &env(), Path::new("/p"));
        assert_eq!(c.program, PathBuf::from("/bin_dir/detector"));
        assert_eq!(
            c.args[..4],
            ["--fast", "--ros-args", "-r", "__node:=sim_bridge"]
        );
        assert!(!c.env.contains_key("PYTHONUNBUFFERED"));
        // What the nodes' own parameter loader makes of the file.
        let dir = std::env::temp_dir().join(format!("affgrasp_launch_cmd_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let c = command_line(&s, &env(), &dir);
        let (path, text) = c.params_file.unwrap();
        std::fs::write(&path, text).unwrap();
        let ros = affgrasp_cell::ros_args::RosArgs::parse(c.args.clone()).unwrap();
        let p = affgrasp_cell::params::Parameters::load(&ros, "/sim_bridge").unwrap();
        assert_eq!(p.values["rate"], Value::from(15.0));
        assert_eq!(ros.remaps, vec![("~/pick_pose".into(), "/goal".into())]);
        let _ = std::fs::remove_dir_all(&dir);

        s.parameters.clear();
        let c = command_line(&s, &env(), Path::new("/p"));
        assert!(c.params_file.is_none() && !c.args.contains(&"--params-file".to_string()));
    }

    #[test]
    fn missing_programs_name_the_node_and_path() {
        let c = command_line(
            &spec(Program::Rust {
                executable: "nope".into(),
            }),
            &env(),
            Path::new("/p"),
        );
        let e = check_programs(&[c]).unwrap_err();
        assert!(
            e.contains("node `sim_bridge`") && e.contains("/bin_dir/nope"),
            "{e}"
        );
        let c = command_line(
            &spec(Program::Python { module: "m".into() }),
            &env(),
            Path::new("/p"),
        );
        assert!(check_programs(&[c])
            .unwrap_err()
            .contains("AFFGRASP_PYTHON"));
    }

    #[test]
    fn quoting_and_path_lookup() {
        assert_eq!(shell_quote("a/b.yaml"), "a/b.yaml");
        assert_eq!(
            shell_quote("DEFAULT?sockets_size=4MB"),
            "'DEFAULT?sockets_size=4MB'"
        );
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
        assert_eq!(
            find_on_path(Path::new("sh"), Some("/nonexistent:/bin".as_ref())),
            Some(PathBuf::from("/bin/sh"))
        );
        assert_eq!(
            find_on_path(Path::new("./x"), None),
            Some(PathBuf::from("./x"))
        );
        assert_eq!(
            find_on_path(Path::new("no_such_prog_zz"), Some("/bin".as_ref())),
            None
        );
    }
}
