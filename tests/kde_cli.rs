//! `mmi kde` end to end: CSV in 1-D, `.npy` in 2-D, and bad input mapped to exit code 2 with a
//! message naming the file, column or row.
use crate::util::mmi_output as mmi;
use mmi_workbench::stats::npy::encode_npy;
use std::path::Path;

/// Deterministic, roughly normal samples without an RNG dependency: sums of 12 uniforms.
fn samples(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut u = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| (0..12).map(|_| u()).sum::<f64>() - 6.0)
        .collect()
}

fn read_rows(p: &Path) -> (String, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let rows = lines
        .map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn csv_1d() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("e.csv");
    let xs = samples(2000, 1);
    let mut csv = String::from("t,e\n");
    for (i, x) in xs.iter().enumerate() {
        csv.push_str(&format!("{i},{x}\n"));
    }
    std::fs::write(&input, csv).unwrap();
    let out = dir.path().join("kde.csv");
    let o = mmi(&[
        "kde",
        "--input",
        input.to_str().unwrap(),
        "--columns",
        "e",
        "--grid",
        "200",
        "--bandwidth",
        "scott",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["n"], 2000);
    assert_eq!(j["rule"], "scott");
    assert_eq!(j["rule_used"], "scott");
    let n = 2000f64;
    let mean = xs.iter().sum::<f64>() / n;
    let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let f = j["factor"].as_f64().unwrap();
    assert!((f / n.powf(-0.2) - 1.0).abs() < 1e-12);
    assert!((j["h"].as_f64().unwrap() / (f * sd) - 1.0).abs() < 1e-12);
    let (header, rows) = read_rows(&out);
    assert_eq!(header, "x,density");
    assert_eq!(rows.len(), 200);
    let dx = rows[1][0] - rows[0][0];
    let mass: f64 = rows.iter().map(|r| r[1]).sum::<f64>() * dx;
    // The grid spans the bulk's 0.1 % / 99.9 % quantiles plus 5 bandwidths: the kernels of
    // the few samples beyond the quantiles reach past it (n = 2000: a few 1e-4 of the mass).
    assert!(mass < 1.0 + 1e-6 && mass > 1.0 - 1e-3, "{mass}");
}

#[test]
fn npy_2d() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("ee.npy");
    let a = samples(3000, 2);
    let b = samples(3000, 3);
    let mut v = Vec::new();
    for (x, y) in a.iter().zip(&b) {
        v.push(*x);
        v.push(0.5 * x + y);
    }
    std::fs::write(&input, encode_npy(&v, 3000, Some(2))).unwrap();
    let out = dir.path().join("kde2.csv");
    let o = mmi(&[
        "kde",
        "--input",
        input.to_str().unwrap(),
        "--grid",
        "40",
        "--bandwidth",
        "silverman",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["n"], 3000);
    let h = &j["H"];
    assert_eq!(h[0][1], h[1][0]);
    assert!(
        h[0][1].as_f64().unwrap() > 0.0,
        "correlated data give a tilted kernel: {h}"
    );
    let (header, rows) = read_rows(&out);
    assert_eq!(header, "x,y,density");
    assert_eq!(rows.len(), 1600);
    let dx = rows[40][0] - rows[0][0];
    let dy = rows[1][1] - rows[0][1];
    let mass: f64 = rows.iter().map(|r| r[2]).sum::<f64>() * dx * dy;
    assert!((mass - 1.0).abs() < 1e-3, "{mass}");
}

#[test]
fn bad_input_exits_2_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("g.csv");
    std::fs::write(&good, "a,b\n1,2\n2,3\n4,1\n").unwrap();
    let text = dir.path().join("t.csv");
    std::fs::write(&text, "a\n1\n2\nabc\n4\n").unwrap();
    let one = dir.path().join("one.csv");
    std::fs::write(&one, "a\n1\n").unwrap();
    let flat = dir.path().join("flat.csv");
    std::fs::write(&flat, "a\n3\n3\n3\n").unwrap();
    let out = dir.path().join("o.csv");
    let o = out.to_str().unwrap();
    let p = |x: &Path| x.to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec![p(&dir.path().join("missing.csv"))], "no such file"),
        (
            vec![p(&good), "--columns".into(), "c".into()],
            "no column `c`",
        ),
        (vec![p(&text)], "data row 3"),
        (vec![p(&one)], "too few samples"),
        (vec![p(&flat)], "zero variance"),
        (
            vec![p(&good), "--bandwidth".into(), "wide".into()],
            "unknown bandwidth",
        ),
        (
            vec![
                p(&good),
                "--columns".into(),
                "a,b".into(),
                "--bandwidth".into(),
                "isj".into(),
            ],
            "isj",
        ),
    ];
    for (args, want) in cases {
        let mut all = vec!["kde".to_string(), "--input".into()];
        all.extend(args);
        all.extend(["--out".to_string(), o.to_string()]);
        let refs: Vec<&str> = all.iter().map(|s| s.as_str()).collect();
        let r = mmi(&refs);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{all:?}: {err}");
        assert!(
            err.to_lowercase().contains(&want.to_lowercase()),
            "{all:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    // `--out` naming a folder: refused (exit 2), the folder and what it holds untouched
    let folder = dir.path().join("results");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("thesis.tex"), "mine").unwrap();
    let r = mmi(&["kde", "--input", &p(&good), "--out", &p(&folder)]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("is a folder"), "{err}");
    assert_eq!(
        std::fs::read_to_string(folder.join("thesis.tex")).unwrap(),
        "mine"
    );
    assert!(!out.exists(), "no output on error");
}

#[test]
fn csv_weights_column() {
    // Doubling every weight changes nothing; the effective n is still n.
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("w.csv");
    let xs = samples(500, 4);
    let mut csv = String::from("e,w\n");
    for x in &xs {
        csv.push_str(&format!("{x},2\n"));
    }
    std::fs::write(&input, csv).unwrap();
    let run = |extra: &[&str], out: &str| {
        let out = dir.path().join(out);
        let mut args = vec![
            "kde",
            "--input",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ];
        args.extend_from_slice(extra);
        let o = mmi(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (j, read_rows(&out).1)
    };
    let (jw, rw) = run(&["--weights", "w"], "a.csv");
    let (ju, ru) = run(&[], "b.csv");
    assert!((jw["neff"].as_f64().unwrap() - 500.0).abs() < 1e-9);
    assert!((jw["h"].as_f64().unwrap() / ju["h"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    // Equal up to the 2^-32 quantisation of the weight split between nodes.
    let peak = ru.iter().map(|r| r[1]).fold(0.0, f64::max);
    for (a, b) in rw.iter().zip(&ru) {
        assert!((a[0] - b[0]).abs() < 1e-9);
        assert!((a[1] - b[1]).abs() <= 1e-9 * peak, "{} vs {}", a[1], b[1]);
    }
}

/// N(0, 1)-like bulk with every 2000th sample (0.05 %) at 1000 sigma.
fn contaminated(n: usize, seed: u64) -> Vec<f64> {
    let mut v = samples(n, seed);
    for x in v.iter_mut().step_by(2000) {
        *x = 1000.0;
    }
    v
}

#[test]
fn contaminated_sample_default_rule_recovers_the_bulk() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("c.csv");
    let xs = contaminated(200_000, 7);
    let ys = contaminated(200_000, 8);
    let mut csv = String::from("x,y\n");
    for (x, y) in xs.iter().zip(&ys) {
        csv.push_str(&format!("{x},{}\n", -y));
    }
    std::fs::write(&input, csv).unwrap();
    let out = dir.path().join("k.csv");
    let o = mmi(&[
        "kde",
        "--input",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["rule"], "auto");
    assert_eq!(j["rule_used"], "isj");
    assert!(j["outside"].as_u64().unwrap() >= 100);
    let (_, rows) = read_rows(&out);
    let f0 = rows
        .iter()
        .min_by(|a, b| a[0].abs().total_cmp(&b[0].abs()))
        .unwrap()[1];
    let truth = 1.0 / (2.0 * std::f64::consts::PI).sqrt();
    assert!((f0 / truth - 1.0).abs() < 0.03, "f(0) = {f0}");
    // 2-D
    let o = mmi(&[
        "kde",
        "--input",
        input.to_str().unwrap(),
        "--columns",
        "x,y",
        "--grid",
        "129",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["rule_used"], "robust-silverman");
    let (_, rows) = read_rows(&out);
    let f0 = rows
        .iter()
        .min_by(|a, b| (a[0].abs() + a[1].abs()).total_cmp(&(b[0].abs() + b[1].abs())))
        .unwrap()[2];
    let truth = 1.0 / (2.0 * std::f64::consts::PI);
    assert!((f0 / truth - 1.0).abs() < 0.05, "f(0, 0) = {f0}");
}

#[test]
fn range_sets_the_output_grid_and_bad_ranges_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("e.csv");
    let mut csv = String::from("e\n");
    for x in samples(1000, 9) {
        csv.push_str(&format!("{x}\n"));
    }
    std::fs::write(&input, csv).unwrap();
    let out = dir.path().join("k.csv");
    let i = input.to_str().unwrap();
    let o = out.to_str().unwrap();
    let r = mmi(&["kde", "--input", i, "--out", o, "--range=-3:3", "--json"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let j: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(j["range"][0], -3.0);
    assert_eq!(j["range"][1], 3.0);
    let (_, rows) = read_rows(&out);
    assert_eq!(rows[0][0], -3.0);
    assert_eq!(rows[rows.len() - 1][0], 3.0);
    for bad in [
        "--range=3:-3",
        "--range=a:1",
        "--range=-1:1,-1:1",
        "--range=1",
    ] {
        let r = mmi(&["kde", "--input", i, "--out", o, bad]);
        assert_eq!(r.status.code(), Some(2), "{bad}");
        assert!(
            String::from_utf8_lossy(&r.stderr).contains("--range"),
            "{bad}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
    }
}
