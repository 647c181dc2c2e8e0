//! JUnit XML: one test suite per case, one test case per metric, so CI shows
//! which metric failed and by how much.

use std::fmt::Write;

use crate::validate::{Summary, Verdict};

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

pub fn junit_xml(summary: &Summary) -> String {
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let failures = summary
        .results
        .iter()
        .filter(|r| r.verdict == Verdict::Fail)
        .count();
    let _ = writeln!(
        out,
        "<testsuites name=\"talus validate\" tests=\"{}\" failures=\"{failures}\" time=\"{:.3}\">",
        summary.results.len(),
        summary.wall_time_s
    );
    for case in &summary.cases {
        let rows: Vec<_> = summary
            .results
            .iter()
            .filter(|r| r.case == case.case)
            .collect();
        let failed = rows.iter().filter(|r| r.verdict == Verdict::Fail).count();
        let _ = writeln!(
            out,
            "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failed}\" time=\"{:.3}\">",
            escape(&case.case),
            rows.len(),
            case.wall_time_s
        );
        for r in rows {
            let _ = write!(
                out,
                "    <testcase classname=\"{}\" name=\"{}\"",
                escape(&r.case),
                escape(&r.metric)
            );
            if r.verdict == Verdict::Pass {
                out.push_str("/>\n");
                continue;
            }
            let show = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.6e}"));
            let _ = writeln!(
                out,
                ">\n      <failure message=\"{}: {}\">talus {}, YADE {}, LIGGGHTS {}, tolerance {} {}</failure>\n    </testcase>",
                escape(&r.metric),
                escape(&r.note),
                show(r.talus),
                show(r.yade),
                show(r.liggghts),
                show(r.tolerance),
                escape(&r.unit)
            );
        }
        out.push_str("  </testsuite>\n");
    }
    out.push_str("</testsuites>\n");
    out
}
