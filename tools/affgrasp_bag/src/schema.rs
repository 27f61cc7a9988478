//! Message definitions for MCAP schemas, in rosbag2's `ros2msg` encoding: the `.msg` text of the
//! type, then each type it uses (depth first, once each) after a line of 80 `=` and
//! `MSG: pkg/Type`. Definitions are looked up along a search path of `share`-like directories
//! (`<dir>/<pkg>/msg/<Type>.msg`); the type hash (RIHS01) comes from the `<Type>.json` that
//! rosidl installs beside it, where there is one.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use thiserror::Error;

macro_rules! embed {
    ($pkg:literal, $name:literal) => {
        (
            $pkg,
            $name,
            include_str!(concat!("../../../msgs/", $pkg, "/msg/", $name, ".msg")),
        )
    };
}

/// Environment variable with extra definition directories (`:`-separated), searched first.
pub const PATH_VAR: &str = "AFFGRASP_MSG_PATH";

const SEPARATOR: &str =
    "================================================================================";

/// The project's own definitions, built into the binary, so that the tool writes their schemas
/// wherever it runs (no checkout needed): found after the search path. A test checks that this
/// is every `.msg` under `msgs/`.
const EMBEDDED: &[(&str, &str, &str)] = &[
    embed!("affgrasp_msgs", "AffordanceSegmentation"),
    embed!("affgrasp_msgs", "GraspCandidate"),
    embed!("affgrasp_msgs", "GraspCandidateArray"),
    embed!("affgrasp_msgs", "ObjectDetection"),
    embed!("affgrasp_msgs", "ObjectDetectionArray"),
    embed!("tf2_msgs", "TFMessage"),
];

#[derive(Debug, Error, PartialEq, Eq)]
pub enum SchemaError {
    #[error("{0:?} is not a ROS 2 message type name (want pkg/msg/Type)")]
    TypeName(String),
    #[error("no definition of {type_name} on the search path ({searched})")]
    NotFound { type_name: String, searched: String },
}

/// A message type name, `pkg/msg/Type`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct TypeName {
    pub package: String,
    pub name: String,
}

impl TypeName {
    /// Parses `pkg/msg/Type` (and `pkg/Type`, the form used inside .msg files).
    pub fn parse(s: &str) -> Result<Self, SchemaError> {
        let parts: Vec<&str> = s.split('/').collect();
        let (package, name) = match parts.as_slice() {
            [p, "msg", n] => (*p, *n),
            [p, n] => (*p, *n),
            _ => return Err(SchemaError::TypeName(s.to_string())),
        };
        if package.is_empty() || name.is_empty() {
            return Err(SchemaError::TypeName(s.to_string()));
        }
        Ok(TypeName {
            package: package.to_string(),
            name: name.to_string(),
        })
    }

    /// From a DDS type name, `pkg::msg::dds_::Type_`.
    pub fn from_dds(dds: &str) -> Option<Self> {
        let parts: Vec<&str> = dds.split("::").collect();
        match parts.as_slice() {
            [p, "msg", "dds_", n] => Some(TypeName {
                package: p.to_string(),
                name: n.strip_suffix('_').unwrap_or(n).to_string(),
            }),
            _ => None,
        }
    }

    pub fn to_dds(&self) -> String {
        format!("{}::msg::dds_::{}_", self.package, self.name)
    }

    /// `pkg/msg/Type`
    pub fn full(&self) -> String {
        format!("{}/msg/{}", self.package, self.name)
    }

    /// `pkg/Type`, as rosbag2 names dependencies after `MSG:`.
    pub fn short(&self) -> String {
        format!("{}/{}", self.package, self.name)
    }
}

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// The message types a `.msg` text refers to, in order of first use. `package` resolves names
/// without a package (types of the same package).
pub fn dependencies(text: &str, package: &str) -> Vec<TypeName> {
    let mut out: Vec<TypeName> = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let Some(ty) = line.split_whitespace().next() else {
            continue;
        };
        // Constants (`int32 X=1`) are primitive; strip array and bound suffixes.
        let base = ty.split('[').next().unwrap_or(ty);
        let base = base.split("<=").next().unwrap_or(base);
        if PRIMITIVES.contains(&base) {
            continue;
        }
        let t = if base == "Header" {
            TypeName {
                package: "std_msgs".into(),
                name: "Header".into(),
            }
        } else if let Ok(t) = TypeName::parse(base) {
            t
        } else {
            TypeName {
                package: package.to_string(),
                name: base.to_string(),
            }
        };
        if !out.contains(&t) {
            out.push(t);
        }
    }
    out
}

/// Where definitions are looked for.
#[derive(Debug, Clone, Default)]
pub struct SearchPath {
    pub dirs: Vec<PathBuf>,
}

impl SearchPath {
    /// `AFFGRASP_MSG_PATH`, then `$AFFGRASP_VENV/share`, each `$AMENT_PREFIX_PATH` entry's
    /// `share` (then the embedded definitions of `msgs/`).
    pub fn from_env() -> Self {
        let mut dirs = Vec::new();
        if let Ok(p) = std::env::var(PATH_VAR) {
            dirs.extend(std::env::split_paths(&p).filter(|d| !d.as_os_str().is_empty()));
        }
        if let Ok(v) = std::env::var("AFFGRASP_VENV") {
            dirs.push(Path::new(&v).join("share"));
        }
        if let Ok(p) = std::env::var("AMENT_PREFIX_PATH") {
            dirs.extend(std::env::split_paths(&p).map(|d| d.join("share")));
        }
        SearchPath { dirs }
    }

    pub fn new(dirs: Vec<PathBuf>) -> Self {
        SearchPath { dirs }
    }

    fn find(&self, t: &TypeName, ext: &str) -> Option<PathBuf> {
        self.dirs
            .iter()
            .map(|d| {
                d.join(&t.package)
                    .join("msg")
                    .join(format!("{}.{ext}", t.name))
            })
            .find(|p| p.is_file())
    }

    fn read_msg(&self, t: &TypeName) -> Result<String, SchemaError> {
        self.find(t, "msg")
            .and_then(|p| std::fs::read_to_string(p).ok())
            .or_else(|| {
                EMBEDDED
                    .iter()
                    .find(|(p, n, _)| *p == t.package && *n == t.name)
                    .map(|(_, _, text)| text.to_string())
            })
            .ok_or_else(|| SchemaError::NotFound {
                type_name: t.full(),
                searched: self
                    .dirs
                    .iter()
                    .map(|d| d.display().to_string())
                    .chain(["the definitions built in from msgs/".to_string()])
                    .collect::<Vec<_>>()
                    .join(":"),
            })
    }

    /// The full `ros2msg` schema text of a type: its definition and all it depends on.
    pub fn definition(&self, type_name: &str) -> Result<String, SchemaError> {
        let root = TypeName::parse(type_name)?;
        let mut text = self.read_msg(&root)?;
        let mut seen: HashSet<TypeName> = HashSet::new();
        seen.insert(root.clone());
        let mut stack: Vec<TypeName> = dependencies(&text, &root.package);
        stack.reverse();
        while let Some(t) = stack.pop() {
            if !seen.insert(t.clone()) {
                continue;
            }
            let body = self.read_msg(&t)?;
            let mut deps = dependencies(&body, &t.package);
            deps.reverse();
            stack.extend(deps);
            if !text.ends_with('\n') {
                text.push('\n');
            }
            text.push_str(SEPARATOR);
            text.push('\n');
            text.push_str(&format!("MSG: {}\n", t.short()));
            text.push_str(&body);
        }
        Ok(text)
    }

    /// The RIHS01 type hash from rosidl's `<Type>.json`, if one is installed.
    pub fn type_hash(&self, type_name: &str) -> Option<String> {
        let t = TypeName::parse(type_name).ok()?;
        let text = std::fs::read_to_string(self.find(&t, "json")?).ok()?;
        let json: serde_json::Value = serde_json::from_str(&text).ok()?;
        json.get("type_hashes")?
            .as_array()?
            .iter()
            .find(|h| h.get("type_name").and_then(|n| n.as_str()) == Some(&t.full()))?
            .get("hash_string")?
            .as_str()
            .map(str::to_string)
    }
}

/// Splits a `ros2msg` schema into (type, text) pieces: the root first, then each `MSG:` part.
pub fn split_definition<'a>(root: &'a str, text: &'a str) -> Vec<(String, &'a str)> {
    let mut out = Vec::new();
    let mut parts = text.split(SEPARATOR);
    out.push((root.to_string(), parts.next().unwrap_or("")));
    for part in parts {
        let part = part.strip_prefix('\n').unwrap_or(part);
        if let Some(rest) = part.strip_prefix("MSG: ") {
            let (name, body) = rest.split_once('\n').unwrap_or((rest, ""));
            out.push((name.trim().to_string(), body));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree() -> (tempfile::TempDir, SearchPath) {
        let d = tempfile::tempdir().unwrap();
        let put = |pkg: &str, name: &str, text: &str| {
            let p = d.path().join(pkg).join("msg");
            std::fs::create_dir_all(&p).unwrap();
            std::fs::write(p.join(format!("{name}.msg")), text).unwrap();
        };
        put("builtin_interfaces", "Time", "int32 sec\nuint32 nanosec\n");
        put(
            "std_msgs",
            "Header",
            "# A header\nbuiltin_interfaces/Time stamp\nstring frame_id\n",
        );
        put(
            "demo_msgs",
            "Thing",
            "std_msgs/Header header\nPart[] parts\nPart[<=3] few\nint32 K=3 # const\nstring<=5 s\nbuiltin_interfaces/Time t\n",
        );
        put("demo_msgs", "Part", "Header h\nfloat64[3] v\n");
        let sp = SearchPath::new(vec![d.path().to_path_buf()]);
        (d, sp)
    }

    #[test]
    fn type_names_convert_between_ros_and_dds() {
        let t = TypeName::parse("sensor_msgs/msg/Image").unwrap();
        assert_eq!(t.to_dds(), "sensor_msgs::msg::dds_::Image_");
        assert_eq!(
            TypeName::from_dds("sensor_msgs::msg::dds_::Image_"),
            Some(t)
        );
        assert_eq!(TypeName::from_dds("DCPSParticipant"), None);
        assert!(TypeName::parse("Image").is_err());
        assert!(TypeName::parse("a/b/c/d").is_err());
    }

    #[test]
    fn dependencies_in_order_without_primitives() {
        let d = dependencies(
            "std_msgs/Header header\nPart[] parts\nPart[<=3] few\nint32 K=3\nstring<=5 s\n",
            "demo_msgs",
        );
        assert_eq!(
            d.iter().map(|t| t.short()).collect::<Vec<_>>(),
            vec!["std_msgs/Header", "demo_msgs/Part"]
        );
    }

    #[test]
    fn definition_appends_each_dependency_once() {
        let (_d, sp) = tree();
        let text = sp.definition("demo_msgs/msg/Thing").unwrap();
        let parts = split_definition("demo_msgs/msg/Thing", &text);
        let names: Vec<&str> = parts.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            vec![
                "demo_msgs/msg/Thing",
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "demo_msgs/Part"
            ]
        );
        assert!(text.starts_with("std_msgs/Header header\n"));
        assert_eq!(parts[3].1, "Header h\nfloat64[3] v\n");
    }

    #[test]
    fn the_embedded_definitions_are_every_msg_of_the_project_unchanged() {
        let msgs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../msgs");
        let mut on_disk = vec![];
        for pkg in std::fs::read_dir(&msgs).unwrap() {
            let dir = pkg.unwrap().path().join("msg");
            let Ok(files) = std::fs::read_dir(&dir) else {
                continue;
            };
            for f in files {
                let f = f.unwrap().path();
                let package = dir
                    .parent()
                    .unwrap()
                    .file_name()
                    .unwrap()
                    .to_str()
                    .unwrap()
                    .to_string();
                let name = f.file_stem().unwrap().to_str().unwrap().to_string();
                on_disk.push((package, name, std::fs::read_to_string(&f).unwrap()));
            }
        }
        on_disk.sort();
        let mut embedded: Vec<_> = EMBEDDED
            .iter()
            .map(|(p, n, t)| (p.to_string(), n.to_string(), t.to_string()))
            .collect();
        embedded.sort();
        assert_eq!(embedded, on_disk);
        // found with nothing on the search path
        let sp = SearchPath::new(vec![]);
        let t = TypeName::parse("affgrasp_msgs/msg/GraspCandidate").unwrap();
        assert!(sp.read_msg(&t).unwrap().contains("geometry_msgs/Pose pose"));
        let e = sp
            .definition("affgrasp_msgs/msg/GraspCandidate")
            .unwrap_err();
        assert!(
            matches!(e, SchemaError::NotFound { ref type_name, .. } if type_name == "geometry_msgs/msg/Pose"),
            "{e:?}"
        );
    }

    #[test]
    fn a_missing_definition_names_the_type() {
        let (_d, sp) = tree();
        let e = sp.definition("demo_msgs/msg/Nope").unwrap_err();
        assert!(
            matches!(e, SchemaError::NotFound { ref type_name, .. } if type_name == "demo_msgs/msg/Nope")
        );
    }

    #[test]
    fn standard_definitions_from_the_venv_match_rosbag2_layout() {
        let venv = std::env::var("AFFGRASP_VENV").expect(
            "AFFGRASP_VENV is not set: run the tests through scripts/test.sh, which sets up the venv",
        );
        let sp = SearchPath::new(vec![Path::new(&venv).join("share")]);
        let text = sp.definition("sensor_msgs/msg/Image").unwrap();
        assert!(text.contains("\nMSG: std_msgs/Header\n"));
        assert!(text.contains("\nMSG: builtin_interfaces/Time\n"));
        let hash = sp.type_hash("sensor_msgs/msg/Image").unwrap();
        assert!(hash.starts_with("RIHS01_"));
    }
}
