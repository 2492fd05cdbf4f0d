//! A diverged draw inside a batch, from a physical cause: the foundation spring `k1` drawn
//! over [-20000, 40000] N/m (Latin hypercube, 6 draws: one at -17,000 N/m, the others above
//! -1,900 N/m). A softening support that stiff pushes harder than the 3000 N actuator can
//! hold beyond 18 cm, and that draw's cart leaves the 50 m bound at 1.15 s. `mmi check`
//! (with Theorem 2), its shards merged, `mmi compare` and `mmi sweep` all finish with exit 0,
//! count the draw in `diverged`/`diverged_runs`, fail it, and keep NaN and infinity out of the
//! JSON, the pooled statistics and the figures.
use std::path::{Path, PathBuf};
use std::process::Command;

fn mmi(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mmi"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(args: &[&str]) {
    let o = mmi(args);
    assert!(
        o.status.success(),
        "{args:?}: exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// tests/data/small.toml with `k1` the only uncertain quantity.
fn experiment(dir: &Path, theorem2: bool) -> PathBuf {
    let text = std::fs::read_to_string("tests/data/small.toml").unwrap();
    let a = text.find("params.cart_mass").unwrap();
    let b = text.find("[check]").unwrap();
    let mut t = format!(
        "{}params.k1 = {{ dist = \"uniform\", lo = -20000.0, hi = 40000.0 }}\n\n{}",
        &text[..a],
        &text[b..]
    )
    .replace("sampler = \"random\"", "sampler = \"lhs\"");
    if theorem2 {
        t = t.replace("theorem2 = false", "theorem2 = true");
    }
    assert!(t.contains("sampler = \"lhs\""));
    let p = dir.join(if theorem2 { "div-t2.toml" } else { "div.toml" });
    std::fs::write(&p, t).unwrap();
    p
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every number in `v` (JSON has no NaN: serde_json writes `null` for it). `null` is allowed
/// only where no number exists: a summary over no values (`n` = 0), the settling and overshoot
/// of a reference without jumps, Theorem 2 when off, and the far/near rate-spread ratio
/// (undefined when a class is empty, by construction).
fn no_stray_null(v: &serde_json::Value, path: &str, allowed: &dyn Fn(&str) -> bool) {
    match v {
        serde_json::Value::Null => {
            assert!(allowed(path) || documented_null(path), "null at {path}")
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                no_stray_null(x, &format!("{path}[{i}]"), allowed);
            }
        }
        serde_json::Value::Object(m) => {
            let empty = m.get("n").and_then(|n| n.as_u64()) == Some(0);
            for (k, x) in m {
                if empty && x.is_null() {
                    continue;
                }
                no_stray_null(x, &format!("{path}.{k}"), allowed);
            }
        }
        serde_json::Value::Number(n) => {
            assert!(n.as_f64().is_some_and(f64::is_finite), "{path}: {n}")
        }
        _ => {}
    }
}

/// Nulls the statistics define: `runs_needed` of a decided verdict, an end of a quantile's
/// distribution-free interval that no order statistic reaches (too few values), the reason of a
/// resolved highest-density region, the sequential rule of a fixed run count.
fn documented_null(path: &str) -> bool {
    path.ends_with(".runs_needed")
        || path.contains("_ci[")
        || path.ends_with(".hdr_reason")
        || path == ".sequential"
}

fn check_pngs(dir: &Path, at_least: usize) {
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "png") {
            let img = image::open(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert!(img.width() > 100 && img.height() > 100, "{}", p.display());
            n += 1;
        }
    }
    assert!(n >= at_least, "{}: {n} figures", dir.display());
}

fn check_json_checks(c: &serde_json::Value) {
    assert_eq!(c["runs"], 6);
    assert_eq!(c["diverged"], 1, "one draw diverges");
    let runs = c["diverged_runs"].as_array().unwrap();
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0][0], 1, "draw 1 (k1 = -17,000 N/m)");
    assert_eq!(c["theorem1"], false);
    for m in ["output", "base", "actuator"] {
        let r = &c["modules"][m];
        assert_eq!(r["decay_cut_runs"], 1, "{m}");
        assert!(
            r["decay_ratio_max"].as_f64().is_some_and(f64::is_finite),
            "{m}"
        );
        // an unresolved 95 % region (few pooled samples here) has no areas, and says why
        if r["hdr_resolved"] == false {
            assert!(r["hdr_reason"].is_string(), "{m}: {}", r["hdr_reason"]);
            for k in ["area_stable", "area_unstable", "area_quadrants"] {
                assert!(r[k].is_null(), "{m}.{k}: {}", r[k]);
            }
        } else {
            assert_eq!(r["hdr_resolved"], true, "{m}");
            for k in ["area_stable", "area_unstable"] {
                assert!(
                    r[k].as_f64().is_some_and(f64::is_finite),
                    "{m}.{k}: {}",
                    r[k]
                );
            }
        }
        for k in ["r_cross", "spread_ratio_e"] {
            assert!(
                r[k].as_f64().is_some_and(f64::is_finite),
                "{m}.{k}: {}",
                r[k]
            );
        }
    }
    // the note a reader sees names an unresolved region's reason, never a NaN area
    let note = c["paper_criteria_note"].as_str().unwrap();
    assert!(!note.contains("NaN"), "{note}");
    let n_unresolved = ["output", "base", "actuator"]
        .iter()
        .filter(|m| c["modules"][**m]["hdr_resolved"] == false)
        .count();
    assert_eq!(
        note.matches("areas not resolved").count(),
        n_unresolved,
        "{note}"
    );
    let unresolved: Vec<String> = ["output", "base", "actuator"]
        .iter()
        .filter(|m| c["modules"][**m]["hdr_resolved"] == false)
        .map(|m| format!(".modules.{m}."))
        .collect();
    let allowed = |p: &str| {
        unresolved.iter().any(|m| {
            p.starts_with(m.as_str())
                && ["area_stable", "area_unstable", "area_quadrants"]
                    .iter()
                    .any(|k| p.ends_with(k))
        }) || p.ends_with(".spread_ratio_rate_far_near")
            || p == ".theorem2"
            || p == ".settings.modes"
            || p == ".robust"
            || p == ".level_b_failing_draws"
            // Theorem 2's optional numbers: no draw in the envelope, no contraction, ...
            || (p.starts_with(".robust.")
                && [
                    ".empirical_max",
                    ".empirical_max_all",
                    ".bound",
                    ".bound_box",
                    ".beta_sup_box",
                    ".ball_inside",
                    ".level_b",
                ]
                .iter()
                .any(|k| p.ends_with(k)))
            || (p.starts_with(".robust.level_b_runs.runs[") && p.ends_with(']'))
            // a draw whose level-B replay never reached a finite instant (the diverged one)
            || (p.starts_with(".level_b_failing_draws.draws[")
                && (p.ends_with(".level_b") || p.ends_with(".level_b_pass")))
    };
    no_stray_null(c, "", &allowed);
}

#[test]
fn a_diverged_draw_in_check_and_its_merge() {
    let t = tempfile::tempdir().unwrap();
    let exp = experiment(t.path(), true);
    let out = t.path().join("check");
    ok(&[
        "--quiet",
        "check",
        s(&exp),
        "--plant",
        "rigid",
        "--runs",
        "6",
        "--out",
        s(&out),
    ]);
    let c = json(&out.join("check.json"));
    check_json_checks(&c);
    // the runs' rows: the diverged draw fails everything
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut rows = csv.lines();
    let head: Vec<&str> = rows.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let row: Vec<&str> = rows.nth(1).unwrap().split(',').collect();
    assert_eq!(row[col("stop")], "diverged");
    assert_eq!(row[col("theorem1")], "false");
    assert_eq!(row[col("ground_truth")], "false");
    let k1: f64 = row[col("plant.k1")].parse().unwrap();
    assert!(k1 < -15000.0, "{k1}");
    // Theorem 2's level B on the failing draws includes the diverged one
    let f = &c["level_b_failing_draws"];
    let idx: Vec<u64> = f["draws"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["index"].as_u64().unwrap())
        .collect();
    assert!(idx.contains(&1), "{idx:?}");
    assert_eq!(f["failing"].as_u64().unwrap() as usize, idx.len());
    let d1 = f["draws"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["index"] == 1)
        .unwrap();
    assert!(d1["reasons"]
        .as_array()
        .unwrap()
        .contains(&serde_json::json!("diverged")));
    // the pooled figures decode
    check_pngs(&out, 2);

    // two shards merged: the same check.json (a part file holds the infinite decay ratio)
    let parts = t.path().join("parts");
    for k in ["0/2", "1/2"] {
        ok(&[
            "--quiet",
            "check",
            s(&exp),
            "--plant",
            "rigid",
            "--runs",
            "6",
            "--shard",
            k,
            "--out",
            s(&parts),
        ]);
    }
    std::fs::copy(&exp, parts.join("experiment.toml")).unwrap();
    let merged = t.path().join("merged");
    ok(&[
        "--quiet",
        "merge",
        s(&parts.join("part-0-of-2.json")),
        s(&parts.join("part-1-of-2.json")),
        "--out",
        s(&merged),
    ]);
    let m = json(&merged.join("check.json"));
    assert_eq!(m, c, "merged shards differ from one machine");
}

#[test]
fn a_diverged_draw_in_compare() {
    let t = tempfile::tempdir().unwrap();
    let exp = experiment(t.path(), false);
    let out = t.path().join("compare");
    ok(&[
        "--quiet",
        "compare",
        s(&exp),
        "--plant",
        "rigid",
        "--runs",
        "6",
        "--controllers",
        "mmi,pd",
        "--out",
        s(&out),
    ]);
    let c = json(&out.join("compare.json"));
    let mmi_c = &c["controllers"]["mmi"];
    assert_eq!(mmi_c["diverged"], 1, "{mmi_c}");
    assert_eq!(mmi_c["theorem1"], false);
    assert!(c["controllers"]["pd"]["diverged"].as_u64().unwrap() >= 1);
    let allowed = |p: &str| {
        // the harmonic has no jumps
        p.contains("settling") || p.contains("overshoot")
    };
    no_stray_null(&c, "", &allowed);
    check_pngs(&out, 4);
    // MMI's rows equal `mmi check`'s (the same draws)
    let rows = std::fs::read_to_string(out.join("runs-mmi.csv")).unwrap();
    assert_eq!(
        rows.lines().filter(|l| l.contains(",diverged,")).count(),
        1,
        "{rows}"
    );
}

#[test]
fn a_diverged_draw_in_a_sweep() {
    let t = tempfile::tempdir().unwrap();
    let exp = experiment(t.path(), false);
    let out = t.path().join("sweep");
    ok(&[
        "--quiet",
        "sweep",
        s(&exp),
        "--plant",
        "rigid",
        "--runs",
        "6",
        "--param",
        "controller.mmi.base.proximity=0.7:0.8:2",
        "--out",
        s(&out),
    ]);
    let j = json(&out.join("sweep.json"));
    let pts = j["results"].as_array().unwrap();
    assert_eq!(pts.len(), 2);
    for p in pts {
        assert_eq!(p["diverged"], 1, "{p}");
        assert_eq!(p["theorem1"], false);
        for k in [
            "tip_rms_median_m",
            "tip_rms_p95_m",
            "saturated_fraction_median",
        ] {
            assert!(p[k].as_f64().is_some_and(f64::is_finite), "{k}: {}", p[k]);
        }
    }
    let allowed = |p: &str| p.contains("settling") || p.contains("overshoot");
    no_stray_null(&j, "", &allowed);
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert!(
        !csv.to_lowercase().contains("nan") && !csv.contains("inf"),
        "{csv}"
    );
    check_pngs(&out, 2);
}
