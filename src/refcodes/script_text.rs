//! Text that the exporters write into generated scripts from anything the
//! user chose (file paths, names, descriptions). Names are already limited
//! to inert characters by the scenario's validation (`scenario::names`);
//! these helpers are the second wall, for every string whatever its source,
//! so that no value can end a comment or a literal and become code:
//! LIGGGHTS runs every line that is not a comment, and Python runs
//! whatever follows a closed string.

/// `text` as the body of a one-line comment (LIGGGHTS `#`, Python `#`, an
/// STL `solid` name, a LIGGGHTS data file's title): printable ASCII is kept,
/// every other character (newlines, carriage returns, other controls,
/// non-ASCII) becomes `?`.
pub fn comment(text: &str) -> String {
    text.chars()
        .map(|c| if (' '..='~').contains(&c) { c } else { '?' })
        .collect()
}

/// `text` as a Python string literal, in double quotes, made of printable
/// ASCII only: `\` and `"` are escaped, every other character is written
/// as a `\x`, `\u` or `\U` escape, so the literal reads back as `text`.
pub fn python_str(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 2);
    out.push('"');
    for c in text.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '"' => out.push_str("\\\""),
            ' '..='~' => out.push(c),
            c if (c as u32) < 0x100 => out.push_str(&format!("\\x{:02x}", c as u32)),
            c if (c as u32) < 0x10000 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push_str(&format!("\\U{:08x}", c as u32)),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOSTILE: [&str; 6] = [
        "x\nshell touch PWNED",
        "x\r\nimport os; os.system('touch PWNED')",
        "\"; import os #",
        "a\\\"b",
        "line\u{2028}sep\u{85}",
        "é\u{1F600}\0",
    ];

    #[test]
    fn a_comment_is_one_line_of_printable_ascii() {
        for text in HOSTILE {
            let c = comment(text);
            assert!(c.chars().all(|c| (' '..='~').contains(&c)), "{c:?}");
        }
        assert_eq!(comment("a/b c.toml"), "a/b c.toml");
    }

    #[test]
    fn a_python_literal_is_printable_ascii_and_decodes_to_the_text() {
        for text in HOSTILE {
            let literal = python_str(text);
            assert!(
                literal.chars().all(|c| (' '..='~').contains(&c)),
                "{literal:?}"
            );
            // Decode the literal as Python would (the escapes written above).
            let inner = &literal[1..literal.len() - 1];
            let mut decoded = String::new();
            let mut chars = inner.chars();
            while let Some(c) = chars.next() {
                if c != '\\' {
                    assert_ne!(c, '"', "an unescaped quote in {literal}");
                    decoded.push(c);
                    continue;
                }
                let digits = match chars.next().unwrap() {
                    'x' => 2,
                    'u' => 4,
                    'U' => 8,
                    other => {
                        decoded.push(other);
                        continue;
                    }
                };
                let hex: String = (0..digits).map(|_| chars.next().unwrap()).collect();
                decoded.push(char::from_u32(u32::from_str_radix(&hex, 16).unwrap()).unwrap());
            }
            assert_eq!(decoded, text);
        }
    }
}
