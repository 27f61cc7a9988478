//! Task strings as people type them on `/affgrasp/task`: "cut cake", "slice the loaf",
//! "hammer the nail", "ladle out the soup", "hand me the scissors". A task is a use of a tool's
//! functional part on a target, or a handover of a tool.

use std::fmt;

use thiserror::Error;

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

    pub fn name(self) -> &'static str {
        match self {
            Affordance::Grasp => "grasp",
            Affordance::Cut => "cut",
            Affordance::Scoop => "scoop",
            Affordance::Pound => "pound",
            Affordance::Support => "support",
            Affordance::Screw => "screw",
            Affordance::Contain => "contain",
            Affordance::Stick => "stick",
        }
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
    #[error("the task has characters other than letters, digits, spaces, '-', '_' and ',': {0:?}")]
    Malformed(String),
    #[error("unknown verb {verb:?}: the cell knows {known}")]
    UnknownVerb { verb: String, known: String },
    #[error("{verb:?} needs a target, e.g. \"{verb} cake\"")]
    MissingTarget { verb: String },
    #[error("ambiguous task: {0}")]
    Ambiguous(String),
}

/// Verbs (and two-word phrasal verbs) for each affordance.
const VERBS: &[(&str, Affordance)] = &[
    ("cut", Affordance::Cut),
    ("slice", Affordance::Cut),
    ("chop", Affordance::Cut),
    ("carve", Affordance::Cut),
    ("saw", Affordance::Cut),
    ("dice", Affordance::Cut),
    ("trim", Affordance::Cut),
    ("scoop", Affordance::Scoop),
    ("ladle out", Affordance::Scoop),
    ("ladle", Affordance::Scoop),
    ("spoon out", Affordance::Scoop),
    ("dish out", Affordance::Scoop),
    ("serve", Affordance::Scoop),
    ("pound", Affordance::Pound),
    ("hammer", Affordance::Pound),
    ("hit", Affordance::Pound),
    ("strike", Affordance::Pound),
    ("bang", Affordance::Pound),
    ("knock", Affordance::Pound),
    ("tap", Affordance::Pound),
    ("support", Affordance::Support),
    ("flip", Affordance::Support),
    ("turn over", Affordance::Support),
    ("spread", Affordance::Support),
    ("shovel", Affordance::Support),
    ("dig", Affordance::Support),
    ("screw", Affordance::Screw),
    ("unscrew", Affordance::Screw),
    ("tighten", Affordance::Screw),
    ("loosen", Affordance::Screw),
    ("contain", Affordance::Contain),
    ("pour", Affordance::Contain),
    ("fill", Affordance::Contain),
    ("stick", Affordance::Stick),
    ("poke", Affordance::Stick),
    ("pierce", Affordance::Stick),
    ("skewer", Affordance::Stick),
    ("spear", Affordance::Stick),
    ("stab", Affordance::Stick),
    ("prick", Affordance::Stick),
];

/// Phrases that ask for a tool to be handed over, with the object following.
const HANDOVER: &[&str] = &[
    "hand me",
    "hand over",
    "pass me",
    "pass",
    "give me",
    "bring me",
    "hand",
    "give",
];

/// Words that carry nothing for the cell.
const FILLER: &[&str] = &[
    "the", "a", "an", "some", "this", "that", "please", "can", "could", "would", "will", "you",
    "kindly", "now", "robot", "to", "up", "of", "me", "my", "over", "out",
];

fn is_filler(w: &str) -> bool {
    FILLER.contains(&w)
}

fn known_verbs() -> String {
    let mut v: Vec<&str> = VERBS.iter().map(|(w, _)| *w).collect();
    v.extend(["hand me", "pass", "give me"]);
    v.join(", ")
}

/// Parses a task string.
pub fn parse_task(text: &str) -> Result<Task, TaskError> {
    let lower = text.trim().to_lowercase();
    if lower.is_empty() {
        return Err(TaskError::Empty);
    }
    let cleaned: String = lower.trim_end_matches(['.', '!', '?']).to_string();
    if !cleaned
        .chars()
        .all(|c| c.is_alphanumeric() || c == ' ' || c == '-' || c == '_' || c == ',' || c == '\'')
    {
        return Err(TaskError::Malformed(text.to_string()));
    }
    let words: Vec<&str> = cleaned
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|w| !w.is_empty())
        .collect();
    // Leading politeness ("please", "can you", "could you please") goes first.
    let mut start = 0;
    while start < words.len()
        && matches!(
            words[start],
            "please" | "can" | "could" | "would" | "will" | "you" | "kindly" | "robot"
        )
    {
        start += 1;
    }
    let words = &words[start..];
    if words.is_empty() {
        return Err(TaskError::Empty);
    }
    let joined = words.join(" ");
    for phrase in HANDOVER {
        if let Some(rest) = joined.strip_prefix(phrase) {
            if rest.is_empty() || rest.starts_with(' ') {
                let object: Vec<&str> = rest
                    .split(' ')
                    .filter(|w| !w.is_empty() && !is_filler(w))
                    .collect();
                if object.is_empty() {
                    return Err(TaskError::MissingTarget {
                        verb: phrase.to_string(),
                    });
                }
                return Ok(Task::Handover {
                    object: object.join(" "),
                });
            }
        }
    }
    // The verb: the longest known phrase at the start.
    let (verb, affordance, rest) = VERBS
        .iter()
        .filter_map(|(v, a)| {
            joined
                .strip_prefix(v)
                .filter(|r| r.is_empty() || r.starts_with(' '))
                .map(|r| (*v, *a, r.trim()))
        })
        .max_by_key(|(v, _, _)| v.len())
        .ok_or_else(|| TaskError::UnknownVerb {
            verb: words[0].to_string(),
            known: known_verbs(),
        })?;
    // "<target> with/using <tool>"
    let rest: Vec<&str> = rest.split(' ').filter(|w| !w.is_empty()).collect();
    let split = rest.iter().position(|w| matches!(*w, "with" | "using"));
    let (target_words, tool_words) = match split {
        Some(i) => (&rest[..i], Some(&rest[i + 1..])),
        None => (&rest[..], None),
    };
    // "pour the beans into the bowl": what goes in is carried by the tool; the target is where
    // it goes
    let target_words = match target_words
        .iter()
        .rposition(|w| matches!(*w, "into" | "onto"))
    {
        Some(i) => &target_words[i + 1..],
        None => target_words,
    };
    let content = |ws: &[&str]| -> Vec<String> {
        ws.iter()
            .filter(|w| !is_filler(w))
            .map(|w| w.to_string())
            .collect()
    };
    let target = content(target_words);
    if target
        .iter()
        .any(|w| VERBS.iter().any(|(v, a)| v == w && *a != affordance) || w == "and")
    {
        return Err(TaskError::Ambiguous(format!(
            "{text:?} asks for more than one action; send one task at a time"
        )));
    }
    if target.is_empty() {
        return Err(TaskError::MissingTarget {
            verb: verb.to_string(),
        });
    }
    let tool = tool_words
        .map(content)
        .filter(|t| !t.is_empty())
        .map(|t| t.join(" "));
    if tool_words.is_some() && tool.is_none() {
        return Err(TaskError::Ambiguous(format!(
            "{text:?} says \"with\" but names no tool"
        )));
    }
    Ok(Task::Use {
        affordance,
        verb: verb.to_string(),
        target: target.join(" "),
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
            ("pour water", Affordance::Contain, "water"),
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

    #[test]
    fn handover_phrasings() {
        for s in [
            "hand me the scissors",
            "pass the knife",
            "give me a hammer",
            "Could you pass me the spoon?",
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
        assert!(matches!(
            parse_task("cut\u{0}cake"),
            Err(TaskError::Malformed(_))
        ));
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
