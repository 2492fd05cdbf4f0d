//! `mmi merge DIR0 DIR1` (the folders the shards wrote) gives byte for byte what the merge of
//! the part files inside them gives, for check, sweep and compare parts; a shard given twice
//! (a folder and a file in it) and a folder without parts are refused by name.
use crate::util::mmi_output as mmi;
use std::path::{Path, PathBuf};
use std::process::Output;

const SMALL: &str = "tests/data/small.toml";

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn read(p: PathBuf) -> Vec<u8> {
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Shard `i/2` of `cmd` (with `extra` flags) into `dir`.
fn shard(cmd: &str, extra: &[&str], i: usize, dir: &Path) {
    let mut a = vec!["--quiet", cmd, SMALL, "--runs", "2", "--plant", "rigid"];
    a.extend(extra);
    let sh = format!("{i}/2");
    a.extend(["--shard", &sh, "--out", s(dir)]);
    ok(&mmi(&a));
    std::fs::copy(SMALL, dir.join("experiment.toml")).unwrap();
}

fn merge(inputs: &[&Path], out: &Path) -> Output {
    let mut a = vec!["--quiet", "merge", "--no-figures", "--out", s(out)];
    a.extend(inputs.iter().map(|p| s(p)));
    mmi(&a)
}

#[test]
fn merge_of_folders_equals_merge_of_files() {
    let t = tempfile::tempdir().unwrap();
    let sweep_param = ["--param", "controller.mmi.base.proximity=0.7:0.8:2"];
    for (cmd, prefix, extra, outputs) in [
        ("check", "part", &[][..], &["check.json", "runs.csv"][..]),
        (
            "sweep",
            "sweep-part",
            &sweep_param[..],
            &["sweep.csv", "sweep.json"][..],
        ),
        (
            "compare",
            "compare-part",
            &["--controllers", "mmi,pd"][..],
            &["compare.json", "runs-mmi.csv", "runs-pd.csv"][..],
        ),
    ] {
        // each shard in its own folder, as two machines would write them
        let d0 = t.path().join(format!("{cmd}-shard0"));
        let d1 = t.path().join(format!("{cmd}-shard1"));
        shard(cmd, extra, 0, &d0);
        shard(cmd, extra, 1, &d1);
        let f0 = d0.join(format!("{prefix}-0-of-2.json"));
        let f1 = d1.join(format!("{prefix}-1-of-2.json"));
        let by_files = t.path().join(format!("{cmd}-files"));
        ok(&merge(&[&f0, &f1], &by_files));
        let by_folders = t.path().join(format!("{cmd}-folders"));
        ok(&merge(&[&d1, &d0], &by_folders));
        for f in outputs {
            assert_eq!(
                read(by_files.join(f)),
                read(by_folders.join(f)),
                "{cmd}: {f} of the folders' merge differs"
            );
        }
        // a folder and a part file inside it: the shard twice, named
        let dup = merge(&[&d0, &f0, &d1], &t.path().join(format!("{cmd}-dup")));
        let err = String::from_utf8_lossy(&dup.stderr);
        assert_eq!(dup.status.code(), Some(2), "{cmd}: {err}");
        assert!(
            err.contains("given twice") && err.contains(s(&f0)),
            "{cmd}: {err}"
        );
        // a missing shard when only one folder is given
        let one = merge(&[&d0], &t.path().join(format!("{cmd}-one")));
        let err = String::from_utf8_lossy(&one.stderr);
        assert_eq!(one.status.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("missing shard(s) 1/2"), "{cmd}: {err}");
    }
    // a folder without parts is refused, named
    let empty = t.path().join("no-parts");
    std::fs::create_dir_all(&empty).unwrap();
    std::fs::write(empty.join("notes.json"), "{}").unwrap();
    let o = merge(&[&empty], &t.path().join("x"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(s(&empty)) && err.contains("without parts"),
        "{err}"
    );
}

#[test]
fn a_foreign_part_in_a_folder_is_refused_by_name() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path().join("parts");
    let d1 = t.path().join("parts1");
    shard("check", &[], 0, &d);
    shard("check", &[], 1, &d1);
    // shard 1 as a part of another experiment (its hash changed), in a folder of its own
    let text = String::from_utf8(read(d1.join("part-1-of-2.json"))).unwrap();
    let hash = text
        .split("\"hash\": \"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .to_string();
    let other = t.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    let foreign = other.join("part-1-of-2.json");
    std::fs::write(&foreign, text.replace(&hash, &"0".repeat(64))).unwrap();
    let o = merge(&[&d, &other], &t.path().join("m"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(s(&foreign)) && err.contains("different experiment"),
        "{err}"
    );
}
