//! The contact suite (`talus validate --suite contact`, src/validate/contact/):
//! the Chung & Ooi (2011) impacts against theory and the paper's curves.
//! On the CPU engine here (a second); scripts/test runs it on the GPU
//! engine too.

use talus::validate::contact;
use talus::validate::{EngineSetup, Summary, Verdict};

mod common;

fn run() -> Summary {
    let file = common::repo().join("reference/contact.toml");
    contact::validate(&EngineSetup::Cpu { threads: 1 }, &file, &|_| {})
        .unwrap_or_else(|e| panic!("{e}"))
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
    // spin (6) and no slip (7), the last three under both laws.
    for case in [
        "chung-ooi-1-glass",
        "chung-ooi-2-magnesium-alloy",
        "chung-ooi-3-cast-iron",
        "chung-ooi-4-aluminium-oxide",
        "chung-ooi-6-nylon",
        "chung-ooi-7-copper",
        "chung-ooi-8-aluminium-alloy",
        "chung-ooi-8-nylon",
    ] {
        assert!(s.results.iter().any(|r| r.case == case), "{case} missing");
    }
    // Test 6's beta in gross sliding: the coulomb law within its 5 %, and
    // LIGGGHTS' law well outside (its rows are reported, not gated: if the
    // law were not switched, both would read the same).
    let case = "chung-ooi-6-aluminium-alloy";
    let coulomb = value(&s, case, "t6_beta summed error [coulomb]");
    let liggghts = value(&s, case, "t6_beta summed error [liggghts]");
    assert!(coulomb < 0.05, "{coulomb}");
    assert!(
        liggghts > 2.0 * coulomb,
        "liggghts {liggghts}, coulomb {coulomb}"
    );
    // Test 8 (a sphere 5 times as large, 1000 times as dense and stiff) is
    // test 6 to within the contact's E*, m* (0.1 %): its β meets the same
    // 5 % against its own digitized curve.
    let large = value(
        &s,
        "chung-ooi-8-aluminium-alloy",
        "t8_beta summed error [coulomb]",
    );
    assert!(large < 0.05, "{large}");
}

/// The report draws the suite's curves: the paper and talus under both
/// laws, against the paper's own x (test 4 against incident angle).
#[test]
fn the_contact_report_draws_the_paper_and_both_laws() {
    let s = run();
    assert_eq!(
        s.figures.len(),
        11,
        "3 of test 4, 2 of tests 6 and 8 per material"
    );
    for f in &s.figures {
        let names: Vec<&str> = f.series.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names.len(), 3, "{}: {names:?}", f.title);
        assert!(names[0].starts_with("paper"), "{names:?}");
        let n = f.series[0].1.len();
        assert!(f.series.iter().all(|(_, p)| p.len() == n), "{}", f.title);
    }
    let dir = tempfile::tempdir().unwrap();
    talus::report::write(dir.path(), &s, &[], None, None).unwrap_or_else(|e| panic!("{e}"));
    let page = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    for k in 0..11 {
        let file = format!("contact-{k}.svg");
        assert!(dir.path().join(&file).is_file(), "{file}");
        assert!(page.contains(&file));
    }
    // `talus report` re-renders it from summary.json alone.
    talus::report::rerender(dir.path(), None).unwrap_or_else(|e| panic!("{e}"));
}
