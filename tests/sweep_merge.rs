//! `mmi merge` of `mmi sweep --shard` parts: a 2 x 2 grid of tests/data/small.toml on the rigid
//! plant run at once and as three shards (given in any order) merges into byte-identical
//! `sweep.csv` and `sweep.json` and the same figures, and so does a Sobol sweep in two shards;
//! a missing, a duplicated and a foreign shard (another sweep, another experiment, another
//! split) and a mix of check and sweep parts are refused as input errors that name the
//! offending file or shard.
use crate::util::mmi_output as mmi;
use std::path::{Path, PathBuf};
use std::process::Output;

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

const GRID: [&str; 4] = [
    "--param",
    "controller.mmi.base.proximity=0.6:0.8:2",
    "--param",
    "controller.mmi.actuator.proximity=0.5:0.7:2",
];

/// `mmi sweep` of the small grid (2 runs a point unless `extra` says) with `extra` flags
/// into `out`.
fn sweep(out: &Path, extra: &[&str]) {
    let mut a = vec![
        "--quiet",
        "sweep",
        "tests/data/small.toml",
        "--plant",
        "rigid",
    ];
    if !extra.contains(&"--runs") {
        a.extend(["--runs", "2"]);
    }
    a.extend(GRID);
    a.extend(extra);
    a.extend(["--out", s(out)]);
    ok(&mmi(&a));
}

fn part(dir: &Path, i: usize, n: usize) -> PathBuf {
    dir.join(format!("sweep-part-{i}-of-{n}.json"))
}

fn merge(parts: &[PathBuf], out: &Path, figures: bool) -> Output {
    let mut a = vec!["--quiet", "merge", "--out", s(out)];
    if !figures {
        a.push("--no-figures");
    }
    a.extend(parts.iter().map(|p| s(p)));
    mmi(&a)
}

/// Merge that must fail as an input error whose message contains every one of `want`.
fn refused(parts: &[PathBuf], out: &Path, want: &[&str]) {
    let o = merge(parts, out, false);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for w in want {
        assert!(err.contains(w), "{w:?} not in: {err}");
    }
    assert!(!out.join("sweep.json").exists(), "a refused merge wrote");
}

fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn three_sweep_shards_merge_to_the_one_machine_sweep_and_bad_sets_are_refused() {
    let t = tempfile::tempdir().unwrap();
    let whole = t.path().join("whole");
    sweep(&whole, &[]);
    let parts = t.path().join("parts");
    for i in 0..3 {
        sweep(&parts, &["--no-figures", "--shard", &format!("{i}/3")]);
    }
    let merged = t.path().join("merged");
    // given out of order: the merge orders by shard index
    let given = [part(&parts, 2, 3), part(&parts, 0, 3), part(&parts, 1, 3)];
    ok(&merge(&given, &merged, true));
    for f in ["sweep.csv", "sweep.json"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
            "{f}: the merge of 3 shards differs from one machine"
        );
    }
    // metrics no run had (settling under the harmonic reference) are NaN: `null` in the JSON,
    // read back as NaN by the merge, an empty cell in the CSV
    let json = std::fs::read_to_string(merged.join("sweep.json")).unwrap();
    assert!(json.contains("\"settling_median_s\": null"), "{json}");
    // the same outputs: figures (drawn from the same rows) and timing.json
    assert_eq!(files(&whole), files(&merged));
    assert!(files(&merged).iter().any(|f| f.ends_with(".png")));
    // the grid had 4 points; the three shards held 1, 1 and 2 of them
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("timing.json")).unwrap())
            .unwrap();
    let pts: Vec<u64> = timing["shards"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["points"].as_u64().unwrap())
        .collect();
    assert_eq!(pts, vec![1, 1, 2]);

    let bad = t.path().join("bad");
    // a missing shard
    refused(
        &[part(&parts, 0, 3), part(&parts, 2, 3)],
        &bad,
        &["missing shard(s) 1/3"],
    );
    // a duplicated shard, both files named
    let copy = t.path().join("copy.json");
    std::fs::copy(part(&parts, 1, 3), &copy).unwrap();
    refused(
        &[
            part(&parts, 0, 3),
            part(&parts, 1, 3),
            copy.clone(),
            part(&parts, 2, 3),
        ],
        &bad,
        &[
            "shard 1/3 given twice",
            "sweep-part-1-of-3.json",
            "copy.json",
        ],
    );
    // a shard of another sweep (other runs per point) in place of shard 1
    let other = t.path().join("other");
    sweep(&other, &["--no-figures", "--runs", "1", "--shard", "1/3"]);
    refused(
        &[part(&parts, 0, 3), part(&other, 1, 3), part(&parts, 2, 3)],
        &bad,
        &["other/sweep-part-1-of-3.json", "a different sweep", "runs"],
    );
    // ... of another experiment (an override changes the hash)
    let foreign = t.path().join("foreign");
    sweep(
        &foreign,
        &["--no-figures", "--set", "sim.duration=2", "--shard", "1/3"],
    );
    refused(
        &[part(&parts, 0, 3), part(&foreign, 1, 3), part(&parts, 2, 3)],
        &bad,
        &["foreign/sweep-part-1-of-3.json", "different experiment"],
    );
    // ... of another split
    let split = t.path().join("split");
    sweep(&split, &["--no-figures", "--shard", "1/2"]);
    refused(
        &[part(&parts, 0, 3), part(&split, 1, 2), part(&parts, 2, 3)],
        &bad,
        &["sweep-part-1-of-2.json", "shard 1/2", "split into 3"],
    );
    // a check part among sweep parts
    let check = t.path().join("check");
    ok(&mmi(&[
        "--quiet",
        "check",
        "tests/data/small.toml",
        "--plant",
        "rigid",
        "--runs",
        "2",
        "--shard",
        "0/2",
        "--out",
        s(&check),
    ]));
    let check_part = check.join("part-0-of-2.json");
    refused(
        &[part(&parts, 0, 3), check_part.clone()],
        &bad,
        &[
            "different commands",
            "sweep-part-0-of-3.json",
            "part-0-of-2.json",
            "mmi check",
            "mmi sweep",
        ],
    );
    // the one-machine sweep.json is a result, not a part
    refused(&[whole.join("sweep.json")], &bad, &["no `format` field"]);
}

#[test]
fn sobol_sweep_shards_merge_to_the_one_machine_sweep() {
    let t = tempfile::tempdir().unwrap();
    let run = |out: &Path, shard: Option<&str>| {
        let mut a = vec![
            "--quiet",
            "sweep",
            "tests/data/small.toml",
            "--plant",
            "rigid",
            "--runs",
            "1",
            "--sobol",
            "3",
            "--param",
            "controller.mmi.base.proximity=0.6:0.8",
            "--out",
            s(out),
        ];
        if let Some(sh) = shard {
            a.extend(["--no-figures", "--shard", sh]);
        }
        ok(&mmi(&a));
    };
    let whole = t.path().join("whole");
    run(&whole, None);
    let parts = t.path().join("parts");
    run(&parts, Some("0/2"));
    run(&parts, Some("1/2"));
    let merged = t.path().join("merged");
    ok(&merge(
        &[part(&parts, 0, 2), part(&parts, 1, 2)],
        &merged,
        true,
    ));
    for f in ["sweep.csv", "sweep.json"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
            "{f}: the merge of 2 Sobol shards differs from one machine"
        );
    }
    // one parameter: line plots, the same files
    assert_eq!(files(&whole), files(&merged));
}
