//! The one ONNX Runtime environment of the process (the SAM segmenter and the palm detector share
//! it), with the library found by `affgrasp_cell::onnx_runtime`.

use std::sync::OnceLock;

use ort::environment::Environment;

static ENV: OnceLock<Result<Environment, String>> = OnceLock::new();

/// Loads ONNX Runtime on the first call; later calls return the first result.
pub fn ort_environment() -> Result<&'static Environment, String> {
    ENV.get_or_init(|| {
        let path =
            affgrasp_cell::onnx_runtime::onnx_runtime_library().map_err(|e| e.to_string())?;
        ort::init_from(&path)
            .map_err(|e| format!("{}: {e}", path.display()))?
            .with_name("egovideo_labels")
            .with_telemetry(false)
            .build()
            .map_err(|e| format!("{}: {e}", path.display()))
    })
    .as_ref()
    .map_err(|e| e.clone())
}
