//! The SAM-style ONNX loader on a tiny encoder/decoder pair that this test writes itself
//! (protobuf by hand: no onnx package needed). The decoder's mask is a disc of known radius
//! around the first prompt point, so the test checks the loader's preprocessing scale, point
//! transform, low-resolution un-padding and thresholding against geometry.

use std::path::Path;

use egovideo_labels::geometry::{BoxPx, Pt};
use egovideo_labels::segment::sam::SamSegmenter;
use egovideo_labels::segment::{FrameRef, Prompt, PromptSegmenter};
use opencv::core::{Mat, Scalar, CV_8UC3};

mod common;
use common::*;

const S: i64 = 64; // encoder input side
const LOW: i64 = 16; // decoder mask side (over the padded S x S input)
const R_IN: f32 = 8.0; // disc radius in encoder-input pixels

fn write_models(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let enc = model(
        &[node(
            "AveragePool",
            &["image"],
            &["image_embeddings"],
            &[
                attr_ints("kernel_shape", &[4, 4]),
                attr_ints("strides", &[4, 4]),
            ],
        )],
        &[],
        &[value_info(
            "image",
            1,
            &[Some(1), Some(3), Some(S), Some(S)],
        )],
        &[value_info(
            "image_embeddings",
            1,
            &[Some(1), Some(3), Some(LOW), Some(LOW)],
        )],
    );
    // grid of low-res pixel centres in input coordinates: channel 0 = x, 1 = y
    let f = (S / LOW) as f32;
    let mut grid = Vec::new();
    for c in 0..2 {
        for y in 0..LOW {
            for x in 0..LOW {
                grid.push(if c == 0 {
                    (x as f32 + 0.5) * f
                } else {
                    (y as f32 + 0.5) * f
                });
            }
        }
    }
    let dec = model(
        &[
            node(
                "Gather",
                &["point_coords", "zero"],
                &["p0"],
                &[attr_int("axis", 1)],
            ),
            node("Reshape", &["p0", "shape4"], &["p4"], &[]),
            node("Sub", &["grid", "p4"], &["diff"], &[]),
            node("Mul", &["diff", "diff"], &["sq"], &[]),
            node(
                "ReduceSum",
                &["sq", "axis1"],
                &["d2"],
                &[attr_int("keepdims", 1)],
            ),
            node("Sub", &["r2", "d2"], &["masks"], &[]),
        ],
        &[
            tensor_i64("zero", &[], &[0]),
            tensor_i64("shape4", &[4], &[1, 2, 1, 1]),
            tensor_i64("axis1", &[1], &[1]),
            tensor_f32("grid", &[1, 2, LOW, LOW], &grid),
            tensor_f32("r2", &[1], &[R_IN * R_IN]),
        ],
        &[
            value_info(
                "image_embeddings",
                1,
                &[Some(1), Some(3), Some(LOW), Some(LOW)],
            ),
            value_info("point_coords", 1, &[Some(1), None, Some(2)]),
            value_info("point_labels", 1, &[Some(1), None]),
        ],
        &[value_info(
            "masks",
            1,
            &[Some(1), Some(1), Some(LOW), Some(LOW)],
        )],
    );
    let (e, d) = (dir.join("encoder.onnx"), dir.join("decoder.onnx"));
    std::fs::write(&e, enc).unwrap();
    std::fs::write(&d, dec).unwrap();
    (e, d)
}

#[test]
fn sam_loader_maps_prompts_and_masks_back_to_the_frame() {
    require_runtime();
    let dir = tempfile::tempdir().unwrap();
    let (e, d) = write_models(dir.path());
    let mut sam = SamSegmenter::load(&e, &d).unwrap();
    let img = Mat::new_rows_cols_with_default(80, 100, CV_8UC3, Scalar::all(100.0)).unwrap();
    let f = FrameRef {
        key: "f1",
        image: &img,
    };
    let p = Pt::new(30.0, 40.0);
    let m = sam
        .segment(
            &f,
            &Prompt::points(
                BoxPx::new(10.0, 20.0, 60.0, 70.0),
                vec![p],
                vec![Pt::new(55.0, 60.0)],
            ),
        )
        .unwrap();
    assert_eq!((m.width, m.height), (100, 80));
    // radius in frame pixels: 8 input pixels / (64 / 100)
    let r = R_IN / (S as f32 / 100.0);
    assert!(m.at(&p), "the prompt point is inside");
    assert!(!m.at(&Pt::new(30.0 + 1.6 * r, 40.0)) && !m.at(&Pt::new(30.0, 40.0 - 1.6 * r)));
    assert!(m.at(&Pt::new(30.0 + 0.6 * r, 40.0)) && m.at(&Pt::new(30.0, 40.0 + 0.6 * r)));
    let disc = std::f32::consts::PI * r * r;
    let area = m.area() as f32;
    assert!((area - disc).abs() < 0.3 * disc, "area {area}, disc {disc}");
    // the same frame again: the cached embedding gives the same mask
    let m2 = sam
        .segment(
            &f,
            &Prompt::points(BoxPx::new(10.0, 20.0, 60.0, 70.0), vec![p], vec![]),
        )
        .unwrap();
    assert_eq!(m, m2);
    assert!(sam.segment(&f, &Prompt::default()).is_err());
}

#[test]
fn sam_loader_refuses_a_decoder_without_the_prompt_inputs() {
    require_runtime();
    let dir = tempfile::tempdir().unwrap();
    let (e, _) = write_models(dir.path());
    // the encoder as decoder: no point inputs
    let err = SamSegmenter::load(&e, &e)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("no input \"image_embeddings\""), "{err}");
}
