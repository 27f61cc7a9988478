//! A sentence encoder through ONNX Runtime: a model folder holds `model.onnx` (inputs
//! `input_ids` and `attention_mask`, int64 [batch, tokens]; output `sentence_embedding`, float32
//! [batch, dim], unit length) and its WordPiece `vocab.txt`. scripts/text_model.sh writes one for
//! all-MiniLM-L6-v2; `export_minilm.py tiny` writes a small random one for the tests.

use std::path::{Path, PathBuf};

use affgrasp_core::onnx_runtime;
use ndarray::Array2;
use ort::environment::Environment;
use ort::session::Session;
use ort::value::TensorRef;

use crate::wordpiece::WordPiece;
use crate::TextModelError;

/// Tokens per text, `[CLS]` and `[SEP]` included: a task is at most 200 characters.
pub const MAX_TOKENS: usize = 128;

/// The process's one ONNX Runtime environment ([`affgrasp_core::onnx_runtime::environment`]).
fn environment() -> Result<&'static Environment, TextModelError> {
    onnx_runtime::environment().map_err(|e| TextModelError::Runtime(e.to_string()))
}

pub struct SentenceEncoder {
    session: Session,
    tokenizer: WordPiece,
    dim: usize,
    dir: PathBuf,
}

impl std::fmt::Debug for SentenceEncoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SentenceEncoder")
            .field("dir", &self.dir)
            .field("dim", &self.dim)
            .finish()
    }
}

impl SentenceEncoder {
    /// Loads `dir/model.onnx` and `dir/vocab.txt`, runs ONNX Runtime with `threads` intra-op
    /// threads, and checks the graph's inputs and output by encoding one text.
    pub fn load(dir: &Path, threads: usize) -> Result<Self, TextModelError> {
        let model = dir.join("model.onnx");
        let vocab = dir.join("vocab.txt");
        for f in [&model, &vocab] {
            if !f.is_file() {
                return Err(TextModelError::Missing(f.clone()));
            }
        }
        let tokenizer = WordPiece::from_file(&vocab)?;
        let env = environment()?;
        let bad = |e: &dyn std::fmt::Display| TextModelError::Model {
            path: model.clone(),
            reason: e.to_string(),
        };
        let session = Session::builder(env)
            .map_err(|e| bad(&e))?
            .with_intra_threads(threads.clamp(1, 16))
            .map_err(|e| bad(&e))?
            .with_inter_threads(1)
            .map_err(|e| bad(&e))?
            .commit_from_file(&model)
            .map_err(|e| bad(&e))?;
        let mut names: Vec<String> = session
            .inputs()
            .iter()
            .map(|i| i.name().to_string())
            .collect();
        names.sort();
        if names != ["attention_mask", "input_ids"] {
            return Err(TextModelError::Model {
                path: model,
                reason: format!("inputs {names:?}, expected attention_mask and input_ids"),
            });
        }
        let mut enc = SentenceEncoder {
            session,
            tokenizer,
            dim: 0,
            dir: dir.to_path_buf(),
        };
        let probe = enc.embed_ids(&[enc.tokenizer.encode("", MAX_TOKENS)])?;
        enc.dim = probe[0].len();
        if enc.dim == 0 {
            return Err(TextModelError::Model {
                path: model,
                reason: "the embedding has no dimensions".into(),
            });
        }
        Ok(enc)
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn tokens(&self, text: &str) -> Vec<u32> {
        self.tokenizer.encode(text, MAX_TOKENS)
    }

    /// Unit-length embeddings of `texts`, in order.
    pub fn embed(&mut self, texts: &[&str]) -> Result<Vec<Vec<f32>>, TextModelError> {
        let ids: Vec<Vec<u32>> = texts.iter().map(|t| self.tokens(t)).collect();
        self.embed_ids(&ids)
    }

    /// Embeddings of token id sequences (each `[CLS] ... [SEP]`), padded into one batch.
    pub fn embed_ids(&mut self, seqs: &[Vec<u32>]) -> Result<Vec<Vec<f32>>, TextModelError> {
        if seqs.is_empty() {
            return Ok(Vec::new());
        }
        let len = seqs.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let mut ids = Array2::<i64>::zeros((seqs.len(), len));
        let mut mask = Array2::<i64>::zeros((seqs.len(), len));
        for (b, s) in seqs.iter().enumerate() {
            for (k, t) in s.iter().enumerate() {
                ids[[b, k]] = i64::from(*t);
                mask[[b, k]] = 1;
            }
        }
        let run = |e: ort::Error| TextModelError::Inference(e.to_string());
        let outputs = self
            .session
            .run(ort::inputs![
                "input_ids" => TensorRef::from_array_view(&ids).map_err(run)?,
                "attention_mask" => TensorRef::from_array_view(&mask).map_err(run)?,
            ])
            .map_err(run)?;
        let out = outputs
            .get("sentence_embedding")
            .ok_or_else(|| TextModelError::Inference("no output sentence_embedding".into()))?;
        let (shape, data) = out.try_extract_tensor::<f32>().map_err(run)?;
        let dims: Vec<i64> = shape.iter().copied().collect();
        if dims.len() != 2 || dims[0] != seqs.len() as i64 || dims[1] <= 0 {
            return Err(TextModelError::Inference(format!(
                "output shape {dims:?}, expected [{}, dim]",
                seqs.len()
            )));
        }
        let dim = dims[1] as usize;
        Ok(data.chunks(dim).map(<[f32]>::to_vec).collect())
    }
}

/// The cosine of two unit vectors.
pub fn cosine(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
