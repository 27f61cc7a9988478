//! The ONNX Runtime the recognisers run on: the workspace's one environment
//! ([`affgrasp_core::onnx_runtime`]), with the errors the detector reports.

use std::path::PathBuf;

use affgrasp_core::onnx_runtime::OnnxRuntimeError;
use ort::environment::Environment;

/// The ONNX Runtime release the `ort` binding targets (`api-31`), as the PyPI wheel names its library.
pub use affgrasp_core::onnx_runtime::ONNX_RUNTIME_LIBRARY_NAME;

/// Why ONNX Runtime could not be found or started (cloneable: the outcome is cached per process).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RuntimeError {
    #[error(
        "ONNX Runtime library not found: {tried}. Set AFFGRASP_VENV to a venv with onnxruntime==1.31.1 \
         (scripts/setup.sh makes one) or ORT_DYLIB_PATH to {ONNX_RUNTIME_LIBRARY_NAME}"
    )]
    NotFound { tried: String },
    #[error("could not load ONNX Runtime from {path}: {message}")]
    Load { path: PathBuf, message: String },
}

/// The ONNX Runtime shared library to load (see [`affgrasp_core::onnx_runtime`]: the cell venv's
/// onnxruntime wheel, else `$ORT_DYLIB_PATH`), else [`RuntimeError::NotFound`] saying what was tried.
pub fn onnx_runtime_library() -> Result<PathBuf, RuntimeError> {
    affgrasp_core::onnx_runtime::onnx_runtime_library()
        .map_err(|e| RuntimeError::NotFound { tried: e.tried })
}

/// The process's ONNX Runtime environment (ort allows one per process): the workspace's one,
/// [`affgrasp_core::onnx_runtime::environment`], started on first use from the library
/// [`onnx_runtime_library`] finds. Later calls return the same environment, or the same error.
pub fn onnx_environment() -> Result<&'static Environment, RuntimeError> {
    affgrasp_core::onnx_runtime::environment().map_err(|e| match e {
        OnnxRuntimeError::NotFound(e) => RuntimeError::NotFound { tried: e.tried },
        OnnxRuntimeError::Load { path, reason } => RuntimeError::Load {
            path,
            message: reason,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_runtime_is_found() {
        // the tests run with the cell venv (scripts/test.sh): a run without it fails here; what
        // a missing runtime says is affgrasp_core::onnx_runtime's test
        onnx_runtime_library().unwrap_or_else(|e| {
            panic!("{e} (run the tests through scripts/test.sh, which sets AFFGRASP_VENV)")
        });
    }
}
