//! The main job's page: rendered in a real browser (headless Chromium found on the PATH as
//! `chromium`, `chromium-browser` or `google-chrome`; installed by `.ci/run`, a failure there
//! when missing, skipped with a message elsewhere), the browser exits 0 and its screenshot is a
//! PNG 1400 px wide and not blank, every image the page references exists and decodes; and an
//! interrupted `mmi run` leaves the previous report intact.
use crate::util::mmi;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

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

/// The browser: the first of `chromium`, `chromium-browser`, `google-chrome` on the PATH.
fn chromium() -> Option<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let path = std::env::var_os("PATH")?;
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .flat_map(|name| std::env::split_paths(&path).map(move |d| d.join(name)))
        .find(|p| {
            std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        })
}

/// On CI (`CI` set, as `.ci/run` is run with `CI=true`), where the browser is promised.
fn on_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "false" && v != "0")
}

/// The width and height of a PNG file from its signature and IHDR chunk (`None`: not a PNG).
fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    const SIG: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    if bytes.len() < 24 || bytes[..8] != SIG || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    Some((be(&bytes[16..20]), be(&bytes[20..24])))
}

/// The screenshot's width: the browser window's.
const SHOT_WIDTH: u32 = 1400;

/// Nothing raw, a contents list linking every section, every figure inside a section beside
/// a verdict (the nominal runs aside: they have no verdict), Theorem 2's margin and worst case
/// as tables.
fn page_structure(html: &str) {
    for raw in ["{\"", "\":{", "\":[", "null"] {
        assert!(!html.contains(raw), "raw JSON on the page: {raw}");
    }
    let nav = html
        .split("<nav>")
        .nth(1)
        .and_then(|s| s.split("</nav>").next())
        .expect("no contents list");
    let targets = links(nav, "href");
    assert!(targets.len() >= 6, "{targets:?}");
    for t in &targets {
        let id = t.strip_prefix('#').expect("contents links are in-page");
        assert!(
            html.contains(&format!("<section id=\"{id}\">")),
            "contents link {t} has no section"
        );
    }
    let sections: Vec<&str> = html.split("<section id=").skip(1).collect();
    for id in [
        "verdicts",
        "nominal",
        "check-harmonic",
        "check-rectangular",
        "experiment",
    ] {
        assert!(
            targets.contains(&format!("#{id}")),
            "contents lacks {id}: {targets:?}"
        );
    }
    let mut with_figures = 0;
    for sec in &sections {
        let id = sec.split('"').nth(1).unwrap_or_default();
        if sec.contains("<img") {
            with_figures += 1;
            if id != "nominal" {
                let verdict = sec.find("class=\"verdict\"").expect(id);
                let first_img = sec.find("<img").unwrap();
                assert!(verdict < first_img, "{id}: figures before the verdict");
            }
        }
    }
    assert!(with_figures >= 3, "figures in {with_figures} sections");
    // every verdict line links its section
    let verdicts = sections
        .iter()
        .find(|s| s.starts_with("\"verdicts\""))
        .unwrap();
    let lines = verdicts.matches("<li>").count();
    assert!(lines >= 2);
    assert_eq!(
        links(verdicts, "href").len(),
        lines,
        "a verdict without its link"
    );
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
    page_structure(&html);
    let imgs = links(&html, "src");
    assert!(imgs.len() >= 4, "only {} images", imgs.len());
    for src in &imgs {
        assert!(!src.contains("://"), "{src} is not a relative path");
        let img = image::open(out.join(src)).unwrap_or_else(|e| panic!("{src}: {e}"));
        assert!(img.width() > 100 && img.height() > 100, "{src}");
    }
    for href in links(&html, "href") {
        // in-page links are checked by page_structure
        if !href.starts_with('#') {
            assert!(out.join(&href).exists(), "{href} missing");
        }
    }

    let Some(browser) = chromium() else {
        // CI installs chromium (.ci/run): missing there is a failure; on a developer's
        // machine without it, say so
        assert!(
            !on_ci(),
            "chromium missing on CI (none of chromium, chromium-browser, google-chrome on PATH)"
        );
        eprintln!(
            "SKIPPED: browser rendering not checked (no chromium, chromium-browser or \
             google-chrome on PATH)"
        );
        return;
    };
    let shot = t.path().join("shot.png");
    let profile = t.path().join("profile");
    let st = Command::new(&browser)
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
        ])
        .arg(format!("--window-size={SHOT_WIDTH},4000"))
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", out.join("index.html").display()))
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{} exited with {}: {}",
        browser.display(),
        st.status,
        String::from_utf8_lossy(&st.stderr)
    );
    let bytes = std::fs::read(&shot).unwrap_or_else(|e| {
        panic!(
            "no screenshot {}: {e}; browser said: {}",
            shot.display(),
            String::from_utf8_lossy(&st.stderr)
        )
    });
    let Some((w, h)) = png_size(&bytes) else {
        panic!("{} is not a PNG ({} bytes)", shot.display(), bytes.len());
    };
    assert_eq!(
        w, SHOT_WIDTH,
        "screenshot {w}x{h}, not {SHOT_WIDTH} px wide"
    );
    assert!(h > 0);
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
    let partial = t.path().join(".report.mmi-partial");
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

/// Theorem 2 on the page: bounds, margins (level B computed by default, else "not computed"
/// with the setting that enables it) and worst cases as tables with parameter names and units,
/// level B on the failing draws; nothing raw.
#[test]
fn theorem2_tables_on_the_page() {
    use mmi_workbench::cli::{ControllerKind, PlantKind};
    use mmi_workbench::config::{Experiment, ReferenceKind};
    use mmi_workbench::montecarlo::check::{finalize, run_part, CheckSpec, Shard};
    use mmi_workbench::report::html::Page;
    use mmi_workbench::sim::run::RunContext;
    let text = std::fs::read_to_string("tests/data/small.toml")
        .unwrap()
        .replace("theorem2 = false", "theorem2 = true");
    for margin_b in [true, false] {
        let t = text.replace(
            "robust_draws = 20",
            &format!("robust_draws = 20\nlevel_b_margin = {margin_b}"),
        );
        let exp = Experiment::from_str(&t, Path::new("small-t2.toml")).unwrap();
        assert_eq!(exp.check.level_b_margin, margin_b);
        let ctx = RunContext::new(&exp, false).unwrap();
        let spec = CheckSpec {
            plant: PlantKind::Rigid,
            reference: ReferenceKind::Harmonic,
            controller: ControllerKind::Mmi,
            runs: 2,
        };
        let part = run_part(
            &ctx,
            &spec,
            Shard::ALL,
            &mmi_workbench::montecarlo::progress::Silent,
        )
        .unwrap();
        let (r, _, _) = finalize(&ctx, std::slice::from_ref(&part)).unwrap();
        assert_eq!(
            r.robust.as_ref().unwrap()["margin"]["level_b"].is_null(),
            !margin_b
        );
        assert!(r.level_b_failing_draws.is_some());
        let mut page = Page::new(&exp);
        page.check("harmonic", &r);
        let html = page.render(1.0);
        page_structure_raw(&html);
        for s in [
            "Robustness margin",
            "Worst cases",
            "<td>cart_mass</td><td>kg</td>",
            "<td>act_omega</td><td>rad/s</td>",
            "<td>youngs_modulus</td><td>Pa</td>",
            "(overall)",
            "Level B on the draws that fail the decisive verdict",
            "href=\"#check-harmonic\"",
        ] {
            assert!(html.contains(s), "{s} missing (level-B margin {margin_b})");
        }
        let not_computed = html.contains("not computed") && html.contains("level_b_margin = true");
        assert_eq!(not_computed, !margin_b, "level-B margin {margin_b}");
        let b_rows = html.matches("<tr><td>B</td>").count();
        assert_eq!(b_rows, if margin_b { 2 } else { 1 });
        // a margin found without a box search (the nominal plant fails) says so, and only it
        let m = &r.robust.as_ref().unwrap()["margin"];
        let zero = ["level_a", "level_b"]
            .iter()
            .flat_map(|l| ["base", "actuator"].map(|module| &m[l][module]))
            .filter(|v| v["evaluations"].as_u64() == Some(0))
            .count();
        assert_eq!(
            html.matches("fails at the nominal plant, so for every box")
                .count(),
            zero,
            "level-B margin {margin_b}"
        );
    }
}

fn page_structure_raw(html: &str) {
    for raw in ["{\"", "\":{", "\":[", "null", "level_a\"", "NaN"] {
        assert!(!html.contains(raw), "raw JSON on the page: {raw}");
    }
}
