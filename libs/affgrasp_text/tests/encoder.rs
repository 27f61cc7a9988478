//! The sentence encoder's loader and inference: on a small random BERT that this test builds
//! with `export_minilm.py tiny` (numpy's embeddings of it are the reference), and on the real
//! all-MiniLM-L6-v2 that scripts/text_model.sh installs, against Hugging Face's tokenizer ids and
//! transformers' embeddings of the same sentences (tests/data/minilm_reference.json). Both fail,
//! saying what is missing, when set-up has not run.

use std::path::{Path, PathBuf};
use std::process::Command;

use affgrasp_text::encoder::cosine;
use affgrasp_text::{default_model_dir, SentenceEncoder, TextModelError};
use serde::Deserialize;

#[derive(Deserialize)]
struct Reference {
    #[serde(default)]
    text: String,
    ids: Vec<u32>,
    embedding: Vec<f32>,
}

fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read_reference(path: &Path) -> Vec<Reference> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Builds the tiny model into a temporary folder with the export venv's python.
fn tiny_model() -> tempfile::TempDir {
    let python = std::env::var("AFFGRASP_TEXT_PYTHON").expect(
        "AFFGRASP_TEXT_PYTHON is not set: source scripts/setup.sh (it builds the export venv)",
    );
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(&python)
        .arg(crate_dir().join("export_minilm.py"))
        .arg("tiny")
        .arg(dir.path())
        .output()
        .unwrap_or_else(|e| panic!("{python}: {e}"));
    assert!(
        out.status.success(),
        "export_minilm.py tiny failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir
}

#[test]
fn the_tiny_model_matches_numpy_alone_and_padded_in_a_batch() {
    let dir = tiny_model();
    let mut enc = SentenceEncoder::load(dir.path(), 1).unwrap();
    let refs = read_reference(&dir.path().join("reference.json"));
    assert_eq!(enc.dim(), refs[0].embedding.len());
    let seqs: Vec<Vec<u32>> = refs.iter().map(|r| r.ids.clone()).collect();
    let batch = enc.embed_ids(&seqs).unwrap();
    for (r, b) in refs.iter().zip(&batch) {
        let one = enc
            .embed_ids(std::slice::from_ref(&r.ids))
            .unwrap()
            .remove(0);
        for (got, want) in [(&one, &r.embedding), (b, &r.embedding)] {
            let worst = got
                .iter()
                .zip(want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(worst < 1e-4, "ids {:?}: off by {worst}", r.ids);
        }
    }
    // the tokenizer reads the tiny vocabulary too
    assert_eq!(enc.tokens("Cut the CAKE!"), [2, 5, 6, 7, 18, 3]);
    assert_eq!(enc.embed(&[]).unwrap().len(), 0);
}

#[test]
fn the_real_model_matches_transformers_and_hugging_faces_tokenizer() {
    let dir = default_model_dir().expect("no HOME or AFFGRASP_CACHE to find the model under");
    let mut enc = SentenceEncoder::load(&dir, 1)
        .unwrap_or_else(|e| panic!("{e} (run scripts/text_model.sh, which scripts/setup.sh runs)"));
    assert_eq!(enc.dim(), 384);
    let refs = read_reference(&crate_dir().join("tests/data/minilm_reference.json"));
    assert!(refs.len() >= 10);
    for r in &refs {
        assert_eq!(enc.tokens(&r.text), r.ids, "tokens of {:?}", r.text);
        let e = enc.embed(&[&r.text]).unwrap().remove(0);
        let c = cosine(&e, &r.embedding);
        assert!(
            c > 0.9999,
            "{:?}: cosine {c} to transformers' embedding",
            r.text
        );
        let norm: f32 = e.iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-4, "norm {norm}");
    }
    // meaning, not only numbers: a verb is nearer its synonym than an unrelated verb
    let e = enc.embed(&["to slice", "to cut", "to sing"]).unwrap();
    assert!(cosine(&e[0], &e[1]) > cosine(&e[0], &e[2]) + 0.1);
}

#[test]
fn a_missing_or_broken_model_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let e = SentenceEncoder::load(dir.path(), 1).unwrap_err();
    assert!(
        matches!(&e, TextModelError::Missing(p) if p.ends_with("model.onnx")),
        "{e}"
    );
    assert!(e.to_string().contains("scripts/text_model.sh"), "{e}");

    std::fs::write(dir.path().join("model.onnx"), b"not an onnx graph").unwrap();
    std::fs::write(dir.path().join("vocab.txt"), "[PAD]\ncut\n").unwrap();
    let e = SentenceEncoder::load(dir.path(), 1).unwrap_err();
    assert!(
        matches!(&e, TextModelError::BadVocabulary { reason, .. } if reason.contains("[UNK]")),
        "{e}"
    );

    std::fs::write(dir.path().join("vocab.txt"), "[PAD]\n[UNK]\n[CLS]\n[SEP]\n").unwrap();
    let e = SentenceEncoder::load(dir.path(), 1).unwrap_err();
    assert!(
        matches!(&e, TextModelError::Model { path, .. } if path.ends_with("model.onnx")),
        "{e}"
    );
}
