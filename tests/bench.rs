//! `talus bench` end to end on a tiny pour: every engine asked for gives a
//! row with a throughput, LIGGGHTS runs serial and under mpirun, the ratios
//! are to serial LIGGGHTS, repeated runs give the fastest and the slowest,
//! and the CSV, Markdown and plot are written.

use std::process::Command;

#[test]
fn a_tiny_bench_writes_rows_for_talus_and_liggghts() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args([
            "bench",
            "--engines",
            "cpu,liggghts",
            "--n",
            "300",
            "--steps",
            "50",
            "--repeat",
            "2",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let csv = std::fs::read_to_string(dir.path().join("bench.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let engines: Vec<&str> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(engines, ["cpu", "liggghts", "liggghts-np2"], "{csv}");
    for r in &rows {
        assert_eq!(r[1], "300");
        let rate: f64 = r[6].parse().unwrap();
        assert!(rate > 0.0 && rate.is_finite(), "{csv}");
    }
    let liggghts_ratio: f64 = rows[1][8].parse().unwrap();
    assert_eq!(liggghts_ratio, 1.0, "ratios are to serial LIGGGHTS");
    // And to LIGGGHTS on two processes, in the next column.
    let rate = |r: &Vec<&str>| r[6].parse::<f64>().unwrap();
    let np2_ratio: f64 = rows[0][9].parse().unwrap();
    let expected = rate(&rows[0]) / rate(&rows[2]);
    assert!((np2_ratio - expected).abs() <= 1e-12 * expected, "{csv}");
    assert_eq!(rows[2][9].parse::<f64>().unwrap(), 1.0, "{csv}");
    let cpu_bytes: u64 = rows[0][7].parse().unwrap();
    assert!(cpu_bytes > 100, "{csv}");
    // Peak memory of talus's own run, where Linux lets it be measured.
    if std::fs::write("/proc/self/clear_refs", "5").is_ok() {
        let peak_mb: f64 = rows[0][10].parse().unwrap();
        assert!(peak_mb > 1.0 && peak_mb < 1e4, "{csv}");
    }
    assert_eq!(
        rows[1][10], "",
        "no peak memory for the reference codes: {csv}"
    );
    // Each engine ran twice, in turn: the row's time is the faster run.
    for r in &rows {
        assert_eq!(r[11], "2", "{csv}");
        let (fastest, slowest): (f64, f64) = (r[5].parse().unwrap(), r[12].parse().unwrap());
        assert!(fastest <= slowest, "{csv}");
        let rate = 300.0 * 50.0 / fastest;
        assert!(
            (r[6].parse::<f64>().unwrap() - rate).abs() <= 1e-9 * rate,
            "{csv}"
        );
    }
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(stderr.matches("linked-list: cpu ").count(), 2, "{stderr}");
    assert_eq!(stdout.matches("| cpu |").count(), 1, "{stdout}");
    assert!(stdout.contains("| cpu | 300 |"), "{stdout}");
    assert!(dir.path().join("throughput.png").exists());
    assert!(dir.path().join("bench.md").exists());
}
