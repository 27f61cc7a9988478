//! Bad input through the whole pipeline: narrations past the last frame, frames that do not
//! decode, empty or missing detections, unknown nouns. Each clip is skipped with its reason
//! counted; nothing panics. A malformed narrations CSV is an error naming file and line.

use std::path::Path;

use egovideo_labels::narrations::{parse_narrations, read_narrations};
use egovideo_labels::output::CropWriter;
use egovideo_labels::pipeline::{Config, Inputs, Pipeline};
use egovideo_labels::segment::grabcut::GrabCutSegmenter;
use opencv::core::{Mat, Scalar, Vector, CV_8UC3};

const HEADER: &str = "narration_id,participant_id,video_id,narration_timestamp,start_timestamp,stop_timestamp,start_frame,stop_frame,narration,verb,verb_class,noun,noun_class,all_nouns,all_noun_classes\n";

fn row(id: &str, video: &str, start: u32, stop: u32, verb: &str, noun: &str) -> String {
    format!(
        "{id},P01,{video},t,t,t,{start},{stop},{verb} {noun},{verb},0,{noun},0,['{noun}'],[0]\n"
    )
}

fn write_frame(dir: &Path, n: u32) {
    let m = Mat::new_rows_cols_with_default(60, 80, CV_8UC3, Scalar::new(90.0, 120.0, 150.0, 0.0))
        .unwrap();
    std::fs::create_dir_all(dir).unwrap();
    assert!(
        opencv::imgcodecs::imwrite(dir.join(format!("frame_{n:010}.jpg")), &m, &Vector::new())
            .unwrap()
    );
}

fn det_line(video: &str, n: u32, contact: bool) -> String {
    let state = if contact {
        "portable_object"
    } else {
        "no_contact"
    };
    format!(
        r#"{{"video_id":"{video}","frame_number":{n},"hands":[{{"bbox":{{"left":0.2,"top":0.2,"right":0.5,"bottom":0.6}},"score":0.9,"side":"right","state":"{state}","object_offset":{{"x":0.1,"y":0.0}}}}],"objects":[{{"bbox":{{"left":0.3,"top":0.3,"right":0.7,"bottom":0.7}},"score":0.8}}]}}"#
    ) + "\n"
}

#[test]
fn bad_clips_are_skipped_and_counted() {
    let root = tempfile::tempdir().unwrap();
    let frames = root.path().join("frames");
    let dets = root.path().join("detections");
    std::fs::create_dir_all(&dets).unwrap();
    // V1: 5 good frames; V2: frames that do not decode; V3: an empty detections file; V4: no detections file
    for n in 1..=5 {
        write_frame(&frames.join("V1"), n);
        write_frame(&frames.join("V3"), n);
        write_frame(&frames.join("V4"), n);
    }
    std::fs::create_dir_all(frames.join("V2")).unwrap();
    for n in 1..=5 {
        std::fs::write(
            frames.join("V2").join(format!("frame_{n:010}.jpg")),
            b"garbage",
        )
        .unwrap();
    }
    let lines: String = (1..=5).map(|n| det_line("V1", n, n >= 3)).collect();
    std::fs::write(dets.join("V1.jsonl"), lines).unwrap();
    let lines: String = (1..=5).map(|n| det_line("V2", n, n >= 3)).collect();
    std::fs::write(dets.join("V2.jsonl"), lines).unwrap();
    std::fs::write(dets.join("V3.jsonl"), "").unwrap();
    let csv = format!(
        "{HEADER}{}{}{}{}{}{}",
        row("a", "V1", 40, 50, "take", "knife"), // past the last frame (5)
        row("b", "V2", 3, 5, "take", "knife"),   // frames do not decode
        row("c", "V3", 3, 5, "take", "spoon"),   // empty detections
        row("d", "V4", 3, 5, "take", "fork"),    // no detections file
        row("e", "V1", 3, 5, "take", "plate"),   // not in the vocabulary
        row("f", "V9", 3, 5, "take", "knife"),   // no frames folder
    );
    let path = root.path().join("narrations.csv");
    std::fs::write(&path, csv).unwrap();
    let narrations = read_narrations(&path).unwrap();
    let mut seg = GrabCutSegmenter::default();
    let out = root.path().join("out");
    let mut writer = CropWriter::create(&out, 224, serde_json::json!({})).unwrap();
    let inputs = Inputs {
        frames: &frames,
        detections: Some(&dets),
        narrations: &narrations,
    };
    let report = Pipeline::new(Config::default(), &mut seg).run(&inputs, &mut writer, false);
    writer.finish().unwrap();
    let sel = &report.steps["select clip"];
    assert_eq!(report.take_clips, 5);
    assert_eq!(sel.dropped["narration starts past the last frame"], 1);
    assert_eq!(sel.dropped["empty detections"], 1);
    assert_eq!(sel.dropped["no detections file for the video"], 1);
    assert_eq!(sel.dropped["no frames folder for the video"], 1);
    assert_eq!(
        report.not_take_clips["take/hold of an object outside the vocabulary"],
        1
    );
    // V2's frames do not decode: no contact frame can be read
    assert_eq!(
        report.steps["contact frame"].dropped["frame does not decode"],
        1
    );
    assert_eq!(report.written, 0);
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("index.json")).unwrap()).unwrap();
    assert_eq!(index["schema"], "affgrasp-gat-crops/1");
    assert_eq!(index["samples"].as_array().unwrap().len(), 0);
    // the table names every reason
    let t = report.table();
    assert!(
        t.contains("empty detections") && t.contains("past the last frame"),
        "{t}"
    );
}

#[test]
fn a_csv_missing_columns_is_an_error_naming_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("EPIC_100_train.csv");
    std::fs::write(&p, "narration_id,video_id,start_frame,verb\nx,V,1,take\n").unwrap();
    let msg = read_narrations(&p).unwrap_err().to_string();
    assert!(
        msg.contains("EPIC_100_train.csv:1:") && msg.contains("stop_frame") && msg.contains("noun"),
        "{msg}"
    );
    let bad = format!("{HEADER}a,P01,V,t,t,t,9,3,take knife,take,0,knife,0,['knife'],[0]\n");
    let msg = parse_narrations(bad.as_bytes(), Path::new("n.csv"))
        .unwrap_err()
        .to_string();
    assert!(
        msg.starts_with("n.csv:2:") && msg.contains("before start_frame"),
        "{msg}"
    );
}
