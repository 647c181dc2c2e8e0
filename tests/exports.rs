//! Exports run by the real LIGGGHTS and YADE binaries (issue 21): a silo
//! of glass (a finite cylinder, a cone and an orifice plate: three meshes,
//! and a Young's modulus that needs `hard_particles yes`) runs to its end
//! in both; and hostile strings that a scenario may legitimately hold (its
//! folder's name, its description) reach the scripts as inert comments:
//! both codes run the export to the end, and nothing they hold runs.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn talus() -> Command {
    Command::new(env!("CARGO_BIN_EXE_talus"))
}

/// `talus reference CASE_DIR --code all`, which exports, runs both codes
/// and stores their results beside the scenario.
fn reference_all(case: &Path, cwd: &Path) -> (bool, String) {
    let out = talus()
        .current_dir(cwd)
        .env("HOME", cwd)
        .args(["reference", "--code", "all"])
        .arg(case)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout),
    )
}

fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut all = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            all.extend(files_under(&path));
        }
        all.push(path);
    }
    all
}

#[test]
fn a_glass_silo_of_three_mesh_walls_runs_to_its_end_in_liggghts_and_yade() {
    if !common::reference_codes_present() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("silo-glass");
    std::fs::create_dir(&case).unwrap();
    std::fs::copy(
        common::repo().join("tests/fixtures/silo-glass.toml"),
        case.join("scenario.toml"),
    )
    .unwrap();
    let export = dir.path().join("export");
    let status = talus()
        .arg("export")
        .arg(case.join("scenario.toml"))
        .args(["--to", "liggghts", "--out"])
        .arg(&export)
        .status()
        .unwrap();
    assert!(status.success());
    let script = std::fs::read_to_string(export.join("in.talus")).unwrap();
    assert!(script.contains("\nhard_particles yes\n"), "{script}");
    assert_eq!(
        script
            .matches("wall/gran model hertz tangential history mesh")
            .count(),
        1,
        "LIGGGHTS takes one mesh wall fix: {script}"
    );
    assert!(
        script.contains("mesh n_meshes 3 meshes mesh_0 mesh_1 mesh_2"),
        "{script}"
    );
    let (ok, output) = reference_all(&case, dir.path());
    assert!(ok, "{output}");
    for code in ["liggghts", "yade"] {
        let meta = std::fs::read_to_string(case.join(code).join("meta.toml")).unwrap();
        assert!(meta.contains("steps = 15000"), "{code}: {meta}");
    }
}

#[test]
fn hostile_text_in_a_folder_name_and_a_description_stays_a_comment_in_both_codes() {
    if !common::reference_codes_present() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let witness = dir.path().canonicalize().unwrap();
    // Each would act if it escaped its comment or its literal: a LIGGGHTS
    // command on a line of its own (`quit` ends the run early, which talus
    // would see as a short dump), Python after a closed quote (a touch of a
    // file here, or an exit that talus would see as a failed run), a shell
    // substitution.
    let folder = "case\nquit\n\"); raise SystemExit('PWNED') #$(touch PWNED_SH)";
    let case = dir.path().join(folder);
    std::fs::create_dir(&case).unwrap();
    let description = format!(
        "\"; import os; os.system('touch {0}/PWNED_YADE'); x = \"\\\" # é ∑ `touch {0}/PWNED_SH`",
        witness.display()
    );
    let quoted = toml::Value::String(description.clone()).to_string();
    let scenario = common::variant(
        "collision-pair",
        &case,
        &[(
            "description = \"Sphere-sphere and sphere-wall head-on impacts at 1 m/s, e = 0.5\"",
            &format!("description = {quoted}"),
        )],
    );
    assert_eq!(common::load(&scenario).description, description);
    for to in ["liggghts", "yade"] {
        let out = dir.path().join(format!("export-{to}"));
        let status = talus()
            .arg("export")
            .arg(&scenario)
            .args(["--to", to, "--out"])
            .arg(&out)
            .status()
            .unwrap();
        assert!(status.success());
        for file in files_under(&out) {
            let text = std::fs::read_to_string(&file).unwrap();
            assert!(
                text.chars().all(|c| c == '\n' || (' '..='~').contains(&c)),
                "{} holds a character outside printable ASCII",
                file.display()
            );
            for line in text
                .lines()
                .filter(|l| l.contains("PWNED") || l.contains("quit"))
            {
                assert!(
                    line.starts_with('#') || line.starts_with("LIGGGHTS data file"),
                    "{}: {line}",
                    file.display()
                );
            }
        }
    }
    let (ok, output) = reference_all(&case, dir.path());
    assert!(ok, "{output}");
    let ran: Vec<PathBuf> = files_under(dir.path())
        .into_iter()
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("PWNED"))
        })
        .collect();
    assert!(ran.is_empty(), "a hostile string ran: {ran:?}");
}

/// A wall material whose every contact a `[[material_pairs]]` entry sets
/// may have a restitution LIGGGHTS would refuse: its own value reaches no
/// contact, so the export takes the pair's (and e = 1 for the never-used
/// entry between the wall's type and itself); a contact that does use a
/// refused value is still refused, naming both materials.
#[test]
fn a_wall_materials_own_restitution_is_exported_only_where_a_contact_uses_it() {
    let dir = tempfile::tempdir().unwrap();
    let floor = "[materials.floor]\ndensity_kg_m3 = 2500.0\nyoungs_modulus_pa = 5.0e6\npoisson_ratio = 0.3\nrestitution = 0.01\nfriction = 0.5\n\n";
    let pair = "[[material_pairs]]\nmaterials = [\"standard\", \"floor\"]\nrestitution = 0.7\nfriction = 0.4\n\n";
    // The floor wall of collision-pair made of `floor`, with `extra`
    // (the pair entry, or nothing) before the particles.
    let with_floor = |sub: &str, extra: &str| {
        std::fs::create_dir(dir.path().join(sub)).unwrap();
        common::variant(
            "collision-pair",
            &dir.path().join(sub),
            &[
                ("[particles]", &format!("{floor}{extra}[particles]")),
                (
                    "name = \"floor\"\n",
                    "name = \"floor\"\nmaterial = \"floor\"\n",
                ),
            ],
        )
    };
    let overridden = with_floor("overridden", pair);
    let out = dir.path().join("out");
    let o = talus()
        .arg("export")
        .arg(&overridden)
        .args(["--to", "liggghts", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = std::fs::read_to_string(out.join("in.talus")).unwrap();
    assert!(
        script.contains("coefficientRestitution peratomtypepair 2 5e-1 7e-1 7e-1 1e0"),
        "{script}"
    );
    // Without the entry the floor's own 0.01 governs its contacts: refused.
    let plain = with_floor("plain", "");
    let o = talus()
        .arg("export")
        .arg(&plain)
        .args(["--to", "liggghts", "--out"])
        .arg(dir.path().join("refused"))
        .output()
        .unwrap();
    let message = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{message}");
    assert!(
        message.contains("the contact of standard and floor has restitution 0.01"),
        "{message}"
    );
    assert!(!dir.path().join("refused").exists());
}
