//! The README's "Adding a case", run word for word: its `talus` lines, in
//! order, in a fresh folder that sees the repository's examples/, end with
//! `talus validate` passing on the new case; and the errors a user meets on
//! the way name the known cases and where they were looked for.

mod common;

use common::{output_text as text, talus_in as talus};

/// The `talus …` lines of the README section's shell block.
fn readme_commands() -> Vec<Vec<String>> {
    let readme = std::fs::read_to_string(common::repo().join("README.md")).unwrap();
    let section = &readme[readme.find("## Adding a case").expect("the section")..];
    let block = section
        .split("```sh")
        .nth(1)
        .unwrap()
        .split("```")
        .next()
        .unwrap();
    block
        .lines()
        .filter_map(|l| l.strip_prefix("talus "))
        .map(|l| l.split_whitespace().map(String::from).collect())
        .collect()
}

#[test]
fn the_readme_adding_a_case_works_as_written() {
    let dir = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(common::repo().join("examples"), dir.path().join("examples"))
        .unwrap();
    let commands = readme_commands();
    assert_eq!(commands.len(), 4, "{commands:?}");
    for (k, args) in commands.iter().enumerate() {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = talus(dir.path(), &args);
        assert!(o.status.success(), "talus {}: {}", args.join(" "), text(&o));
        if k + 1 == commands.len() {
            assert!(text(&o).contains("PASS"), "{}", text(&o));
        }
    }
    // The suggested table is the references' own, commented.
    let thresholds = std::fs::read_to_string(dir.path().join("my-cases/thresholds.toml")).unwrap();
    assert!(
        thresholds.contains("[cases.unequal-impacts.metrics]"),
        "{thresholds}"
    );
    assert!(
        thresholds.contains("restitution_pair = { floor"),
        "{thresholds}"
    );
    assert!(
        thresholds.contains("# Theory: the input restitution 0.7"),
        "{thresholds}"
    );
    // A 3-sphere case has no bed.
    assert!(!thresholds.contains("phi_central"), "{thresholds}");
    // Without --cases, a folder of one's own validates every case it holds.
    let o = talus(
        dir.path(),
        &["validate", "--references", "my-cases", "--engine", "cpu"],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("1 cases"), "{}", text(&o));

    // What a user meets when a step is wrong or repeated.
    let o = talus(
        dir.path(),
        &[
            "thresholds",
            "suggest",
            "unequal-impacts",
            "--references",
            "my-cases",
            "--write",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("[cases.unequal-impacts] is already there"),
        "{}",
        text(&o)
    );
    let o = talus(
        dir.path(),
        &["reference", "nosuch", "--references", "my-cases"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("my-cases (known there: unequal-impacts)"),
        "{}",
        text(&o)
    );
    let o = talus(
        dir.path(),
        &[
            "thresholds",
            "suggest",
            "nosuch",
            "--references",
            "my-cases",
        ],
    );
    assert!(
        text(&o).contains("cases there: unequal-impacts"),
        "{}",
        text(&o)
    );
    let o = talus(
        dir.path(),
        &["validate", "--references", "my-cases", "--cases", "nosuch"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("unequal-impacts"), "{}", text(&o));
    let o = talus(
        dir.path(),
        &[
            "case",
            "new",
            "unequal-impacts",
            "--scenario",
            "examples/unequal-impacts/scenario.toml",
            "--references",
            "my-cases",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("already exists"), "{}", text(&o));
    // A bad scenario makes no case folder.
    std::fs::write(dir.path().join("bad.toml"), "name = \"x\"\n").unwrap();
    let o = talus(
        dir.path(),
        &[
            "case",
            "new",
            "other",
            "--scenario",
            "bad.toml",
            "--references",
            "my-cases",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(!dir.path().join("my-cases/other").exists());
}

/// A chaotic case of one's own: a 150-sphere pour. One realization per
/// code gets a warning in its suggested table; an ensemble of 3
/// (`reference --realizations 3`) gets the statistical rule and validates.
#[test]
fn a_pour_of_ones_own_is_suggested_an_ensemble_and_validates_as_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scenario = std::fs::read_to_string(common::reference_scenario("packing-small"))
        .unwrap()
        .replace("count = 1000", "count = 150")
        .replace("duration_s = 0.8", "duration_s = 0.3")
        .replace(
            "region_max_m = [0.02, 0.02, 0.09]",
            "region_max_m = [0.02, 0.02, 0.04]",
        );
    std::fs::write(d.join("pour.toml"), scenario).unwrap();
    for (name, realizations) in [("one-pour", None), ("pours", Some("3"))] {
        let o = talus(
            d,
            &[
                "case",
                "new",
                name,
                "--scenario",
                "pour.toml",
                "--references",
                "mine",
            ],
        );
        assert!(o.status.success(), "{}", text(&o));
        let mut args = vec!["reference", name, "--references", "mine"];
        if let Some(k) = realizations {
            args.extend(["--realizations", k]);
        }
        let o = talus(d, &args);
        assert!(o.status.success(), "{}", text(&o));
    }
    let o = talus(
        d,
        &["thresholds", "suggest", "one-pour", "--references", "mine"],
    );
    assert!(
        text(&o).contains("WARNING: 150 spheres from one realization"),
        "{}",
        text(&o)
    );
    let o = talus(
        d,
        &[
            "thresholds",
            "suggest",
            "pours",
            "--references",
            "mine",
            "--write",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("realizations = 3"), "{}", text(&o));
    assert!(
        text(&o).contains("ke_final_J = { scale = \"log\" }"),
        "{}",
        text(&o)
    );
    let o = talus(
        d,
        &[
            "validate",
            "--references",
            "mine",
            "--cases",
            "pours",
            "--engine",
            "cpu",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("PASS"), "{}", text(&o));
}
