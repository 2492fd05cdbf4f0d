//! Snapshot tests (insta): the `check.json` and `compare.json` of a small fixed-seed experiment
//! (`tests/data/small.toml`, rigid plant, six draws), pinned in `tests/snapshots/`. Any change of
//! a number, key or rule shows as a diff in review; accept a deliberate one with
//! `INSTA_UPDATE=always cargo test --release --test tests snapshot::` (or `cargo insta review`)
//! and say in the commit why the numbers moved. On CI (`CI=true`) a mismatch fails.
use crate::util::mmi;

/// Run one `mmi` command writing into a fresh folder and return the named output's text.
fn output_of(args: &[&str], file: &str) -> String {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("out");
    let o = mmi().args(args).arg("--out").arg(&out).output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.join(file)).unwrap();
    // the file must be what it claims: JSON, not empty
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(v.is_object() && !v.as_object().unwrap().is_empty());
    text
}

#[test]
fn check_json_of_the_small_experiment() {
    let text = output_of(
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
        "check.json",
    );
    insta::assert_snapshot!("check_json", text);
}

#[test]
fn compare_json_of_the_small_experiment() {
    let text = output_of(
        &[
            "--quiet",
            "compare",
            "tests/data/small.toml",
            "--plant",
            "rigid",
            "--reference",
            "rectangular",
            "--controllers",
            "mmi,pd,zv",
            "--no-figures",
        ],
        "compare.json",
    );
    insta::assert_snapshot!("compare_json", text);
}
