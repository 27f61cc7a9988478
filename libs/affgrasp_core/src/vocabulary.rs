//! Words for the object library's types: the class a task's word or phrase names ("the nail" ->
//! `board_with_nail`, "bread" -> `loaf`, "shears" -> `scissors`), for the detector matching a
//! task's target and the task runner matching a named tool to detections.

/// Words (and phrases, joined by `_`) a task may use for an object type of the library.
const SYNONYMS: &[(&str, &str)] = &[
    // targets
    ("cake", "cake"),
    ("birthday_cake", "cake"),
    ("gateau", "cake"),
    ("bowl", "bowl"),
    ("soup", "bowl"),
    ("soup_bowl", "bowl"),
    ("cereal", "bowl"),
    // what a bowl holds: "scoop the beans" scoops from the bowl they are in
    ("bean", "bowl"),
    ("rice", "bowl"),
    ("sugar", "bowl"),
    ("flour", "bowl"),
    ("pea", "bowl"),
    ("lentil", "bowl"),
    ("board_with_nail", "board_with_nail"),
    ("board_with_a_nail", "board_with_nail"),
    ("nail", "board_with_nail"),
    ("board", "board_with_nail"),
    ("plank", "board_with_nail"),
    ("loaf", "loaf"),
    ("loaves", "loaf"),
    ("bread", "loaf"),
    ("loaf_of_bread", "loaf"),
    ("baguette", "loaf"),
    ("pancake", "pancake"),
    ("crepe", "pancake"),
    ("flapjack", "pancake"),
    ("cookie", "pancake"),
    ("biscuit", "pancake"),
    // tools
    ("knife", "knife"),
    ("knives", "knife"),
    ("kitchen_knife", "knife"),
    ("fork", "fork"),
    ("spoon", "spoon"),
    ("teaspoon", "spoon"),
    ("ladle", "ladle"),
    ("spatula", "spatula"),
    ("turner", "spatula"),
    ("shovel", "shovel"),
    ("spade", "shovel"),
    ("trowel", "trowel"),
    ("garden_trowel", "trowel"),
    ("screwdriver", "screwdriver"),
    ("hammer", "hammer"),
    ("mallet", "hammer"),
    ("scissors", "scissors"),
    ("shears", "scissors"),
    ("pan", "pan"),
    ("frying_pan", "pan"),
    ("skillet", "pan"),
    ("cup", "cup"),
    ("mug", "cup"),
    // the person of a handover
    ("hand", "hand"),
    ("person", "hand"),
    // distractors
    ("block", "block"),
    ("cube", "block"),
    ("ball", "ball"),
    ("bottle", "bottle"),
    ("box", "box"),
    ("carton", "box"),
];

/// Every word and phrase (words joined by `_`) the vocabulary knows, with its object type.
pub fn synonyms() -> &'static [(&'static str, &'static str)] {
    SYNONYMS
}

/// What a container holds rather than what it is: a task's "the beans" names the bowl they lie
/// in as a target to scoop from, never a tool or a place to pour into.
const CONTENTS: &[&str] = &[
    "bean", "beans", "rice", "soup", "cereal", "sugar", "flour", "water", "pea", "peas", "lentil",
    "lentils", "contents", "it", "them",
];

/// Whether every word of `phrase` (a task's words, fillers taken out) names contents
/// ("beans", "some rice").
pub fn is_contents(phrase: &str) -> bool {
    let words = normalise_words(phrase);
    !words.is_empty()
        && words
            .iter()
            .all(|w| CONTENTS.contains(&w.as_str()) || STOP_WORDS.contains(&w.as_str()))
}

const STOP_WORDS: &[&str] = &["the", "a", "an", "me", "my", "please", "this", "that"];

pub fn normalise_words(text: &str) -> Vec<String> {
    text.to_lowercase()
        .split(|c: char| !c.is_alphanumeric() && c != '_')
        .filter(|w| !w.is_empty())
        .map(String::from)
        .collect()
}

fn lookup(key: &str, classes: &[String]) -> Option<String> {
    let hit = |k: &str| -> Option<String> {
        if classes.iter().any(|c| c == k) {
            return Some(k.to_string());
        }
        SYNONYMS
            .iter()
            .find(|(w, _)| *w == k)
            .map(|(_, c)| (*c).to_string())
            .filter(|c| classes.iter().any(|x| x == c))
    };
    hit(key).or_else(|| {
        // plurals: "nails", "bowls", "boxes"
        key.strip_suffix("es")
            .and_then(&hit)
            .or_else(|| key.strip_suffix('s').and_then(&hit))
    })
}

/// The class a task's target word or phrase names ("the cake", "nail", "a loaf of bread", "hand me
/// the knife"), among `classes`; `None` when no word of it names one.
///
/// The whole phrase is tried first (words joined by `_`: "board with nail"), then every run of
/// consecutive words, longest first and the last words first (the head noun of an English noun
/// phrase comes last), each as a class name, a synonym or a plural of one.
pub fn resolve_class(target: &str, classes: &[String]) -> Option<String> {
    let words: Vec<String> = normalise_words(target)
        .into_iter()
        .filter(|w| !STOP_WORDS.contains(&w.as_str()))
        .collect();
    for len in (1..=words.len()).rev() {
        for start in (0..=words.len() - len).rev() {
            if let Some(c) = lookup(&words[start..start + len].join("_"), classes) {
                return Some(c);
            }
        }
    }
    None
}

/// Every object type a word of the vocabulary names, each once.
pub fn known_types() -> Vec<&'static str> {
    let mut out: Vec<&'static str> = Vec::new();
    for (_, c) in SYNONYMS {
        if !out.contains(c) {
            out.push(c);
        }
    }
    out
}

/// The object type of the library a word or phrase names, by [`resolve_class`] over every type
/// the vocabulary knows ("the shears": `scissors`).
pub fn library_class(text: &str) -> Option<&'static str> {
    let types: Vec<String> = SYNONYMS.iter().map(|(_, c)| (*c).to_string()).collect();
    let class = resolve_class(text, &types)?;
    SYNONYMS.iter().map(|(_, c)| *c).find(|c| *c == class)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn classes() -> Vec<String> {
        [
            "knife",
            "fork",
            "spoon",
            "ladle",
            "spatula",
            "shovel",
            "trowel",
            "screwdriver",
            "hammer",
            "scissors",
            "pan",
            "cup",
            "cake",
            "bowl",
            "board_with_nail",
            "loaf",
            "pancake",
            "block",
            "ball",
            "bottle",
            "box",
        ]
        .map(String::from)
        .to_vec()
    }

    #[test]
    fn target_words_resolve_to_classes() {
        let c = classes();
        for (word, class) in [
            ("cake", "cake"),
            ("the cake", "cake"),
            ("nail", "board_with_nail"),
            ("the nail", "board_with_nail"),
            ("board with nail", "board_with_nail"),
            ("board_with_nail", "board_with_nail"),
            ("bread", "loaf"),
            ("a loaf of bread", "loaf"),
            ("soup", "bowl"),
            ("Hand me the knife!", "knife"),
            ("knives", "knife"),
            ("hammers", "hammer"),
            ("boxes", "box"),
            ("frying pan", "pan"),
            ("mug", "cup"),
            ("pancake", "pancake"),
            ("the pancakes", "pancake"),
            ("a cookie", "pancake"),
        ] {
            assert_eq!(resolve_class(word, &c).as_deref(), Some(class), "{word}");
        }
        for word in ["", "the", "unicorn", "giraffe please"] {
            assert_eq!(resolve_class(word, &c), None, "{word}");
        }
        assert_eq!(library_class("the shears"), Some("scissors"));
        assert_eq!(library_class("a kitchen knife"), Some("knife"));
        assert_eq!(library_class("lightsaber"), None);
        // a synonym whose class the model lacks gives nothing
        assert_eq!(resolve_class("bread", &["cake".to_string()]), None);
    }
}
