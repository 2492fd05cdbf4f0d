//! `mmi tune`: identical `tune.json` at 1 and 2 threads; the best ranks at least as well as
//! candidate 0 (and is the history's best, recomputed here); `best.toml` pasted into the
//! experiment reproduces `best_score` as its candidate 0; bad input exits 2.
use crate::util::mmi;
use std::path::{Path, PathBuf};

fn tune(exp: &Path, out: &Path, threads: usize, extra: &[&str]) -> serde_json::Value {
    let o = mmi()
        .env("RAYON_NUM_THREADS", threads.to_string())
        .args(["--quiet", "tune"])
        .arg(exp)
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{extra:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&std::fs::read(out.join("tune.json")).unwrap()).unwrap()
}

fn small() -> PathBuf {
    PathBuf::from("tests/data/small.toml")
}

/// (meets_bounds, score) of an entry: the rank key.
fn key(h: &serde_json::Value) -> (bool, f64) {
    (
        h["meets_bounds"].as_bool().unwrap(),
        h["score"].as_f64().unwrap(),
    )
}

/// Is `a` ranked strictly before `b` (bounds met first, then the lower score)?
fn before(a: (bool, f64), b: (bool, f64)) -> bool {
    (a.0 && !b.0) || (a.0 == b.0 && a.1 < b.1)
}

#[test]
fn tune_json_is_identical_at_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["--controller", "mmi", "--budget", "40", "--draws", "2"];
    tune(&small(), &dir.path().join("a"), 1, &args);
    tune(&small(), &dir.path().join("b"), 2, &args);
    for f in ["tune.json", "best.toml"] {
        let a = std::fs::read(dir.path().join("a").join(f)).unwrap();
        let b = std::fs::read(dir.path().join("b").join(f)).unwrap();
        assert!(a == b, "{f} differs between 1 and 2 threads");
    }
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("a/tune.json")).unwrap()).unwrap();
    let keys: Vec<&String> = j.as_object().unwrap().keys().collect();
    let mut want = vec![
        "best",
        "best_score",
        "budget",
        "controller",
        "draws",
        "evaluations",
        "history",
    ];
    want.sort();
    assert_eq!(keys, want);
    assert_eq!(j["budget"], 40);
    assert_eq!(j["draws"], 2);
    assert_eq!(
        j["evaluations"].as_u64().unwrap() as usize,
        j["history"].as_array().unwrap().len()
    );
    assert!(j["evaluations"].as_u64().unwrap() <= 40);
}

#[test]
fn the_best_is_the_historys_best_and_never_worse_than_candidate_0() {
    let dir = tempfile::tempdir().unwrap();
    for (c, budget) in [("pd", "30"), ("lqr", "20")] {
        let out = dir.path().join(c);
        let j = tune(
            &small(),
            &out,
            2,
            &["--controller", c, "--budget", budget, "--draws", "1"],
        );
        let h = j["history"].as_array().unwrap();
        // candidate 0 is the experiment's own set
        let exp: toml::Table = toml::from_str(&std::fs::read_to_string(small()).unwrap()).unwrap();
        if c == "pd" {
            let pd = &exp["controller"]["pd"];
            assert_eq!(h[0]["params"]["kp"].as_f64(), pd["kp"].as_float());
            assert_eq!(h[0]["params"]["kd"].as_f64(), pd["kd"].as_float());
        }
        let best = (
            h.iter()
                .find(|e| e["params"] == j["best"])
                .map(|e| e["meets_bounds"].as_bool().unwrap())
                .unwrap(),
            j["best_score"].as_f64().unwrap(),
        );
        assert!(!before(key(&h[0]), best), "{c}: candidate 0 beats the best");
        for e in h {
            assert!(!before(key(e), best), "{c}: {e} beats the best");
        }
    }
}

/// `best.toml`'s section in place of the experiment's: candidate 0 of a budget-1 tuning is
/// then the best set, and its score must be `best_score`.
#[test]
fn best_toml_reproduces_best_score() {
    let dir = tempfile::tempdir().unwrap();
    for (c, extra) in [
        ("zv", vec!["--budget", "12"]),
        // the best is candidate 0 and the experiment has no [controller.zvd]: best.toml
        // writes the shared PD and shaper settings as ZVD's own section
        ("zvd", vec!["--budget", "1"]),
        ("mmi", vec!["--budget", "30", "--exponents", "free"]),
    ] {
        let out = dir.path().join(c);
        let mut args = vec!["--controller", c, "--draws", "1"];
        args.extend(&extra);
        let j = tune(&small(), &out, 2, &args);
        let best: toml::Table =
            toml::from_str(&std::fs::read_to_string(out.join("best.toml")).unwrap()).unwrap();
        let mut exp: toml::Table =
            toml::from_str(&std::fs::read_to_string(small()).unwrap()).unwrap();
        let section = best["controller"][c].clone();
        exp["controller"]
            .as_table_mut()
            .unwrap()
            .insert(c.into(), section);
        let pasted = dir.path().join(format!("{c}.toml"));
        std::fs::write(&pasted, toml::to_string(&exp).unwrap()).unwrap();
        let mut args1 = vec!["--controller", c, "--draws", "1", "--budget", "1"];
        if c == "mmi" {
            args1.extend(["--exponents", "free"]);
        }
        let again = tune(&pasted, &dir.path().join(format!("{c}-again")), 1, &args1);
        assert_eq!(again["history"][0]["params"], j["best"], "{c}");
        assert_eq!(again["best_score"], j["best_score"], "{c}");
        assert!(c == "zvd" || j["history"].as_array().unwrap().len() > 1);
    }
}

#[test]
fn bad_input_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    for args in [
        vec!["--controller", "fuzzy"],
        vec!["--controller", "mmi", "--budget", "0"],
        vec!["--controller", "mmi", "--draws", "0"],
        vec!["--controller", "pd", "--exponents", "free"],
        vec!["--controller", "mmi", "--reference", "file"],
    ] {
        let o = mmi()
            .args(["--quiet", "tune", "tests/data/small.toml"])
            .args(&args)
            .arg("--out")
            .arg(dir.path().join("x"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(!o.stderr.is_empty(), "{args:?}: no message");
        assert!(!dir.path().join("x").exists(), "{args:?}: wrote output");
    }
}

/// docs/tuning.md's table of the MMI tuning is experiments/tuning/mmi.json's (candidate 0 and
/// the best, to the 4 digits printed) and mmi-free-exponents.json's best: every linear
/// parameter and every exponent the free run moved away from 1.
#[test]
fn the_tuning_doc_table_is_the_committed_runs() {
    let doc = std::fs::read_to_string("docs/tuning.md").unwrap();
    let load = |p: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
    };
    let lin = load("experiments/tuning/mmi.json");
    let free = load("experiments/tuning/mmi-free-exponents.json");
    let start = doc
        .find("| parameter | candidate 0 (the earlier default) |")
        .expect("the table");
    let mut rows = std::collections::BTreeSet::new();
    for line in doc[start..].lines().skip(2) {
        if !line.starts_with("| `") {
            break;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let name = cells[1].trim_matches('`');
        let num = |s: &str| s.parse::<f64>().unwrap();
        let close = |doc: f64, v: &serde_json::Value, what: &str| {
            let v = v.as_f64().unwrap_or(1.0);
            assert!(
                (doc - v).abs() <= 5e-4 * v.abs(),
                "{name} {what}: doc {doc}, json {v}"
            );
        };
        close(
            num(cells[2]),
            &lin["history"][0]["params"][name],
            "candidate 0",
        );
        close(num(cells[3]), &lin["best"][name], "best");
        close(num(cells[4]), &free["best"][name], "free");
        rows.insert(name.to_string());
    }
    let keys = |v: &serde_json::Value| -> Vec<String> {
        v["best"].as_object().unwrap().keys().cloned().collect()
    };
    let mut want: std::collections::BTreeSet<String> = keys(&lin).into_iter().collect();
    for k in keys(&free) {
        let moved = (free["best"][&k].as_f64().unwrap() - 1.0).abs() > 5e-4;
        if (k.ends_with(".gam") || k.ends_with(".nu")) && moved {
            want.insert(k);
        }
    }
    assert_eq!(
        rows, want,
        "the linear parameters and the exponents the free run moved"
    );
}
