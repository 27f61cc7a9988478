//! What the segmenter's integration tests share.

use std::path::Path;

use affgrasp_fixtures::Fixture;
use affgrasp_wire::affgrasp::ObjectDetection;
use affgrasp_wire::standard::{Header, Image, RegionOfInterest};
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

pub fn mono8(header: &Header, width: u32, height: u32, data: Vec<u8>) -> Image {
    Image {
        header: header.clone(),
        width,
        height,
        encoding: "mono8".into(),
        step: width,
        data,
        ..Default::default()
    }
}

/// Object `id` of the fixture as the detector reports it: labelled by its id less `_1`, its box
/// and its mask local to the box, from the true labels.
pub fn true_detection(fx: &Fixture, id: &str, header: &Header) -> ObjectDetection {
    let w = fx.camera.width;
    let full = fx.instance_mask(id);
    let (mut u0, mut v0, mut u1, mut v1) = (u32::MAX, u32::MAX, 0, 0);
    for (i, _) in full.iter().enumerate().filter(|(_, m)| **m) {
        let (u, v) = (i as u32 % w, i as u32 / w);
        (u0, v0, u1, v1) = (u0.min(u), v0.min(v), u1.max(u), v1.max(v));
    }
    assert!(u1 >= u0 && v1 >= v0, "{id}: an empty mask");
    let (bw, bh) = (u1 - u0 + 1, v1 - v0 + 1);
    let local = (v0..=v1)
        .flat_map(|v| (u0..=u1).map(move |u| (u, v)))
        .map(|(u, v)| if full[(v * w + u) as usize] { 255 } else { 0 })
        .collect();
    ObjectDetection {
        id: id.to_string(),
        label: id.trim_end_matches("_1").into(),
        score: 0.9,
        r#box: RegionOfInterest {
            x_offset: u0,
            y_offset: v0,
            width: bw,
            height: bh,
            do_rectify: false,
        },
        mask: mono8(header, bw, bh, local),
        ..Default::default()
    }
}
