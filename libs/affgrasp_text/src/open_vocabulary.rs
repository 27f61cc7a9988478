//! Task strings with words outside the parser's lexicon, read by sentence-embedding similarity.
//!
//! The exact parser ([`parse_task`]) is the fast path. Where it finds no verb it knows, the
//! first word is embedded ("to <word>") and compared with every verb of the lexicon, embedded the
//! same way; an affordance is taken only when its nearest verb is similar enough and clearly nearer
//! than every other affordance's, and the task is then read again with that affordance's verb in
//! the word's place ("bisect the loaf" -> "cut the loaf"); below the thresholds the task is
//! refused, naming the nearest verbs ("did you mean ...?"). A target, tool or object to hand over
//! that names no object type is compared with every word and phrase of the vocabulary the same
//! way and read as the nearest type when it clears the thresholds. Below them, a target goes on
//! as written, and perception says whether it is in view; a tool (to use or to hand over) is
//! refused, naming the nearest tools, for the library's tools are all the cell can use. Without
//! an encoder the reader is the exact parser, which refuses a tool outside the library.

use std::fmt;

use affgrasp_core::task::{parse_task, verbs, Affordance, Task, TaskError};
use affgrasp_core::vocabulary::{library_class, synonyms};
use thiserror::Error;
use unicode_normalization::UnicodeNormalization;

use crate::encoder::{cosine, SentenceEncoder};
use crate::TextModelError;

/// When a similarity reading is taken: the nearest candidate's cosine is at least `min` and at
/// least `margin` above the nearest candidate of another class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Threshold {
    pub min: f32,
    pub margin: f32,
}

/// The thresholds, set on the dev split of tests/data/phrasings/open_vocabulary.yaml.
pub const VERB_THRESHOLD: Threshold = Threshold {
    min: 0.60,
    margin: 0.12,
};
pub const OBJECT_THRESHOLD: Threshold = Threshold {
    min: 0.70,
    margin: 0.10,
};

/// A word read by similarity: what it was read as, and how close.
#[derive(Debug, Clone, PartialEq)]
pub struct Guess {
    pub word: String,
    pub read_as: String,
    pub similarity: f32,
}

impl fmt::Display for Guess {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:?} read as {:?} (similarity {:.2})",
            self.word, self.read_as, self.similarity
        )
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Reading {
    pub task: Task,
    /// the words read by similarity, none on the exact path
    pub guesses: Vec<Guess>,
}

#[derive(Debug, Error)]
pub enum ReadError {
    #[error(transparent)]
    Task(#[from] TaskError),
    #[error("{}", unsure(what, phrase, candidates, needed))]
    Unsure {
        /// "verb" or "tool"
        what: &'static str,
        phrase: String,
        /// the nearest of each class, nearest first: a verb of the lexicon, or an object type
        candidates: Vec<(String, f32)>,
        needed: Threshold,
    },
    #[error("the text model failed: {0}")]
    Model(#[from] TextModelError),
}

fn unsure(what: &str, phrase: &str, c: &[(String, f32)], needed: &Threshold) -> String {
    let head = match what {
        "verb" => format!("unknown verb {phrase:?}: no verb the cell knows is close enough"),
        _ => format!("{phrase:?} is not a {what} the cell knows, nor close enough to one"),
    };
    format!(
        "{head} (closest: {}; {:.2} and a lead of {:.2} needed); did you mean {}?",
        list(c),
        needed.min,
        needed.margin,
        did_you_mean(c)
    )
}

fn list(c: &[(String, f32)]) -> String {
    c.iter()
        .map(|(n, s)| format!("{n} {s:.2}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn did_you_mean(c: &[(String, f32)]) -> String {
    c.iter()
        .take(2)
        .map(|(n, _)| format!("{n:?}"))
        .collect::<Vec<_>>()
        .join(" or ")
}

struct Anchor {
    /// the class: an affordance's name, or an object type
    class: String,
    /// what the reader writes in the word's place: a verb of the lexicon, or the type's name
    word: String,
    embedding: Vec<f32>,
}

pub struct TaskReader {
    encoder: Option<SentenceEncoder>,
    verbs: Vec<Anchor>,
    objects: Vec<Anchor>,
}

impl fmt::Debug for TaskReader {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TaskReader")
            .field("encoder", &self.encoder)
            .field("verbs", &self.verbs.len())
            .field("objects", &self.objects.len())
            .finish()
    }
}

impl TaskReader {
    /// The exact parser alone.
    pub fn exact() -> Self {
        TaskReader {
            encoder: None,
            verbs: Vec::new(),
            objects: Vec::new(),
        }
    }

    /// The exact parser with `encoder` behind it: embeds every verb and object word of the
    /// vocabulary once, here.
    pub fn with_encoder(mut encoder: SentenceEncoder) -> Result<Self, TextModelError> {
        // (class, the word read in the unknown one's place, the text embedded)
        let verb_anchors: Vec<(String, String, String)> = verbs()
            .iter()
            .map(|(v, a)| (a.name().to_string(), v.to_string(), prompt(v, true)))
            .collect();
        let object_anchors: Vec<(String, String, String)> = synonyms()
            .iter()
            .map(|(w, c)| (c.to_string(), c.to_string(), w.replace('_', " ")))
            .collect();
        let embed = |enc: &mut SentenceEncoder, anchors: Vec<(String, String, String)>| {
            let refs: Vec<&str> = anchors.iter().map(|(_, _, t)| t.as_str()).collect();
            let e = enc.embed(&refs)?;
            Ok::<_, TextModelError>(
                anchors
                    .into_iter()
                    .zip(e)
                    .map(|((class, word, _), embedding)| Anchor {
                        class,
                        word,
                        embedding,
                    })
                    .collect::<Vec<_>>(),
            )
        };
        let verbs = embed(&mut encoder, verb_anchors)?;
        let objects = embed(&mut encoder, object_anchors)?;
        Ok(TaskReader {
            encoder: Some(encoder),
            verbs,
            objects,
        })
    }

    pub fn has_encoder(&self) -> bool {
        self.encoder.is_some()
    }

    /// Reads a task: the exact parser first, then, with an encoder, similarity for an unknown
    /// verb, for a tool the library lacks and for a target that names no type of the library.
    pub fn read(&mut self, text: &str) -> Result<Reading, ReadError> {
        let mut guesses = Vec::new();
        let (mut text, mut verb_guess) = (text.to_string(), None);
        let task = loop {
            let e = match parse_task(&text) {
                Ok(t) => break t,
                Err(e) if self.encoder.is_none() => return Err(e.into()),
                Err(e) => e,
            };
            // each unknown word is read by similarity once, and the text parsed again with the
            // word it was read as in its place
            let g = match &e {
                TaskError::UnknownVerb { verb, .. } if verb_guess.is_none() => {
                    self.nearest("verb", verb)?
                }
                TaskError::UnknownTool { tool }
                    if !guesses.iter().any(|g: &Guess| &g.word == tool) =>
                {
                    self.nearest("tool", tool)?
                }
                _ => return Err(e.into()),
            };
            let replaced = replace_word(&text, &g.word, &g.read_as);
            if replaced == text {
                return Err(e.into());
            }
            text = replaced;
            match e {
                TaskError::UnknownVerb { .. } => verb_guess = Some(g),
                _ => guesses.push(g),
            }
        };
        if let Some(g) = verb_guess {
            let affordance = match &task {
                Task::Use { affordance, .. } => affordance.name(),
                Task::Handover { .. } => "hand over",
            };
            guesses.insert(
                0,
                Guess {
                    read_as: affordance.to_string(),
                    ..g
                },
            );
        }
        let task = match task {
            Task::Use {
                affordance,
                verb,
                target,
                tool,
            } if self.encoder.is_some() && library_class(&target).is_none() => Task::Use {
                affordance,
                verb,
                target: self.map_target(target, &mut guesses)?,
                tool,
            },
            t => t,
        };
        Ok(Reading { task, guesses })
    }

    /// A target the vocabulary lacks, read as the nearest type; one close to none goes on as it
    /// is, and perception says whether it is in view, naming what it saw.
    fn map_target(
        &mut self,
        target: String,
        guesses: &mut Vec<Guess>,
    ) -> Result<String, ReadError> {
        match self.nearest("target", &target) {
            Ok(g) => {
                let class = g.read_as.clone();
                guesses.push(g);
                Ok(class)
            }
            Err(ReadError::Unsure { .. }) => Ok(target),
            Err(e) => Err(e),
        }
    }

    /// The anchor nearest `phrase`, when it clears the threshold; else [`ReadError::Unsure`]
    /// with the nearest of each class.
    fn nearest(&mut self, what: &'static str, phrase: &str) -> Result<Guess, ReadError> {
        let verb = what == "verb";
        let enc = self
            .encoder
            .as_mut()
            .expect("nearest is called with an encoder");
        let e = enc.embed(&[&prompt(phrase, verb)])?.remove(0);
        let (anchors, needed) = if verb {
            (&self.verbs, VERB_THRESHOLD)
        } else {
            (&self.objects, OBJECT_THRESHOLD)
        };
        let anchors: Vec<&Anchor> = anchors
            .iter()
            .filter(|a| match what {
                "tool" => Affordance::of_tool(&a.class).is_some(),
                "target" => Affordance::of_tool(&a.class).is_none(),
                _ => true,
            })
            .collect();
        // the nearest anchor of each class, nearest first
        let mut best: Vec<(&Anchor, f32)> = Vec::new();
        for a in anchors {
            let s = cosine(&a.embedding, &e);
            match best.iter_mut().find(|(b, _)| b.class == a.class) {
                Some(entry) if entry.1 >= s => {}
                Some(entry) => *entry = (a, s),
                None => best.push((a, s)),
            }
        }
        best.sort_by(|a, b| b.1.total_cmp(&a.1));
        let lead = match best.as_slice() {
            [(_, s0), (_, s1), ..] => s0 - s1,
            [(_, s0)] => *s0,
            [] => 0.0,
        };
        match best.first() {
            Some((a, s)) if *s >= needed.min && lead >= needed.margin => Ok(Guess {
                word: phrase.to_string(),
                read_as: a.word.clone(),
                similarity: *s,
            }),
            _ => Err(ReadError::Unsure {
                what,
                phrase: phrase.to_string(),
                candidates: best
                    .iter()
                    .take(3)
                    .map(|(a, s)| (a.word.clone(), *s))
                    .collect(),
                needed,
            }),
        }
    }
}

/// How a word is put to the encoder: a verb as "to <verb>", an object as it is.
fn prompt(word: &str, verb: bool) -> String {
    if verb {
        format!("to {word}")
    } else {
        word.to_string()
    }
}

/// `text` (NFKC, lower case) with its first whole-word `word` replaced by `with`.
fn replace_word(text: &str, word: &str, with: &str) -> String {
    let folded: String = text.nfkc().collect::<String>().to_lowercase();
    let is_word = |c: char| c.is_alphanumeric() || c == '\'';
    let mut from = 0;
    while let Some(i) = folded[from..].find(word).map(|i| i + from) {
        let end = i + word.len();
        let before = folded[..i].chars().next_back().is_none_or(|c| !is_word(c));
        let after = folded[end..].chars().next().is_none_or(|c| !is_word(c));
        if before && after {
            return format!("{}{with}{}", &folded[..i], &folded[end..]);
        }
        from = end;
    }
    folded
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_word_is_replaced_whole_and_once() {
        assert_eq!(
            replace_word("Bisect the bisected loaf", "bisect", "cut"),
            "cut the bisected loaf"
        );
        assert_eq!(
            replace_word("please, ＢＩＳＥＣＴ it", "bisect", "cut"),
            "please, cut it"
        );
        assert_eq!(replace_word("rebisect", "bisect", "cut"), "rebisect");
    }

    #[test]
    fn without_an_encoder_the_reader_is_the_exact_parser() {
        let mut r = TaskReader::exact();
        let got = r.read("cut the cake with the scissors").unwrap();
        assert_eq!(
            got.task,
            parse_task("cut the cake with the scissors").unwrap()
        );
        assert!(got.guesses.is_empty());
        let e = r.read("bisect the loaf").unwrap_err();
        assert!(e.to_string().starts_with("unknown verb \"bisect\""), "{e}");
        // a target the vocabulary lacks goes on to perception, as the exact parser reads it
        let got = r.read("cut the sausage").unwrap();
        assert!(matches!(got.task, Task::Use { ref target, .. } if target == "sausage"));
        // a tool outside the library is refused, naming the library's tools
        for text in ["cut the cake with the laser", "hand me the chainsaw"] {
            let e = r.read(text).unwrap_err();
            assert!(
                matches!(e, ReadError::Task(TaskError::UnknownTool { .. })),
                "{text}: {e}"
            );
            let m = e.to_string();
            assert!(
                m.contains("is not a tool the cell knows (it knows: knife,"),
                "{m}"
            );
            assert!(!m.contains("cake,") && !m.contains("hand,"), "{m}");
        }
    }

    #[test]
    fn unsure_readings_name_the_candidates() {
        let e = ReadError::Unsure {
            what: "verb",
            phrase: "juggle".into(),
            candidates: vec![("pound".into(), 0.55), ("cut".into(), 0.51)],
            needed: VERB_THRESHOLD,
        };
        let m = e.to_string();
        assert!(m.starts_with("unknown verb \"juggle\""), "{m}");
        assert!(m.contains("pound 0.55, cut 0.51"), "{m}");
        assert!(m.contains("did you mean \"pound\" or \"cut\"?"), "{m}");
        let e = ReadError::Unsure {
            what: "tool",
            phrase: "lightsaber".into(),
            candidates: vec![("knife".into(), 0.52)],
            needed: OBJECT_THRESHOLD,
        };
        let m = e.to_string();
        assert!(
            m.contains("\"lightsaber\" is not a tool the cell knows"),
            "{m}"
        );
    }
}
