//! The main job's page: rendered in a real browser (headless Chromium, installed by `.ci/run`),
//! the screenshot is not blank, every image the page references exists and decodes; and an
//! interrupted `mmi run` leaves the previous report intact.
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn mmi() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mmi"))
}

fn run_report(out: &Path) {
    let o = mmi()
        .args(["--quiet", "run", "tests/data/small.toml", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `src="..."` and `href="..."` targets of a page.
fn links(html: &str, attr: &str) -> Vec<String> {
    let key = format!("{attr}=\"");
    html.split(&key)
        .skip(1)
        .filter_map(|s| s.split('"').next())
        .map(String::from)
        .collect()
}

fn chromium() -> Option<PathBuf> {
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
}

#[test]
fn page_renders_in_a_browser_and_every_image_decodes() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("report");
    run_report(&out);
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("Theorem 1"), "verdicts missing");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    for k in ["modes", "nominal", "check", "compare", "sweeps", "timing_s"] {
        assert!(summary.get(k).is_some(), "summary.json lacks {k}");
    }
    let imgs = links(&html, "src");
    assert!(imgs.len() >= 4, "only {} images", imgs.len());
    for src in &imgs {
        assert!(!src.contains("://"), "{src} is not a relative path");
        let img = image::open(out.join(src)).unwrap_or_else(|e| panic!("{src}: {e}"));
        assert!(img.width() > 100 && img.height() > 100, "{src}");
    }
    for href in links(&html, "href") {
        assert!(out.join(&href).exists(), "{href} missing");
    }

    let Some(browser) = chromium() else {
        // CI installs chromium (.ci/run); on a developer machine without it, say so and fail
        // only where the browser is promised
        assert!(std::env::var("CI").is_err(), "chromium missing on CI");
        eprintln!("chromium not installed: browser rendering not checked");
        return;
    };
    let shot = t.path().join("shot.png");
    let profile = t.path().join("profile");
    let st = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",
            "--hide-scrollbars",
            // tall enough to reach the first figures below the verdicts, which carry their
            // intervals and the agreement sentence (with few runs they read UNDECIDED, amber)
            "--window-size=1200,4000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", out.join("index.html").display()))
        .output()
        .unwrap();
    assert!(
        shot.exists(),
        "no screenshot: {}",
        String::from_utf8_lossy(&st.stderr)
    );
    let img = image::open(&shot).unwrap().to_rgb8();
    let (mut dark, mut blue) = (0usize, 0usize);
    for p in img.pixels() {
        let [r, g, b] = p.0;
        if (r as u32 + g as u32 + b as u32) < 300 {
            dark += 1;
        }
        if b > 150 && r < 100 {
            blue += 1;
        }
    }
    let n = (img.width() * img.height()) as usize;
    // text and figures: a blank page has no dark pixels at all
    assert!(
        dark > n / 200,
        "screenshot looks blank: {dark} dark pixels of {n}"
    );
    assert!(blue > 0, "no coloured figure content in the screenshot");
}

#[test]
fn an_interrupted_run_leaves_the_previous_report_intact() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("report");
    run_report(&out);
    let before = std::fs::read(out.join("index.html")).unwrap();
    let summary_before = std::fs::read(out.join("summary.json")).unwrap();
    // the second run is killed midway (after it has started writing its partial folder)
    let mut child = mmi()
        .args(["--quiet", "run", "tests/data/small.toml", "--out"])
        .arg(&out)
        .spawn()
        .unwrap();
    let partial = t.path().join(".report.partial");
    let start = Instant::now();
    while !partial.join("nominal").exists() && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(partial.exists(), "the run never started its partial folder");
    child.kill().unwrap();
    let _ = child.wait();
    assert_eq!(std::fs::read(out.join("index.html")).unwrap(), before);
    assert_eq!(
        std::fs::read(out.join("summary.json")).unwrap(),
        summary_before
    );
    // a new run completes and replaces it
    run_report(&out);
    assert!(!partial.exists(), "the partial folder was left behind");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let old: serde_json::Value = serde_json::from_slice(&summary_before).unwrap();
    // identical numbers on regeneration (timings aside)
    assert_eq!(summary["check"], old["check"]);
    assert_eq!(summary["nominal"], old["nominal"]);
}

#[test]
fn the_sweeps_of_the_file_are_run_and_shown_as_mmi_sweep_computes_them() {
    let t = tempfile::tempdir().unwrap();
    let exp = t.path().join("with-sweep.toml");
    let mut text = std::fs::read_to_string("tests/data/small.toml").unwrap();
    text += r#"
[[sweep]]
name = "prox"
params = ["controller.mmi.base.proximity=0.6:0.8:2", "controller.mmi.actuator.proximity=0.5:0.7:2"]
runs = 2
plant = "rigid"
"#;
    std::fs::write(&exp, text).unwrap();
    let out = t.path().join("report");
    let o = mmi()
        .args(["--quiet", "run"])
        .arg(&exp)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let sw = &summary["sweeps"][0];
    assert_eq!(sw["name"], "prox");
    assert_eq!(sw["plant"], "rigid");
    assert_eq!(sw["reference"], "harmonic");
    assert_eq!(sw["runs"], 2);
    assert_eq!(sw["params"].as_array().unwrap().len(), 2);
    let pts = sw["points"].as_array().unwrap();
    assert_eq!(pts.len(), 4);
    assert!(out.join("sweep-prox/sweep.csv").exists());

    // the same sweep by `mmi sweep` (the sweeps removed from the file, as the job does)
    let plain = t.path().join("plain.toml");
    std::fs::copy("tests/data/small.toml", &plain).unwrap();
    let sweep_out = t.path().join("sweep");
    let o = mmi()
        .args(["--quiet", "sweep"])
        .arg(&plain)
        .args([
            "--plant",
            "rigid",
            "--runs",
            "2",
            "--param",
            "controller.mmi.base.proximity=0.6:0.8:2",
            "--param",
            "controller.mmi.actuator.proximity=0.5:0.7:2",
            "--no-figures",
            "--out",
        ])
        .arg(&sweep_out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let direct: serde_json::Value =
        serde_json::from_slice(&std::fs::read(sweep_out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(&direct["results"], &sw["points"]);

    // the page shows the sweep's table and its figures, which exist and decode
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("Sweep prox"), "no sweep table");
    let maps: Vec<String> = links(&html, "src")
        .into_iter()
        .filter(|s| s.starts_with("sweep-prox/"))
        .collect();
    assert_eq!(maps.len(), 4, "{maps:?}");
    for src in &maps {
        let img = image::open(out.join(src)).unwrap_or_else(|e| panic!("{src}: {e}"));
        assert!(img.width() > 100, "{src}");
    }
}
