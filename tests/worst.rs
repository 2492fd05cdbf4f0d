//! Issue 15: subset simulation against an analytic answer, the budgeted search on test functions
//! with a known minimum (vertex, face, inside), `mmi worst` / `mmi fragility` byte-identical at
//! 1 and 2 threads, and their bad input refused with exit 2.
use crate::util::mmi;
use mmi_workbench::stability::falsify::{falsify, FalsifyOptions};
use mmi_workbench::stats::subset::{subset_simulation, SubsetOptions};
use statrs::distribution::{ContinuousCDF, Normal};
use std::path::Path;

#[test]
fn subset_simulation_covers_a_linear_limit_state() {
    // g(z) = beta - a.z / |a| in 10 dimensions: P = Phi(-beta), beta = 3.5 (2.33e-4)
    let beta = 3.5;
    let d = 10;
    let a: Vec<f64> = (0..d).map(|i| 1.0 + i as f64 * 0.3).collect();
    let norm = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let g = |z: &[f64]| beta - z.iter().zip(&a).map(|(x, y)| x * y).sum::<f64>() / norm;
    let truth = Normal::new(0.0, 1.0).unwrap().cdf(-beta);
    let mut inside = 0;
    let mut log_err = Vec::new();
    for seed in 0..20u64 {
        let r = subset_simulation(
            &g,
            d,
            &SubsetOptions {
                n: 1000,
                seed,
                ..Default::default()
            },
        );
        assert!(!r.upper_bound);
        assert!(r.ci.0 <= r.p && r.p <= r.ci.1);
        if r.ci.0 <= truth && truth <= r.ci.1 {
            inside += 1;
        }
        log_err.push((r.p / truth).ln());
        // 4 levels of 1000 samples (1e-1, 1e-2, 1e-3, then the failures)
        assert!(r.evaluations <= 5000, "{}", r.evaluations);
    }
    let mean = log_err.iter().sum::<f64>() / 20.0;
    eprintln!("{inside} of 20 intervals hold the truth {truth:.3e}; mean log error {mean:.3}");
    assert!(inside >= 17, "{inside} of 20");
    assert!(mean.abs() < 0.3, "biased: mean log(p / truth) = {mean}");
}

fn min_of(f: &(dyn Fn(&[f64]) -> f64 + Sync), dim: usize, budget: usize) -> (f64, Vec<f64>) {
    let r = falsify(
        &|x: &[f64]| f(x),
        dim,
        &FalsifyOptions {
            budget,
            ..Default::default()
        },
    );
    assert!(r.evaluations <= budget);
    (r.best, r.argmin)
}

#[test]
fn search_finds_known_minima() {
    // on a vertex
    let (v, x) = min_of(&|x: &[f64]| -x[0] + x[1] - x[2] + x[3] - x[4], 5, 200);
    assert!((v + 3.0).abs() < 1e-12, "{v}");
    assert_eq!(x, vec![1.0, 0.0, 1.0, 0.0, 1.0]);
    // on a face (x1 = 1), inside it
    let (v, x) = min_of(
        &|x: &[f64]| (x[0] - 0.4).powi(2) - x[1] + (x[2] - 0.65).powi(2),
        3,
        300,
    );
    assert!((v + 1.0).abs() < 1e-4, "{v} at {x:?}");
    assert_eq!(x[1], 1.0);
    assert!(
        (x[0] - 0.4).abs() < 0.01 && (x[2] - 0.65).abs() < 0.01,
        "{x:?}"
    );
    // inside the box
    let c = [0.37, 0.61, 0.18, 0.83];
    let (v, x) = min_of(
        &|x: &[f64]| x.iter().zip(&c).map(|(a, b)| (a - b).powi(2)).sum::<f64>(),
        4,
        400,
    );
    assert!(v < 1e-5, "{v}");
    for (a, b) in x.iter().zip(&c) {
        assert!((a - b).abs() < 0.005, "{x:?}");
    }
}

fn run(threads: &str, args: &[&str], out: &Path) {
    let st = mmi()
        .env("RAYON_NUM_THREADS", threads)
        .arg("--quiet")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
}

#[test]
fn worst_and_fragility_do_not_depend_on_the_thread_count() {
    let t = tempfile::tempdir().unwrap();
    let w = [
        "worst",
        "tests/data/small.toml",
        "--plant",
        "rigid",
        "--budget",
        "12",
        "--level",
        "3",
        "--no-figures",
    ];
    let f = [
        "fragility",
        "tests/data/small.toml",
        "--plant",
        "rigid",
        "--levels",
        "1,4",
        "--runs",
        "20",
        "--method",
        "auto",
        "--margin-budget",
        "6",
        "--no-figures",
    ];
    for (args, file) in [(&w[..], "worst.json"), (&f[..], "fragility.json")] {
        // one folder per command: each replaces its whole --out folder
        let (a, b) = (
            t.path().join(format!("a-{file}")),
            t.path().join(format!("b-{file}")),
        );
        run("1", args, &a);
        run("2", args, &b);
        let (x, y) = (
            std::fs::read(a.join(file)).unwrap(),
            std::fs::read(b.join(file)).unwrap(),
        );
        assert_eq!(x, y, "{file} differs between 1 and 2 threads");
    }
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(t.path().join("a-worst.json/worst.json")).unwrap())
            .unwrap();
    for k in [
        "budget",
        "simulations",
        "score",
        "fails",
        "params",
        "first_failure_at",
    ] {
        assert!(j.get(k).is_some(), "worst.json lacks {k}");
    }
    assert!(j["simulations"].as_u64().unwrap() <= 12);
    // never higher than the yardstick
    assert!(j["score"].as_f64().unwrap() <= j["monte_carlo"]["score"].as_f64().unwrap());
    let j: serde_json::Value = serde_json::from_slice(
        &std::fs::read(t.path().join("b-fragility.json/fragility.json")).unwrap(),
    )
    .unwrap();
    let levels = j["levels"].as_array().unwrap();
    assert_eq!(levels.len(), 2);
    for l in levels {
        for k in [
            "level",
            "method",
            "runs",
            "failures",
            "p_fail",
            "p_fail_ci",
            "status",
        ] {
            assert!(l.get(k).is_some(), "fragility level lacks {k}");
        }
    }
    assert!(j["margin"]["budget"].as_u64() == Some(6));
}

/// One level of `mmi fragility` on paper.toml's FE plant: (p_fail, its interval, status).
fn fragility_level(dir: &Path, level: &str, runs: &str, method: &str) -> (f64, f64, f64, String) {
    let out = dir.join(method);
    let o = mmi()
        .args([
            "--quiet",
            "fragility",
            "experiments/paper.toml",
            "--levels",
            level,
        ])
        .args(["--runs", runs, "--method", method, "--margin-budget", "0"])
        .arg("--no-figures")
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("fragility.json")).unwrap()).unwrap();
    let l = &j["levels"][0];
    (
        l["p_fail"].as_f64().unwrap_or(f64::NAN),
        l["p_fail_ci"][0].as_f64().unwrap(),
        l["p_fail_ci"][1].as_f64().unwrap(),
        l["status"].as_str().unwrap().to_string(),
    )
}

#[test]
fn subset_simulation_agrees_with_plain_monte_carlo_on_the_fe_plant() {
    // level 1 of paper.toml (about 1 % fail): plain Monte Carlo of 1,000 runs against subset
    // simulation of 200 a level following the subset score (whose failure domain is rho's, so
    // both estimate one P): their 95 % intervals overlap. (Each estimate inside the other's
    // interval is stricter than the two intervals allow: on this seed plain sampling's first
    // 1,000 runs read 0.6 % [0.22, 1.30 %] against 1.12 % over 20,000, subset simulation 1.6 %
    // [0.87, 2.95 %].) A score with another failure domain, or chains that stall, fails here.
    let t = tempfile::tempdir().unwrap();
    let (p_mc, lo_mc, hi_mc, _) = fragility_level(t.path(), "1", "1000", "mc");
    let (p_ss, lo_ss, hi_ss, status) = fragility_level(t.path(), "1", "200", "subset");
    eprintln!(
        "mc {p_mc:.3e} [{lo_mc:.3e}, {hi_mc:.3e}], subset {p_ss:.3e} [{lo_ss:.3e}, {hi_ss:.3e}] \
         {status}"
    );
    assert_eq!(status, "estimate");
    assert!(p_mc > 0.0, "plain Monte Carlo saw no failure");
    assert!(lo_ss <= p_ss && p_ss <= hi_ss);
    assert!(
        lo_ss <= hi_mc && lo_mc <= hi_ss,
        "intervals apart: subset [{lo_ss}, {hi_ss}], mc [{lo_mc}, {hi_mc}]"
    );
}

fn exit_code(args: &[&str]) -> (Option<i32>, String) {
    let t = tempfile::tempdir().unwrap();
    let o = mmi()
        .arg("--quiet")
        .args(args)
        .arg("--out")
        .arg(t.path().join("o"))
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn bad_input_exits_2() {
    let e = "tests/data/small.toml";
    for (args, needle) in [
        (vec!["fragility", e, "--levels", "0,1"], "> 0"),
        (vec!["fragility", e, "--levels=-1,1"], "> 0"),
        (vec!["fragility", e, "--levels", "1,0.5"], "increasing"),
        (vec!["fragility", e, "--levels", "1,1"], "increasing"),
        (vec!["fragility", e, "--levels", "1,20"], "non-positive"),
        (
            vec!["fragility", e, "--levels", "1", "--runs", "0"],
            "--runs",
        ),
        (
            vec!["fragility", e, "--levels", "1", "--method", "mcmc"],
            "--method",
        ),
        (vec!["worst", e, "--budget", "0"], "--budget"),
        (vec!["worst", e, "--level", "0"], "level"),
        (vec!["worst", e, "--level", "20"], "non-positive"),
    ] {
        let (code, err) = exit_code(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn bad_worst_and_fragility_sections_exit_2_naming_the_field() {
    let base = std::fs::read_to_string("tests/data/small.toml").unwrap();
    let t = tempfile::tempdir().unwrap();
    for (section, field) in [
        ("[worst]\nbudget = 0\n", "worst.budget"),
        ("[worst]\nbudget = 5\nlevel = 0.0\n", "worst.level"),
        ("[worst]\nbudget = 5\nlevel = 20.0\n", "worst.level"),
        (
            "[fragility]\nlevels = [1.0, 0.5]\nruns = 5\n",
            "fragility.levels",
        ),
        ("[fragility]\nlevels = []\nruns = 5\n", "fragility.levels"),
        ("[fragility]\nlevels = [1.0]\nruns = 0\n", "fragility.runs"),
        (
            "[fragility]\nlevels = [1.0]\nruns = 5\nmethod = \"x\"\n",
            "fragility.method",
        ),
    ] {
        let p = t.path().join("e.toml");
        std::fs::write(&p, format!("{base}\n{section}")).unwrap();
        let o = mmi()
            .args(["--quiet", "worst"])
            .arg(&p)
            .arg("--out")
            .arg(t.path().join("o"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{section}: {err}");
        assert!(err.contains(field), "{section}: {err}");
    }
}

/// `mmi fragility` with `--shard i/n` into `dir` (`threads` rayon threads).
fn fragility_shard(threads: &str, args: &[&str], shard: &str, dir: &Path) {
    let mut a: Vec<&str> = args.to_vec();
    a.extend(["--shard", shard]);
    run(threads, &a, dir);
}

fn merge_parts(parts: &[&Path], out: &Path) -> std::process::Output {
    mmi()
        .args(["--quiet", "merge"])
        .args(parts)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn sharded_fragility_merges_to_the_one_machine_result() {
    // plain Monte Carlo levels (split by run ranges) with the margin (run whole), and auto
    // levels (run whole, one task each): 1 shard and 3 shards, 1 and 2 threads, merged, give
    // the unsharded fragility.json byte for byte
    let t = tempfile::tempdir().unwrap();
    let common = [
        "fragility",
        "tests/data/small.toml",
        "--plant",
        "rigid",
        "--levels",
        "1,3,4",
        "--runs",
        "16",
        "--margin-budget",
        "6",
    ];
    for method in ["mc", "auto"] {
        let mut args = common.to_vec();
        args.extend(["--method", method]);
        let whole = t.path().join(format!("whole-{method}"));
        run("2", &args, &whole);
        let want = std::fs::read(whole.join("fragility.json")).unwrap();
        for (n, threads) in [(1, "1"), (3, "1"), (3, "2")] {
            let parts = t.path().join(format!("parts-{method}-{n}-{threads}"));
            for i in 0..n {
                fragility_shard(threads, &args, &format!("{i}/{n}"), &parts);
            }
            let out = t.path().join(format!("merged-{method}-{n}-{threads}"));
            let o = merge_parts(&[&parts], &out);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            assert_eq!(
                std::fs::read(out.join("fragility.json")).unwrap(),
                want,
                "{method}: {n} shards at {threads} threads differ from one machine"
            );
            assert!(out.join("fragility.png").exists() && out.join("fragility.svg").exists());
        }
        // the split really splits: with mc, every shard holds some of the runs
        if method == "mc" {
            for i in 0..3 {
                let p: serde_json::Value = serde_json::from_slice(
                    &std::fs::read(
                        t.path()
                            .join(format!("parts-mc-3-1/fragility-part-{i}-of-3.json")),
                    )
                    .unwrap(),
                )
                .unwrap();
                let runs: u64 = p["mc"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|b| b["end"].as_u64().unwrap() - b["start"].as_u64().unwrap())
                    .sum();
                assert_eq!(runs, 16, "shard {i}: 48 runs in 3 shards");
            }
        }
    }

    // a duplicated, a missing and a foreign part are refused by name
    let dir = t.path().join("parts-mc-3-1");
    let p = |i: usize| dir.join(format!("fragility-part-{i}-of-3.json"));
    let refused = |parts: &[&Path], needle: &str| {
        let o = merge_parts(parts, &t.path().join("refused"));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(!t.path().join("refused").exists());
    };
    refused(&[&p(0), &p(1), &p(1), &p(2)], "fragility-part-1-of-3.json");
    refused(&[&p(0), &p(1), &p(1), &p(2)], "given twice");
    refused(&[&p(0), &p(2)], "missing shard(s) 1/3");
    // a shard of the same split but another seed
    let other = t.path().join("other-seed");
    let mut args = common.to_vec();
    args.extend(["--method", "mc", "--seed", "7"]);
    fragility_shard("1", &args, "1/3", &other);
    let foreign = other.join("fragility-part-1-of-3.json");
    refused(&[&p(0), &foreign, &p(2)], "a different fragility run");
    refused(&[&p(0), &foreign, &p(2)], &foreign.display().to_string());
    // a part of another command
    let check = t.path().join("check");
    run(
        "1",
        &[
            "check",
            "tests/data/small.toml",
            "--plant",
            "rigid",
            "--runs",
            "2",
            "--shard",
            "1/3",
        ],
        &check,
    );
    refused(
        &[&p(0), &check.join("part-1-of-3.json"), &p(2)],
        "cannot merge parts of different commands",
    );
    // a shard that is not one, and --shard with a bad value
    let (code, err) = exit_code(&[
        "fragility",
        "tests/data/small.toml",
        "--levels",
        "1",
        "--shard",
        "3/3",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--shard"), "{err}");
}
