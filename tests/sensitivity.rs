//! `mmi sensitivity` on the rigid plant of tests/data/small.toml at N = 16 (256 simulations):
//! byte-identical `sensitivity.json` and `runs.csv` at 1 and 2 threads and between one machine
//! and a 2-shard split merged by `mmi merge`; the JSON has the documented shape (no NaN, a
//! zero-variance output with null indices and a note); bad input (N not a power of two of at
//! least 16, an unknown output, an experiment without uncertain parameters, a bad
//! `[sensitivity]` field) exits 2 naming the reason; `mmi slurm --command sensitivity` shards
//! it.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn mmi(args: &[&str], threads: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mmi"))
        .args(args)
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .expect("run mmi")
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

const BASE: [&str; 7] = [
    "--quiet",
    "sensitivity",
    "tests/data/small.toml",
    "--plant",
    "rigid",
    "--samples",
    "16",
];

fn run(out: &Path, threads: &str, extra: &[&str]) {
    let mut a: Vec<&str> = BASE.to_vec();
    a.extend(extra);
    a.extend(["--out", s(out)]);
    ok(&mmi(&a, threads));
}

fn same(a: &Path, b: &Path, what: &str) {
    for f in ["sensitivity.json", "runs.csv"] {
        let x = std::fs::read(a.join(f)).unwrap();
        let y = std::fs::read(b.join(f)).unwrap();
        assert!(x == y, "{f} differs: {what}");
    }
}

#[test]
fn deterministic_across_threads_and_shards() {
    let dir = tempfile::tempdir().unwrap();
    let one = dir.path().join("one");
    let two = dir.path().join("two");
    run(&one, "1", &[]);
    run(&two, "2", &["--no-figures"]);
    same(&one, &two, "1 vs 2 threads");

    // the JSON's shape
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(one.join("sensitivity.json")).unwrap())
            .unwrap();
    assert_eq!(j["samples"], 16);
    assert_eq!(j["simulations"], 16 * (14 + 2));
    let params = j["params"].as_array().unwrap();
    assert_eq!(params.len(), 14);
    // in design order: the parameter columns of runs.csv
    let csv = std::fs::read_to_string(one.join("runs.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let names: Vec<&str> = params.iter().map(|p| p.as_str().unwrap()).collect();
    assert_eq!(&head[2..16], &names[..]);
    assert_eq!(csv.lines().count(), 1 + 16 * 16);
    let outs = j["outputs"].as_object().unwrap();
    for o in [
        "tip_rms_error_m",
        "residual_vibration_m",
        "saturated_fraction",
        "peak_command_n",
    ] {
        let e = &outs[o];
        assert!(e["variance"].is_number(), "{o}");
        let idx = e["indices"].as_object().unwrap();
        assert_eq!(idx.len(), 14, "{o}");
        for p in params {
            let x = &idx[p.as_str().unwrap()];
            for k in ["S1", "S1_ci", "ST", "ST_ci"] {
                assert!(x.get(k).is_some(), "{o} {p} {k}");
            }
        }
    }
    // the rigid harmonic runs of small.toml never saturate: zero variance, null indices, a note
    let sat = &outs["saturated_fraction"];
    assert_eq!(sat["variance"], 0.0);
    assert!(sat["note"].is_string());
    assert!(sat["indices"]["plant.k1"]["ST"].is_null());
    let tip = &outs["tip_rms_error_m"];
    assert!(tip["variance"].as_f64().unwrap() > 0.0);
    assert!(tip["indices"]["plant.k1"]["ST"].is_number());
    let text = std::fs::read_to_string(one.join("sensitivity.json")).unwrap();
    assert!(!text.contains("NaN"));
    assert!(one.join("sensitivity.png").exists() && one.join("sensitivity.svg").exists());

    // two shards, given in reverse order, merge into what one machine wrote
    let parts = dir.path().join("parts");
    for i in [1, 0] {
        let sh = format!("{i}/2");
        run(&parts, "2", &["--shard", &sh]);
    }
    std::fs::copy("tests/data/small.toml", parts.join("experiment.toml")).unwrap();
    let merged = dir.path().join("merged");
    let p: Vec<PathBuf> = [1, 0]
        .iter()
        .map(|i| parts.join(format!("sensitivity-part-{i}-of-2.json")))
        .collect();
    ok(&mmi(
        &[
            "--quiet",
            "merge",
            "--no-figures",
            "--out",
            s(&merged),
            s(&p[0]),
            s(&p[1]),
        ],
        "2",
    ));
    same(&one, &merged, "one machine vs 2 shards merged");
    // a missing shard is refused
    let o = mmi(&["--quiet", "merge", "--out", s(&merged), s(&p[0])], "2");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing shard"));
}

fn fails_with(args: &[&str], needle: &str) {
    let o = mmi(args, "2");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: {err}");
}

#[test]
fn bad_input_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = s(&out);
    let sens = |extra: &[&str]| {
        let mut a = vec![
            "--quiet",
            "sensitivity",
            "tests/data/small.toml",
            "--plant",
            "rigid",
        ];
        a.extend(extra);
        a.extend(["--out", o]);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    for (extra, needle) in [
        (vec!["--samples", "8"], "power of two"),
        (vec!["--samples", "24"], "power of two"),
        (
            vec!["--samples", "16", "--outputs", "nope"],
            "unknown output \"nope\"",
        ),
        (
            vec!["--samples", "16", "--outputs", "stop"],
            "unknown output \"stop\"",
        ),
        (
            vec!["--samples", "16", "--reference", "file"],
            "harmonic or the rectangular",
        ),
    ] {
        let a = sens(&extra);
        let a: Vec<&str> = a.iter().map(|s| s.as_str()).collect();
        fails_with(&a, needle);
    }
    // no uncertain parameter
    let text = std::fs::read_to_string("tests/data/small.toml").unwrap();
    let cut = text.find("[uncertainty]").unwrap();
    let end = text[cut..].find("[check]").unwrap() + cut;
    let bare = dir.path().join("bare.toml");
    std::fs::write(&bare, format!("{}{}", &text[..cut], &text[end..])).unwrap();
    fails_with(
        &["--quiet", "sensitivity", s(&bare), "--out", o],
        "no uncertain parameter",
    );
    // a bad [sensitivity] field names the field
    for (section, field) in [
        ("[sensitivity]\nsamples = 10\n", "sensitivity.samples"),
        (
            "[sensitivity]\noutputs = [\"tip\"]\n",
            "sensitivity.outputs",
        ),
    ] {
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, format!("{text}\n{section}")).unwrap();
        fails_with(&["--quiet", "sensitivity", s(&p), "--out", o], field);
    }
    assert!(!out.join("sensitivity.json").exists());
}

#[test]
fn slurm_shards_the_simulations() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("job");
    ok(&mmi(
        &[
            "--quiet",
            "slurm",
            "tests/data/small.toml",
            "--command",
            "sensitivity",
            "--shards",
            "4",
            "--samples",
            "32",
            "--plant",
            "rigid",
            "--out",
            s(&out),
        ],
        "2",
    ));
    let array = std::fs::read_to_string(out.join("array.sbatch")).unwrap();
    assert!(array.contains(" sensitivity "), "{array}");
    assert!(array.contains("--samples 32"), "{array}");
    assert!(
        array.contains("--shard \"${SLURM_ARRAY_TASK_ID}/4\""),
        "{array}"
    );
    let merge = std::fs::read_to_string(out.join("merge.sbatch")).unwrap();
    assert!(merge.contains("sensitivity-part-3-of-4.json"), "{merge}");
    // a flag of another command, and too many shards, are refused
    fails_with(
        &[
            "--quiet",
            "slurm",
            "tests/data/small.toml",
            "--command",
            "sensitivity",
            "--shards",
            "2",
            "--runs",
            "5",
            "--out",
            s(&out),
        ],
        "--runs",
    );
    fails_with(
        &[
            "--quiet",
            "slurm",
            "tests/data/small.toml",
            "--command",
            "check",
            "--shards",
            "2",
            "--samples",
            "16",
            "--out",
            s(&out),
        ],
        "--samples belongs to --command sensitivity",
    );
}

#[test]
fn mmi_run_includes_a_sensitivity_section() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("tests/data/small.toml").unwrap();
    let exp = dir.path().join("small.toml");
    std::fs::write(
        &exp,
        format!("{text}\n[sensitivity]\nsamples = 16\nplant = \"rigid\"\noutputs = [\"tip_rms_error_m\", \"theorem1\"]\n"),
    )
    .unwrap();
    let out = dir.path().join("report");
    ok(&mmi(&["--quiet", "run", s(&exp), "--out", s(&out)], "2"));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let sa = &summary["sensitivity"];
    assert_eq!(sa["samples"], 16);
    assert_eq!(sa["plant"], "rigid");
    assert!(sa["outputs"]["tip_rms_error_m"]["indices"]["plant.tip_mass"]["ST"].is_number());
    assert!(summary["timing_s"]["sensitivity"].is_number());
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("<h2>Global sensitivity</h2>"), "no section");
    assert!(html.contains("sensitivity/sensitivity.png"), "no figure");
    assert!(out.join("sensitivity/sensitivity.svg").exists());
    // the parameters above ST = 0.1 of the tip error are named on the page
    let named: Vec<String> = sa["outputs"]["tip_rms_error_m"]["indices"]
        .as_object()
        .unwrap()
        .iter()
        .filter(|(_, v)| v["ST"].as_f64().is_some_and(|x| x > 0.1))
        .map(|(k, _)| k.clone())
        .collect();
    assert!(!named.is_empty());
    for n in named {
        assert!(html.contains(&n), "{n} not on the page");
    }
}
