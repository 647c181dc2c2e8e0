//! The rule for the strings of a scenario that reach generated files.
//!
//! A scenario's name, its material names and its wall names are written
//! into LIGGGHTS input scripts, YADE Python scripts, STL meshes and run
//! metadata. None of those formats has one quoting rule that is safe
//! everywhere (a LIGGGHTS input line has no quotes at all; a newline ends
//! a comment and starts a command), so a name is restricted to characters
//! that mean nothing in any of them. Free text (the description) may say
//! anything on one line; the exporters write it only through
//! `refcodes::script_text`, which keeps it inert.

/// Longest name accepted (names become parts of file and fix names).
pub const MAX_NAME_CHARS: usize = 64;

/// Why `value` is not a valid name, or `None` if it is one: 1 to
/// `MAX_NAME_CHARS` characters, each an ASCII letter, digit, `-`, `_` or
/// `.`, the first a letter, digit or `_` (a leading `-` reads as an option
/// on a command line, a leading `.` as a hidden file).
pub fn name_problem(value: &str) -> Option<String> {
    if value.is_empty() {
        return Some("is empty".into());
    }
    if value.chars().count() > MAX_NAME_CHARS {
        return Some(format!(
            "has {} characters, more than {MAX_NAME_CHARS}",
            value.chars().count()
        ));
    }
    if let Some(bad) = value
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')))
    {
        return Some(format!("holds the character {bad:?}"));
    }
    if value.starts_with(['-', '.']) {
        return Some("starts with `-` or `.`".into());
    }
    None
}

/// The fix shown with a refused name.
pub const NAME_FIX: &str =
    "use only letters, digits, `-`, `_` and `.` (at most 64, starting with a letter, digit or `_`)";

/// Why `text` cannot be one line of free text, or `None`: control
/// characters (newlines, tabs, escapes, NUL) and Unicode line and paragraph
/// separators are refused.
pub fn free_text_problem(text: &str) -> Option<String> {
    text.chars()
        .find(|&c| c.is_control() || matches!(c, '\u{2028}' | '\u{2029}'))
        .map(|c| format!("holds the control character {c:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_of_the_reference_cases_pass_and_hostile_ones_do_not() {
        for ok in ["hopper-poly", "standard", "gate", "glass_2.5mm", "_x", "A1"] {
            assert_eq!(name_problem(ok), None, "{ok}");
        }
        for bad in [
            "",
            "x\nshell touch FILE",
            "x\rrun 1",
            "a b",
            "x;y",
            "\"quoted\"",
            "$(touch x)",
            "`id`",
            "-option",
            ".hidden",
            "café",
            "x\u{2028}y",
            "tab\there",
            "nul\0",
            &"a".repeat(65),
        ] {
            assert!(name_problem(bad).is_some(), "{bad:?}");
        }
        assert_eq!(name_problem(&"a".repeat(64)), None);
    }

    #[test]
    fn free_text_is_one_line_of_anything_printable() {
        assert_eq!(
            free_text_problem("2000 spheres, φ ≈ 0.6 \"quoted\" $x"),
            None
        );
        for bad in [
            "a\nb",
            "a\rb",
            "a\tb",
            "a\u{1b}[31m",
            "a\u{2028}b",
            "a\u{85}b",
        ] {
            assert!(free_text_problem(bad).is_some(), "{bad:?}");
        }
    }
}
