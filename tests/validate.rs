//! `talus validate` and its report: the gate can be seen to fail, the packing
//! fraction of the stored references agrees with an independent Monte Carlo
//! estimate, the report's PNGs are real images, the HTML renders in headless
//! Chromium, and `talus report` re-renders a saved folder.

mod common;

use std::path::Path;
use std::process::Command;

use talus::physics::Vec3;
use talus::refcodes::{reference, Code};
use talus::scenario::distribution::SeededRng;
use talus::validate::thresholds::Thresholds;

fn talus(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(args)
        .output()
        .unwrap()
}

/// One talus realization of packing-poly on the CPU engine, judged
/// against the stored ones with the LIGGGHTS ensemble's spread (talus's
/// side and YADE's single run borrow it).
fn validate_packing_poly_once(extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "validate",
        "--cases",
        "packing-poly",
        "--engine",
        "cpu",
        "--realizations",
        "1",
    ];
    args.extend_from_slice(extra);
    talus(&args)
}

#[test]
fn lowered_friction_on_packing_poly_fails_the_gate_and_junit_names_the_metric() {
    let dir = tempfile::tempdir().unwrap();
    let junit = dir.path().join("junit.xml");
    let o = validate_packing_poly_once(&[
        "--perturb",
        "friction=0.1",
        "--junit",
        junit.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    eprintln!("{stdout}");
    assert_eq!(o.status.code(), Some(1), "a regression exits 1: {stdout}");
    let xml = std::fs::read_to_string(&junit).unwrap();
    // Frictionless-ish spheres pack denser: the packing fraction must be
    // among the failures, named in the JUnit file.
    assert!(xml.contains("<failure message=\"phi_central:"), "{xml}");
    assert!(stdout.contains("FAIL"), "{stdout}");
    // The same run unperturbed passes: the failure is the perturbation's.
    let o = validate_packing_poly_once(&[]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "unperturbed: {stdout}");
}

/// φ of the central box by counting random points inside spheres: 4e6
/// points give a standard error of 2.5e-4 at φ = 0.6.
fn monte_carlo_packing_fraction(
    spheres: &[talus::physics::sphere::Sphere],
    lo: Vec3,
    hi: Vec3,
) -> f64 {
    let cell = 0.005;
    let key = |x: &Vec3| {
        (
            (x.x / cell).floor() as i64,
            (x.y / cell).floor() as i64,
            (x.z / cell).floor() as i64,
        )
    };
    let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<usize>> = Default::default();
    for (i, s) in spheres.iter().enumerate() {
        grid.entry(key(&s.position_m)).or_default().push(i);
    }
    let mut rng = SeededRng::new(12345);
    let n = 4_000_000;
    let mut inside = 0u64;
    for _ in 0..n {
        let p = Vec3::new(
            rng.uniform_in(lo.x, hi.x),
            rng.uniform_in(lo.y, hi.y),
            rng.uniform_in(lo.z, hi.z),
        );
        let (cx, cy, cz) = key(&p);
        let hit = (-1..=1).any(|dx| {
            (-1..=1).any(|dy| {
                (-1..=1).any(|dz| {
                    grid.get(&(cx + dx, cy + dy, cz + dz)).is_some_and(|m| {
                        m.iter()
                            .any(|&i| (spheres[i].position_m - p).norm() < spheres[i].radius_m)
                    })
                })
            })
        });
        inside += hit as u64;
    }
    inside as f64 / n as f64
}

#[test]
fn exact_packing_fraction_of_the_references_agrees_with_monte_carlo() {
    let thresholds = Thresholds::load(&common::repo().join("reference/thresholds.toml")).unwrap();
    let (lo, hi) = thresholds.cases["packing-poly"].sampling_box.unwrap();
    let s = common::load(&common::reference_scenario("packing-poly"));
    for code in Code::ALL {
        let r = reference::load_in(&s, code, reference::Storage::Ensemble).unwrap();
        let spheres: Vec<_> = r
            .record
            .final_state
            .spheres
            .iter()
            .map(|(_, s)| *s)
            .collect();
        let exact = talus::metrics::packing::packing_fraction(
            spheres.iter().map(|s| (&s.position_m, s.radius_m)),
            &lo,
            &hi,
        );
        let estimate = monte_carlo_packing_fraction(&spheres, lo, hi);
        eprintln!(
            "packing-poly/{}: φ exact {exact:.5}, Monte Carlo {estimate:.5}",
            code.name()
        );
        assert!(
            (exact - estimate).abs() < 1e-3,
            "{}: {exact} vs {estimate}",
            code.name()
        );
    }
}

/// An SVG plot's width and height, its drawn shapes and texts, and the
/// smallest font size of its texts (px).
fn svg_content(path: &Path) -> (u32, u32, usize, usize, f64) {
    let svg = std::fs::read_to_string(path).unwrap();
    let attribute = |tag: &str, name: &str| -> Option<String> {
        let start = tag.find(&format!(" {name}=\""))? + name.len() + 3;
        Some(tag[start..].split('"').next()?.to_string())
    };
    let root = &svg[svg.find("<svg").expect("an SVG")..];
    let root = &root[..root.find('>').unwrap()];
    let size = |name| {
        attribute(root, name)
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    };
    let shapes = [
        "<polyline",
        "<path",
        "<circle",
        "<rect",
        "<polygon",
        "<line",
    ]
    .iter()
    .map(|t| svg.matches(t).count())
    .sum();
    let texts: Vec<&str> = svg.split("<text").skip(1).collect();
    let smallest = texts
        .iter()
        .filter_map(|t| attribute(&t[..t.find('>').unwrap_or(t.len())], "font-size"))
        .filter_map(|v| v.trim_end_matches("px").parse::<f64>().ok())
        .fold(f64::INFINITY, f64::min);
    (size("width"), size("height"), shapes, texts.len(), smallest)
}

/// Share of pixels that are not (near) white, and the number of distinct
/// colours.
fn image_content(path: &Path) -> (u32, u32, f64, usize) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let pixels: Vec<&[u8]> = buf[..info.buffer_size()].chunks(channels).collect();
    let inked = pixels
        .iter()
        .filter(|p| p[..3].iter().any(|&c| c < 200))
        .count();
    let colours: std::collections::HashSet<Vec<u8>> =
        pixels.iter().map(|p| p[..3].to_vec()).collect();
    (
        info.width,
        info.height,
        inked as f64 / pixels.len() as f64,
        colours.len(),
    )
}

#[test]
fn the_report_has_real_plots_renders_in_chromium_and_re_renders() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let history = dir.path().join("history.csv");
    for _ in 0..2 {
        let o = talus(&[
            "validate",
            "--cases",
            "collision-pair,energy-elastic,packing-small",
            "--engine",
            "cpu",
            "--realizations",
            "2",
            "--report",
            report.to_str().unwrap(),
            "--history",
            history.to_str().unwrap(),
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stdout)
        );
    }
    let rows = std::fs::read_to_string(&history).unwrap().lines().count();
    assert_eq!(rows, 3, "a header and one row per run");

    let plots: Vec<_> = std::fs::read_dir(&report)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "svg"))
        .collect();
    for kind in [
        "kinetic_energy",
        "impact_force",
        "energy_drift",
        "phi_profile",
        "overlaps",
        "trend_",
    ] {
        assert!(
            plots
                .iter()
                .any(|p| p.file_name().unwrap().to_string_lossy().contains(kind)),
            "a {kind} plot"
        );
    }
    for p in &plots {
        let (w, h, shapes, texts, smallest_font) = svg_content(p);
        assert!(w >= 600 && h >= 400, "{}", p.display());
        assert!(
            shapes > 3 && texts > 5,
            "{} looks blank: {shapes} shapes, {texts} texts",
            p.display()
        );
        // Legible at the page's width: no text under 14 px.
        assert!(
            smallest_font >= 14.0,
            "{}: a {smallest_font} px text",
            p.display()
        );
    }
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    for p in &plots {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            html.contains(&format!("src=\"{name}\"")),
            "index.html shows {name}"
        );
    }

    // The header names the commit and the machine, and the verdicts come
    // first: a summary above the table.
    assert!(!html.contains("commit unknown"), "a commit in the header");
    assert!(html.contains("; machine "), "the machine in the header");
    let summary_at = html
        .find("metrics passed, in 3 cases")
        .expect("a verdict summary");
    assert!(
        summary_at < html.find("<table>").unwrap(),
        "the summary above the table"
    );

    // Headless Chromium (Debian `chromium`, installed by scripts/test), at a
    // desktop and a narrow width. The screenshots are kept in the test's
    // output folder (target/tmp/report-screenshots/) for a person to look at.
    let shots = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("report-screenshots");
    std::fs::create_dir_all(&shots).unwrap();
    for width in [1400, 800] {
        let shot = shots.join(format!("report-{width}px.png"));
        let status = Command::new("chromium")
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--hide-scrollbars",
                &format!("--window-size={width},2400"),
            ])
            .arg(format!("--screenshot={}", shot.display()))
            .arg(format!("file://{}", report.join("index.html").display()))
            .env("HOME", dir.path())
            .output()
            .expect("chromium runs (scripts/test installs it)");
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        let (w, h, inked, colours) = image_content(&shot);
        eprintln!(
            "screenshot {} {w}×{h}: {:.1} % inked, {colours} colours",
            shot.display(),
            100.0 * inked
        );
        // A blank page is one colour with nothing inked; the report is
        // text, a table and plots (measured at 1280 px: 4.6 % of the pixels
        // inked, ~5000 colours).
        assert!(
            w == width && inked > 0.02 && colours > 50,
            "the page rendered with content at {width} px"
        );
    }

    // packing-small's curves are drawn as ensembles: every engine's mean
    // and band, saved for the re-render.
    let bands = std::fs::read_to_string(report.join("data/packing-small/bands.csv")).unwrap();
    for engine in ["cpu", "liggghts", "yade"] {
        for curve in ["kinetic_energy", "phi_profile"] {
            assert!(
                bands.contains(&format!("\n{engine},{curve},")),
                "bands.csv has {engine}'s {curve}"
            );
        }
    }
    assert!(bands.contains("\ncpu,phi_profile,2,"), "talus ran 2");

    // Re-render from the saved folder alone: the same pictures.
    let drawn: Vec<Vec<u8>> = plots.iter().map(|p| std::fs::read(p).unwrap()).collect();
    for p in &plots {
        std::fs::remove_file(p).unwrap();
    }
    std::fs::remove_file(report.join("index.html")).unwrap();
    let o = talus(&[
        "report",
        report.to_str().unwrap(),
        "--history",
        history.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (p, before) in plots.iter().zip(&drawn) {
        assert!(
            std::fs::read(p).is_ok_and(|now| &now == before),
            "{} re-rendered as drawn",
            p.display()
        );
    }
    assert_eq!(
        std::fs::read_to_string(report.join("index.html")).unwrap(),
        html
    );
}

#[test]
fn a_stale_reference_stops_validate_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let refs = dir.path().join("reference");
    std::fs::create_dir_all(refs.join("collision-pair/liggghts")).unwrap();
    std::fs::create_dir_all(refs.join("collision-pair/yade")).unwrap();
    let source = common::repo().join("reference");
    std::fs::copy(source.join("thresholds.toml"), refs.join("thresholds.toml")).unwrap();
    for f in [
        "spheres.csv",
        "liggghts/meta.toml",
        "liggghts/series.csv",
        "liggghts/final.csv",
        "liggghts/trajectories.csv",
        "yade/meta.toml",
        "yade/series.csv",
        "yade/final.csv",
        "yade/trajectories.csv",
    ] {
        std::fs::copy(
            source.join("collision-pair").join(f),
            refs.join("collision-pair").join(f),
        )
        .unwrap();
    }
    let scenario = std::fs::read_to_string(source.join("collision-pair/scenario.toml")).unwrap();
    std::fs::write(
        refs.join("collision-pair/scenario.toml"),
        scenario.replace("duration_s = 1.0e-3", "duration_s = 1.1e-3"),
    )
    .unwrap();
    let o = talus(&[
        "validate",
        "--cases",
        "collision-pair",
        "--engine",
        "cpu",
        "--references",
        refs.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("stale") && stderr.contains("liggghts/meta.toml"),
        "{stderr}"
    );
}

/// Two validate runs into one report folder: the second is refused while
/// the first holds the folder; a validate killed with SIGKILL leaves no
/// index.html (the page is written last) and no stale lock.
#[test]
fn a_report_folder_is_written_by_one_validate_at_a_time_and_a_killed_one_leaves_no_page() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let args = [
        "validate",
        "--engine",
        "cpu",
        "--cases",
        "packing-small",
        "--realizations",
        "1",
        "--report",
        report.to_str().unwrap(),
    ];
    let mut first = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let lock = report.join(talus::output::lock::LOCK_FILE);
    let started = std::time::Instant::now();
    while !std::fs::read_to_string(&lock).is_ok_and(|t| t.contains("pid")) {
        assert!(
            started.elapsed().as_secs() < 60,
            "the first validate never locked"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let second = talus(&args);
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("being written by another talus"),
        "{stderr}"
    );
    assert!(stderr.contains(&format!("pid {}", first.id())), "{stderr}");

    first.kill().unwrap();
    first.wait().unwrap();
    assert!(
        !report.join("index.html").exists(),
        "a killed validate wrote no page"
    );
    // The lock died with the process: the next validate completes.
    let third = talus(&args);
    assert_eq!(
        third.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&third.stderr)
    );
    assert!(report.join("index.html").exists());
}

/// `talus sensitivity` on packing-small with one talus realization per run
/// (judged with the references' spread): Young's modulus doubled shrinks
/// the Hertz overlaps by 2^(−2/3) = 0.63, tens of standard errors, and the
/// table says the gate detects it by the mean overlap; the unperturbed run
/// passes.
#[test]
fn sensitivity_finds_a_doubled_youngs_modulus_in_the_overlaps() {
    let dir = tempfile::tempdir().unwrap();
    let o = talus(&[
        "sensitivity",
        "--cases",
        "packing-small",
        "--engine",
        "cpu",
        "--realizations",
        "1",
        "--perturb",
        "youngs_modulus*=2",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("sensitivity.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["baseline"]["cases"][0]["talus_realizations"], 1);
    let detected = json["detected_by"][0][1].as_array().unwrap();
    assert!(
        detected
            .iter()
            .any(|m| m == "packing-small/overlap_mean_rel"),
        "{stdout}"
    );
    let shift = json["responses"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["metric"] == "overlap_mean_rel")
        .unwrap()["shift"]
        .as_f64()
        .unwrap();
    let base = json["baseline"]["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["metric"] == "overlap_mean_rel")
        .unwrap()["talus"]
        .as_f64()
        .unwrap();
    // Hertz under the same loads: δ ∝ E^(−2/3).
    let ratio = (base + shift) / base;
    assert!((ratio - 0.63).abs() < 0.08, "overlap ratio {ratio}");
    assert!(stdout.contains("Unperturbed run: passes"), "{stdout}");
    assert!(std::fs::read_to_string(dir.path().join("sensitivity.md"))
        .unwrap()
        .contains("youngs_modulus*=2"));
    // The folder is also the unperturbed run's report, with the table; a
    // re-render keeps it, and a validate report written there drops it.
    let page = || std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    let with_table = page();
    assert!(
        with_table.contains("<h2 id=\"sensitivity\">")
            && with_table.contains("<th>youngs_modulus*=2</th>")
            && with_table.contains("<td class=\"fail\"><b>"),
        "{with_table}"
    );
    assert!(dir.path().join("packing-small_phi_profile.svg").exists());
    std::fs::remove_file(dir.path().join("index.html")).unwrap();
    let o = talus(&["report", dir.path().to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(page(), with_table);
}

/// `--realization-offset 16`: talus runs cloud 16, which no reference ran
/// (they hold 0..15), and says so in the summary.
#[test]
fn a_realization_offset_runs_clouds_the_references_never_ran() {
    let o = talus(&[
        "validate",
        "--cases",
        "packing-small",
        "--engine",
        "cpu",
        "--realizations",
        "1",
        "--realization-offset",
        "16",
        "--json",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["cases"][0]["first_realization"], 16, "{stdout}");
    assert_eq!(json["cases"][0]["reference_realizations"], 16, "{stdout}");
    let phi = json["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["metric"] == "phi_central")
        .unwrap();
    assert_eq!(phi["realizations"]["talus"].as_array().unwrap().len(), 1);
    assert_eq!(phi["realizations"]["yade"].as_array().unwrap().len(), 16);
    assert_eq!(o.status.code(), Some(0), "{stdout}");
}
