//! The vocabulary of the paper's release as the pipeline reads it: the affordances and the
//! object -> affordance relation (affgrasp_core's, the cell's one vocabulary), and the narration
//! verbs that mean "take" and "use for affordance X".

use affgrasp_core::task::Affordance;

/// Affordance classes in label order: label k = `AFFORDANCES[k - 1]`, 0 = background.
pub const AFFORDANCES: [&str; 8] = Affordance::NAMES;

/// Verbs of hand-object interaction clips (EPIC-KITCHENS-100 verb words).
pub const TAKE_VERBS: [&str; 6] = ["take", "hold", "grab", "pick-up", "pick", "get"];

/// Verbs of tool-object interaction clips, per functional affordance.
pub const USE_VERBS: [(&str, &[&str]); 7] = [
    ("cut", &["cut", "slice", "chop", "trim", "dice"]),
    ("scoop", &["scoop", "spoon", "serve", "stir"]),
    ("stick", &["stick", "pierce", "stab", "poke"]),
    ("pound", &["hammer", "pound", "hit", "smash", "crush"]),
    ("support", &["lift", "flip", "scrape", "spread", "turn"]),
    ("screw", &["screw", "unscrew", "tighten", "loosen"]),
    ("contain", &["pour", "fill"]),
];

/// The functional affordance of an object noun (EPIC nouns may carry a `:` qualifier, as in
/// "knife:butter": the part before it is the object).
pub fn object_affordance(noun: &str) -> Option<&'static str> {
    let base = noun.split(':').next().unwrap_or(noun).trim();
    Affordance::of_tool(base).map(Affordance::name)
}

pub fn is_take_verb(verb: &str) -> bool {
    TAKE_VERBS.contains(&verb.trim())
}

pub fn is_use_verb(affordance: &str, verb: &str) -> bool {
    USE_VERBS
        .iter()
        .find(|(a, _)| *a == affordance)
        .is_some_and(|(_, vs)| vs.contains(&verb.trim()))
}

/// Label value of an affordance (1-based; 0 = background).
pub fn label_of(affordance: &str) -> Option<u8> {
    AFFORDANCES
        .iter()
        .position(|a| *a == affordance)
        .map(|i| i as u8 + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relations() {
        assert_eq!(object_affordance("knife"), Some("cut"));
        assert_eq!(object_affordance("knife:butter"), Some("cut"));
        assert_eq!(object_affordance("plate"), None);
        assert!(is_take_verb("take") && !is_take_verb("cut"));
        assert!(is_use_verb("pound", "hammer") && !is_use_verb("cut", "hammer"));
        assert_eq!(label_of("grasp"), Some(1));
        assert_eq!(label_of("stick"), Some(8));
    }
}
