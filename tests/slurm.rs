//! `mmi slurm`: the job array and the merge it writes, executed task by task with bash exactly as
//! Slurm would (each task sees its SLURM_ARRAY_TASK_ID), give a `check.json` byte-identical to the
//! one-machine run; a re-run of one task changes nothing; a missing shard is refused by name.
use std::path::Path;
use std::process::Command;

fn mmi() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mmi"))
}

fn bash(script: &Path, task: Option<usize>) {
    let mut c = Command::new("bash");
    c.arg(script);
    if let Some(t) = task {
        c.env("SLURM_ARRAY_TASK_ID", t.to_string());
    }
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "{}: {}",
        script.display(),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn job_array_then_merge_equals_one_machine() {
    let t = tempfile::tempdir().unwrap();
    let job = t.path().join("job");
    let o = mmi()
        .args([
            "--quiet",
            "slurm",
            "tests/data/small.toml",
            "--command",
            "check",
            "--shards",
            "4",
            "--plant",
            "rigid",
            "--partition",
            "debug",
            "--time",
            "00:10:00",
            "--out",
        ])
        .arg(&job)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let array = std::fs::read_to_string(job.join("array.sbatch")).unwrap();
    assert!(array.contains("#SBATCH --array=0-3\n"), "{array}");
    assert!(
        array.contains("#SBATCH --partition=debug\n")
            && array.contains("#SBATCH --time=00:10:00\n")
    );
    assert!(
        array.contains("--shard \"${SLURM_ARRAY_TASK_ID}/4\""),
        "{array}"
    );
    let submit = std::fs::read_to_string(job.join("submit.sh")).unwrap();
    assert!(submit.contains("--dependency=afterok:$jid"), "{submit}");

    for task in 0..4 {
        bash(&job.join("array.sbatch"), Some(task));
    }
    // a failed task re-submitted alone (sbatch --array=2) is the same shard
    let part2 = std::fs::read(job.join("parts/part-2-of-4.json")).unwrap();
    bash(&job.join("array.sbatch"), Some(2));
    let part2_again = std::fs::read(job.join("parts/part-2-of-4.json")).unwrap();
    let strip = |b: &[u8]| {
        // timings differ between runs; everything else must not
        let v: serde_json::Value = serde_json::from_slice(b).unwrap();
        let mut v = v;
        v["timing_s"] = serde_json::Value::Null;
        v
    };
    assert_eq!(strip(&part2), strip(&part2_again));
    bash(&job.join("merge.sbatch"), None);

    let whole = t.path().join("whole");
    let o = mmi()
        .args([
            "--quiet",
            "check",
            "tests/data/small.toml",
            "--plant",
            "rigid",
            "--out",
        ])
        .arg(&whole)
        .output()
        .unwrap();
    assert!(o.status.success());
    for f in ["check.json", "runs.csv"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(job.join("result").join(f)).unwrap(),
            "{f} of the job array differs from one machine"
        );
    }

    // a missing shard is refused, by name
    std::fs::remove_file(job.join("parts/part-1-of-4.json")).unwrap();
    let o = Command::new("bash")
        .arg(job.join("merge.sbatch"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("part-1-of-4.json"), "{err}");
}

#[test]
fn unsupported_commands_are_input_errors() {
    let t = tempfile::tempdir().unwrap();
    let o = mmi()
        .args([
            "--quiet",
            "slurm",
            "tests/data/small.toml",
            "--command",
            "compare",
            "--shards",
            "2",
            "--out",
        ])
        .arg(t.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}
