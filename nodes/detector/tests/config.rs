//! The detector's configuration as a parameter file gives it.

use detector::config::Config;
use detector::recognizer::RecognizerKind;
use serde_json::json;

fn config(extra: serde_json::Value) -> Result<Config, serde_json::Error> {
    let mut v =
        json!({"urdf_path": "urdf/affgrasp_arm.urdf", "model_dir": "models/target_classifier"});
    v.as_object_mut()
        .unwrap()
        .extend(extra.as_object().unwrap().clone());
    serde_json::from_value(v)
}

#[test]
fn the_recognizer_is_the_classifier_unless_a_file_names_the_open_vocabulary_detector() {
    assert_eq!(
        config(json!({})).unwrap().recognizer,
        RecognizerKind::Classifier
    );
    let c = config(json!({"recognizer": "open_vocab"})).unwrap();
    assert_eq!(c.recognizer, RecognizerKind::OpenVocab);
    let e = config(json!({"recognizer": "owlvit"}))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unknown variant `owlvit`")
            && e.contains("`classifier`")
            && e.contains("`open_vocab`"),
        "{e}"
    );
}
