//! Bounded fuzzing of the input parsers (proptest): mutated scenario TOML,
//! sphere CSV, reference series and thresholds never panic — every input is
//! either accepted or refused with an error. Seeds are the stored reference
//! files; mutations delete, insert and overwrite bytes with the characters
//! that matter to the formats (digits, signs, exponents, brackets, quotes,
//! separators, NaN/inf spellings). 1000 cases per parser by default (about a
//! second in all); set PROPTEST_CASES for a longer run.

mod common;

use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence};

const FRAGMENTS: &[&str] = &[
    "0",
    "1",
    "9",
    "-",
    "+",
    ".",
    "e",
    "e308",
    "e-320",
    "nan",
    "inf",
    "-inf",
    "=",
    "[",
    "]",
    "{",
    "}",
    "\"",
    ",",
    "\n",
    "#",
    " ",
    "[[walls]]",
    "kind = ",
    "1e999",
    "0x10",
    "\u{0}",
    "é",
    "99999999999999999999",
];

#[derive(Debug, Clone)]
enum Mutation {
    Delete { at: usize, len: usize },
    Insert { at: usize, fragment: usize },
    Overwrite { at: usize, fragment: usize },
}

fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    let one = prop_oneof![
        (any::<usize>(), 1..40usize).prop_map(|(at, len)| Mutation::Delete { at, len }),
        (any::<usize>(), 0..FRAGMENTS.len())
            .prop_map(|(at, f)| Mutation::Insert { at, fragment: f }),
        (any::<usize>(), 0..FRAGMENTS.len())
            .prop_map(|(at, f)| Mutation::Overwrite { at, fragment: f }),
    ];
    prop::collection::vec(one, 1..6)
}

/// Applies the mutations at char boundaries (positions taken modulo the
/// length), so the result stays UTF-8.
fn mutate(seed: &str, mutations: &[Mutation]) -> String {
    let mut chars: Vec<char> = seed.chars().collect();
    for m in mutations {
        let n = chars.len().max(1);
        match *m {
            Mutation::Delete { at, len } => {
                let start = at % n;
                let end = (start + len).min(chars.len());
                chars.drain(start.min(chars.len())..end);
            }
            Mutation::Insert { at, fragment } => {
                let at = (at % n).min(chars.len());
                for (k, c) in FRAGMENTS[fragment].chars().enumerate() {
                    chars.insert(at + k, c);
                }
            }
            Mutation::Overwrite { at, fragment } => {
                let at = at % n;
                for (k, c) in FRAGMENTS[fragment].chars().enumerate() {
                    if let Some(slot) = chars.get_mut(at + k) {
                        *slot = c;
                    }
                }
            }
        }
    }
    chars.into_iter().collect()
}

fn config() -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000);
    Config {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Off)),
        ..Config::default()
    }
}

fn seed(path: &str) -> String {
    std::fs::read_to_string(common::repo().join(path)).unwrap()
}

/// A scenario folder with a (mutated) scenario.toml beside the seed's
/// sphere file.
fn load_scenario(dir: &Path, text: &str) {
    std::fs::write(dir.join("scenario.toml"), text).unwrap();
    let _ = talus::scenario::Scenario::load(&dir.join("scenario.toml"), Default::default());
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn mutated_scenarios_never_panic(m in mutations(), which in 0..3usize) {
        let case = ["collision-pair", "energy-elastic", "hopper-poly"][which];
        let dir = tempfile::tempdir().unwrap();
        for entry in std::fs::read_dir(common::repo().join("reference").join(case)).unwrap() {
            let entry = entry.unwrap();
            if entry.file_type().unwrap().is_file() {
                std::fs::copy(entry.path(), dir.path().join(entry.file_name())).unwrap();
            }
        }
        let text = mutate(&seed(&format!("reference/{case}/scenario.toml")), &m);
        load_scenario(dir.path(), &text);
    }

    #[test]
    fn mutated_sphere_csv_never_panics(m in mutations()) {
        let text = mutate(&seed("reference/collision-pair/spheres.csv"), &m);
        let _ = talus::spheres::parse_csv(Path::new("spheres.csv"), &text);
    }

    #[test]
    fn arbitrary_sphere_csv_never_panics(text in "[-0-9a-z_,.#\n eE+]{0,200}") {
        let _ = talus::spheres::parse_csv(Path::new("spheres.csv"), &text);
    }

    #[test]
    fn mutated_reference_series_never_panic(m in mutations()) {
        // The head of a stored series, so that each case stays small.
        let whole = seed("reference/collision-pair/liggghts/series.csv");
        let head: String = whole.lines().take(30).map(|l| format!("{l}\n")).collect();
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("series.csv");
        std::fs::write(&file, mutate(&head, &m)).unwrap();
        let _ = talus::refcodes::reference::read_series(&file);
    }

    #[test]
    fn mutated_thresholds_never_panic(m in mutations()) {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("thresholds.toml");
        std::fs::write(&file, mutate(&seed("reference/thresholds.toml"), &m)).unwrap();
        let _ = talus::validate::thresholds::Thresholds::load(&file);
    }
}
