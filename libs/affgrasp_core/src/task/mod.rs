//! Task strings as people type them on `/affgrasp/task`: "cut cake", "slice the loaf",
//! "hammer the nail", "ladle out the soup", "hand me the scissors". A task is a use of a tool's
//! functional part on a target, or a handover of a tool.

use std::fmt;

use thiserror::Error;

use crate::vocabulary::{is_contents, known_types, library_class};
use lexicon::{
    is_filler, known_verbs, verb_form, CLOSINGS, HANDOVER, NEGATIONS, OPENINGS, PRONOUNS,
    TOOL_VERBS, TURNED_BY_SCREWING, VERBS,
};

mod lexicon;
mod surface;

pub use surface::MAX_CHARS;

/// The verbs (and phrasal verbs) the parser knows, each with its affordance.
pub fn verbs() -> &'static [(&'static str, Affordance)] {
    VERBS
}

/// The affordances of the paper's vocabulary (shared/notes/reference.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Affordance {
    Grasp,
    Cut,
    Scoop,
    Pound,
    Support,
    Screw,
    Contain,
    Stick,
}

impl Affordance {
    pub const ALL: [Affordance; 8] = [
        Affordance::Grasp,
        Affordance::Cut,
        Affordance::Scoop,
        Affordance::Pound,
        Affordance::Support,
        Affordance::Screw,
        Affordance::Contain,
        Affordance::Stick,
    ];

    /// The names, in [`Affordance::ALL`]'s order: the label order of the models' outputs and
    /// label images (label k = `NAMES[k - 1]`, 0 = background). msgs/vocabulary.yaml holds the
    /// same list for the Python side, and a test checks the two agree.
    pub const NAMES: [&'static str; 8] = [
        "grasp", "cut", "scoop", "pound", "support", "screw", "contain", "stick",
    ];

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == s)
    }

    /// The functional affordance of a tool of the object library, by its type name.
    pub fn of_tool(object_type: &str) -> Option<Self> {
        Some(match object_type {
            "knife" | "scissors" => Affordance::Cut,
            "spoon" | "ladle" => Affordance::Scoop,
            "fork" => Affordance::Stick,
            "hammer" => Affordance::Pound,
            "spatula" | "shovel" | "trowel" => Affordance::Support,
            "screwdriver" => Affordance::Screw,
            "pan" | "cup" => Affordance::Contain,
            _ => return None,
        })
    }
}

impl fmt::Display for Affordance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Task {
    /// Apply a tool's functional part to `target` ("cut cake").
    Use {
        affordance: Affordance,
        /// the verb as written
        verb: String,
        target: String,
        /// "cut the cake with the knife": a tool named by the user
        tool: Option<String>,
    },
    /// Grasp `object` by its functional part and offer the handle to the person.
    Handover { object: String },
}

impl fmt::Display for Task {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Task::Use {
                affordance,
                target,
                tool: Some(t),
                ..
            } => write!(f, "{affordance} {target} with {t}"),
            Task::Use {
                affordance, target, ..
            } => write!(f, "{affordance} {target}"),
            Task::Handover { object } => write!(f, "hand over {object}"),
        }
    }
}

#[derive(Debug, Clone, Error, PartialEq, Eq)]
pub enum TaskError {
    #[error("the task is empty: say what to do, e.g. \"cut cake\"")]
    Empty,
    #[error("the task has characters other than letters, digits, spaces and punctuation: {0:?}")]
    Malformed(String),
    #[error("the task has a control character (U+{code:04X}) at character {at}")]
    ControlCharacter { code: u32, at: usize },
    #[error("the task is {chars} characters long; at most {max} are read")]
    TooLong { chars: usize, max: usize },
    #[error("negated task: {0}")]
    Negated(String),
    #[error("unknown verb {verb:?}: the cell knows {known}")]
    UnknownVerb { verb: String, known: String },
    #[error("{verb:?} needs a target, e.g. {:?}", lexicon::example(verb))]
    MissingTarget { verb: String },
    #[error("ambiguous task: {0}")]
    Ambiguous(String),
    #[error("{tool:?} is not a tool the cell knows (it knows: {})", known_tools().join(", "))]
    UnknownTool { tool: String },
}

/// The object types of the library that are tools, each once.
pub fn known_tools() -> Vec<&'static str> {
    known_types()
        .into_iter()
        .filter(|c| Affordance::of_tool(c).is_some())
        .collect()
}

/// Parses a task string: a use of a tool ("cut the cake", "use the hammer to hit the nail",
/// "pour the beans from the cup into the bowl") or a request for one ("hand me the knife", "can
/// I have the scissors"). The text's surface form is folded first ([`surface`]); a negation, two
/// actions in one, a target never named, an unknown verb and a tool the library lacks are refused
/// with the reason.
pub fn parse_task(text: &str) -> Result<Task, TaskError> {
    let task = parse_words(text)?;
    let tool = match &task {
        Task::Use { tool, .. } => tool.as_deref(),
        Task::Handover { object } => Some(object.as_str()),
    };
    match tool {
        Some(t) if library_class(t).and_then(Affordance::of_tool).is_none() => {
            Err(TaskError::UnknownTool {
                tool: t.to_string(),
            })
        }
        _ => Ok(task),
    }
}

fn parse_words(text: &str) -> Result<Task, TaskError> {
    let mut words = surface::words(text)?;
    if words.is_empty() {
        return Err(TaskError::Empty);
    }
    if let Some(n) = NEGATIONS.iter().find(|n| contains(&words, n)) {
        return Err(TaskError::Negated(format!(
            "{text:?} says {n:?}: the cell does not guess what not to do; say what to do"
        )));
    }
    strip_openings(&mut words);
    strip_closings(&mut words);
    if words.is_empty() {
        return Err(TaskError::Empty);
    }
    if let Some(t) = handover(&words, text)? {
        return Ok(t);
    }
    if let Some(t) = tool_first(&words, text)? {
        return Ok(t);
    }
    use_of(&words, text, None)
}

/// The words after `phrase` when `words` start with it.
fn after<'a>(words: &'a [String], phrase: &str) -> Option<&'a [String]> {
    let p: Vec<&str> = phrase.split(' ').collect();
    (words.len() >= p.len() && words.iter().zip(&p).all(|(w, q)| w == q)).then(|| &words[p.len()..])
}

fn contains(words: &[String], phrase: &str) -> bool {
    (0..words.len()).any(|i| after(&words[i..], phrase).is_some())
}

fn strip_openings(words: &mut Vec<String>) {
    while let Some(n) = OPENINGS
        .iter()
        .find_map(|o| after(words, o).map(|rest| words.len() - rest.len()))
    {
        words.drain(..n);
    }
}

fn strip_closings(words: &mut Vec<String>) {
    while let Some(n) = CLOSINGS.iter().find_map(|c| {
        let k = c.split(' ').count();
        (words.len() >= k && after(&words[words.len() - k..], c).is_some()).then_some(k)
    }) {
        words.truncate(words.len() - n);
    }
}

/// The words before a clause of purpose or benefit ("for me", "for the cake"), which says
/// nothing about what to do.
fn until_for(words: &[String]) -> &[String] {
    match words.iter().skip(1).position(|w| w == "for") {
        Some(i) => &words[..i + 1],
        None => words,
    }
}

/// The words that carry something, fillers taken out.
fn content(words: &[String]) -> Vec<String> {
    words.iter().filter(|w| !is_filler(w)).cloned().collect()
}

/// The tool of the object library that `words` name, if they name one.
fn tool_class(words: &[String]) -> Option<&'static str> {
    library_class(&words.join(" ")).filter(|c| Affordance::of_tool(c).is_some())
}

/// The verb phrase `words` start with, its affordance and its length in words, the longest
/// that fits.
fn verb_at(words: &[String]) -> Option<(&'static str, Affordance, usize)> {
    let forms = verb_form(words.first()?);
    VERBS
        .iter()
        .filter_map(|(v, a)| {
            let n = v.split(' ').count();
            let mut parts = v.split(' ');
            let first = parts.next()?;
            (forms.iter().any(|f| f == first)
                && words.len() >= n
                && words[1..n].iter().zip(parts).all(|(w, p)| w == p))
            .then_some((*v, *a, n))
        })
        .max_by_key(|(_, _, n)| *n)
}

fn tool_verb_at(words: &[String]) -> Option<(&'static str, usize)> {
    TOOL_VERBS
        .iter()
        .filter_map(|v| after(words, v).map(|rest| (*v, words.len() - rest.len())))
        .max_by_key(|(_, n)| *n)
}

/// "hand me the knife", "pass the scissors to me", "can I have the hammer".
fn handover(words: &[String], text: &str) -> Result<Option<Task>, TaskError> {
    let Some((phrase, rest)) = HANDOVER
        .iter()
        .find_map(|p| after(words, p).map(|rest| (*p, rest)))
    else {
        return Ok(None);
    };
    let object = content(until_for(rest));
    if object.is_empty() {
        return Err(TaskError::MissingTarget {
            verb: phrase.to_string(),
        });
    }
    if object == ["hand"] {
        return Err(TaskError::Ambiguous(format!(
            "{text:?} asks for a hand, not a tool: name the tool to hand over"
        )));
    }
    Ok(Some(Task::Handover {
        object: object.join(" "),
    }))
}

/// The tool named before the verb: "use the knife to cut the cake", "take the scissors and cut
/// the cake", "with the hammer, pound the nail", "use the spatula to lift the pancake" (a verb
/// that says what to do only through the tool). `None` when the words do not have that shape.
fn tool_first(words: &[String], text: &str) -> Result<Option<Task>, TaskError> {
    let (lead, to_or_and) = match words[0].as_str() {
        "use" | "take" | "grab" => (1, true),
        "pick" if words.get(1).map(String::as_str) == Some("up") => (2, true),
        "with" | "using" => (1, false),
        _ => return Ok(None),
    };
    for k in lead + 1..words.len() {
        let task = if to_or_and {
            if !matches!(words[k].as_str(), "to" | "and") {
                continue;
            }
            &words[k + 1..]
        } else {
            &words[k..]
        };
        if verb_at(task).is_none() && tool_verb_at(task).is_none() {
            continue;
        }
        // "with the hammer, pound the nail": "hammer" is a verb too, but the tool comes first
        let tool = content(&words[lead..k]);
        if tool.is_empty() {
            continue;
        }
        return use_of(task, text, Some(tool.join(" "))).map(Some);
    }
    Ok(None)
}

/// The parts of what follows a verb: its object, and the phrases "with/using X" (a tool),
/// "from/out of X" (where something comes from) and "into/in/onto/on/to/under X" (where it
/// goes), each with fillers taken out.
#[derive(Default)]
struct Phrases {
    object: Vec<String>,
    with: Option<Vec<String>>,
    from: Vec<String>,
    to: Vec<String>,
}

impl Phrases {
    fn of(words: &[String]) -> Phrases {
        enum Slot {
            Object,
            With,
            From,
            To,
        }
        let mut p = Phrases::default();
        let mut slot = Slot::Object;
        let mut i = 0;
        while i < words.len() {
            let w = words[i].as_str();
            let next = words.get(i + 1).map(String::as_str);
            let new_slot = match w {
                "with" | "using" => Some(Slot::With),
                "from" => Some(Slot::From),
                "out" if next == Some("of") => {
                    i += 1;
                    Some(Slot::From)
                }
                "into" | "in" | "onto" | "on" | "to" | "under" => Some(Slot::To),
                _ => None,
            };
            match new_slot {
                Some(s) => {
                    if matches!(s, Slot::With) {
                        p.with.get_or_insert_with(Vec::new);
                    }
                    slot = s;
                }
                None if !is_filler(w) => match slot {
                    Slot::Object => p.object.push(w.to_string()),
                    Slot::With => p.with.get_or_insert_with(Vec::new).push(w.to_string()),
                    Slot::From => p.from.push(w.to_string()),
                    Slot::To => p.to.push(w.to_string()),
                },
                None => {}
            }
            i += 1;
        }
        p
    }
}

/// A use of a tool: the verb, then what it acts on and with what.
fn use_of(words: &[String], text: &str, named: Option<String>) -> Result<Task, TaskError> {
    let unknown = || TaskError::UnknownVerb {
        verb: words[0].clone(),
        known: known_verbs(),
    };
    let (verb, affordance, n) = match verb_at(words) {
        Some((v, a, n)) => (v, Some(a), n),
        None => tool_verb_at(words)
            .map(|(v, n)| (v, None, n))
            .ok_or_else(unknown)?,
    };
    let rest = until_for(&words[n..]);
    if rest
        .iter()
        .any(|w| matches!(w.as_str(), "and" | "then" | "or" | "also"))
    {
        return Err(TaskError::Ambiguous(format!(
            "{text:?} asks for more than one action or object; send one task at a time"
        )));
    }
    let p = Phrases::of(rest);
    let with = match &p.with {
        Some(w) if w.is_empty() => {
            return Err(TaskError::Ambiguous(format!(
                "{text:?} says \"with\" but names no tool"
            )))
        }
        // "fill the bowl with beans": what goes in, not a tool
        Some(w) if is_contents(&w.join(" ")) => None,
        Some(w) => Some(w.join(" ")),
        None => None,
    };
    let mut tool = match (named, with) {
        (Some(a), Some(b)) if a != b => {
            return Err(TaskError::Ambiguous(format!(
                "{text:?} names two tools, {a:?} and {b:?}"
            )))
        }
        (a, b) => a.or(b),
    };
    let object_tool = tool_class(&p.object);
    let from_tool = tool_class(&p.from);
    let to_tool = tool_class(&p.to);
    // a verb that says what to do only through its tool
    let affordance = match affordance {
        Some(a) => a,
        None => tool
            .as_deref()
            .or(from_tool)
            .and_then(library_class)
            .and_then(Affordance::of_tool)
            .ok_or_else(unknown)?,
    };
    let joined = |w: &[String]| (!w.is_empty()).then(|| w.join(" "));
    let target = match affordance {
        // the target is where the contents go; the container poured from is the tool
        Affordance::Contain => {
            if tool.is_none() {
                tool = from_tool
                    .map(|_| p.from.join(" "))
                    .or(object_tool.map(|_| p.object.join(" ")));
            }
            joined(&p.to).or_else(|| {
                (object_tool.is_none() && !is_contents(&p.object.join(" ")))
                    .then(|| joined(&p.object))
                    .flatten()
            })
        }
        // the target is the container scooped from ("scoop the beans out of the bowl")
        Affordance::Scoop => joined(&p.from).or_else(|| joined(&p.object)),
        _ => {
            if object_tool.is_some() && !p.to.is_empty() && tool.is_none() {
                // "stick the fork into the cake", "slide the spatula under the cookie"
                tool = joined(&p.object);
                joined(&p.to)
            } else if to_tool.is_some() && !p.object.is_empty() && tool.is_none() {
                // "impale the sausage on the fork"
                tool = joined(&p.to);
                joined(&p.object)
            } else {
                // "hammer in the nail": the particle took the object
                joined(&p.object)
                    .or_else(|| joined(&p.to))
                    .or_else(|| joined(&p.from))
            }
        }
    };
    let target = target
        .filter(|t| !PRONOUNS.contains(&t.as_str()))
        .ok_or_else(|| TaskError::MissingTarget {
            verb: verb.to_string(),
        })?;
    // "turn the pancake over" turns it over; "turn the screw" screws
    let affordance =
        if verb == "turn" && !target.split(' ').any(|w| TURNED_BY_SCREWING.contains(&w)) {
            Affordance::Support
        } else {
            affordance
        };
    Ok(Task::Use {
        affordance,
        verb: verb.to_string(),
        target,
        tool,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn use_of(a: Affordance, target: &str) -> impl Fn(&Task) -> bool + '_ {
        move |t| matches!(t, Task::Use { affordance, target: tg, .. } if *affordance == a && tg == target)
    }

    #[test]
    fn verbs_synonyms_articles_and_filler() {
        for (s, a, target) in [
            ("cut cake", Affordance::Cut, "cake"),
            ("Cut the cake.", Affordance::Cut, "cake"),
            ("please slice the loaf", Affordance::Cut, "loaf"),
            ("chop a carrot", Affordance::Cut, "carrot"),
            ("hammer the nail", Affordance::Pound, "nail"),
            ("pound the nail", Affordance::Pound, "nail"),
            ("hit nail", Affordance::Pound, "nail"),
            ("ladle out the soup", Affordance::Scoop, "soup"),
            ("scoop some rice", Affordance::Scoop, "rice"),
            ("could you flip the pancake", Affordance::Support, "pancake"),
            ("tighten the screw", Affordance::Screw, "screw"),
            ("pour water into the bowl", Affordance::Contain, "bowl"),
            ("fill the bowl with beans", Affordance::Contain, "bowl"),
            ("scoop the beans out of the bowl", Affordance::Scoop, "bowl"),
            ("would you mind cutting the cake", Affordance::Cut, "cake"),
            ("hammer in the nail", Affordance::Pound, "nail"),
            ("turn the pancake over", Affordance::Support, "pancake"),
            ("turn the screw clockwise", Affordance::Screw, "screw"),
            ("ＣＵＴ　ＣＡＫＥ", Affordance::Cut, "cake"),
            ("pour the beans into the bowl", Affordance::Contain, "bowl"),
            ("pour into the bowl", Affordance::Contain, "bowl"),
            ("poke the sausage", Affordance::Stick, "sausage"),
            ("cut the birthday cake", Affordance::Cut, "birthday cake"),
        ] {
            let t = parse_task(s).unwrap();
            assert!(use_of(a, target)(&t), "{s:?} -> {t:?}");
        }
        let t = parse_task("cut the cake with the knife").unwrap();
        assert!(
            matches!(t, Task::Use { tool: Some(ref k), .. } if k == "knife"),
            "{t:?}"
        );
    }

    /// The support primitive's phrasings: the tool slid under the target, or the target lifted
    /// with the tool; the verb the runner reads ("flip" asks for another motion) stays as written.
    #[test]
    fn sliding_under_and_lifting_with_a_blade_are_support() {
        for (s, verb, tool) in [
            (
                "slide the spatula under the pancake",
                "slide",
                Some("spatula"),
            ),
            ("slide under the pancake", "slide under", None),
            ("lift the pancake with the spatula", "lift", Some("spatula")),
            (
                "use the spatula to lift the pancake",
                "lift",
                Some("spatula"),
            ),
            (
                "pick up the cookie with the shovel",
                "pick up",
                Some("shovel"),
            ),
            ("flip the pancake", "flip", None),
        ] {
            match parse_task(s) {
                Ok(Task::Use {
                    affordance: Affordance::Support,
                    verb: v,
                    target,
                    tool: t,
                }) => {
                    assert_eq!(v, verb, "{s:?}");
                    assert_eq!(t.as_deref(), tool, "{s:?}");
                    assert!(
                        target == "pancake" || target == "cookie",
                        "{s:?} -> {target}"
                    );
                }
                other => panic!("{s:?} -> {other:?}"),
            }
        }
    }

    fn tool_of(s: &str) -> (Affordance, String, Option<String>) {
        match parse_task(s) {
            Ok(Task::Use {
                affordance,
                target,
                tool,
                ..
            }) => (affordance, target, tool),
            other => panic!("{s:?} -> {other:?}"),
        }
    }

    #[test]
    fn a_tool_named_before_after_or_as_the_object_of_the_verb() {
        let knife = Some("knife".to_string());
        for s in [
            "use the knife to cut the cake",
            "with the knife, cut the cake",
            "take the knife and cut the cake",
            "cut the cake w/ the knife",
        ] {
            assert_eq!(
                tool_of(s),
                (Affordance::Cut, "cake".into(), knife.clone()),
                "{s}"
            );
        }
        assert_eq!(
            tool_of("pour the beans from the cup into the bowl"),
            (Affordance::Contain, "bowl".into(), Some("cup".into()))
        );
        assert_eq!(
            tool_of("stick the fork into the sausage"),
            (Affordance::Stick, "sausage".into(), Some("fork".into()))
        );
        assert_eq!(
            tool_of("impale the sausage on the fork"),
            (Affordance::Stick, "sausage".into(), Some("fork".into()))
        );
        // a verb that says what to do only through its tool
        assert_eq!(
            tool_of("pick up the sausage with the fork"),
            (Affordance::Stick, "sausage".into(), Some("fork".into()))
        );
        assert!(matches!(
            parse_task("pick up the sausage"),
            Err(TaskError::UnknownVerb { .. })
        ));
    }

    #[test]
    fn handover_phrasings() {
        for s in [
            "hand me the scissors",
            "pass the knife",
            "give me a hammer",
            "Could you pass me the spoon?",
            "can I have the knife please",
            "hand the knife to me",
            "I need the scissors",
        ] {
            let t = parse_task(s).unwrap();
            assert!(matches!(t, Task::Handover { .. }), "{s:?} -> {t:?}");
        }
        assert_eq!(
            parse_task("pass the knife").unwrap(),
            Task::Handover {
                object: "knife".into()
            }
        );
    }

    #[test]
    fn bad_tasks_say_why() {
        assert_eq!(parse_task(""), Err(TaskError::Empty));
        assert_eq!(parse_task("   please "), Err(TaskError::Empty));
        assert!(
            matches!(parse_task("juggle the cake"), Err(TaskError::UnknownVerb { ref verb, .. }) if verb == "juggle")
        );
        assert!(matches!(
            parse_task("cut"),
            Err(TaskError::MissingTarget { .. })
        ));
        assert!(matches!(
            parse_task("cut the"),
            Err(TaskError::MissingTarget { .. })
        ));
        assert!(matches!(
            parse_task("hand me"),
            Err(TaskError::MissingTarget { .. })
        ));
        assert!(matches!(
            parse_task("cut and scoop the cake"),
            Err(TaskError::Ambiguous(_))
        ));
        assert!(matches!(
            parse_task("cut cake with"),
            Err(TaskError::Ambiguous(_))
        ));
        assert!(matches!(
            parse_task("cut <cake>; rm -rf"),
            Err(TaskError::Malformed(_))
        ));
        assert_eq!(
            parse_task("cut\u{0}cake"),
            Err(TaskError::ControlCharacter { code: 0, at: 3 })
        );
        assert!(matches!(
            parse_task(&"cut cake ".repeat(30)),
            Err(TaskError::TooLong { max: MAX_CHARS, .. })
        ));
        for s in [
            "don't cut the cake",
            "Do NOT pour the beans",
            "never hammer the nail",
        ] {
            assert!(matches!(parse_task(s), Err(TaskError::Negated(_))), "{s}");
        }
        for s in ["pour the beans", "pound it", "dig with the trowel"] {
            assert!(
                matches!(parse_task(s), Err(TaskError::MissingTarget { .. })),
                "{s}: {:?}",
                parse_task(s)
            );
        }
        assert_eq!(
            parse_task("pour the beans").unwrap_err().to_string(),
            "\"pour\" needs a target, e.g. \"pour the beans into the bowl\""
        );
        for s in [
            "cut the cake or the bread",
            "cut the cake then pound the nail",
            "give me a hand",
            "use the knife to cut the cake with the scissors",
        ] {
            assert!(matches!(parse_task(s), Err(TaskError::Ambiguous(_))), "{s}");
        }
    }

    #[test]
    fn tools_map_to_their_functional_affordance() {
        assert_eq!(Affordance::of_tool("knife"), Some(Affordance::Cut));
        assert_eq!(Affordance::of_tool("trowel"), Some(Affordance::Support));
        assert_eq!(Affordance::of_tool("cake"), None);
        for a in Affordance::ALL {
            assert_eq!(Affordance::from_name(a.name()), Some(a));
        }
    }
}
