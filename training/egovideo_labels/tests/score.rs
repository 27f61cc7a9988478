//! The scorer cuts the ground truth exactly as the writer cut the crop: labels written from the
//! ground truth itself score 100, and a known error scores what it should.

use egovideo_labels::geometry::{BoxPx, Pt};
use egovideo_labels::output::{labels_to_mat, CropWriter, SampleMeta};
use egovideo_labels::score::score;
use opencv::core::{Mat, Scalar, Vector, CV_8UC3};

fn meta(frame: u32, object_box: BoxPx) -> SampleMeta {
    SampleMeta {
        id: String::new(),
        tool: "knife".into(),
        affordance: "cut".into(),
        video_id: "V".into(),
        narration_id: "V_0".into(),
        use_narration_id: None,
        frame,
        contact_frame: frame + 1,
        frame_size: [120, 80],
        object_box,
        crop_box: object_box.square(0.1),
        grasp_point: Pt::new(0.0, 0.0),
        functional_point: Pt::new(0.0, 0.0),
        functional_source: "farthest point".into(),
        segmenter: "test".into(),
    }
}

#[test]
fn ground_truth_labels_score_100_and_a_swap_scores_0() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (120usize, 80usize);
    // a knife near the frame's edge (the crop leaves the frame): handle x 90..105, blade 105..120
    let mut gt = vec![0u8; w * h];
    for y in 30..40 {
        for x in 90..120 {
            gt[y * w + x] = if x < 105 { 1 } else { 2 };
        }
    }
    let gdir = dir.path().join("gt/V");
    std::fs::create_dir_all(&gdir).unwrap();
    let gm = labels_to_mat(&gt, w, h).unwrap();
    assert!(
        opencv::imgcodecs::imwrite(gdir.join("frame_0000000007.png"), &gm, &Vector::new()).unwrap()
    );
    let frame =
        Mat::new_rows_cols_with_default(h as i32, w as i32, CV_8UC3, Scalar::all(80.0)).unwrap();
    let object = BoxPx::new(88.0, 28.0, 120.0, 42.0);
    let out = dir.path().join("crops");
    let mut wr = CropWriter::create(&out, 64, serde_json::json!({})).unwrap();
    wr.write(&frame, &gt, meta(7, object)).unwrap();
    wr.finish().unwrap();
    let s = score(&out, &dir.path().join("gt"), None).unwrap();
    assert_eq!(s.samples, 1);
    assert!(
        (s.miou_parts - 100.0).abs() < 1e-9 && (s.miou_classes - 100.0).abs() < 1e-9,
        "{s:?}"
    );
    // graspable and functional swapped: both IoUs 0
    let swapped: Vec<u8> = gt
        .iter()
        .map(|&v| match v {
            1 => 2,
            2 => 1,
            o => o,
        })
        .collect();
    let out2 = dir.path().join("crops2");
    let mut wr = CropWriter::create(&out2, 64, serde_json::json!({})).unwrap();
    wr.write(&frame, &swapped, meta(7, object)).unwrap();
    wr.finish().unwrap();
    let s = score(&out2, &dir.path().join("gt"), None).unwrap();
    assert!(s.iou_graspable < 1e-9 && s.iou_functional < 1e-9, "{s:?}");
}
