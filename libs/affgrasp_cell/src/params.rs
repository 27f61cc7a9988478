//! Node parameters from ROS 2 parameter files (`--params-file`) and `-p NAME:=VALUE`, read into a
//! typed configuration struct.
//!
//! A parameter file is the one `ros2 run ... --params-file` takes:
//! ```yaml
//! primitive_executor:          # or /primitive_executor, /ns/primitive_executor, /**
//!   ros__parameters:
//!     urdf_path: urdf/affgrasp_arm.urdf
//! ```
//! Configuration structs use `#[serde(deny_unknown_fields)]`, so a misspelt key fails start-up
//! naming the key. `use_sim_time` is the one standard parameter every node accepts; it is taken
//! out before the struct is read.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde_yaml::{Mapping, Value};
use thiserror::Error;

use crate::ros_args::RosArgs;

#[derive(Debug, Error)]
pub enum ParamError {
    #[error("cannot read parameter file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("parameter file {path} is not valid YAML: {source}")]
    Yaml {
        path: PathBuf,
        source: serde_yaml::Error,
    },
    #[error("parameter file {path}: {what}")]
    Layout { path: PathBuf, what: String },
    #[error("parameter `-p {name}:={value}`: {source}")]
    Override {
        name: String,
        value: String,
        source: serde_yaml::Error,
    },
    #[error("parameter `use_sim_time` must be true or false, got {0:?}")]
    UseSimTime(Value),
    /// The serde error is in the text, not a source: a log of the error chain would say it twice.
    #[error("parameters of node {node}: {error}")]
    Invalid {
        node: String,
        error: serde_yaml::Error,
    },
    #[error("parameters of node {node}: {what}")]
    Rejected { node: String, what: String },
}

/// The parameters of one node, merged from every source that applies to it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Parameters {
    pub values: Mapping,
    pub use_sim_time: bool,
}

fn node_key_matches(key: &str, node_fqn: &str) -> bool {
    if key == "/**" || key == "**" {
        return true;
    }
    let key = key.trim_start_matches('/');
    let fqn = node_fqn.trim_start_matches('/');
    key == fqn || fqn.rsplit('/').next() == Some(key) && !key.contains('/')
}

/// Merges `b` into `a`: nested mappings are merged key by key, anything else is replaced.
fn merge(a: &mut Mapping, b: Mapping) {
    for (k, v) in b {
        match (a.get_mut(&k), v) {
            (Some(Value::Mapping(am)), Value::Mapping(bm)) => merge(am, bm),
            (_, v) => {
                a.insert(k, v);
            }
        }
    }
}

/// `a.b.c: v` becomes `{a: {b: {c: v}}}` (ROS flattens nested parameters with dots).
fn insert_dotted(map: &mut Mapping, name: &str, value: Value) {
    let mut parts = name.split('.').peekable();
    let mut cur = map;
    while let Some(p) = parts.next() {
        let key = Value::String(p.to_string());
        if parts.peek().is_none() {
            cur.insert(key, value);
            return;
        }
        if !matches!(cur.get(&key), Some(Value::Mapping(_))) {
            cur.insert(key.clone(), Value::Mapping(Mapping::new()));
        }
        cur = match cur.get_mut(&key) {
            Some(Value::Mapping(m)) => m,
            _ => unreachable!("inserted a mapping above"),
        };
    }
}

fn read_file(path: &Path, node_fqn: &str) -> Result<Mapping, ParamError> {
    let text = std::fs::read_to_string(path).map_err(|source| ParamError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let doc: Value = serde_yaml::from_str(&text).map_err(|source| ParamError::Yaml {
        path: path.to_path_buf(),
        source,
    })?;
    let layout = |what: String| ParamError::Layout {
        path: path.to_path_buf(),
        what,
    };
    let top = match doc {
        Value::Mapping(m) => m,
        Value::Null => return Ok(Mapping::new()),
        _ => {
            return Err(layout(
                "the top level must map node names to `ros__parameters`".into(),
            ))
        }
    };
    let mut out = Mapping::new();
    for (key, body) in top {
        let key = key
            .as_str()
            .ok_or_else(|| layout(format!("node key {key:?} is not a string")))?
            .to_string();
        if !node_key_matches(&key, node_fqn) {
            continue;
        }
        let params = body
            .as_mapping()
            .and_then(|m| m.get("ros__parameters"))
            .ok_or_else(|| layout(format!("`{key}` has no `ros__parameters` mapping")))?;
        match params {
            Value::Mapping(m) => {
                let mut expanded = Mapping::new();
                for (k, v) in m.clone() {
                    match k.as_str() {
                        Some(name) => insert_dotted(&mut expanded, name, v),
                        None => {
                            return Err(layout(format!("parameter name {k:?} is not a string")))
                        }
                    }
                }
                merge(&mut out, expanded)
            }
            Value::Null => {}
            _ => return Err(layout(format!("`{key}.ros__parameters` is not a mapping"))),
        }
    }
    Ok(out)
}

impl Parameters {
    /// Collects the parameters for the node `node_fqn` (e.g. `/primitive_executor`).
    pub fn load(args: &RosArgs, node_fqn: &str) -> Result<Self, ParamError> {
        let mut values = Mapping::new();
        for f in &args.params_files {
            merge(&mut values, read_file(f, node_fqn)?);
        }
        for (name, value) in &args.params {
            let v: Value = serde_yaml::from_str(value).map_err(|source| ParamError::Override {
                name: name.clone(),
                value: value.clone(),
                source,
            })?;
            insert_dotted(&mut values, name, v);
        }
        let use_sim_time = match values.remove("use_sim_time") {
            None => false,
            Some(Value::Bool(b)) => b,
            Some(other) => return Err(ParamError::UseSimTime(other)),
        };
        Ok(Parameters {
            values,
            use_sim_time,
        })
    }

    /// Reads the parameters into a configuration struct.
    pub fn into_config<T: DeserializeOwned>(self, node: &str) -> Result<T, ParamError> {
        serde_yaml::from_value(Value::Mapping(self.values)).map_err(|error| ParamError::Invalid {
            node: node.to_string(),
            error,
        })
    }
}

/// A configuration that can check itself after loading (ranges, files that must exist).
pub trait Validate {
    fn validate(&self) -> Result<(), String>;
}

/// Loads and validates a node's configuration in one step.
pub fn load_config<T: DeserializeOwned + Validate>(
    args: &RosArgs,
    node_fqn: &str,
) -> Result<(T, bool), ParamError> {
    let p = Parameters::load(args, node_fqn)?;
    let sim = p.use_sim_time;
    let cfg: T = p.into_config(node_fqn)?;
    cfg.validate().map_err(|what| ParamError::Rejected {
        node: node_fqn.to_string(),
        what,
    })?;
    Ok((cfg, sim))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Cfg {
        speed: f64,
        #[serde(default)]
        gains: Gains,
    }
    #[derive(Debug, Default, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Gains {
        #[serde(default)]
        kp: f64,
    }

    fn write(text: &str) -> tempfile_path::TempPath {
        tempfile_path::TempPath::with(text)
    }

    mod tempfile_path {
        pub struct TempPath(pub std::path::PathBuf);
        impl TempPath {
            pub fn with(text: &str) -> Self {
                use std::sync::atomic::{AtomicUsize, Ordering};
                static N: AtomicUsize = AtomicUsize::new(0);
                let p = std::env::temp_dir().join(format!(
                    "affgrasp_params_{}_{}.yaml",
                    std::process::id(),
                    N.fetch_add(1, Ordering::SeqCst)
                ));
                std::fs::write(&p, text).unwrap();
                TempPath(p)
            }
        }
        impl Drop for TempPath {
            fn drop(&mut self) {
                let _ = std::fs::remove_file(&self.0);
            }
        }
    }

    fn args(files: &[&tempfile_path::TempPath], params: &[(&str, &str)]) -> RosArgs {
        RosArgs {
            params_files: files.iter().map(|f| f.0.clone()).collect(),
            params: params
                .iter()
                .map(|(a, b)| (a.to_string(), b.to_string()))
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn reads_own_section_wildcards_dots_and_overrides() {
        let f = write(
            "/**:\n  ros__parameters:\n    use_sim_time: true\n    speed: 1.0\n\
             other_node:\n  ros__parameters:\n    speed: 9.0\n\
             exec:\n  ros__parameters:\n    gains.kp: 3.0\n",
        );
        let p = Parameters::load(&args(&[&f], &[("speed", "0.25")]), "/exec").unwrap();
        assert!(p.use_sim_time);
        let c: Cfg = p.into_config("/exec").unwrap();
        assert_eq!(
            c,
            Cfg {
                speed: 0.25,
                gains: Gains { kp: 3.0 }
            }
        );
    }

    #[test]
    fn a_misspelt_key_is_named() {
        let f = write("exec:\n  ros__parameters:\n    sped: 1.0\n");
        let err = Parameters::load(&args(&[&f], &[]), "/exec")
            .unwrap()
            .into_config::<Cfg>("/exec")
            .unwrap_err()
            .to_string();
        assert!(err.contains("unknown field `sped`"), "{err}");
    }

    #[test]
    fn broken_files_name_the_file() {
        let f = write("exec: [1, 2\n");
        let err = Parameters::load(&args(&[&f], &[]), "/exec")
            .unwrap_err()
            .to_string();
        assert!(err.contains(&f.0.display().to_string()), "{err}");
        let g = write("exec:\n  speed: 1\n");
        let err = Parameters::load(&args(&[&g], &[]), "/exec")
            .unwrap_err()
            .to_string();
        assert!(err.contains("ros__parameters"), "{err}");
        let missing = RosArgs {
            params_files: vec!["/nonexistent/p.yaml".into()],
            ..Default::default()
        };
        assert!(matches!(
            Parameters::load(&missing, "/exec"),
            Err(ParamError::Read { .. })
        ));
    }
}
