//! The results as tables: the HTML table of the page, the plain text one
//! `talus validate` prints, and the sensitivity section.

use std::fmt::Write as _;

use crate::validate::sensitivity::{self, Sensitivity};
use crate::validate::{Summary, Verdict};

/// The sensitivity table as an HTML section (bold: validate fails).
pub(super) fn sensitivity_html(s: &Sensitivity) -> String {
    let t = sensitivity::table(s);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "<h2 id=\"sensitivity\">Sensitivity</h2>\n<p>{}</p>\n<table>",
        html(&t.caption)
    );
    let header: String = t
        .header
        .iter()
        .map(|h| format!("<th>{}</th>", html(h)))
        .collect();
    let _ = writeln!(out, "<tr>{header}</tr>");
    for row in &t.rows {
        let cells: String = row
            .iter()
            .map(|(text, failed)| {
                if *failed {
                    format!("<td class=\"fail\"><b>{}</b></td>", html(text))
                } else {
                    format!("<td>{}</td>", html(text))
                }
            })
            .collect();
        let _ = writeln!(out, "<tr>{cells}</tr>");
    }
    let _ = writeln!(out, "</table>\n<ul>");
    for v in &t.verdicts {
        let _ = writeln!(out, "<li>{}</li>", html(v));
    }
    let _ = writeln!(out, "</ul>\n<p>{}</p>", html(&t.closing));
    out
}

pub(super) fn html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn number(v: Option<f64>) -> String {
    v.map_or("n/a".to_string(), |v| format!("{v:.5e}"))
}

/// A value, with ± its standard error and the realization count for an
/// ensemble's mean.
fn value_cell(
    v: Option<f64>,
    summary: Option<&crate::validate::statistics::Summary>,
    log: bool,
) -> String {
    match (v, summary) {
        (Some(v), Some(s)) if !log => format!("{v:.5e} ± {:.1e} (n {})", s.se(), s.n),
        (Some(v), Some(s)) => format!("{v:.5e} (ln ± {:.2}, n {})", s.se(), s.n),
        (v, _) => number(v),
    }
}

/// The test column: the tolerance of a deterministic metric; s against its
/// critical value for an ensemble's.
fn test_cell(r: &crate::validate::MetricResult) -> String {
    match &r.ensemble {
        Some(e) => format!(
            "s = {:.2} vs {:.2} ({})",
            e.binding.statistic, e.binding.critical, e.binding.reference
        ),
        None => r
            .tolerance
            .map_or("n/a".to_string(), |t| format!("{t:.2e}")),
    }
}

fn is_log(r: &crate::validate::MetricResult) -> bool {
    r.ensemble.as_ref().is_some_and(|e| e.log_scale)
}

pub(super) fn table_html(summary: &Summary) -> String {
    let mut t = String::from(
        "<table>\n<tr><th>case</th><th>metric</th><th>unit</th><th>talus</th><th>YADE</th><th>LIGGGHTS</th>\
         <th>spread</th><th>tolerance, or s vs critical</th><th>theory</th><th>verdict</th><th>note</th></tr>\n",
    );
    // Failures first, each group in the run's order.
    let failed = summary
        .results
        .iter()
        .filter(|r| r.verdict == Verdict::Fail);
    let passed = summary
        .results
        .iter()
        .filter(|r| r.verdict == Verdict::Pass);
    for r in failed.chain(passed) {
        let class = if r.verdict == Verdict::Pass {
            "pass"
        } else {
            "fail"
        };
        let _ = writeln!(
            t,
            "<tr class=\"{class}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            html(&r.case),
            html(&r.metric),
            html(&r.unit),
            html(&value_cell(r.talus, r.ensemble.as_ref().map(|e| &e.talus), is_log(r))),
            html(&value_cell(r.yade, r.ensemble.as_ref().map(|e| &e.yade), is_log(r))),
            html(&value_cell(r.liggghts, r.ensemble.as_ref().map(|e| &e.liggghts), is_log(r))),
            number(r.spread),
            html(&test_cell(r)),
            r.theory.map_or(String::new(), |(a, b)| format!("[{a:.4e}, {b:.4e}]")),
            class,
            html(&r.note)
        );
    }
    t.push_str("</table>\n");
    t
}

/// The plain-text table printed by `talus validate`.
pub fn table_text(summary: &Summary) -> String {
    let mut t = format!(
        "{:<24} {:<34} {:>13} {:>13} {:>13} {:>11} {:>26}  verdict\n",
        "case", "metric", "talus", "YADE", "LIGGGHTS", "spread", "tolerance | s vs critical"
    );
    for r in &summary.results {
        let short = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.5e}"));
        let tiny = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.2e}"));
        let _ = writeln!(
            t,
            "{:<24} {:<34} {:>13} {:>13} {:>13} {:>11} {:>26}  {}{}",
            r.case,
            r.metric,
            short(r.talus),
            short(r.yade),
            short(r.liggghts),
            tiny(r.spread),
            test_cell(r),
            if r.verdict == Verdict::Pass {
                "pass"
            } else {
                "FAIL"
            },
            if r.note.is_empty() {
                String::new()
            } else {
                format!(" ({})", r.note)
            }
        );
    }
    t
}

/// The verdicts at a glance, above the table: how many metrics of how many
/// cases passed, and every failure named with its reason.
pub(super) fn verdicts_html(summary: &Summary) -> String {
    let failed: Vec<_> = summary
        .results
        .iter()
        .filter(|r| r.verdict == Verdict::Fail)
        .collect();
    let mut cases: Vec<&str> = summary.results.iter().map(|r| r.case.as_str()).collect();
    cases.dedup();
    let mut out = format!(
        "<div class=\"verdicts\"><p><b>{}</b>: {} of {} metrics passed, in {} case{}.</p>\n",
        if failed.is_empty() { "PASS" } else { "FAIL" },
        summary.results.len() - failed.len(),
        summary.results.len(),
        cases.len(),
        if cases.len() == 1 { "" } else { "s" }
    );
    if !failed.is_empty() {
        out.push_str("<ul>\n");
        for r in failed {
            let _ = writeln!(
                out,
                "<li class=\"fail\"><a href=\"#{case}\">{case}</a> {metric}: {note}</li>",
                case = html(&r.case),
                metric = html(&r.metric),
                note = html(if r.note.is_empty() {
                    "outside its tolerance"
                } else {
                    &r.note
                })
            );
        }
        out.push_str("</ul>\n");
    }
    out.push_str("</div>");
    out
}
