//! `mmi sweep` end to end on the rigid plant with few, short runs: deterministic whatever the
//! thread count, a one-point sweep equal to `mmi check` at the same settings, descending
//! ranges, Sobol points, figures, and bad specs / paths / values mapped to exit code 2.
use mmi_workbench::config::Experiment;
use mmi_workbench::montecarlo::sweep::{full_value, revalidate};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn mmi_env(args: &[&str], threads: Option<&str>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mmi"));
    c.args(args);
    if let Some(t) = threads {
        c.env("RAYON_NUM_THREADS", t);
    }
    c.output().expect("run mmi")
}

fn mmi(args: &[&str]) -> Output {
    mmi_env(args, None)
}

fn prototype() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/prototype.toml")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The columns of a CSV as (header, rows of cells).
fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

fn col<'a>(h: &[String], row: &'a [String], name: &str) -> &'a str {
    &row[h.iter().position(|c| c == name).unwrap()]
}

const SHORT: &str = "sim.duration=3";

#[test]
fn a_two_by_two_sweep_is_the_same_on_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let run = |threads: &str| {
        let out = dir.path().join(format!("t{threads}"));
        let o = mmi_env(
            &[
                "sweep",
                s(&prototype()),
                "--plant",
                "rigid",
                "--runs",
                "3",
                "--set",
                SHORT,
                "--param",
                "controller.mmi.base.proximity=0.3:0.9:2",
                "--param",
                "controller.mmi.actuator.slope=100:140:2",
                "--out",
                s(&out),
                "--quiet",
            ],
            Some(threads),
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        out
    };
    let (a, b) = (run("1"), run("2"));
    let ca = std::fs::read_to_string(a.join("sweep.csv")).unwrap();
    let cb = std::fs::read_to_string(b.join("sweep.csv")).unwrap();
    assert_eq!(ca, cb);
    let (h, rows) = read_csv(&a.join("sweep.csv"));
    assert_eq!(h[0], "controller.mmi.base.proximity");
    assert_eq!(h[1], "controller.mmi.actuator.slope");
    assert_eq!(rows.len(), 4);
    // the last parameter varies fastest
    let vals: Vec<(&str, &str)> = rows.iter().map(|r| (&r[0][..], &r[1][..])).collect();
    assert_eq!(
        vals,
        vec![
            ("0.3", "100"),
            ("0.3", "140"),
            ("0.9", "100"),
            ("0.9", "140")
        ]
    );
    for r in &rows {
        assert_eq!(col(&h, r, "runs"), "3");
        let f: f64 = col(&h, r, "theorem1_pass_fraction").parse().unwrap();
        assert!((0.0..=1.0).contains(&f));
        // 3 runs a point can never pass at 95 % confidence: fail or undecided, with its interval
        let d = col(&h, r, "theorem1_decision");
        assert!(d == "fail" || d == "undecided", "{d}");
        assert_eq!(col(&h, r, "theorem1"), "false");
        let lo: f64 = col(&h, r, "theorem1_pass_ci_lo").parse().unwrap();
        let hi: f64 = col(&h, r, "theorem1_pass_ci_hi").parse().unwrap();
        assert!(lo <= f && f <= hi && hi - lo > 0.3, "{lo} {f} {hi}");
        assert_eq!(col(&h, r, "runs_needed").is_empty(), d == "fail");
    }
    // the JSON holds the same points, and the two-parameter figures are there
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(j["results"].as_array().unwrap().len(), 4);
    assert_eq!(j["theorem2"], false);
    for stem in [
        "sweep_theorem1_pass_fraction",
        "sweep_ground_truth_fraction",
        "sweep_tip_rms",
        "sweep_theorem1_verdict",
    ] {
        assert!(a.join(format!("{stem}.png")).exists(), "{stem}.png");
        assert!(a.join(format!("{stem}.svg")).exists(), "{stem}.svg");
    }
}

#[test]
fn a_one_point_sweep_equals_mmi_check_at_the_same_settings() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(prototype()).unwrap();
    let exp = Experiment::from_str(&text, &prototype()).unwrap();
    let nominal = exp.controller.mmi.base.proximity;
    // the same experiment written out with the short duration and Theorem 2 off
    let mut v = full_value(&exp).unwrap();
    mmi_workbench::montecarlo::sweep::set_path(&mut v, "sim.duration", "3").unwrap();
    mmi_workbench::montecarlo::sweep::set_path(&mut v, "check.theorem2", "false").unwrap();
    let file = dir.path().join("short.toml");
    std::fs::write(&file, toml::to_string(&v).unwrap()).unwrap();
    let chk = dir.path().join("check");
    let o = mmi(&[
        "check",
        s(&file),
        "--plant",
        "rigid",
        "--runs",
        "3",
        "--out",
        s(&chk),
        "--no-figures",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sw = dir.path().join("sweep");
    let param = format!("controller.mmi.base.proximity={nominal}:{nominal}:1");
    let o = mmi(&[
        "sweep",
        s(&prototype()),
        "--plant",
        "rigid",
        "--runs",
        "3",
        "--set",
        SHORT,
        "--param",
        &param,
        "--out",
        s(&sw),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(chk.join("check.json")).unwrap()).unwrap();
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sw.join("sweep.json")).unwrap()).unwrap();
    let p = &j["results"][0];
    assert_eq!(p["theorem1"], c["theorem1"]);
    assert_eq!(p["theorem1_pass_fraction"], c["theorem1_pass_fraction"]);
    assert_eq!(p["paper_criteria"], c["paper_criteria"]);
    assert_eq!(p["ground_truth_fraction"], c["ground_truth_fraction"]);
    assert_eq!(p["diverged"], c["diverged"]);
    assert_eq!(
        p["tip_rms_median_m"],
        c["tracking"]["tip_rms_error_m"]["median"]
    );
    assert_eq!(p["tip_rms_p95_m"], c["tracking"]["tip_rms_error_m"]["p95"]);
    assert_eq!(
        p["saturated_fraction_median"],
        c["saturation"]["saturated_fraction"]["median"]
    );
    // one parameter: the line plots
    assert!(sw.join("sweep_fractions.png").exists());
}

#[test]
fn an_unedited_experiment_survives_the_round_trip() {
    let exp = Experiment::load(&prototype()).unwrap();
    let back = revalidate(&full_value(&exp).unwrap(), &exp).unwrap();
    assert_eq!(back.hash, exp.hash);
}

#[test]
fn descending_ranges_and_sobol_points() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let o = mmi(&[
        "sweep",
        s(&prototype()),
        "--plant",
        "rigid",
        "--runs",
        "1",
        "--set",
        "sim.duration=3",
        "--param",
        "controller.mmi.base.slope=260:220:3",
        "--out",
        s(&out),
        "--quiet",
        "--no-figures",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, rows) = read_csv(&out.join("sweep.csv"));
    let x: Vec<&str> = rows.iter().map(|r| &r[0][..]).collect();
    assert_eq!(x, vec!["260", "240", "220"]);
    assert!(!out.join("sweep_fractions.png").exists());

    let out = dir.path().join("s");
    let o = mmi(&[
        "sweep",
        s(&prototype()),
        "--plant",
        "rigid",
        "--runs",
        "1",
        "--set",
        "sim.duration=3",
        "--sobol",
        "3",
        "--param",
        "controller.mmi.base.proximity=0.4:0.6",
        "--param",
        "controller.mmi.actuator.proximity=0.6:0.7",
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, rows) = read_csv(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 3);
    for r in &rows {
        let a: f64 = r[0].parse().unwrap();
        let b: f64 = r[1].parse().unwrap();
        assert!(
            (0.4..=0.6).contains(&a) && (0.6..=0.7).contains(&b),
            "{a} {b}"
        );
    }
    assert!(out.join("sweep_theorem1_verdict.svg").exists());
}

#[test]
fn bad_specs_paths_and_values_exit_2_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let cases: [(&[&str], &str); 10] = [
        (
            &["--param", "controller.mmi.base.proximity=0.3:0.9"],
            "NAME=START:STOP:N",
        ),
        (
            &["--param", "controller.mmi.base.proximity=0.3:abc:3"],
            "not a finite number",
        ),
        (
            &["--param", "controller.mmi.base.proximity=0.3:0.9:0"],
            "at least 1",
        ),
        (
            &["--param", "controller.mmi.base.nearness=0.3:0.9:2"],
            "unknown field `nearness`",
        ),
        (
            &["--param", "controller.mmi.base=0.3:0.9:2"],
            "not a numeric field",
        ),
        (&["--param", "sim.substeps=1.5:2.5:2"], "whole number"),
        (&["--param", "sim.duration=-1:-2:2"], "sim.duration"),
        (&["--param", "a=1:2:2", "--runs", "0"], "--runs"),
        (&["--param", "name=1:2:2"], "not a numeric field"),
        (&["--param", "sim.substeps=5:10:3"], "whole number"),
    ];
    let proto = prototype();
    for (extra, want) in cases {
        let mut args = vec![
            "sweep",
            s(&proto),
            "--plant",
            "rigid",
            "--out",
            s(&out),
            "--quiet",
        ];
        args.extend_from_slice(extra);
        let o = mmi(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(want), "{extra:?}: {err}");
    }
    // an unknown --set path as well
    let o = mmi(&[
        "sweep",
        s(&prototype()),
        "--set",
        "sim.durration=3",
        "--param",
        "sim.duration=1:2:2",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown field `durration`"));
}

#[test]
fn shards_over_points_concatenate_to_the_whole_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let proto = prototype();
    let run = |out: &Path, shard: Option<&str>| {
        let mut args = vec![
            "sweep",
            s(&proto),
            "--plant",
            "rigid",
            "--runs",
            "2",
            "--set",
            SHORT,
            "--param",
            "controller.mmi.base.proximity=0.4:0.8:3",
            "--out",
            s(out),
            "--quiet",
            "--no-figures",
        ];
        if let Some(sh) = shard {
            args.extend(["--shard", sh]);
        }
        let o = mmi(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let whole = dir.path().join("whole");
    run(&whole, None);
    let parts = dir.path().join("parts");
    run(&parts, Some("0/2"));
    run(&parts, Some("1/2"));
    let (h, all) = read_csv(&whole.join("sweep.csv"));
    let (h0, mut rows) = read_csv(&parts.join("sweep-part-0-of-2.csv"));
    let (h1, r1) = read_csv(&parts.join("sweep-part-1-of-2.csv"));
    assert_eq!((&h0, &h1), (&h, &h));
    assert!(!rows.is_empty() && !r1.is_empty());
    rows.extend(r1);
    assert_eq!(rows, all);
}
