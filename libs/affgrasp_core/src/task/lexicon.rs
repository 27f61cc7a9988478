//! The words the task parser knows: verbs per affordance, requests for a tool, politeness and
//! other words that carry nothing for the cell.

use super::Affordance;

/// Verbs (and phrasal verbs) for each affordance. "turn" is a screw's unless its target is not
/// one ("turn the pancake over").
pub(super) const VERBS: &[(&str, Affordance)] = &[
    ("cut", Affordance::Cut),
    ("slice", Affordance::Cut),
    ("chop", Affordance::Cut),
    ("carve", Affordance::Cut),
    ("saw", Affordance::Cut),
    ("dice", Affordance::Cut),
    ("trim", Affordance::Cut),
    ("snip", Affordance::Cut),
    ("halve", Affordance::Cut),
    ("scoop", Affordance::Scoop),
    ("ladle out", Affordance::Scoop),
    ("ladle", Affordance::Scoop),
    ("spoon out", Affordance::Scoop),
    ("spoon", Affordance::Scoop),
    ("dish out", Affordance::Scoop),
    ("serve", Affordance::Scoop),
    ("pound", Affordance::Pound),
    ("hammer", Affordance::Pound),
    ("hit", Affordance::Pound),
    ("strike", Affordance::Pound),
    ("bang", Affordance::Pound),
    ("knock", Affordance::Pound),
    ("tap", Affordance::Pound),
    ("drive", Affordance::Pound),
    ("nail", Affordance::Pound),
    ("smash", Affordance::Pound),
    ("whack", Affordance::Pound),
    ("bash", Affordance::Pound),
    ("support", Affordance::Support),
    ("flip", Affordance::Support),
    ("turn over", Affordance::Support),
    ("spread", Affordance::Support),
    ("shovel", Affordance::Support),
    ("dig", Affordance::Support),
    ("slide under", Affordance::Support),
    ("slide", Affordance::Support),
    ("screw", Affordance::Screw),
    ("unscrew", Affordance::Screw),
    ("tighten", Affordance::Screw),
    ("loosen", Affordance::Screw),
    ("turn", Affordance::Screw),
    ("contain", Affordance::Contain),
    ("pour", Affordance::Contain),
    ("fill", Affordance::Contain),
    ("tip", Affordance::Contain),
    ("empty", Affordance::Contain),
    ("transfer", Affordance::Contain),
    ("stick", Affordance::Stick),
    ("poke", Affordance::Stick),
    ("pierce", Affordance::Stick),
    ("skewer", Affordance::Stick),
    ("spear", Affordance::Stick),
    ("stab", Affordance::Stick),
    ("prick", Affordance::Stick),
    ("spike", Affordance::Stick),
    ("impale", Affordance::Stick),
    ("fork", Affordance::Stick),
];

/// Verbs that say what to do only through the tool named with them: "pick up the sausage with
/// the fork" is the fork's affordance, "put the beans from the cup in the bowl" the cup's.
pub(super) const TOOL_VERBS: &[&str] = &["pick up", "lift", "get", "take", "put", "grab"];

/// Targets that "turn" turns with a screwdriver; "turn" on anything else turns it over.
pub(super) const TURNED_BY_SCREWING: &[&str] = &["screw", "screws", "bolt", "bolts", "nut"];

/// Requests for a tool to be handed over, with the object following, longest first.
pub(super) const HANDOVER: &[&str] = &[
    "could i have",
    "can i have",
    "may i have",
    "hand me",
    "hand over",
    "pass me",
    "give me",
    "bring me",
    "get me",
    "fetch me",
    "i need",
    "i want",
    "i'd like",
    "hand",
    "pass",
    "give",
    "bring",
    "fetch",
];

/// Openings that ask politely or set the scene, taken off the front, longest first.
pub(super) const OPENINGS: &[&str] = &[
    "i would like you to",
    "i'd like you to",
    "i want you to",
    "i need you to",
    "would you mind",
    "go ahead and",
    "could you",
    "can you",
    "would you",
    "will you",
    "could u",
    "can u",
    "please",
    "pls",
    "plz",
    "kindly",
    "now",
    "just",
    "robot",
    "hey",
    "hi",
    "ok",
    "okay",
    "you",
    "carefully",
    "gently",
    "quickly",
];

/// Closings taken off the end.
pub(super) const CLOSINGS: &[&str] = &["thank you", "thanks", "please", "pls", "plz", "now"];

/// Words that say no: a task with one of them is refused rather than guessed at.
pub(super) const NEGATIONS: &[&str] = &["don't", "dont", "do not", "not", "never", "no"];

/// Words that carry nothing for the cell.
pub(super) const FILLER: &[&str] = &[
    "the",
    "a",
    "an",
    "some",
    "this",
    "that",
    "these",
    "those",
    "please",
    "can",
    "could",
    "would",
    "will",
    "you",
    "kindly",
    "now",
    "robot",
    "to",
    "up",
    "of",
    "me",
    "my",
    "over",
    "out",
    "off",
    "down",
    "in",
    "carefully",
    "gently",
    "quickly",
    "slowly",
    "just",
    "clockwise",
    "anticlockwise",
    "counterclockwise",
    "counter",
    "thanks",
];

/// A target that points back at something never said.
pub(super) const PRONOUNS: &[&str] = &["it", "them", "this", "that", "one"];

pub(super) fn is_filler(w: &str) -> bool {
    FILLER.contains(&w)
}

/// The verbs the parser knows, for an error message.
pub(super) fn known_verbs() -> String {
    let mut v: Vec<&str> = VERBS.iter().map(|(w, _)| *w).collect();
    v.extend(["hand me", "pass", "give me"]);
    v.join(", ")
}

/// A task with `verb` and a target, for an error message.
pub(super) fn example(verb: &str) -> String {
    let contain = VERBS
        .iter()
        .any(|(v, a)| *v == verb && *a == Affordance::Contain);
    if contain {
        format!("{verb} the beans into the bowl")
    } else if HANDOVER.contains(&verb) {
        format!("{verb} the knife")
    } else {
        format!("{verb} the cake")
    }
}

/// `word` as the verb of a phrase: a verb's base form, or its "-ing" form ("cutting",
/// "slicing").
pub(super) fn verb_form(word: &str) -> Vec<String> {
    let mut forms = vec![word.to_string()];
    if let Some(stem) = word.strip_suffix("ing").filter(|s| s.len() >= 2) {
        forms.push(stem.to_string());
        forms.push(format!("{stem}e"));
        let b = stem.as_bytes();
        if b.len() >= 2 && b[b.len() - 1] == b[b.len() - 2] {
            forms.push(stem[..stem.len() - 1].to_string());
        }
    }
    forms
}
