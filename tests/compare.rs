//! `mmi compare`: every controller on the same draws; `compare.json` recomputed independently
//! from the per-run rows; MMI's rows identical to `mmi check`'s; shards merged byte-identical;
//! `timing.json` kept apart.
use crate::util::mmi;
use std::path::{Path, PathBuf};

const CONTROLLERS: [&str; 6] = ["mmi", "pd", "zv", "zvd", "lqr", "mpc"];

fn run(args: &[&str], dir: &Path) -> String {
    let o = mmi().args(args).arg("--out").arg(dir).output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn compare(dir: &Path, extra: &[&str]) -> String {
    let mut a = vec![
        "--quiet",
        "compare",
        "tests/data/small.toml",
        "--plant",
        "rigid",
        "--reference",
        "rectangular",
        "--no-figures",
    ];
    a.extend_from_slice(extra);
    run(&a, dir)
}

fn read(p: PathBuf) -> Vec<u8> {
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn json(p: PathBuf) -> serde_json::Value {
    serde_json::from_slice(&read(p)).unwrap()
}

/// numpy's default quantile, written out independently of the crate's.
fn np_quantile(mut v: Vec<f64>, q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let pos = q * (v.len() - 1) as f64;
    let i = pos as usize;
    let frac = pos - i as f64;
    Some(if i + 1 < v.len() {
        v[i] * (1.0 - frac) + v[i + 1] * frac
    } else {
        v[i]
    })
}

fn column(rows: &[csv::StringRecord], head: &csv::StringRecord, name: &str) -> Vec<Option<f64>> {
    let j = head
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    rows.iter().map(|r| r[j].parse::<f64>().ok()).collect()
}

fn close(a: Option<f64>, b: &serde_json::Value, what: &str) {
    match (a, b.as_f64()) {
        (None, None) => {}
        (Some(a), Some(b)) => assert!(
            (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300),
            "{what}: rows give {a}, compare.json {b}"
        ),
        (a, _) => panic!("{what}: rows give {a:?}, compare.json {b}"),
    }
}

#[test]
fn summary_matches_the_rows_and_draws_are_shared() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path().join("c");
    let table = compare(&d, &[]);
    let r = json(d.join("compare.json"));
    assert_eq!(r["reference"], "rectangular");
    assert_eq!(r["runs"], 6);
    let mut params: Option<Vec<Vec<String>>> = None;
    for name in CONTROLLERS {
        assert!(table.contains(name), "the table lists {name}:\n{table}");
        let mut rd = csv::Reader::from_path(d.join(format!("runs-{name}.csv"))).unwrap();
        let head = rd.headers().unwrap().clone();
        let rows: Vec<_> = rd.records().map(|r| r.unwrap()).collect();
        assert_eq!(rows.len(), 6, "{name}");
        // the same draws for every controller: seed and sampled parameters agree
        let drawn: Vec<Vec<String>> = rows
            .iter()
            .map(|r| {
                head.iter()
                    .zip(r.iter())
                    .filter(|(h, _)| *h == "seed" || h.starts_with("plant."))
                    .map(|(_, v)| v.to_string())
                    .collect()
            })
            .collect();
        match &params {
            None => params = Some(drawn),
            Some(p) => assert_eq!(p, &drawn, "{name} ran other draws than mmi"),
        }
        let c = &r["controllers"][name];
        for m in [
            "residual_vibration_m",
            "settling_time_s",
            "overshoot_fraction",
            "saturated_fraction",
        ] {
            let v: Vec<f64> = column(&rows, &head, m).into_iter().flatten().collect();
            close(np_quantile(v.clone(), 0.5), &c[m], &format!("{name} {m}"));
            close(
                np_quantile(v, 0.95),
                &c[format!("{m}_p95")],
                &format!("{name} {m}_p95"),
            );
        }
        // a rectangle has no harmonic tip RMS
        assert!(c["tip_rms_error_m"].is_null(), "{name}");
        let gt: Vec<bool> = {
            let j = head.iter().position(|h| h == "ground_truth").unwrap();
            rows.iter().map(|r| &r[j] == "true").collect()
        };
        let share = gt.iter().filter(|&&g| g).count() as f64 / 6.0;
        close(
            Some(share),
            &c["stable_fraction"],
            &format!("{name} stable"),
        );
        let modules = c["judged_modules"].as_array().unwrap().len();
        assert_eq!(modules, if name == "mmi" { 3 } else { 2 }, "{name}");
    }
    // timing apart: every controller measured, and none of it in compare.json
    let tj = json(d.join("timing.json"));
    for name in CONTROLLERS {
        let ns = tj["controllers"][name]["step_time_ns"].as_f64().unwrap();
        assert!(ns > 0.0 && ns.is_finite(), "{name}: {ns}");
    }
    let text = String::from_utf8(read(d.join("compare.json"))).unwrap();
    assert!(!text.contains("step_time") && !text.contains("wall_s"));
}

#[test]
fn mmi_rows_equal_those_of_mmi_check() {
    let t = tempfile::tempdir().unwrap();
    let (c, k) = (t.path().join("c"), t.path().join("k"));
    compare(&c, &["--controllers", "mmi,pd"]);
    run(
        &[
            "--quiet",
            "check",
            "tests/data/small.toml",
            "--plant",
            "rigid",
            "--reference",
            "rectangular",
            "--no-figures",
        ],
        &k,
    );
    assert_eq!(
        read(c.join("runs-mmi.csv")),
        read(k.join("runs.csv")),
        "compare's MMI runs differ from check's"
    );
    let r = json(c.join("compare.json"));
    let k = json(k.join("check.json"));
    assert_eq!(r["controllers"]["mmi"]["theorem1"], k["theorem1"]);
    assert_eq!(
        r["controllers"]["mmi"]["theorem1_pass_fraction"],
        k["theorem1_pass_fraction"]
    );
    // the same intervals and decision as check's, for every controller
    for key in [
        "theorem1_pass_ci",
        "theorem1_pass_bound",
        "theorem1_decision",
        "runs_needed",
        "ground_truth_ci",
    ] {
        assert_eq!(r["controllers"]["mmi"][key], k[key], "{key}");
    }
    assert_eq!(r["confidence"], k["confidence"]);
    for name in ["mmi", "pd"] {
        let c = &r["controllers"][name];
        let n = r["runs"].as_u64().unwrap();
        let frac = c["theorem1_pass_fraction"].as_f64().unwrap();
        let ci = c["theorem1_pass_ci"].as_array().unwrap();
        let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
        assert!(lo <= frac && frac <= hi && hi - lo > 0.0, "{name}: {ci:?}");
        // a handful of draws cannot decide a 95 % pass
        assert!(n < 59);
        assert_ne!(c["theorem1_decision"], "pass", "{name}");
        assert_eq!(c["theorem1"], false, "{name}");
        let gt = c["ground_truth_ci"].as_array().unwrap();
        assert_eq!(gt.len(), 2);
        // order-statistic intervals of the medians: 6 draws are too few for a 95 % one
        let q = &c["quantile_ci"]["residual_vibration_m"];
        assert!(q["median_ci"].is_array() && q["p95_ci"].is_array(), "{q}");
    }
}

#[test]
fn shards_merged_equal_one_machine_and_merge_refuses_gaps() {
    let t = tempfile::tempdir().unwrap();
    let whole = t.path().join("whole");
    compare(&whole, &["--controllers", "mmi,lqr"]);
    let parts = t.path().join("parts");
    for s in ["0/3", "1/3", "2/3"] {
        compare(&parts, &["--controllers", "mmi,lqr", "--shard", s]);
    }
    // the merge finds the experiment beside the parts
    std::fs::copy("tests/data/small.toml", parts.join("experiment.toml")).unwrap();
    let p = |i: usize| {
        parts
            .join(format!("compare-part-{i}-of-3.json"))
            .display()
            .to_string()
    };
    let merged = t.path().join("merged");
    run(
        &["--quiet", "merge", &p(2), &p(0), &p(1), "--no-figures"],
        &merged,
    );
    for f in ["compare.json", "runs-mmi.csv", "runs-lqr.csv"] {
        assert_eq!(
            read(whole.join(f)),
            read(merged.join(f)),
            "{f}: merged differs from one machine"
        );
    }
    let tj = json(merged.join("timing.json"));
    assert_eq!(tj["shards"], 3);
    let o = mmi()
        .args(["--quiet", "merge", &p(0), &p(2), "--out"])
        .arg(t.path().join("bad"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("missing shard(s) 1/3"), "{err}");
}

#[test]
fn bad_inputs_are_refused_clearly() {
    let t = tempfile::tempdir().unwrap();
    for (args, needle) in [
        (vec!["--runs", "0"], "--runs must be at least 1"),
        (vec!["--shard", "3/3"], "need 0 <= i < n"),
        (vec!["--controllers", "mmi,foo"], "foo"),
    ] {
        let mut a = vec!["--quiet", "compare", "tests/data/small.toml"];
        a.extend(args);
        let o = mmi().args(&a).arg("--out").arg(t.path()).output().unwrap();
        assert!(!o.status.success(), "{a:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{a:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn thread_count_does_not_change_the_comparison() {
    let t = tempfile::tempdir().unwrap();
    let mut out = Vec::new();
    for threads in ["1", "2"] {
        let d = t.path().join(threads);
        let o = mmi()
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "--quiet",
                "compare",
                "tests/data/small.toml",
                "--plant",
                "rigid",
                "--controllers",
                "mmi,zvd,mpc",
                "--no-figures",
                "--out",
            ])
            .arg(&d)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        out.push(d);
    }
    for f in [
        "compare.json",
        "runs-mmi.csv",
        "runs-zvd.csv",
        "runs-mpc.csv",
    ] {
        assert_eq!(
            read(out[0].join(f)),
            read(out[1].join(f)),
            "{f} differs between 1 and 2 threads"
        );
    }
}
