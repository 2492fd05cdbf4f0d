//! `mmi modes` end to end: the JSON shape the issue fixes, the table, and bad input (exit 2).
use std::process::Command;

fn mmi(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mmi"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn modes_json_has_the_fixed_keys_and_matching_frequencies() {
    let out = mmi(&["modes", "experiments/paper.toml", "--json", "--count", "3"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let fe: Vec<f64> = serde_json::from_value(v["fe_hz"].clone()).unwrap();
    let exact: Vec<f64> = serde_json::from_value(v["exact_hz"].clone()).unwrap();
    let rigid = v["rigid_hz"].as_f64().unwrap();
    assert_eq!((fe.len(), exact.len()), (3, 3));
    for (f, e) in fe.iter().zip(&exact) {
        assert!((f - e).abs() / e < 1e-3);
    }
    assert!((rigid - fe[0]).abs() / fe[0] < 0.02);
    assert_eq!(v["modes_kept"].as_u64(), Some(5));
}

#[test]
fn modes_table_shows_the_convergence() {
    let out = mmi(&["modes", "experiments/paper.toml"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("exact Hz") && text.contains("rel change"),
        "{text}"
    );
    assert!(text.contains("modes kept: automatic: 5 modes"), "{text}");
}

#[test]
fn modes_on_a_missing_file_exits_2() {
    let out = mmi(&["modes", "experiments/no-such-file.toml"]);
    assert_eq!(out.status.code(), Some(2));
}
