//! The Rust wire types against the interface definitions they claim to be, field for field: our
//! own `msgs/affgrasp_msgs` and the standard ROS 2 ones shipped in the project's venv
//! (`$AFFGRASP_VENV/share/<package>/msg`). The Rust side is read by tracing its serde layout, so
//! what is compared is exactly what goes on the wire.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use affgrasp_wire::{affgrasp as a, standard as s};
use serde_reflection::{ContainerFormat, Format, Registry, Samples, Tracer, TracerConfig};

#[derive(Debug, Clone)]
struct Field {
    ty: String,
    name: String,
}

/// The fields of a .msg (or one section of a .srv): constants and comments dropped, defaults
/// ignored.
fn parse_fields(text: &str) -> Vec<Field> {
    text.lines()
        .filter_map(|l| {
            let l = l.split('#').next().unwrap_or("").trim();
            if l.is_empty() {
                return None;
            }
            let mut parts = l.split_whitespace();
            if l.contains('=') {
                return None; // a constant: TYPE NAME=VALUE
            }
            let ty = parts.next()?.to_string();
            let rest = parts.next()?;
            Some(Field {
                ty,
                name: rest.to_string(),
            })
        })
        .collect()
}

struct Definitions {
    ours: PathBuf,
    standard: PathBuf,
}

impl Definitions {
    fn find() -> Self {
        let ours = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../msgs/affgrasp_msgs");
        let venv = std::env::var("AFFGRASP_VENV").unwrap_or_else(|_| {
            panic!("AFFGRASP_VENV is not set: run the tests through scripts/test.sh, which sets up the venv")
        });
        Definitions {
            ours,
            standard: PathBuf::from(venv).join("share"),
        }
    }

    /// (package, kind, name) -> text of the definition.
    fn read(&self, package: &str, kind: &str, name: &str) -> String {
        let dir = if package == "affgrasp_msgs" {
            self.ours.join(kind)
        } else {
            self.standard.join(package).join(kind)
        };
        // tf2_msgs has no PyPI wheel: the project builds its own from `msgs/tf2_msgs` into the venv.
        let dir = if !dir.exists() && package == "tf2_msgs" {
            self.ours.join("../tf2_msgs").join(kind)
        } else {
            dir
        };
        let path = dir.join(format!("{name}.{kind}"));
        std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
    }
}

fn primitive(ty: &str) -> Option<Format> {
    Some(match ty {
        "bool" => Format::Bool,
        "byte" | "uint8" | "char" => Format::U8,
        "int8" => Format::I8,
        "uint16" => Format::U16,
        "int16" => Format::I16,
        "uint32" => Format::U32,
        "int32" => Format::I32,
        "uint64" => Format::U64,
        "int64" => Format::I64,
        "float32" => Format::F32,
        "float64" => Format::F64,
        t if t == "string" || t.starts_with("string<=") => Format::Str,
        _ => return None,
    })
}

/// Which Rust struct stands for a ROS type (by its serde name).
fn rust_name(package: &str, ty: &str) -> (String, String) {
    let (pkg, name) = match ty.split_once('/') {
        Some((p, n)) => (p.to_string(), n.to_string()),
        None if ty == "Header" => ("std_msgs".to_string(), "Header".to_string()),
        None => (package.to_string(), ty.to_string()),
    };
    (pkg, name)
}

struct Checker<'a> {
    defs: &'a Definitions,
    registry: &'a Registry,
    checked: Vec<String>,
}

impl Checker<'_> {
    fn check_format(&mut self, package: &str, ros_ty: &str, fmt: &Format, at: &str) {
        // Arrays first: T[], T[N], T[<=N].
        if let Some(open) = ros_ty.find('[') {
            let elem = &ros_ty[..open];
            let bound = &ros_ty[open + 1..ros_ty.len() - 1];
            if bound.is_empty() || bound.starts_with("<=") {
                match fmt {
                    Format::Bytes if elem == "uint8" || elem == "byte" => {}
                    Format::Seq(inner) => self.check_format(package, elem, inner, at),
                    other => panic!("{at}: `{ros_ty}` is a sequence, the Rust type is {other:?}"),
                }
            } else {
                let n: usize = bound
                    .parse()
                    .unwrap_or_else(|_| panic!("{at}: bad array bound in {ros_ty}"));
                match fmt {
                    Format::TupleArray { content, size } => {
                        assert_eq!(
                            *size, n,
                            "{at}: `{ros_ty}` has {n} elements, the Rust array {size}"
                        );
                        self.check_format(package, elem, content, at)
                    }
                    other => {
                        panic!("{at}: `{ros_ty}` is a fixed array, the Rust type is {other:?}")
                    }
                }
            }
            return;
        }
        if let Some(p) = primitive(ros_ty) {
            assert_eq!(
                *fmt, p,
                "{at}: `{ros_ty}` on the wire differs from the Rust type"
            );
            return;
        }
        let (pkg, name) = rust_name(package, ros_ty);
        match fmt {
            Format::TypeName(rust) => {
                assert_eq!(
                    *rust, name,
                    "{at}: `{ros_ty}` is not the Rust struct `{rust}`"
                );
                self.check_message(&pkg, "msg", &name, None);
            }
            other => panic!("{at}: `{ros_ty}` is a message, the Rust type is {other:?}"),
        }
    }

    /// Checks the Rust struct named `rust` (default: `name`) against `package/kind/name`.
    fn check_message(
        &mut self,
        package: &str,
        kind: &str,
        name: &str,
        section: Option<(usize, &str)>,
    ) {
        let rust = section.map_or(name.to_string(), |(_, r)| r.to_string());
        let id = format!(
            "{package}/{kind}/{name}{}",
            section.map_or(String::new(), |(i, _)| format!("#{i}"))
        );
        if self.checked.contains(&id) {
            return;
        }
        self.checked.push(id.clone());
        let text = self.defs.read(package, kind, name);
        let text = match section {
            Some((i, _)) => text
                .lines()
                .collect::<Vec<_>>()
                .split(|l| l.trim() == "---")
                .nth(i)
                .map(|ls| ls.join("\n"))
                .unwrap_or_default(),
            None => text,
        };
        let ros = parse_fields(&text);
        let Some(ContainerFormat::Struct(rust_fields)) = self.registry.get(&rust) else {
            panic!(
                "{id}: no Rust struct `{rust}` was traced (got {:?})",
                self.registry.get(&rust)
            );
        };
        if ros.is_empty() {
            // An empty ROS message carries one hidden byte.
            assert_eq!(rust_fields.len(), 1, "{id}: empty definition");
            assert_eq!(rust_fields[0].name, "structure_needs_at_least_one_member");
            assert_eq!(rust_fields[0].value, Format::U8);
            return;
        }
        let ros_names: Vec<_> = ros.iter().map(|f| f.name.as_str()).collect();
        let rust_names: Vec<_> = rust_fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(
            ros_names, rust_names,
            "{id}: field names or order differ from Rust `{rust}`"
        );
        for (f, r) in ros.iter().zip(rust_fields) {
            self.check_format(package, &f.ty, &r.value, &format!("{id}.{}", f.name));
        }
    }
}

fn trace_all() -> Registry {
    let mut tracer = Tracer::new(TracerConfig::default());
    let samples = Samples::new();
    macro_rules! trace {
        ($($t:ty),* $(,)?) => { $( tracer.trace_type::<$t>(&samples).unwrap(); )* };
    }
    trace!(
        s::Time,
        s::Duration,
        s::Header,
        s::Bool,
        s::Float64,
        s::Point,
        s::Vector3,
        s::Quaternion,
        s::Pose,
        s::PoseStamped,
        s::Image,
        s::RegionOfInterest,
        s::CameraInfo,
        s::JointState,
        s::JointTrajectoryPoint,
        s::JointTrajectory,
        s::Clock,
        s::KeyValue,
        s::DiagnosticStatus,
        s::TriggerRequest,
        s::TriggerResponse,
        s::ColorRGBA,
        s::Transform,
        s::TransformStamped,
        s::CompressedImage,
        s::TFMessage,
        s::UVCoordinate,
        s::MeshFile,
        s::Marker,
        s::MarkerArray,
        a::ObjectDetection,
        a::ObjectDetectionArray,
        a::AffordanceSegmentation,
        a::GraspCandidate,
        a::GraspCandidateArray,
        a::ProposeGraspsRequest,
        a::ProposeGraspsResponse,
        a::DetectObjectsRequest,
        a::DetectObjectsResponse,
        a::SegmentAffordancesRequest,
        a::SegmentAffordancesResponse,
    );
    tracer.registry().unwrap()
}

#[test]
fn rust_types_match_their_interface_definitions() {
    let defs = Definitions::find();
    let registry = trace_all();
    let mut c = Checker {
        defs: &defs,
        registry: &registry,
        checked: vec![],
    };
    let messages: BTreeMap<&str, &[&str]> = BTreeMap::from([
        ("builtin_interfaces", &["Time", "Duration"][..]),
        ("std_msgs", &["Header", "Bool", "Float64", "ColorRGBA"][..]),
        (
            "geometry_msgs",
            &[
                "Point",
                "Vector3",
                "Quaternion",
                "Pose",
                "PoseStamped",
                "Transform",
                "TransformStamped",
            ][..],
        ),
        (
            "sensor_msgs",
            &[
                "Image",
                "RegionOfInterest",
                "CameraInfo",
                "JointState",
                "CompressedImage",
            ][..],
        ),
        ("tf2_msgs", &["TFMessage"][..]),
        ("visualization_msgs", &["Marker", "MarkerArray"][..]),
        (
            "trajectory_msgs",
            &["JointTrajectoryPoint", "JointTrajectory"][..],
        ),
        ("rosgraph_msgs", &["Clock"][..]),
        ("diagnostic_msgs", &["KeyValue", "DiagnosticStatus"][..]),
    ]);
    for (pkg, names) in messages {
        for n in names {
            c.check_message(pkg, "msg", n, None);
        }
    }
    c.check_message("std_srvs", "srv", "Trigger", Some((0, "TriggerRequest")));
    c.check_message("std_srvs", "srv", "Trigger", Some((1, "TriggerResponse")));

    // Every definition of ours has its Rust type.
    let ours = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../msgs/affgrasp_msgs");
    for kind in ["msg", "srv"] {
        for entry in std::fs::read_dir(ours.join(kind)).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_stem().unwrap().to_str().unwrap().to_string();
            if kind == "msg" {
                c.check_message("affgrasp_msgs", "msg", &name, None);
            } else {
                c.check_message(
                    "affgrasp_msgs",
                    "srv",
                    &name,
                    Some((0, &format!("{name}Request"))),
                );
                c.check_message(
                    "affgrasp_msgs",
                    "srv",
                    &name,
                    Some((1, &format!("{name}Response"))),
                );
            }
        }
    }
    assert!(c.checked.len() >= 41, "checked only {:?}", c.checked);
}

/// The checker run on definitions written to a temporary folder: the panic message of a mismatch.
fn check_written(package: &str, name: &str, text: &str) -> Option<String> {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let dir = std::env::temp_dir().join(format!("affgrasp_msg_defs_{}_{n}", std::process::id()));
    let msg_dir = dir.join(package).join("msg");
    std::fs::create_dir_all(&msg_dir).unwrap();
    std::fs::write(msg_dir.join(format!("{name}.msg")), text).unwrap();
    let defs = Definitions {
        ours: dir.join("affgrasp_msgs"),
        standard: dir.clone(),
    };
    let registry = trace_all();
    let failure = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        Checker {
            defs: &defs,
            registry: &registry,
            checked: vec![],
        }
        .check_message(package, "msg", name, None)
    }))
    .err()
    .map(|e| {
        e.downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    });
    let _ = std::fs::remove_dir_all(&dir);
    failure
}

#[test]
fn the_checker_catches_a_mismatch() {
    // The real definition passes; one that swaps two fields of Point, or changes a type, fails.
    assert_eq!(
        check_written(
            "geometry_msgs",
            "Point",
            "float64 x\nfloat64 y\nfloat64 z\n"
        ),
        None
    );
    let swapped = check_written(
        "geometry_msgs",
        "Point",
        "float64 y\nfloat64 x\nfloat64 z\n",
    )
    .expect("a swapped field list fails");
    assert!(swapped.contains("field names or order differ"), "{swapped}");
    let retyped = check_written(
        "geometry_msgs",
        "Point",
        "float32 x\nfloat64 y\nfloat64 z\n",
    )
    .expect("a changed type fails");
    assert!(retyped.contains("differs from the Rust type"), "{retyped}");
    // Constants and defaults are not fields.
    let f = parse_fields("uint8 OK=0\nbyte WARN = 1\nfloat64 w 1 # default\n");
    assert_eq!(f.len(), 1);
    assert_eq!(f[0].name, "w");
}
