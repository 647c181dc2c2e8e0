//! Bounded fuzzing of the input parsers (proptest): mutated scenario TOML,
//! sphere CSV, reference series and thresholds never panic — every input is
//! either accepted or refused with an error. Seeds are the stored reference
//! files; mutations delete, insert and overwrite bytes with the characters
//! that matter to the formats (digits, signs, exponents, brackets, quotes,
//! separators, NaN/inf spellings). 1000 cases per parser by default (about a
//! second in all); set PROPTEST_CASES for a longer run. Checkpoints with
//! flipped bytes or cut short are always refused (their SHA-256), and
//! exports of any name or description the scenario accepts run the same
//! commands as the stored case's, every file printable ASCII.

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
    // A failure's seed is saved beside this file, in
    // tests/fuzz.proptest-regressions (commit it: every later run replays it
    // first), and printed with the failing input; the cases are otherwise
    // drawn afresh each run.
    Config {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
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

/// A real checkpoint: the CPU engine's state of collision-pair after 50
/// steps, as `talus run` writes it.
fn checkpoint_bytes() -> &'static [u8] {
    static BYTES: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    BYTES.get_or_init(|| {
        use talus::engine::{checkpoint, Engine};
        let scenario = common::load(&common::reference_scenario("collision-pair"));
        let mut engine = talus::engine::cpu::CpuEngine::new(&scenario).unwrap();
        for _ in 0..50 {
            engine.step().unwrap();
        }
        let identity = checkpoint::RunIdentity {
            talus_version: "0.1.0".into(),
            scenario: "scenario.toml".into(),
            scenario_sha256: scenario.file_sha256.clone(),
            initial_csv_sha256: String::new(),
            engine: "cpu".into(),
            grid: scenario.run.grid,
            force_dt: false,
        };
        let progress = talus::engine::driver::Progress {
            step: 50,
            ..Default::default()
        };
        let dir = tempfile::tempdir().unwrap();
        checkpoint::write(
            dir.path(),
            &identity,
            &progress,
            &engine.save_state().unwrap(),
        )
        .unwrap();
        std::fs::read(dir.path().join(checkpoint::FILE_NAME)).unwrap()
    })
}

/// The lines of an exported file that are not comments (nor the data
/// file's title line): what the reference code runs.
fn commands(name: &str, text: &str) -> Vec<String> {
    text.lines()
        .enumerate()
        .filter(|(k, l)| {
            let title = name.ends_with(".data") && *k == 0;
            !(l.starts_with('#') || title)
        })
        .map(|(_, l)| l.to_string())
        .collect()
}

fn exported(scenario: &talus::scenario::Scenario) -> Vec<(String, Vec<u8>)> {
    let mut files = talus::refcodes::liggghts::files(scenario).unwrap();
    files.extend(talus::refcodes::yade::files(scenario).unwrap());
    files
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_damaged_checkpoint_is_refused_never_restored(
        flips in prop::collection::vec((any::<usize>(), 1..=255u8), 1..4),
        cut in prop::option::of(any::<usize>()),
    ) {
        let good = checkpoint_bytes();
        let mut bad = good.to_vec();
        for (at, mask) in flips {
            let n = bad.len();
            bad[at % n] ^= mask;
        }
        if let Some(cut) = cut {
            bad.truncate(cut % good.len());
        }
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(talus::engine::checkpoint::FILE_NAME), &bad).unwrap();
        let read = talus::engine::checkpoint::read(dir.path());
        // Two flips of one byte with one mask undo each other.
        prop_assert_eq!(read.is_ok(), bad == good, "a damaged checkpoint was read back");
    }

    #[test]
    fn any_name_or_description_is_refused_or_exported_as_a_comment(
        name in "[ -~\n\r\t\u{85}\u{2028}é∑]{0,24}",
        description in any::<String>(),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let source = common::reference_scenario("collision-pair");
        std::fs::copy(source.with_file_name("spheres.csv"), dir.path().join("spheres.csv")).unwrap();
        let text = seed("reference/collision-pair/scenario.toml")
            .replace("name = \"collision-pair\"", &format!("name = {}", toml::Value::String(name.clone())))
            .replacen(
                "description = \"Sphere-sphere and sphere-wall head-on impacts at 1 m/s, e = 0.5\"",
                &format!("description = {}", toml::Value::String(description)),
                1,
            );
        let path = dir.path().join("scenario.toml");
        std::fs::write(&path, text).unwrap();
        let Ok(scenario) = talus::scenario::Scenario::load(&path, Default::default()) else {
            return Ok(());
        };
        prop_assert_eq!(&scenario.name, &name);
        let baseline = common::load(&source);
        for ((file, bytes), (_, plain)) in exported(&scenario).iter().zip(exported(&baseline).iter()) {
            let text = std::str::from_utf8(bytes).unwrap();
            prop_assert!(
                text.chars().all(|c| c == '\n' || (' '..='~').contains(&c)),
                "{} holds a character outside printable ASCII", file
            );
            let plain = std::str::from_utf8(plain).unwrap();
            prop_assert_eq!(commands(file, text), commands(file, plain), "{}", file);
        }
    }
}
