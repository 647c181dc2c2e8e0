//! `talus bench` end to end on a tiny pour and its settled bed: every
//! engine asked for gives a row with a throughput and the contacts per
//! sphere, LIGGGHTS runs serial and under mpirun, the ratios are to serial
//! LIGGGHTS of the same regime, repeated runs give the fastest and the
//! slowest, the bed is settled once and then read from its cache, and the
//! CSV, Markdown and plot are written.

use std::process::Command;

fn bench(out: &std::path::Path, beds: &std::path::Path, regimes: &str) -> (String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args([
            "bench",
            "--engines",
            "cpu,liggghts",
            "--regime",
            regimes,
            "--n",
            "300",
            "--steps",
            "50",
            "--repeat",
            "2",
            "--threads",
            "1,2",
            "--beds",
        ])
        .arg(beds)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    );
    assert!(o.status.success(), "{stdout}\n{stderr}");
    (stdout, stderr)
}

#[test]
fn a_tiny_bench_writes_rows_for_talus_and_liggghts_in_each_regime() {
    let (dir, beds) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (stdout, stderr) = bench(dir.path(), beds.path(), "pour,dense");
    let csv = std::fs::read_to_string(dir.path().join("bench.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let names: Vec<(&str, &str, &str)> = rows
        .iter()
        .map(|r| (r[col("regime")], r[col("engine")], r[col("configuration")]))
        .collect();
    let expected = |regime| {
        [
            (regime, "cpu", "1 thread"),
            (regime, "cpu", "2 threads"),
            (regime, "liggghts", "serial"),
            (regime, "liggghts-np2", "mpirun -np 2; processors * * 1"),
        ]
    };
    assert_eq!(names[..4], expected("pour"), "{csv}");
    assert_eq!(names[4..], expected("dense"), "{csv}");
    let number = |r: &Vec<&str>, name: &str| r[col(name)].parse::<f64>().unwrap();
    for r in &rows {
        assert_eq!(r[col("n_spheres")], "300");
        let rate = number(r, "sphere_steps_per_s");
        assert!(rate > 0.0 && rate.is_finite(), "{csv}");
        // Each engine ran twice, in turn: the row's time is the faster run.
        assert_eq!(r[col("runs")], "2", "{csv}");
        let fastest = number(r, "wall_time_s");
        assert!(fastest <= number(r, "wall_time_slowest_s"), "{csv}");
        let expected = 300.0 * 50.0 / fastest;
        assert!((rate - expected).abs() <= 1e-9 * expected, "{csv}");
    }
    // The pour's first steps are free fall; the settled bed's spheres touch
    // four or more others, the same bed in both codes.
    for r in &rows[..4] {
        assert!(number(r, "contacts_per_sphere") < 0.1, "{csv}");
    }
    for r in &rows[4..] {
        let contacts = number(r, "contacts_per_sphere");
        assert!(contacts > 3.0 && contacts < 7.0, "{csv}");
    }
    // Ratios within each regime: to serial LIGGGHTS, and to -np 2.
    for group in rows.chunks(4) {
        assert_eq!(number(&group[2], "ratio_to_liggghts_serial"), 1.0, "{csv}");
        assert_eq!(number(&group[3], "ratio_to_liggghts_np2"), 1.0, "{csv}");
        let expected =
            number(&group[0], "sphere_steps_per_s") / number(&group[3], "sphere_steps_per_s");
        let np2_ratio = number(&group[0], "ratio_to_liggghts_np2");
        assert!((np2_ratio - expected).abs() <= 1e-12 * expected, "{csv}");
    }
    assert!(number(&rows[0], "bytes_per_sphere") > 100.0, "{csv}");
    // Peak memory of talus's own run, where Linux lets it be measured.
    if std::fs::write("/proc/self/clear_refs", "5").is_ok() {
        let peak_mb = number(&rows[0], "peak_rss_MB");
        assert!(peak_mb > 1.0 && peak_mb < 1e4, "{csv}");
    }
    assert_eq!(
        rows[2][col("peak_rss_MB")],
        "",
        "no peak memory for the reference codes: {csv}"
    );
    assert_eq!(
        stderr.matches("settled a bed of 300").count(),
        1,
        "{stderr}"
    );
    assert_eq!(
        stderr.matches("linked-list: cpu (1 thread) ").count(),
        4,
        "{stderr}"
    );
    assert!(
        stdout.contains("### pour:") && stdout.contains("### dense:"),
        "{stdout}"
    );
    assert!(
        stdout.contains("| cpu | 2 threads | dense | 300 |"),
        "{stdout}"
    );
    assert!(stdout.contains("processors * * 1"), "{stdout}");
    assert!(dir.path().join("throughput.png").exists());
    assert!(dir.path().join("bench.md").exists());

    // The bed is cached: a second bench reads it and settles nothing.
    let again = tempfile::tempdir().unwrap();
    let (_, stderr) = bench(again.path(), beds.path(), "discharge");
    assert!(!stderr.contains("settled a bed"), "{stderr}");
    let csv = std::fs::read_to_string(again.path().join("bench.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
}
