//! Launch files: one YAML file per scenario in `launch_configs/`, nodes in data-flow order.
//!
//! ```yaml
//! description: The cell in simulation picking a block.
//! startup_timeout_s: 60            # optional, top-level file only: how long nodes may take to join
//! arguments:                       # NAME:=VALUE on the command line; no default = required
//!   rate: {default: "15.0", description: "camera rate, Hz"}
//! environment: {MUJOCO_GL: osmesa} # for every node of this file and of its includes
//! remappings:                      # for every node of this file and of its includes
//!   /camera/color/image_raw: /wrist/color/image_raw
//! include:                         # other launch files whose nodes join this launch
//!   - file: "$(dirname)/cell_sim.yaml"
//!     arguments: {rate: "$(arg rate)"}
//! nodes:
//!   - name: sim_bridge             # ROS node name and log prefix
//!     python_module: sim_bridge    # or `executable: NAME` for a Rust binary (exactly one)
//!     namespace: /                 # optional
//!     required: true               # default true
//!     shutdown_on_exit: false      # default false
//!     wait_for_graph: true         # default true
//!     respawn: false               # default false: restart the node whenever it exits
//!     respawn_delay_s: 1.0         # first wait before a restart; doubles while it keeps failing
//!     parameters: {camera_rate_hz: "$(arg rate)"}
//!     remappings: {"~/pick_pose": "/goal"}
//!     environment: {FOO: bar}
//!     args: []
//! ```
//!
//! Substitutions, in any string value: `$(arg NAME)`, `$(env NAME)`, `$(env NAME DEFAULT)`,
//! `$(dirname)` (the absolute directory of the file the string is written in). A parameter value
//! that contains a substitution is read again as a YAML scalar after substitution, so
//! `"$(arg rate)"` with `rate:=15.0` is the float 15.0 (numbers and booleans only; anything else
//! stays a string). Argument defaults may use `$(env)` and `$(dirname)` but not `$(arg)`.
//!
//! Flattening ([`resolve`]): the nodes of each include come first, in include order, then the
//! file's own nodes. A node's environment is the environment of each enclosing file, outermost
//! first, then the included file's own, then the node's (the nearer one wins). Remappings go the
//! same way, as ROS 2 launch's `SetRemap` does: a node's own rules first, then its file's, then
//! each enclosing file's; ROS applies the first rule that matches a name. Arguments are not
//! inherited by includes: an include passes them explicitly. Every error names the file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_yaml::{Mapping, Value};
use thiserror::Error;

/// Used when the top-level file does not set `startup_timeout_s`.
pub const DEFAULT_STARTUP_TIMEOUT_S: f64 = 60.0;

#[derive(Debug, Error)]
pub enum LaunchError {
    #[error("cannot read launch file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// YAML syntax errors and unknown or mistyped keys; the message carries line and column.
    #[error("launch file {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("launch file {path}: {what}")]
    Invalid { path: PathBuf, what: String },
    #[error("launch file {path}: {location}: {what}")]
    Substitution {
        path: PathBuf,
        location: String,
        what: String,
    },
    #[error(
        "launch file {path}: argument `{name}` (given {origin}) is not declared; it declares: {declared}"
    )]
    UndeclaredArgument {
        path: PathBuf,
        name: String,
        origin: String,
        declared: String,
    },
    #[error("launch file {path}: required argument `{name}` ({description}) is missing; give it as {name}:=VALUE")]
    MissingArgument {
        path: PathBuf,
        name: String,
        description: String,
    },
    #[error("node name `{name}` is used twice: in {first} and in {second}")]
    DuplicateNode {
        name: String,
        first: PathBuf,
        second: PathBuf,
    },
    #[error("launch file {path}: include cycle: {chain}")]
    IncludeCycle { path: PathBuf, chain: String },
}

/// A launch file as written, before substitution.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    #[serde(default)]
    pub description: Option<String>,
    /// Seconds for every `wait_for_graph` node to join the graph (top-level file only).
    #[serde(default)]
    pub startup_timeout_s: Option<f64>,
    #[serde(default)]
    pub arguments: BTreeMap<String, ArgumentDecl>,
    #[serde(default)]
    pub environment: BTreeMap<String, String>,
    /// `from: to`, for every node of this file and of its includes (after their own rules).
    #[serde(default)]
    pub remappings: Mapping,
    #[serde(default)]
    pub include: Vec<IncludeDecl>,
    #[serde(default)]
    pub nodes: Vec<NodeDecl>,
}

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ArgumentDecl {
    /// Without a default the argument is required.
    #[serde(default)]
    pub default: Option<String>,
    #[serde(default)]
    pub description: Option<String>,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IncludeDecl {
    /// Relative paths are relative to the including file's directory.
    pub file: String,
    #[serde(default)]
    pub arguments: BTreeMap<String, String>,
}

fn yes() -> bool {
    true
}

fn d_respawn_delay() -> f64 {
    1.0
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NodeDecl {
    pub name: String,
    #[serde(default)]
    pub executable: Option<String>,
    #[serde(default)]
    pub python_module: Option<String>,
    #[serde(default)]
    pub namespace: Option<String>,
    #[serde(default = "yes")]
    pub required: bool,
    #[serde(default)]
    pub shutdown_on_exit: bool,
    #[serde(default = "yes")]
    pub wait_for_graph: bool,
    #[serde(default)]
    pub respawn: bool,
    #[serde(default = "d_respawn_delay")]
    pub respawn_delay_s: f64,
    #[serde(default)]
    pub parameters: Mapping,
    /// `from: to`, in order (the first matching rule wins).
    #[serde(default)]
    pub remappings: Mapping,
    #[serde(default)]
    pub environment: BTreeMap<String, String>,
    #[serde(default)]
    pub args: Vec<String>,
}

/// What a node runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Program {
    /// A binary of the workspace, by name.
    Rust { executable: String },
    /// `python -m MODULE`.
    Python { module: String },
}

impl std::fmt::Display for Program {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Program::Rust { executable } => write!(f, "executable {executable}"),
            Program::Python { module } => write!(f, "python module {module}"),
        }
    }
}

/// One node of a resolved launch: every substitution done, environments merged.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSpec {
    pub name: String,
    /// `None`: the root namespace, no `__ns` remap passed.
    pub namespace: Option<String>,
    pub program: Program,
    pub required: bool,
    pub shutdown_on_exit: bool,
    pub wait_for_graph: bool,
    /// Restart the node when it exits, first after this long (doubling while it keeps failing);
    /// `None`: no restart.
    pub respawn_delay_s: Option<f64>,
    pub parameters: Mapping,
    pub remappings: Vec<(String, String)>,
    /// The environments of the enclosing files and of the node, merged (nearest wins).
    pub environment: BTreeMap<String, String>,
    pub args: Vec<String>,
    /// The launch file the node is written in.
    pub source: PathBuf,
}

impl NodeSpec {
    /// `/namespace/name`, as the node shows in the ROS graph.
    pub fn fully_qualified_name(&self) -> String {
        let ns = self
            .namespace
            .as_deref()
            .unwrap_or("/")
            .trim_end_matches('/');
        format!("{ns}/{}", self.name)
    }
}

/// A resolved launch: the flattened node list, in start order.
#[derive(Debug, Clone, PartialEq)]
pub struct LaunchPlan {
    pub file: PathBuf,
    pub description: Option<String>,
    pub startup_timeout_s: f64,
    pub nodes: Vec<NodeSpec>,
}

impl LaunchFile {
    /// Reads and parses one file (no includes, no substitutions).
    pub fn load(path: &Path) -> Result<LaunchFile, LaunchError> {
        let text = std::fs::read_to_string(path).map_err(|source| LaunchError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses launch file text; `path` is used in errors only.
    pub fn parse(text: &str, path: &Path) -> Result<LaunchFile, LaunchError> {
        if text.trim().is_empty() {
            return Err(LaunchError::Invalid {
                path: path.to_path_buf(),
                what: "the file is empty".into(),
            });
        }
        serde_yaml::from_str(text).map_err(|e| LaunchError::Parse {
            path: path.to_path_buf(),
            message: with_location(&e),
        })
    }
}

/// serde_yaml puts "at line L column C" in its message when it knows the place; make sure of it.
fn with_location(e: &serde_yaml::Error) -> String {
    let msg = e.to_string();
    match e.location() {
        Some(loc) if !msg.contains(" line ") => {
            format!("{msg} at line {} column {}", loc.line(), loc.column())
        }
        _ => msg,
    }
}

/// Splits `NAME:=VALUE` command-line launch arguments.
pub fn parse_cli_argument(s: &str) -> Option<(String, String)> {
    match s.split_once(":=") {
        Some((name, value)) if !name.is_empty() => Some((name.to_string(), value.to_string())),
        _ => None,
    }
}

/// Loads `path` with its includes, applies `cli_args` (`NAME`, `VALUE`) and every substitution,
/// and checks the result.
pub fn resolve(path: &Path, cli_args: &[(String, String)]) -> Result<LaunchPlan, LaunchError> {
    let root = absolute(path).map_err(|source| LaunchError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut stack = Vec::new();
    let mut nodes = Vec::new();
    let file = resolve_into(
        &root,
        cli_args,
        "on the command line",
        &Outer::default(),
        &mut stack,
        &mut nodes,
    )?;
    let mut seen: BTreeMap<&str, &Path> = BTreeMap::new();
    for n in &nodes {
        if let Some(first) = seen.insert(&n.name, &n.source) {
            return Err(LaunchError::DuplicateNode {
                name: n.name.clone(),
                first: first.to_path_buf(),
                second: n.source.clone(),
            });
        }
    }
    let startup_timeout_s = file.startup_timeout_s.unwrap_or(DEFAULT_STARTUP_TIMEOUT_S);
    if !(startup_timeout_s.is_finite() && startup_timeout_s > 0.0) {
        return Err(LaunchError::Invalid {
            path: root,
            what: format!(
                "startup_timeout_s must be a positive number of seconds, got {startup_timeout_s}"
            ),
        });
    }
    Ok(LaunchPlan {
        file: root,
        description: file.description,
        startup_timeout_s,
        nodes,
    })
}

/// An absolute, normalised path (symlinks resolved when the file exists).
fn absolute(path: &Path) -> std::io::Result<PathBuf> {
    match std::fs::canonicalize(path) {
        Ok(p) => Ok(p),
        Err(_) if path.is_absolute() => Ok(path.to_path_buf()),
        Err(_) => Ok(std::env::current_dir()?.join(path)),
    }
}

/// What substitutions may use inside one file.
struct Scope<'a> {
    dir: &'a str,
    /// `None` while the argument defaults themselves are being read.
    args: Option<&'a BTreeMap<String, String>>,
}

const KNOWN_SUBSTITUTIONS: &str = "$(arg NAME), $(env NAME), $(env NAME DEFAULT), $(dirname)";

/// Replaces every `$(...)` in `s`. Returns the new string and whether anything was substituted.
fn substitute(s: &str, scope: &Scope) -> Result<(String, bool), String> {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    let mut any = false;
    while let Some(start) = rest.find("$(") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let end = after
            .find(')')
            .ok_or_else(|| format!("unclosed `$(` in {s:?}"))?;
        let inner = &after[..end];
        let words: Vec<&str> = inner.split_whitespace().collect();
        let value = match words.as_slice() {
            ["dirname"] => scope.dir.to_string(),
            ["arg", name] => match scope.args {
                None => {
                    return Err(format!(
                        "`$(arg {name})` cannot be used in an argument default"
                    ))
                }
                Some(args) => match args.get(*name) {
                    Some(v) => v.clone(),
                    None => {
                        return Err(format!(
                            "unknown argument `{name}` in `$({inner})` (declared: {})",
                            list(args.keys())
                        ))
                    }
                },
            },
            ["env", name] => std::env::var(name)
                .map_err(|_| format!("environment variable `{name}` is not set (use `$(env {name} DEFAULT)` for a fallback)"))?,
            ["env", name, default] => std::env::var(name).unwrap_or_else(|_| default.to_string()),
            _ => {
                return Err(format!(
                    "unknown substitution `$({inner})` (known: {KNOWN_SUBSTITUTIONS})"
                ))
            }
        };
        out.push_str(&value);
        any = true;
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    Ok((out, any))
}

fn list<'a, I: IntoIterator<Item = &'a String>>(names: I) -> String {
    let v: Vec<String> = names.into_iter().map(|n| format!("`{n}`")).collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

/// Substitutes inside a parameter value, recursively; substituted scalars are read again as YAML
/// so that numbers, booleans and lists of them (`[0.1, 2]`, an array parameter) get their type.
fn substitute_value(v: &Value, scope: &Scope) -> Result<Value, String> {
    Ok(match v {
        Value::String(s) => {
            let (text, any) = substitute(s, scope)?;
            if any {
                match serde_yaml::from_str::<Value>(&text) {
                    Ok(typed @ (Value::Bool(_) | Value::Number(_))) => typed,
                    Ok(Value::Sequence(items))
                        if !items.is_empty()
                            && items
                                .iter()
                                .all(|i| matches!(i, Value::Bool(_) | Value::Number(_))) =>
                    {
                        Value::Sequence(items)
                    }
                    _ => Value::String(text),
                }
            } else {
                Value::String(text)
            }
        }
        Value::Sequence(items) => Value::Sequence(
            items
                .iter()
                .map(|i| substitute_value(i, scope))
                .collect::<Result<_, _>>()?,
        ),
        Value::Mapping(m) => {
            let mut out = Mapping::new();
            for (k, v) in m {
                out.insert(k.clone(), substitute_value(v, scope)?);
            }
            Value::Mapping(out)
        }
        Value::Tagged(t) => {
            return Err(format!("tagged values ({}) are not supported", t.tag));
        }
        other => other.clone(),
    })
}

/// ROS 2 base names: a letter or `_`, then letters, digits and `_`.
fn valid_ros_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn valid_namespace(s: &str) -> bool {
    s == "/" || (s.starts_with('/') && !s.ends_with('/') && s[1..].split('/').all(valid_ros_name))
}

/// What the enclosing files hand an included one: their environment and remapping rules.
#[derive(Debug, Default, Clone)]
struct Outer {
    environment: BTreeMap<String, String>,
    /// nearest file's rules first
    remappings: Vec<(String, String)>,
}

/// `from: to` rules of a mapping, substituted; `at` names where they are written.
fn remapping_rules(
    rules: &Mapping,
    at: &str,
    sub: &dyn Fn(&str, String) -> Result<String, LaunchError>,
    invalid: &dyn Fn(String) -> LaunchError,
) -> Result<Vec<(String, String)>, LaunchError> {
    let mut out = Vec::new();
    for (k, v) in rules {
        let (Some(from), Some(to)) = (k.as_str(), v.as_str()) else {
            return Err(invalid(format!(
                "{at}: remapping {k:?}: {v:?} must map a name to a name (strings)"
            )));
        };
        out.push((
            sub(from, format!("{at}.remappings"))?,
            sub(to, format!("{at}.remappings.{from}"))?,
        ));
    }
    Ok(out)
}

fn resolve_into(
    path: &Path,
    given: &[(String, String)],
    origin: &str,
    outer: &Outer,
    stack: &mut Vec<PathBuf>,
    out: &mut Vec<NodeSpec>,
) -> Result<LaunchFile, LaunchError> {
    if let Some(pos) = stack.iter().position(|p| p == path) {
        let chain: Vec<String> = stack[pos..]
            .iter()
            .chain(std::iter::once(&path.to_path_buf()))
            .map(|p| p.display().to_string())
            .collect();
        return Err(LaunchError::IncludeCycle {
            path: path.to_path_buf(),
            chain: chain.join(" -> "),
        });
    }
    let file = LaunchFile::load(path)?;
    let dir_path = path.parent().unwrap_or(Path::new("/"));
    let dir = dir_path.to_string_lossy().into_owned();
    let subst_err = |location: String| {
        let path = path.to_path_buf();
        move |what: String| LaunchError::Substitution {
            path,
            location,
            what,
        }
    };

    // Arguments: declared defaults, then what the caller gives.
    let mut args = BTreeMap::new();
    let defaults_scope = Scope {
        dir: &dir,
        args: None,
    };
    for (name, decl) in &file.arguments {
        if let Some(d) = &decl.default {
            let (v, _) = substitute(d, &defaults_scope)
                .map_err(subst_err(format!("arguments.{name}.default")))?;
            args.insert(name.clone(), v);
        }
    }
    for (name, value) in given {
        if !file.arguments.contains_key(name) {
            return Err(LaunchError::UndeclaredArgument {
                path: path.to_path_buf(),
                name: name.clone(),
                origin: origin.to_string(),
                declared: list(file.arguments.keys()),
            });
        }
        args.insert(name.clone(), value.clone());
    }
    for (name, decl) in &file.arguments {
        if !args.contains_key(name) {
            return Err(LaunchError::MissingArgument {
                path: path.to_path_buf(),
                name: name.clone(),
                description: decl
                    .description
                    .clone()
                    .unwrap_or_else(|| "no description".into()),
            });
        }
    }
    let scope = Scope {
        dir: &dir,
        args: Some(&args),
    };
    let sub = |s: &str, location: String| -> Result<String, LaunchError> {
        substitute(s, &scope)
            .map(|(v, _)| v)
            .map_err(subst_err(location))
    };

    let invalid = |what: String| LaunchError::Invalid {
        path: path.to_path_buf(),
        what,
    };
    let mut env = outer.environment.clone();
    for (k, v) in &file.environment {
        env.insert(k.clone(), sub(v, format!("environment.{k}"))?);
    }
    let mut file_remaps = remapping_rules(&file.remappings, "file", &sub, &invalid)?;
    file_remaps.extend(outer.remappings.iter().cloned());
    let inner = Outer {
        environment: env.clone(),
        remappings: file_remaps.clone(),
    };

    stack.push(path.to_path_buf());
    for (i, inc) in file.include.iter().enumerate() {
        let target = sub(&inc.file, format!("include[{i}].file"))?;
        let target = dir_path.join(target);
        let target = absolute(&target).map_err(|source| LaunchError::Read {
            path: target.clone(),
            source,
        })?;
        let mut inc_args = Vec::new();
        for (k, v) in &inc.arguments {
            inc_args.push((k.clone(), sub(v, format!("include[{i}].arguments.{k}"))?));
        }
        let origin = format!("by the include in {}", path.display());
        resolve_into(&target, &inc_args, &origin, &inner, stack, out).map_err(|e| match e {
            // A missing include names the including file too.
            LaunchError::Read { path: p, source } => LaunchError::Invalid {
                path: path.to_path_buf(),
                what: format!("include[{i}]: cannot read {}: {source}", p.display()),
            },
            other => other,
        })?;
    }
    stack.pop();

    for (i, n) in file.nodes.iter().enumerate() {
        let name = sub(&n.name, format!("nodes[{i}].name"))?;
        if !valid_ros_name(&name) {
            return Err(invalid(format!(
                "nodes[{i}]: `{name}` is not a ROS node name (letters, digits and `_`, not starting with a digit)"
            )));
        }
        let at = format!("node `{name}`");
        let program = match (&n.executable, &n.python_module) {
            (Some(e), None) => Program::Rust {
                executable: sub(e, format!("{at}.executable"))?,
            },
            (None, Some(m)) => Program::Python {
                module: sub(m, format!("{at}.python_module"))?,
            },
            (Some(_), Some(_)) => {
                return Err(invalid(format!(
                    "{at} has both `executable` and `python_module`; give exactly one"
                )))
            }
            (None, None) => {
                return Err(invalid(format!(
                    "{at} has neither `executable` nor `python_module`; give exactly one"
                )))
            }
        };
        let namespace = match &n.namespace {
            None => None,
            Some(ns) => {
                let ns = sub(ns, format!("{at}.namespace"))?;
                if !valid_namespace(&ns) {
                    return Err(invalid(format!(
                        "{at}: namespace `{ns}` must be absolute, like `/` or `/cell`"
                    )));
                }
                Some(ns)
            }
        };
        let mut parameters = Mapping::new();
        for (k, v) in &n.parameters {
            let key = k
                .as_str()
                .ok_or_else(|| invalid(format!("{at}: parameter name {k:?} is not a string")))?;
            let loc = format!("{at}.parameters.{key}");
            let v = substitute_value(v, &scope).map_err(subst_err(loc))?;
            parameters.insert(k.clone(), v);
        }
        let mut remappings = remapping_rules(&n.remappings, &at, &sub, &invalid)?;
        remappings.extend(file_remaps.iter().cloned());
        let mut environment = env.clone();
        for (k, v) in &n.environment {
            environment.insert(k.clone(), sub(v, format!("{at}.environment.{k}"))?);
        }
        let args = n
            .args
            .iter()
            .enumerate()
            .map(|(j, a)| sub(a, format!("{at}.args[{j}]")))
            .collect::<Result<_, _>>()?;
        if !(n.respawn_delay_s.is_finite() && (0.0..=3600.0).contains(&n.respawn_delay_s)) {
            return Err(invalid(format!(
                "{at}: respawn_delay_s {} must be between 0 and 3600 s",
                n.respawn_delay_s
            )));
        }
        if n.respawn && n.shutdown_on_exit {
            return Err(invalid(format!(
                "{at}: respawn and shutdown_on_exit contradict each other: choose one"
            )));
        }
        out.push(NodeSpec {
            name,
            namespace,
            program,
            required: n.required,
            shutdown_on_exit: n.shutdown_on_exit,
            wait_for_graph: n.wait_for_graph,
            respawn_delay_s: n.respawn.then_some(n.respawn_delay_s),
            parameters,
            remappings,
            environment,
            args,
            source: path.to_path_buf(),
        });
    }
    Ok(file)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh directory per test, removed afterwards.
    struct Dir(PathBuf);
    impl Dir {
        fn new(tag: &str) -> Dir {
            use std::sync::atomic::{AtomicUsize, Ordering};
            static N: AtomicUsize = AtomicUsize::new(0);
            let p = std::env::temp_dir().join(format!(
                "affgrasp_launch_file_{tag}_{}_{}",
                std::process::id(),
                N.fetch_add(1, Ordering::SeqCst)
            ));
            std::fs::create_dir_all(&p).unwrap();
            Dir(std::fs::canonicalize(&p).unwrap())
        }
        fn write(&self, name: &str, text: &str) -> PathBuf {
            let p = self.0.join(name);
            std::fs::write(&p, text).unwrap();
            p
        }
    }
    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn cli(a: &[(&str, &str)]) -> Vec<(String, String)> {
        a.iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    fn err(path: &Path, args: &[(&str, &str)]) -> String {
        resolve(path, &cli(args)).unwrap_err().to_string()
    }

    const PICK: &str = r#"
description: pick
arguments:
  scene: {default: "$(dirname)/scenes/pick_block.yaml", description: scene YAML}
  rate: {default: "15.0", description: "camera rate, Hz"}
environment:
  MUJOCO_GL: osmesa
  LEVEL: outer
include:
  - file: "$(dirname)/cell.yaml"
    arguments: {scene: "$(arg scene)", rate: "$(arg rate)"}
nodes:
  - name: pick_client
    python_module: sim_bridge.pick_client
    shutdown_on_exit: true
    wait_for_graph: false
    remappings: {"~/pick_pose": "/goal", "b": "/c"}
    environment: {FOO: bar}
    args: ["--verbose", "$(arg rate)"]
"#;

    const CELL: &str = r#"
arguments:
  scene: {description: scene path}
  rate: {default: "30"}
  offset: {default: "[0.5, -1, 2e-3]"}
environment: {LEVEL: inner}
nodes:
  - name: sim_bridge
    python_module: sim_bridge
    parameters:
      urdf_path: "$(dirname)/../urdf/arm.urdf"
      scene: "$(arg scene)"
      camera_rate_hz: "$(arg rate)"
      quoted_number: "15"
      flag: "$(env AFFGRASP_TEST_UNSET_VAR true)"
      label: "rate $(arg rate)"
      nested: {list: ["$(arg rate)", x]}
      offset: "$(arg offset)"
      words: "[$(arg rate), x]"
      use_sim_time: true
  - name: primitive_executor
    executable: primitive_executor
    namespace: /cell
    required: false
    respawn: true
    environment: {LEVEL: node}
"#;

    #[test]
    fn file_remappings_reach_every_node_of_the_file_and_its_includes_after_their_own() {
        let d = Dir::new("remap");
        let top = d.write(
            "top.yaml",
            r#"
arguments:
  camera: {default: /wrist}
remappings: {/camera/color/image_raw: "$(arg camera)/color/image_raw", /x: /top_x}
include:
  - file: mid.yaml
nodes:
  - name: client
    executable: pick_client
"#,
        );
        d.write(
            "mid.yaml",
            r#"
remappings: {/x: /mid_x}
nodes:
  - name: detector
    executable: detector
    remappings: {/x: /own_x}
  - name: sim_bridge
    python_module: sim_bridge
"#,
        );
        let plan = resolve(&top, &[]).unwrap();
        let rules = |name: &str| -> Vec<(String, String)> {
            let n = plan.nodes.iter().find(|n| n.name == name).unwrap();
            n.remappings.clone()
        };
        let pair = |a: &str, b: &str| (a.to_string(), b.to_string());
        let color = pair("/camera/color/image_raw", "/wrist/color/image_raw");
        // the node's own rule first, then its file's, then the including file's
        assert_eq!(
            rules("detector"),
            [
                pair("/x", "/own_x"),
                pair("/x", "/mid_x"),
                color.clone(),
                pair("/x", "/top_x")
            ]
        );
        assert_eq!(
            rules("sim_bridge"),
            [pair("/x", "/mid_x"), color.clone(), pair("/x", "/top_x")]
        );
        assert_eq!(rules("client"), [color, pair("/x", "/top_x")]);
        let bad = d.write("bad.yaml", "remappings: {/a: [1]}\nnodes: []\n");
        let e = err(&bad, &[]);
        assert!(
            e.contains("bad.yaml") && e.contains("file: remapping"),
            "{e}"
        );
    }

    #[test]
    fn resolves_includes_substitutions_and_environment() {
        let d = Dir::new("ok");
        let pick = d.write("pick.yaml", PICK);
        d.write("cell.yaml", CELL);
        let plan = resolve(&pick, &cli(&[("rate", "12.5")])).unwrap();
        assert_eq!(plan.startup_timeout_s, DEFAULT_STARTUP_TIMEOUT_S);
        let names: Vec<&str> = plan.nodes.iter().map(|n| n.name.as_str()).collect();
        assert_eq!(names, ["sim_bridge", "primitive_executor", "pick_client"]);

        let sim = &plan.nodes[0];
        assert_eq!(
            sim.program,
            Program::Python {
                module: "sim_bridge".into()
            }
        );
        assert!(sim.required && sim.wait_for_graph && !sim.shutdown_on_exit);
        assert_eq!(sim.namespace, None);
        assert_eq!(sim.fully_qualified_name(), "/sim_bridge");
        let dir = d.0.display().to_string();
        let p = &sim.parameters;
        assert_eq!(
            p["urdf_path"],
            Value::String(format!("{dir}/../urdf/arm.urdf"))
        );
        assert_eq!(
            p["scene"],
            Value::String(format!("{dir}/scenes/pick_block.yaml"))
        );
        assert_eq!(p["camera_rate_hz"], Value::from(12.5));
        assert_eq!(p["quoted_number"], Value::String("15".into()));
        assert_eq!(p["flag"], Value::Bool(true));
        assert_eq!(p["label"], Value::String("rate 12.5".into()));
        assert_eq!(p["nested"]["list"][0], Value::from(12.5));
        // a substituted list of numbers is an array parameter; one with words stays a string
        let offset: Vec<f64> = serde_yaml::from_value(p["offset"].clone()).unwrap();
        assert_eq!(offset, [0.5, -1.0, 2e-3]);
        assert_eq!(p["words"], Value::String("[12.5, x]".into()));
        assert_eq!(p["use_sim_time"], Value::Bool(true));
        assert_eq!(sim.environment["MUJOCO_GL"], "osmesa");
        assert_eq!(sim.environment["LEVEL"], "inner");

        let exec = &plan.nodes[1];
        assert_eq!(
            exec.program,
            Program::Rust {
                executable: "primitive_executor".into()
            }
        );
        assert!(!exec.required);
        assert_eq!(
            exec.respawn_delay_s,
            Some(1.0),
            "respawn with the default first delay"
        );
        assert_eq!(sim.respawn_delay_s, None);
        assert_eq!(exec.fully_qualified_name(), "/cell/primitive_executor");
        assert_eq!(exec.environment["LEVEL"], "node");

        let pick = &plan.nodes[2];
        assert!(pick.shutdown_on_exit && !pick.wait_for_graph);
        assert_eq!(
            pick.remappings,
            vec![
                ("~/pick_pose".into(), "/goal".into()),
                ("b".into(), "/c".into())
            ]
        );
        assert_eq!(pick.environment["LEVEL"], "outer");
        assert_eq!(pick.environment["FOO"], "bar");
        assert_eq!(pick.args, vec!["--verbose".to_string(), "12.5".to_string()]);
        assert_eq!(pick.source, d.0.join("pick.yaml"));
    }

    #[test]
    fn respawn_settings_are_checked() {
        let d = Dir::new("respawn");
        let node = |extra: &str| format!("nodes:\n  - {{name: a, executable: a, {extra}}}\n");
        let ok = d.write("ok.yaml", &node("respawn: true, respawn_delay_s: 0.5"));
        assert_eq!(
            resolve(&ok, &[]).unwrap().nodes[0].respawn_delay_s,
            Some(0.5)
        );
        for (file, extra, needle) in [
            (
                "neg.yaml",
                "respawn: true, respawn_delay_s: -1",
                "respawn_delay_s -1",
            ),
            (
                "nan.yaml",
                "respawn: true, respawn_delay_s: .nan",
                "respawn_delay_s NaN",
            ),
            (
                "both.yaml",
                "respawn: true, shutdown_on_exit: true",
                "contradict",
            ),
        ] {
            let f = d.write(file, &node(extra));
            let e = err(&f, &[]);
            assert!(e.contains(needle) && e.contains(file), "{file}: {e}");
        }
    }

    #[test]
    fn substitutions_in_isolation() {
        let args = BTreeMap::from([("a".to_string(), "1".to_string())]);
        let s = Scope {
            dir: "/x",
            args: Some(&args),
        };
        assert_eq!(substitute("plain", &s).unwrap(), ("plain".into(), false));
        assert_eq!(
            substitute("$(dirname)/$(arg a)", &s).unwrap(),
            ("/x/1".into(), true)
        );
        assert_eq!(
            substitute("$(env AFFGRASP_TEST_UNSET_VAR fallback)", &s)
                .unwrap()
                .0,
            "fallback"
        );
        std::env::set_var("AFFGRASP_TEST_SET_VAR", "v");
        assert_eq!(
            substitute("$(env AFFGRASP_TEST_SET_VAR)", &s).unwrap().0,
            "v"
        );
        assert!(substitute("$(env AFFGRASP_TEST_UNSET_VAR)", &s)
            .unwrap_err()
            .contains("not set"));
        assert!(substitute("$(find pkg)", &s)
            .unwrap_err()
            .contains("unknown substitution `$(find pkg)`"));
        assert!(substitute("$(arg b)", &s)
            .unwrap_err()
            .contains("unknown argument `b`"));
        assert!(substitute("$(arg a", &s).unwrap_err().contains("unclosed"));
        let no_args = Scope {
            dir: "/x",
            args: None,
        };
        assert!(substitute("$(arg a)", &no_args)
            .unwrap_err()
            .contains("argument default"));
    }

    #[test]
    fn a_typo_names_file_line_column_key_and_expected_keys() {
        let d = Dir::new("typo");
        let f = d.write(
            "t.yaml",
            "nodes:\n  - name: a\n    executable: detector\n    remapings: {a: b}\n",
        );
        let e = err(&f, &[]);
        assert!(e.contains(&f.display().to_string()), "{e}");
        assert!(e.contains("unknown field `remapings`"), "{e}");
        assert!(
            e.contains("expected one of") && e.contains("`remappings`"),
            "{e}"
        );
        assert!(e.contains("line 4 column 5"), "{e}");
        let top = d.write("top.yaml", "nodez: []\n");
        let e = err(&top, &[]);
        assert!(
            e.contains("unknown field `nodez`") && e.contains("line 1 column 1"),
            "{e}"
        );
    }

    #[test]
    fn syntax_errors_carry_line_and_column() {
        let d = Dir::new("syntax");
        let f = d.write("s.yaml", "nodes:\n  - name: a\n    args: [x, y\n");
        let e = err(&f, &[]);
        assert!(
            e.contains(&f.display().to_string()) && e.contains("line "),
            "{e}"
        );
        assert!(e.contains("column"), "{e}");
        let empty = d.write("e.yaml", "\n");
        assert!(err(&empty, &[]).contains("empty"));
    }

    #[test]
    fn a_missing_file_or_include_is_named() {
        let d = Dir::new("missing");
        let e = err(&d.0.join("nope.yaml"), &[]);
        assert!(e.contains("nope.yaml") && e.contains("cannot read"), "{e}");
        let f = d.write("inc.yaml", "include: [{file: gone.yaml}]\n");
        let e = err(&f, &[]);
        assert!(e.contains("inc.yaml") && e.contains("gone.yaml"), "{e}");
    }

    #[test]
    fn program_must_be_exactly_one() {
        let d = Dir::new("prog");
        let both = d.write(
            "b.yaml",
            "nodes: [{name: a, executable: x, python_module: y}]\n",
        );
        assert!(err(&both, &[]).contains("both `executable` and `python_module`"));
        let none = d.write("n.yaml", "nodes: [{name: a}]\n");
        let e = err(&none, &[]);
        assert!(e.contains("neither") && e.contains("n.yaml"), "{e}");
    }

    #[test]
    fn duplicate_names_across_includes() {
        let d = Dir::new("dup");
        d.write("inner.yaml", "nodes: [{name: a, executable: x}]\n");
        let outer = d.write(
            "outer.yaml",
            "include: [{file: inner.yaml}]\nnodes: [{name: a, executable: y}]\n",
        );
        let e = err(&outer, &[]);
        assert!(
            e.contains("`a` is used twice") && e.contains("inner.yaml") && e.contains("outer.yaml"),
            "{e}"
        );
        let same = d.write(
            "same.yaml",
            "nodes: [{name: b, executable: x}, {name: b, executable: x}]\n",
        );
        assert!(err(&same, &[]).contains("used twice"));
    }

    #[test]
    fn argument_errors() {
        let d = Dir::new("args");
        let f = d.write(
            "a.yaml",
            "arguments: {need: {description: the thing}, opt: {default: x}}\n\
             nodes: [{name: a, executable: \"$(arg need)\"}]\n",
        );
        let e = err(&f, &[]);
        assert!(
            e.contains("required argument `need` (the thing)") && e.contains("a.yaml"),
            "{e}"
        );
        let e = err(&f, &[("need", "x"), ("typo", "1")]);
        assert!(
            e.contains("`typo`") && e.contains("command line") && e.contains("`need`, `opt`"),
            "{e}"
        );
        let plan = resolve(&f, &cli(&[("need", "det")])).unwrap();
        assert_eq!(
            plan.nodes[0].program,
            Program::Rust {
                executable: "det".into()
            }
        );

        let u = d.write(
            "u.yaml",
            "nodes: [{name: a, executable: \"$(arg nope)\"}]\n",
        );
        let e = err(&u, &[]);
        assert!(
            e.contains("unknown argument `nope`")
                && e.contains("u.yaml")
                && e.contains("executable"),
            "{e}"
        );
        let s = d.write(
            "s.yaml",
            "nodes: [{name: a, executable: \"$(eval 1+1)\"}]\n",
        );
        assert!(err(&s, &[]).contains("unknown substitution"));

        // An include passing an argument the included file does not declare.
        d.write("inner.yaml", "nodes: [{name: i, executable: x}]\n");
        let o = d.write(
            "o.yaml",
            "include: [{file: inner.yaml, arguments: {z: \"1\"}}]\n",
        );
        let e = err(&o, &[]);
        assert!(
            e.contains("inner.yaml") && e.contains("`z`") && e.contains("o.yaml"),
            "{e}"
        );
    }

    #[test]
    fn include_cycles_are_refused() {
        let d = Dir::new("cycle");
        let a = d.write("a.yaml", "include: [{file: b.yaml}]\n");
        d.write("b.yaml", "include: [{file: \"$(dirname)/a.yaml\"}]\n");
        let e = err(&a, &[]);
        assert!(
            e.contains("include cycle") && e.contains("a.yaml -> ") && e.contains("b.yaml"),
            "{e}"
        );
        let selfie = d.write("self.yaml", "include: [{file: self.yaml}]\n");
        assert!(err(&selfie, &[]).contains("include cycle"));
    }

    #[test]
    fn names_namespaces_and_timeout_are_checked() {
        let d = Dir::new("names");
        let bad = d.write("n.yaml", "nodes: [{name: 9lives, executable: x}]\n");
        assert!(err(&bad, &[]).contains("not a ROS node name"));
        let ns = d.write(
            "ns.yaml",
            "nodes: [{name: a, executable: x, namespace: cell}]\n",
        );
        assert!(err(&ns, &[]).contains("must be absolute"));
        let t = d.write("t.yaml", "startup_timeout_s: 0\nnodes: []\n");
        assert!(err(&t, &[]).contains("startup_timeout_s"));
        let t = d.write("t2.yaml", "startup_timeout_s: 2.5\nnodes: []\n");
        assert_eq!(resolve(&t, &[]).unwrap().startup_timeout_s, 2.5);
        let r = d.write(
            "r.yaml",
            "nodes: [{name: a, executable: x, remappings: {a: [1]}}]\n",
        );
        assert!(err(&r, &[]).contains("remapping"));
    }

    #[test]
    fn cli_arguments_split_on_the_first_assignment() {
        assert_eq!(
            parse_cli_argument("a:=b:=c"),
            Some(("a".into(), "b:=c".into()))
        );
        assert_eq!(parse_cli_argument("a:="), Some(("a".into(), String::new())));
        assert_eq!(parse_cli_argument(":=x"), None);
        assert_eq!(parse_cli_argument("a=b"), None);
    }

    #[test]
    fn the_project_launch_files_resolve() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../launch_configs");
        let entries = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()));
        let mut resolved = 0;
        for e in entries.flatten() {
            let p = e.path();
            if p.extension().and_then(|x| x.to_str()) == Some("yaml") {
                if let Err(err) = resolve(&p, &[]) {
                    panic!("{err}");
                }
                resolved += 1;
            }
        }
        assert!(
            resolved >= 5,
            "only {resolved} launch files in {}",
            dir.display()
        );
    }
}
