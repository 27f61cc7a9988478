//! The surface form of a task string: the text as typed, made into lower-case words. Unicode
//! compatibility forms are folded (NFKC: full-width "ＣＵＴ" is "cut", "…" is "..."), curly quotes
//! and apostrophes are straightened, and punctuation separates words. Control characters, text
//! longer than [`MAX_CHARS`] and characters that no task needs (`<`, `$`, `;`...) are refused.

use unicode_normalization::UnicodeNormalization;

use super::TaskError;

/// The longest task string read, in characters.
pub const MAX_CHARS: usize = 200;

/// The words of `text`, lower case, with punctuation and quotes taken off; apostrophes inside a
/// word stay ("don't").
pub(super) fn words(text: &str) -> Result<Vec<String>, TaskError> {
    let chars = text.chars().count();
    if chars > MAX_CHARS {
        return Err(TaskError::TooLong {
            chars,
            max: MAX_CHARS,
        });
    }
    if let Some((at, c)) = text
        .chars()
        .enumerate()
        .find(|(_, c)| c.is_control() && !matches!(c, '\t' | '\n' | '\r'))
    {
        return Err(TaskError::ControlCharacter {
            code: u32::from(c),
            at,
        });
    }
    let folded: String = text.nfkc().collect::<String>().to_lowercase();
    let mut cleaned = String::with_capacity(folded.len());
    for c in folded.chars() {
        match c {
            '\u{2018}' | '\u{2019}' | '\u{201B}' | '`' | '\u{00B4}' => cleaned.push('\''),
            '"' | '\u{201C}' | '\u{201D}' | '\u{201E}' | '\u{00AB}' | '\u{00BB}' => {
                cleaned.push(' ')
            }
            c if c.is_alphanumeric() || c == '_' || c == '\'' || c.is_whitespace() => {
                cleaned.push(c)
            }
            ',' | '.' | '!' | '?' | ':' | '-' | '(' | ')' => cleaned.push(' '),
            // "w/ the knife"
            '/' => cleaned.push_str(" / "),
            _ => return Err(TaskError::Malformed(text.to_string())),
        }
    }
    let mut out = Vec::new();
    let tokens: Vec<&str> = cleaned.split_whitespace().collect();
    for (i, w) in tokens.iter().enumerate() {
        if *w == "/" {
            if i > 0 && tokens[i - 1] == "w" {
                out.pop();
                out.push("with".to_string());
            }
            continue;
        }
        let w = w.trim_matches('\'');
        if !w.is_empty() {
            out.push(w.to_string());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn w(s: &str) -> Vec<String> {
        words(s).unwrap()
    }

    #[test]
    fn compatibility_forms_quotes_and_punctuation_are_folded() {
        assert_eq!(w("ＣＵＴ　ＣＡＫＥ"), ["cut", "cake"]);
        assert_eq!(w("“Cut the cake…”"), ["cut", "the", "cake"]);
        assert_eq!(w("'slice the bread'"), ["slice", "the", "bread"]);
        assert_eq!(w("Don’t cut-the-cake!"), ["don't", "cut", "the", "cake"]);
        assert_eq!(
            w("cut the cake w/ the knife"),
            ["cut", "the", "cake", "with", "the", "knife"]
        );
        assert_eq!(w("  cut\tcake\n"), ["cut", "cake"]);
        assert_eq!(w("?!? ..."), Vec::<String>::new());
    }

    #[test]
    fn control_characters_long_text_and_odd_characters_are_refused() {
        assert_eq!(
            words("cut\u{7}cake"),
            Err(TaskError::ControlCharacter { code: 7, at: 3 })
        );
        assert_eq!(
            words("cut the cake\u{1b}[31m"),
            Err(TaskError::ControlCharacter { code: 27, at: 12 })
        );
        let long = "cut the cake ".repeat(16);
        assert_eq!(
            words(&long),
            Err(TaskError::TooLong {
                chars: long.chars().count(),
                max: MAX_CHARS
            })
        );
        assert!(words(&"a".repeat(MAX_CHARS)).is_ok());
        assert!(matches!(words("cut <cake>"), Err(TaskError::Malformed(_))));
        assert!(matches!(
            words("cut cake; rm -rf"),
            Err(TaskError::Malformed(_))
        ));
    }
}
