//! What the segmenter's integration tests share.

use std::path::Path;

use gat_segmenter::model::{DepthMode, GatModel, GatOptions};

/// The shipped model as the node runs it: 2 threads, the depth injector on, the folder's
/// precision. ONNX Runtime comes from `$AFFGRASP_VENV` (scripts/setup.sh) or `$ORT_DYLIB_PATH`.
pub fn shipped_model() -> GatModel {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/gat_mobilenetv2_sim_v5");
    let opts = GatOptions {
        threads: 2,
        spinning: false,
        depth: DepthMode::WithDepth,
        precision: None,
        runtime_library: None,
    };
    GatModel::load(&dir, &opts).unwrap_or_else(|e| {
        panic!("{e} (run the tests through scripts/test.sh, which sets AFFGRASP_VENV)")
    })
}
