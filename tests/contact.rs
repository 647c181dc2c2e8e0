//! The contact suite (`talus validate --suite contact`, src/validate/contact/):
//! the Chung & Ooi (2011) impacts against theory and the paper's curves.
//! On the CPU engine here (a second); scripts/test runs it on the GPU
//! engine too.

use std::sync::OnceLock;

use talus::refcodes::Code;
use talus::validate::contact::{self, references::Outcomes};
use talus::validate::{EngineSetup, Summary, Verdict};

mod common;

/// The suite on the CPU engine, once for the tests of this file.
fn run() -> &'static Summary {
    static RUN: OnceLock<Summary> = OnceLock::new();
    RUN.get_or_init(|| {
        let file = common::repo().join("reference/contact.toml");
        contact::validate(&EngineSetup::Cpu { threads: 1 }, &file, None, &|_| {})
            .unwrap_or_else(|e| panic!("{e}"))
    })
}

fn value(s: &Summary, case: &str, metric: &str) -> f64 {
    s.results
        .iter()
        .find(|r| r.case == case && r.metric == metric)
        .unwrap_or_else(|| panic!("no row {case} / {metric}"))
        .talus
        .unwrap()
}

#[test]
fn the_contact_suite_passes_on_the_cpu_engine_and_tells_the_two_laws_apart() {
    let s = run();
    let failed: Vec<String> = s
        .results
        .iter()
        .filter(|r| r.verdict == Verdict::Fail)
        .map(|r| format!("{} {}: {}", r.case, r.metric, r.note))
        .collect();
    assert!(failed.is_empty(), "failed:\n{}", failed.join("\n"));
    // Every gated test ran: Hertz (1, 2), restitution (3), oblique (4),
    // tangential velocity (5), spin (6), no slip (7), a large sphere (8),
    // and the MFiX-DEM cases.
    for case in [
        "chung-ooi-1-glass",
        "chung-ooi-2-magnesium-alloy",
        "chung-ooi-3-cast-iron",
        "chung-ooi-4-aluminium-oxide",
        "chung-ooi-5-steel",
        "chung-ooi-5-polyethylene",
        "chung-ooi-6-nylon",
        "chung-ooi-7-copper",
        "chung-ooi-8-aluminium-alloy",
        "chung-ooi-8-nylon",
        "mfix-bounce",
        "mfix-stack",
        "mfix-slide-to-roll",
    ] {
        assert!(s.results.iter().any(|r| r.case == case), "{case} missing");
    }
    // The cases each test declares (what --cases picks from) are those
    // its rows belong to.
    let mut seen: Vec<&str> = Vec::new();
    for r in &s.results {
        if !seen.contains(&r.case.as_str()) {
            seen.push(&r.case);
        }
    }
    assert_eq!(seen, contact::cases());
    // Test 6's beta in gross sliding: the coulomb law within its 5 %, and
    // LIGGGHTS' law well outside (its rows are reported, not gated: if the
    // law were not switched, both would read the same).
    let case = "chung-ooi-6-aluminium-alloy";
    let coulomb = value(s, case, "t6_beta summed error [coulomb]");
    let liggghts = value(s, case, "t6_beta summed error [liggghts]");
    assert!(coulomb < 0.05, "{coulomb}");
    assert!(
        liggghts > 2.0 * coulomb,
        "liggghts {liggghts}, coulomb {coulomb}"
    );
    // Test 8 (a sphere 5 times as large, 1000 times as dense and stiff) is
    // test 6 to within the contact's E*, m* (0.1 %): its β meets the same
    // 5 % against its own digitized curve.
    let large = value(
        s,
        "chung-ooi-8-aluminium-alloy",
        "t8_beta summed error [coulomb]",
    );
    assert!(large < 0.05, "{large}");
    // Sliding then rolling: the coulomb law ends the slip at t* within
    // 1 %; LIGGGHTS' law, its dashpot beyond the cap at first touch, 4 %
    // early (reported, not gated).
    let t_star = 2.0 * 0.1 / (7.0 * 0.5 * 9.81);
    let slip_end = |law: &str| {
        value(
            s,
            "mfix-slide-to-roll",
            &format!("time the slip ends, t* (s) [{law}]"),
        ) / t_star
            - 1.0
    };
    assert!(slip_end("coulomb").abs() < 0.01, "{}", slip_end("coulomb"));
    assert!(slip_end("liggghts") < -0.02, "{}", slip_end("liggghts"));
}

/// Every row carries the stored LIGGGHTS and YADE runs of its impacts,
/// and talus's liggghts law is gated against LIGGGHTS point by point: on
/// the CPU engine it is LIGGGHTS' law to round-off, flaws included (test
/// 6's beta 40 % off the paper in both), while the coulomb law is not.
#[test]
fn every_row_carries_the_reference_codes_and_the_liggghts_law_is_liggghts() {
    let s = run();
    let row = |metric: &str| {
        s.results
            .iter()
            .find(|r| r.case == "chung-ooi-6-nylon" && r.metric == metric)
            .unwrap_or_else(|| panic!("no row {metric}"))
    };
    let ours = row("t6_beta summed error [liggghts]");
    let theirs = ours.liggghts.expect("LIGGGHTS' value");
    assert!((ours.talus.unwrap() - theirs).abs() < 1e-12, "{ours:?}");
    assert!(ours.yade.is_some(), "YADE's value: {ours:?}");
    let coulomb = row("t6_beta summed error [coulomb]").talus.unwrap();
    assert!(
        (coulomb - theirs).abs() > 0.05,
        "{coulomb} against {theirs}"
    );
    let against = row("t6_beta summed error against liggghts [liggghts]");
    assert_eq!(against.verdict, Verdict::Pass);
    assert!(against.talus.unwrap() < 1e-12, "{against:?}");
    // One agreement row per gated liggghts-law row, except test 7's
    // tangential speed (zero to round-off in both) and restitution 0.05,
    // which LIGGGHTS' export refuses.
    // (The MFiX cases are not impacts: theory only.)
    let gated = s
        .results
        .iter()
        .filter(|r| r.case.starts_with("chung-ooi-"))
        .filter(|r| r.metric.ends_with(" [liggghts]") && !r.metric.contains(" against "))
        .count();
    let agreements = s
        .results
        .iter()
        .filter(|r| r.metric.contains(" against liggghts "))
        .count();
    assert_eq!(agreements, gated - 6 - 2, "{gated} rows");
    assert!(
        s.references.contains("liggghts (LIGGGHTS (Version"),
        "{}",
        s.references
    );
}

/// The stored runs are what the codes give today: two impacts (Hertz, and
/// test 6's spinning sphere with friction) run again in the real LIGGGHTS
/// and YADE match them.
#[test]
fn stored_reference_runs_of_the_contact_suite_are_current() {
    if !common::reference_codes_present() {
        return;
    }
    let dir = common::repo().join("reference");
    let impacts = contact::impacts(&dir.join("contact.toml")).unwrap();
    assert_eq!(impacts.len(), 253, "distinct impacts of the suite");
    let spinning = impacts
        .iter()
        .find(|i| i.friction > 0.0 && i.spin_rad_s.y != 0.0)
        .unwrap();
    for code in Code::ALL {
        let stored = Outcomes::load(&dir, code).unwrap().expect("stored");
        for impact in [&impacts[0], spinning] {
            let now = contact::references::run_now(code, impact)
                .unwrap_or_else(|e| panic!("{e}"))
                .expect("expressed");
            let then = stored.get(code, impact).unwrap();
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-12);
            assert!(
                close(now.velocity_m_s.z, then.velocity_m_s.z)
                    && close(now.spin_rad_s.y, then.spin_rad_s.y)
                    && close(now.max_force_n, then.max_force_n),
                "{}: {} now {now:?}, stored {then:?}",
                code.name(),
                impact.key()
            );
        }
    }
}

/// A stored file that lacks an impact of the suite (the suite changed, or
/// the file was cut) stops validate with the file and the command that
/// makes it again.
#[test]
fn a_stale_contact_reference_names_the_file_and_the_fix() {
    let repo = common::repo().join("reference");
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(repo.join("contact.toml"), dir.path().join("contact.toml")).unwrap();
    let stored = dir.path().join("contact");
    std::fs::create_dir(&stored).unwrap();
    for f in ["liggghts.csv", "liggghts.toml"] {
        std::fs::copy(repo.join("contact").join(f), stored.join(f)).unwrap();
    }
    let csv = stored.join("liggghts.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let cut: Vec<&str> = text.lines().take(20).collect();
    std::fs::write(&csv, cut.join("\n") + "\n").unwrap();
    let e = contact::validate(
        &EngineSetup::Cpu { threads: 1 },
        &dir.path().join("contact.toml"),
        None,
        &|_| {},
    )
    .expect_err("refused");
    let message = e.to_string();
    assert!(
        message.contains("liggghts.csv")
            && message.contains("has no liggghts run of the impact")
            && message.contains("talus reference --suite contact"),
        "{message}"
    );
    // A malformed row is named by its line.
    std::fs::write(&csv, text.replacen(",true,", ",maybe,", 1)).unwrap();
    let message = contact::validate(
        &EngineSetup::Cpu { threads: 1 },
        &dir.path().join("contact.toml"),
        None,
        &|_| {},
    )
    .expect_err("refused")
    .to_string();
    assert!(message.contains("liggghts.csv:2:"), "{message}");
}

/// The report draws the suite's curves: the paper, talus under both laws,
/// LIGGGHTS and YADE, against the paper's own x (test 4 against incident
/// angle).
#[test]
fn the_contact_report_draws_the_paper_and_both_laws() {
    let s = run();
    assert_eq!(
        s.figures.len(),
        15,
        "3 of test 4, 2 of tests 5, 6 and 8 per material"
    );
    for f in &s.figures {
        let names: Vec<&str> = f.series.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names.len(), 5, "{}: {names:?}", f.title);
        assert!(names[0].starts_with("paper"), "{names:?}");
        assert!(
            names[3].starts_with("LIGGGHTS") && names[4].starts_with("YADE"),
            "{names:?}"
        );
        let n = f.series[0].1.len();
        assert!(f.series.iter().all(|(_, p)| p.len() == n), "{}", f.title);
    }
    let dir = tempfile::tempdir().unwrap();
    talus::report::write(dir.path(), s, &[], None, None).unwrap_or_else(|e| panic!("{e}"));
    let page = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    for k in 0..15 {
        let file = format!("contact-{k}.svg");
        assert!(dir.path().join(&file).is_file(), "{file}");
        assert!(page.contains(&file));
    }
    // `talus report` re-renders it from summary.json alone.
    talus::report::rerender(dir.path(), None).unwrap_or_else(|e| panic!("{e}"));
}
