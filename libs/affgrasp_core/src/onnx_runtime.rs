//! Where the ONNX Runtime shared library is: the `onnxruntime` wheel of the cell venv
//! (`scripts/setup.sh`), or `ORT_DYLIB_PATH`; and the process's one ONNX Runtime environment,
//! loaded from it ([`environment`]). Every crate that loads ONNX Runtime (`ort` with
//! `load-dynamic`) finds it and starts it here. [`Precision`] names which of a model folder's
//! graphs runs: the float export or its int8 quantisation.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::environment::Environment;

/// A model folder's float graph or its statically quantised int8 (QDQ) one; `fp32` and `int8` in
/// parameter files and metadata.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    #[default]
    Fp32,
    Int8,
}

impl Precision {
    pub const NAMES: [&'static str; 2] = ["fp32", "int8"];

    pub fn name(self) -> &'static str {
        match self {
            Precision::Fp32 => "fp32",
            Precision::Int8 => "int8",
        }
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fp32" => Ok(Precision::Fp32),
            "int8" => Ok(Precision::Int8),
            _ => Err(format!("precision {s:?}: one of {:?}", Precision::NAMES)),
        }
    }
}

/// The ONNX Runtime release the `ort` binding targets (`api-31`), as the PyPI wheel names its library.
pub const ONNX_RUNTIME_LIBRARY_NAME: &str = "libonnxruntime.so.1.31.1";

/// The library was not found; `tried` says where it was looked for.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "ONNX Runtime library not found: {tried}. Set AFFGRASP_VENV to a venv with onnxruntime==1.31.1 \
     (scripts/setup.sh makes one) or ORT_DYLIB_PATH to {ONNX_RUNTIME_LIBRARY_NAME}"
)]
pub struct NotFound {
    pub tried: String,
}

/// The ONNX Runtime shared library to load: `$AFFGRASP_VENV/lib/python3.*/site-packages/
/// onnxruntime/capi/libonnxruntime.so.1.31.1` (the onnxruntime wheel of the cell venv), else
/// `$ORT_DYLIB_PATH`, else [`NotFound`] saying what was tried.
pub fn onnx_runtime_library() -> Result<PathBuf, NotFound> {
    find_library(
        std::env::var_os("AFFGRASP_VENV").as_deref(),
        std::env::var_os("ORT_DYLIB_PATH").as_deref(),
    )
}

/// [`onnx_runtime_library`] with the two variables' values.
fn find_library(venv: Option<&OsStr>, dylib: Option<&OsStr>) -> Result<PathBuf, NotFound> {
    let mut tried = Vec::new();
    match venv {
        Some(venv) => {
            let venv = PathBuf::from(venv);
            if let Some(p) = library_in_venv(&venv) {
                return Ok(p);
            }
            tried.push(format!(
                "no {ONNX_RUNTIME_LIBRARY_NAME} under {}/lib/python3*/site-packages/onnxruntime/capi",
                venv.display()
            ));
        }
        None => tried.push("AFFGRASP_VENV is not set".to_string()),
    }
    match dylib {
        Some(p) => {
            let p = PathBuf::from(p);
            if p.is_file() {
                return Ok(p);
            }
            tried.push(format!("ORT_DYLIB_PATH={} is not a file", p.display()));
        }
        None => tried.push("ORT_DYLIB_PATH is not set".to_string()),
    }
    Err(NotFound {
        tried: tried.join("; "),
    })
}

/// Why the process has no ONNX Runtime environment (cloneable: the outcome is kept per process).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OnnxRuntimeError {
    /// No library to load; the message says where it was looked for.
    #[error(transparent)]
    NotFound(#[from] NotFound),
    /// The library at `path` did not load, or ONNX Runtime did not start from it.
    #[error("could not load ONNX Runtime from {}: {reason}", path.display())]
    Load { path: PathBuf, reason: String },
}

/// The process's ONNX Runtime: its environment and the library it was loaded from.
#[derive(Debug)]
pub struct OnnxRuntime {
    pub environment: Environment,
    pub library: PathBuf,
}

/// The name ONNX Runtime's own log lines carry (one environment for every model in the process).
pub const ENVIRONMENT_NAME: &str = "affgrasp";

static RUNTIME: OnceLock<Result<OnnxRuntime, OnnxRuntimeError>> = OnceLock::new();

/// The process's one ONNX Runtime environment, started on the first call from the library
/// [`onnx_runtime_library`] finds (named [`ENVIRONMENT_NAME`], telemetry off). Later calls
/// return the same environment, or the same error.
pub fn environment() -> Result<&'static Environment, OnnxRuntimeError> {
    runtime(None).map(|rt| &rt.environment)
}

/// [`environment`] with the library it was loaded from. `library` names the file to load instead
/// of looking for one; it counts only on the process's first call (of this or [`environment`]):
/// later calls return what the first one started, whatever they pass.
pub fn runtime(library: Option<&Path>) -> Result<&'static OnnxRuntime, OnnxRuntimeError> {
    RUNTIME
        .get_or_init(|| {
            let path = match library {
                Some(p) if p.is_file() => p.to_path_buf(),
                Some(p) => {
                    return Err(NotFound {
                        tried: format!("{} is not a file", p.display()),
                    }
                    .into())
                }
                None => onnx_runtime_library()?,
            };
            let load = |e: &dyn std::fmt::Display| OnnxRuntimeError::Load {
                path: path.clone(),
                reason: e.to_string(),
            };
            let environment = ort::init_from(&path)
                .map_err(|e| load(&e))?
                .with_name(ENVIRONMENT_NAME)
                .with_telemetry(false)
                .build()
                .map_err(|e| load(&e))?;
            Ok(OnnxRuntime {
                environment,
                library: path,
            })
        })
        .as_ref()
        .map_err(Clone::clone)
}

fn library_in_venv(venv: &Path) -> Option<PathBuf> {
    let capi = |py: &Path| {
        py.join("site-packages")
            .join("onnxruntime")
            .join("capi")
            .join(ONNX_RUNTIME_LIBRARY_NAME)
    };
    let first = capi(&venv.join("lib").join("python3.11"));
    if first.is_file() {
        return Some(first);
    }
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(venv.join("lib"))
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("python3"))
        })
        .collect();
    dirs.sort();
    dirs.iter().map(|d| capi(d)).find(|p| p.is_file())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tests run with the cell venv (scripts/test.sh sets AFFGRASP_VENV): the runtime is
    /// there, and a run without it fails here rather than passing every ONNX test unrun.
    #[test]
    fn the_cell_venv_has_the_runtime() {
        let p = onnx_runtime_library().unwrap_or_else(|e| {
            panic!("{e} (run the tests through scripts/test.sh, which sets AFFGRASP_VENV)")
        });
        assert!(p.ends_with(ONNX_RUNTIME_LIBRARY_NAME), "{}", p.display());
    }

    /// The environment starts from the library the lookup finds, and every call returns that one.
    #[test]
    fn one_environment_from_the_library_found() {
        let first = environment().unwrap_or_else(|e| panic!("{e}"));
        let again = runtime(Some(Path::new("/nonexistent/libonnxruntime.so")))
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(std::ptr::eq(first, &again.environment));
        assert_eq!(
            Ok(again.library.clone()),
            onnx_runtime_library().map_err(|e| e.to_string())
        );
    }

    #[test]
    fn errors_say_which_library_and_why() {
        let not_found: OnnxRuntimeError = NotFound {
            tried: "AFFGRASP_VENV is not set".into(),
        }
        .into();
        assert!(
            not_found
                .to_string()
                .starts_with("ONNX Runtime library not found: AFFGRASP_VENV is not set"),
            "{not_found}"
        );
        let load = OnnxRuntimeError::Load {
            path: PathBuf::from("/opt/libonnxruntime.so.1.31.1"),
            reason: "wrong ELF class".into(),
        };
        assert_eq!(
            load.to_string(),
            "could not load ONNX Runtime from /opt/libonnxruntime.so.1.31.1: wrong ELF class"
        );
    }

    #[test]
    fn lookup_names_what_it_tried() {
        let msg = find_library(None, None).unwrap_err().to_string();
        assert!(
            msg.contains("AFFGRASP_VENV is not set") && msg.contains("ORT_DYLIB_PATH is not set"),
            "{msg}"
        );
        let missing = OsStr::new("/nonexistent/affgrasp");
        let msg = find_library(Some(missing), Some(missing))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("under /nonexistent/affgrasp/lib/python3*")
                && msg.contains("ORT_DYLIB_PATH=/nonexistent/affgrasp is not a file"),
            "{msg}"
        );
    }

    #[test]
    fn a_venv_with_the_wheel_wins_over_ort_dylib_path() {
        let venv = std::env::temp_dir().join(format!("affgrasp-ort-{}", std::process::id()));
        let capi = venv.join("lib/python3.12/site-packages/onnxruntime/capi");
        std::fs::create_dir_all(&capi).unwrap();
        let lib = capi.join(ONNX_RUNTIME_LIBRARY_NAME);
        std::fs::write(&lib, b"").unwrap();
        let other = OsStr::new("/nonexistent/libonnxruntime.so");
        assert_eq!(
            find_library(Some(venv.as_os_str()), Some(other)),
            Ok(lib.clone())
        );
        // no wheel in the venv: ORT_DYLIB_PATH, when it is a file
        let empty = venv.join("empty");
        std::fs::create_dir_all(empty.join("lib")).unwrap();
        assert_eq!(
            find_library(Some(empty.as_os_str()), Some(lib.as_os_str())),
            Ok(lib.clone())
        );
        std::fs::remove_dir_all(&venv).unwrap();
    }
}
