//! Results never depend on the thread count or on how a batch was split: `check.json` and
//! `runs.csv` byte-identical between 1 and 2 threads, and between one machine and two shards
//! merged. Also the merge's refusals (missing, duplicated, foreign shards).
use crate::util::mmi;
use std::path::{Path, PathBuf};

fn check(dir: &Path, threads: &str, extra: &[&str]) {
    let st = mmi()
        .env("RAYON_NUM_THREADS", threads)
        .args([
            "--quiet",
            "check",
            "tests/data/small.toml",
            "--plant",
            "rigid",
            "--no-figures",
            "--out",
        ])
        .arg(dir)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
}

fn read(p: PathBuf) -> Vec<u8> {
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn thread_count_does_not_change_results() {
    let t = tempfile::tempdir().unwrap();
    let (a, b) = (t.path().join("one"), t.path().join("two"));
    check(&a, "1", &[]);
    check(&b, "2", &[]);
    for f in ["check.json", "runs.csv"] {
        assert_eq!(
            read(a.join(f)),
            read(b.join(f)),
            "{f} differs between 1 and 2 threads"
        );
    }
}

#[test]
fn runs_auto_is_identical_at_1_and_2_threads_and_stops_when_decided() {
    let t = tempfile::tempdir().unwrap();
    let (a, b) = (t.path().join("one"), t.path().join("two"));
    let auto = ["--runs", "auto", "--max-runs", "150"];
    check(&a, "1", &auto);
    check(&b, "2", &auto);
    for f in ["check.json", "runs.csv"] {
        assert_eq!(
            read(a.join(f)),
            read(b.join(f)),
            "{f} differs between 1 and 2 threads with --runs auto"
        );
    }
    let j: serde_json::Value = serde_json::from_slice(&read(a.join("check.json"))).unwrap();
    let seq = &j["sequential"];
    assert_eq!(seq["rule"], "bonferroni");
    assert_eq!(seq["looks_planned"], 3);
    let looks = seq["looks"].as_array().unwrap();
    let runs = j["runs"].as_u64().unwrap() as usize;
    // index-ordered batches of 64, the last look is the result
    assert_eq!(looks.last().unwrap()[0].as_u64().unwrap() as usize, runs);
    for (i, l) in looks.iter().enumerate() {
        assert_eq!(l[0].as_u64().unwrap() as usize, (64 * (i + 1)).min(150));
    }
    assert_eq!(looks.last().unwrap()[2], j["theorem1_decision"]);
    // it stopped at the first decided look, or at the most runs
    for l in &looks[..looks.len() - 1] {
        assert_eq!(l[2], "undecided");
    }
    assert!(runs == 150 || j["theorem1_decision"] != "undecided");
    assert_eq!(j["theorem1"], j["theorem1_decision"] == "pass");
}

#[test]
fn runs_auto_with_shard_is_refused() {
    let t = tempfile::tempdir().unwrap();
    let o = mmi()
        .args([
            "--quiet",
            "check",
            "tests/data/small.toml",
            "--plant",
            "rigid",
            "--runs",
            "auto",
            "--shard",
            "0/2",
            "--out",
        ])
        .arg(t.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--runs auto cannot be combined with --shard"),
        "{err}"
    );
    assert!(!t.path().join("part-0-of-2.json").exists());
}

#[test]
fn two_shards_merged_equal_one_machine() {
    let t = tempfile::tempdir().unwrap();
    let whole = t.path().join("whole");
    check(&whole, "2", &[]);
    let parts = t.path().join("parts");
    check(&parts, "2", &["--shard", "0/2"]);
    check(&parts, "1", &["--shard", "1/2"]);
    std::fs::copy("tests/data/small.toml", parts.join("experiment.toml")).unwrap();
    let merged = t.path().join("merged");
    let out = mmi()
        .args(["--quiet", "merge", "--no-figures", "--out"])
        .arg(&merged)
        .arg(parts.join("part-0-of-2.json"))
        .arg(parts.join("part-1-of-2.json"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["check.json", "runs.csv"] {
        assert_eq!(
            read(whole.join(f)),
            read(merged.join(f)),
            "{f}: merged shards differ from one machine"
        );
    }

    // a missing shard is named
    let out = mmi()
        .args(["--quiet", "merge", "--no-figures", "--out"])
        .arg(t.path().join("x"))
        .arg(parts.join("part-1-of-2.json"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("missing shard(s) 0/2"), "{err}");

    // a duplicated shard is named
    let out = mmi()
        .args(["--quiet", "merge", "--no-figures", "--out"])
        .arg(t.path().join("y"))
        .arg(parts.join("part-0-of-2.json"))
        .arg(parts.join("part-0-of-2.json"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("given twice"));

    // a part of another experiment is refused
    let text = String::from_utf8(read(parts.join("part-1-of-2.json"))).unwrap();
    let hash = text
        .split("\"hash\": \"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap();
    let fp = parts.join("foreign.json");
    std::fs::write(&fp, text.replace(hash, &"0".repeat(64))).unwrap();
    let out = mmi()
        .args(["--quiet", "merge", "--no-figures", "--out"])
        .arg(t.path().join("z"))
        .arg(parts.join("part-0-of-2.json"))
        .arg(&fp)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("different experiment"), "{err}");
}

#[test]
fn bad_shard_spec_is_an_input_error() {
    let t = tempfile::tempdir().unwrap();
    let out = mmi()
        .args([
            "--quiet",
            "check",
            "tests/data/small.toml",
            "--plant",
            "rigid",
            "--shard",
            "2/2",
            "--out",
        ])
        .arg(t.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("numbered from 0"));
}
