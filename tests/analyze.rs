//! `mmi analyze` end to end: the `timeseries.csv` of `mmi simulate` gives the criteria computed
//! in-process from the same run; a damped oscillator passes (with its rate column and with the
//! low-pass derivative), a growing one fails; bad input exits 2 naming file, column and row.
use crate::util::mmi_output as mmi;
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::montecarlo::analyze::{analyze_pairs, lowpass_rate};
use mmi_workbench::montecarlo::sweep::{full_value, set_path};
use mmi_workbench::sim::run::RunContext;
use std::path::Path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Equal, floats to within a few ulp: serde_json's default parser (no `float_roundtrip`)
/// can read a shortest-round-trip number back one ulp off, so exact float equality would test
/// the JSON reader, not the analysis.
fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value::{Array, Number};
    match (a, b) {
        (Number(x), Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            x == y || (x - y).abs() <= 1e-14 * x.abs().max(y.abs())
        }
        (Array(x), Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same(p, q)),
        _ => a == b,
    }
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// `x'' + 2 z w x' + w^2 x = 0` from `(x0, v0)`, exact, sampled at `dt` for `n` samples.
fn oscillator(z: f64, w: f64, x0: f64, v0: f64, dt: f64, n: usize) -> String {
    let wd = w * (1.0 - z * z).sqrt();
    let sg = z * w;
    let (a, b) = (x0, (v0 + sg * x0) / wd);
    let mut out = String::from("t,x,v\n");
    for k in 0..n {
        let t = k as f64 * dt;
        let (ex, c, si) = ((-sg * t).exp(), (wd * t).cos(), (wd * t).sin());
        let x = ex * (a * c + b * si);
        let v = ex * (-sg * (a * c + b * si) + wd * (-a * si + b * c));
        out.push_str(&format!("{t},{x},{v}\n"));
    }
    out
}

#[test]
fn a_simulated_run_gives_the_in_process_criteria() {
    let dir = tempfile::tempdir().unwrap();
    let proto = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/prototype.toml");
    let exp0 = Experiment::load(&proto).unwrap();
    let mut v = full_value(&exp0).unwrap();
    set_path(&mut v, "sim.duration", "3").unwrap();
    let file = dir.path().join("short.toml");
    std::fs::write(&file, toml::to_string(&v).unwrap()).unwrap();
    let sim = dir.path().join("sim");
    let o = mmi(&[
        "simulate",
        s(&file),
        "--plant",
        "rigid",
        "--out",
        s(&sim),
        "--no-figures",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.path().join("an");
    let csv = sim.join("timeseries.csv");
    let o = mmi(&[
        "analyze",
        "--input",
        s(&csv),
        "--module",
        "output=e_output,de_output",
        "--module",
        "base=e_base,de_base",
        "--module",
        "actuator=e_actuator,de_actuator",
        "--module",
        "base_lp=e_base",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("actuator"));
    let j = json(&out.join("analyze.json"));

    // the same run in-process
    let exp = Experiment::load(&file).unwrap();
    let ctx = RunContext::new(&exp, false).unwrap();
    let setup = ctx.setup(
        exp.reference(ReferenceKind::Harmonic).unwrap(),
        Vec::new(),
        exp.seed,
    );
    let (tr, _) = ctx
        .run(PlantKind::Rigid, ControllerKind::Mmi, &exp.plant, &setup)
        .unwrap();
    let keys = [
        "r_cross",
        "spread_ratio_e",
        "spread_ratio_rate",
        "area_stable",
        "area_unstable",
        "quadrant_mass",
        "property1",
        "property2",
        "area_test",
        "pass",
    ];
    for (m, name) in ["output", "base", "actuator"].iter().enumerate() {
        let e: Vec<f64> = tr.samples.iter().map(|s| s.module_errors()[m].0).collect();
        let r: Vec<f64> = tr.samples.iter().map(|s| s.module_errors()[m].1).collect();
        let (_, n, c) = analyze_pairs(&e, &r, 1.0).unwrap();
        let got = &j["modules"][*name];
        assert_eq!(got["n"], n, "{name}");
        let want = serde_json::to_value(&c).unwrap();
        for k in keys {
            assert!(
                same(&got[k], &want[k]),
                "{name}.{k}: {} vs {}",
                got[k],
                want[k]
            );
        }
        if m == 1 {
            // no rate column: the low-pass derivative, one sample period
            let t0 = tr.samples[0].t;
            let t1 = tr.samples[tr.samples.len() - 1].t;
            let dt = (t1 - t0) / (tr.samples.len() - 1) as f64;
            let (_, _, c) = analyze_pairs(&e, &lowpass_rate(&e, dt, dt), 1.0).unwrap();
            let want = serde_json::to_value(&c).unwrap();
            for k in keys {
                let got = &j["modules"]["base_lp"][k];
                assert!(same(got, &want[k]), "base_lp.{k}: {got} vs {}", want[k]);
            }
            assert_eq!(j["modules"]["base_lp"]["rate"], "lowpass_derivative");
        }
    }
}

#[test]
fn a_damped_oscillator_passes_and_a_growing_one_fails() {
    let dir = tempfile::tempdir().unwrap();
    let w = 2.0 * std::f64::consts::PI;
    for (name, z, pass) in [("damped", 0.3, true), ("growing", -0.05, false)] {
        let f = dir.path().join(format!("{name}.csv"));
        std::fs::write(&f, oscillator(z, w, 1.0, 0.0, 1e-3, 10_000)).unwrap();
        let out = dir.path().join(name);
        let o = mmi(&[
            "analyze",
            "--input",
            s(&f),
            "--module",
            "osc=x,v",
            "--module",
            "lp=x",
            "--out",
            s(&out),
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let j = json(&out.join("analyze.json"));
        for m in ["osc", "lp"] {
            let got = &j["modules"][m];
            assert_eq!(got["pass"], pass, "{name} {m}: {got}");
            assert_eq!(got["property1"], pass, "{name} {m}");
        }
        assert_eq!(j["paper_criteria"], pass);
        assert!((j["sample_period"].as_f64().unwrap() - 1e-3).abs() < 1e-12);
    }
}

#[test]
fn bad_input_exits_2_naming_file_column_and_row() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.csv");
    std::fs::write(&good, "t,x,v\n0,1,0\n0.1,0.5,-1\n0.2,0.2,-0.5\n").unwrap();
    let bad_cell = dir.path().join("cell.csv");
    std::fs::write(&bad_cell, "t,x\n0,1\n0.1,oops\n").unwrap();
    let short = dir.path().join("short.csv");
    std::fs::write(&short, "t,x\n0,1\n").unwrap();
    let back = dir.path().join("back.csv");
    std::fs::write(&back, "t,x\n0,1\n0.2,1\n0.1,1\n").unwrap();
    let missing = dir.path().join("nope.csv");
    let out = dir.path().join("out");
    let cases: [(&Path, &str, &[&str]); 6] = [
        (
            &good,
            "x=missing_col",
            &["good.csv", "no column `missing_col`"],
        ),
        (&good, "x=x,nope", &["no column `nope`"]),
        (
            &bad_cell,
            "x=x",
            &["cell.csv", "column `x`", "data row 2", "oops"],
        ),
        (&short, "x=x", &["short.csv", "at least 2"]),
        (
            &back,
            "x=x",
            &["column `t`", "data row 3", "does not increase"],
        ),
        (&missing, "x=x", &["nope.csv", "cannot read"]),
    ];
    for (file, module, want) in cases {
        let o = mmi(&[
            "analyze",
            "--input",
            s(file),
            "--module",
            module,
            "--out",
            s(&out),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{module}: {err}");
        for w in want {
            assert!(err.contains(w), "{module}: want {w:?} in {err}");
        }
    }
    // no finite pair
    let nan = dir.path().join("nan.csv");
    std::fs::write(&nan, "t,x\n0,NaN\n0.1,NaN\n0.2,NaN\n").unwrap();
    let o = mmi(&[
        "analyze",
        "--input",
        s(&nan),
        "--module",
        "x=x",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("finite"));
    // a bad --module spec and a missing time column
    let o = mmi(&[
        "analyze",
        "--input",
        s(&good),
        "--module",
        "x",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let o = mmi(&[
        "analyze",
        "--input",
        s(&good),
        "--time",
        "time",
        "--module",
        "x=x",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no column `time`"));
}

#[test]
fn t_start_pools_only_the_later_samples() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("osc.csv");
    std::fs::write(&f, oscillator(0.3, 6.0, 1.0, 0.0, 1e-3, 4000)).unwrap();
    let out = dir.path().join("a");
    let o = mmi(&[
        "analyze",
        "--input",
        s(&f),
        "--module",
        "osc=x,v",
        "--t-start",
        "1",
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&out.join("analyze.json"));
    assert_eq!(j["modules"]["osc"]["n"], 3000);
    let o = mmi(&[
        "analyze",
        "--input",
        s(&f),
        "--module",
        "osc=x,v",
        "--t-start",
        "10",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
}
