//! BERT's uncased WordPiece tokenizer, as all-MiniLM-L6-v2's `tokenizer.json` configures it:
//! text cleaned (control characters dropped, whitespace folded), CJK ideographs split apart,
//! lower case with accents stripped (NFD, combining marks dropped), words split at punctuation,
//! then each word cut greedily into the longest pieces of the vocabulary (`##` for a piece inside
//! a word), a word of no pieces or over 100 characters being `[UNK]`. `[CLS]` and `[SEP]` go
//! around the ids.
//!
//! Punctuation is ASCII punctuation and any other character that is neither alphanumeric,
//! whitespace nor a combining mark (BERT asks for Unicode category P; Rust's standard library has
//! no categories, and the symbols this counts too are split the same way by BERT's rule for
//! ASCII). The ids match Hugging Face's tokenizer on the reference sentences
//! (tests/data/minilm_reference.json).

use std::collections::HashMap;
use std::path::Path;

use unicode_normalization::char::is_combining_mark;
use unicode_normalization::UnicodeNormalization;

use crate::TextModelError;

const MAX_CHARS_PER_WORD: usize = 100;

#[derive(Debug, Clone)]
pub struct WordPiece {
    vocab: HashMap<String, u32>,
    unk: u32,
    cls: u32,
    sep: u32,
}

impl WordPiece {
    /// A vocabulary file: one token per line, the line number its id.
    pub fn from_file(path: &Path) -> Result<Self, TextModelError> {
        let text = std::fs::read_to_string(path).map_err(|e| TextModelError::Io {
            path: path.into(),
            reason: e.to_string(),
        })?;
        Self::from_tokens(text.lines()).map_err(|reason| TextModelError::BadVocabulary {
            path: path.into(),
            reason,
        })
    }

    pub fn from_tokens<'a>(tokens: impl Iterator<Item = &'a str>) -> Result<Self, String> {
        let mut vocab = HashMap::new();
        for (i, t) in tokens.enumerate() {
            let id = u32::try_from(i).map_err(|_| "more than 2^32 tokens".to_string())?;
            vocab.entry(t.to_string()).or_insert(id);
        }
        let special = |t: &str| {
            vocab
                .get(t)
                .copied()
                .ok_or_else(|| format!("no {t} token among {} tokens", vocab.len()))
        };
        Ok(WordPiece {
            unk: special("[UNK]")?,
            cls: special("[CLS]")?,
            sep: special("[SEP]")?,
            vocab,
        })
    }

    pub fn len(&self) -> usize {
        self.vocab.len()
    }

    pub fn is_empty(&self) -> bool {
        self.vocab.is_empty()
    }

    /// `[CLS]`, the text's pieces (the first `max_tokens - 2`), `[SEP]`.
    pub fn encode(&self, text: &str, max_tokens: usize) -> Vec<u32> {
        let mut ids = vec![self.cls];
        let room = max_tokens.max(2) - 2;
        'words: for word in basic_tokens(text) {
            for id in self.pieces(&word) {
                if ids.len() > room {
                    break 'words;
                }
                ids.push(id);
            }
        }
        ids.push(self.sep);
        ids
    }

    fn pieces(&self, word: &str) -> Vec<u32> {
        let chars: Vec<char> = word.chars().collect();
        if chars.len() > MAX_CHARS_PER_WORD {
            return vec![self.unk];
        }
        let mut out = Vec::new();
        let mut start = 0;
        while start < chars.len() {
            let found = (start + 1..=chars.len()).rev().find_map(|end| {
                let piece: String = chars[start..end].iter().collect();
                let key = if start > 0 {
                    format!("##{piece}")
                } else {
                    piece
                };
                self.vocab.get(&key).map(|id| (*id, end))
            });
            match found {
                Some((id, end)) => {
                    out.push(id);
                    start = end;
                }
                None => return vec![self.unk],
            }
        }
        out
    }
}

fn is_punctuation(c: char) -> bool {
    c.is_ascii_punctuation()
        || (!c.is_ascii() && !c.is_alphanumeric() && !c.is_whitespace() && !is_combining_mark(c))
}

fn is_cjk(c: char) -> bool {
    matches!(u32::from(c),
        0x4E00..=0x9FFF | 0x3400..=0x4DBF | 0x20000..=0x2A6DF | 0x2A700..=0x2B73F
        | 0x2B740..=0x2B81F | 0x2B820..=0x2CEAF | 0xF900..=0xFAFF | 0x2F800..=0x2FA1F)
}

/// The words and punctuation marks of `text`, cleaned, lower case, accents stripped.
fn basic_tokens(text: &str) -> Vec<String> {
    let mut cleaned = String::with_capacity(text.len());
    for c in text.chars() {
        if c == '\0' || c == '\u{fffd}' || (c.is_control() && !c.is_whitespace()) {
            continue;
        }
        if c.is_whitespace() {
            cleaned.push(' ');
        } else if is_cjk(c) {
            cleaned.push(' ');
            cleaned.push(c);
            cleaned.push(' ');
        } else {
            cleaned.push(c);
        }
    }
    let mut out = Vec::new();
    for word in cleaned.split_whitespace() {
        let folded: String = word
            .to_lowercase()
            .nfd()
            .filter(|c| !is_combining_mark(*c))
            .collect();
        let mut current = String::new();
        for c in folded.chars() {
            if is_punctuation(c) {
                if !current.is_empty() {
                    out.push(std::mem::take(&mut current));
                }
                out.push(c.to_string());
            } else {
                current.push(c);
            }
        }
        if !current.is_empty() {
            out.push(current);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> WordPiece {
        let v = [
            "[PAD]", "[UNK]", "[CLS]", "[SEP]", "cut", "the", "cake", "un", "##screw", "##s", "!",
            ",", "cafe",
        ];
        WordPiece::from_tokens(v.into_iter()).unwrap()
    }

    #[test]
    fn words_pieces_punctuation_and_unknowns() {
        let t = tiny();
        assert_eq!(t.encode("Cut the CAKE!", 64), [2, 4, 5, 6, 10, 3]);
        assert_eq!(t.encode("unscrews, cut", 64), [2, 7, 8, 9, 11, 4, 3]);
        // no piece for "x": the whole word is unknown
        assert_eq!(t.encode("unx cut", 64), [2, 1, 4, 3]);
        // accents stripped, control characters dropped, tabs are spaces
        assert_eq!(t.encode("Café\u{7}\tcut", 64), [2, 12, 4, 3]);
        assert_eq!(t.encode("", 64), [2, 3]);
        assert_eq!(t.encode(&"a".repeat(101), 64), [2, 1, 3]);
    }

    #[test]
    fn long_text_is_cut_to_the_token_budget() {
        let t = tiny();
        let ids = t.encode(&"cut ".repeat(50), 8);
        assert_eq!(ids.len(), 8);
        assert_eq!((ids[0], ids[7]), (2, 3));
        assert_eq!(t.encode("cut cut", 0), [2, 3]);
    }

    #[test]
    fn a_vocabulary_without_its_special_tokens_is_refused() {
        let e = WordPiece::from_tokens(["[PAD]", "cut"].into_iter()).unwrap_err();
        assert!(e.contains("[UNK]"), "{e}");
    }
}
