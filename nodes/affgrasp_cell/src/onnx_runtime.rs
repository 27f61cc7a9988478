//! Where the ONNX Runtime shared library is: the `onnxruntime` wheel of the cell venv
//! (`scripts/setup.sh`), or `ORT_DYLIB_PATH`. Every crate that loads ONNX Runtime (`ort` with
//! `load-dynamic`) finds it here.

use std::path::{Path, PathBuf};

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
    let mut tried = Vec::new();
    match std::env::var_os("AFFGRASP_VENV") {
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
    match std::env::var_os("ORT_DYLIB_PATH") {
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

    #[test]
    fn lookup_names_what_it_tried() {
        if let Err(e) = onnx_runtime_library() {
            let msg = e.to_string();
            assert!(
                msg.contains("AFFGRASP_VENV") && msg.contains("ORT_DYLIB_PATH"),
                "{msg}"
            );
        }
    }
}
