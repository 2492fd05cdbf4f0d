//! `mmi slurm`: the job array and the merge it writes, executed task by task with bash exactly as
//! Slurm would (each task sees its SLURM_ARRAY_TASK_ID), give a `check.json` byte-identical to the
//! one-machine run; a re-run of one task changes nothing; a missing shard is refused by name.
//! The same for a sweep (`sweep.csv`, `sweep.json`), whose `--param` / `--set` values reach
//! every task verbatim however many quotes and `$(..)` they hold; and for a comparison of
//! controllers (`compare.json`) and for a fragility curve (`fragility.json`).
use crate::util::{assert_ok, assert_same_files, mmi};
use std::path::Path;
use std::process::Command;

/// Run `script` with bash as Slurm would (task `task` sees its SLURM_ARRAY_TASK_ID), from
/// folder `dir` (the test's own by default); it must succeed.
fn bash_in(script: &Path, task: Option<usize>, dir: Option<&Path>) {
    let mut c = Command::new("bash");
    c.arg(script);
    if let Some(d) = dir {
        c.current_dir(d);
    }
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

fn bash(script: &Path, task: Option<usize>) {
    bash_in(script, task, None);
}

/// Each `(extra flags, message)` of `bad` given to `mmi slurm` on the small experiment is an
/// input error (exit 2) whose message holds `message`, and writes no job.
fn assert_refused(dir: &Path, bad: &[(&[&str], &str)]) {
    for &(extra, want) in bad {
        let o = mmi()
            .args(["--quiet", "slurm", "tests/data/small.toml"])
            .args(extra)
            .arg("--out")
            .arg(dir.join("x"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(want), "{extra:?}: {err}");
        assert!(!dir.join("x/array.sbatch").exists());
    }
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
    assert_ok(&o);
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
    assert_ok(&o);
    assert_same_files(
        &whole,
        &job.join("result"),
        &["check.json", "runs.csv"],
        "the job array",
    );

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
fn sweep_job_array_then_merge_equals_one_machine() {
    let t = tempfile::tempdir().unwrap();
    let job = t.path().join("job");
    // bash must pass this through untouched: quotes, a command substitution, backticks
    let set = "description=Bob's sweep; $(touch PWNED) `touch PWNED` \"q\" $HOME";
    let grid = [
        "--param",
        "controller.mmi.base.proximity=0.6:0.8:2",
        "--param",
        "controller.mmi.actuator.proximity=0.5:0.7:2",
    ];
    let mut a = vec![
        "--quiet",
        "slurm",
        "tests/data/small.toml",
        "--command",
        "sweep",
        "--shards",
        "3",
        "--plant",
        "rigid",
        "--runs",
        "2",
        "--set",
        set,
    ];
    a.extend(grid);
    a.push("--out");
    let o = mmi().args(&a).arg(&job).output().unwrap();
    assert_ok(&o);
    let array = std::fs::read_to_string(job.join("array.sbatch")).unwrap();
    assert!(array.contains("#SBATCH --array=0-2\n"), "{array}");
    assert!(
        array.contains("#SBATCH --job-name=mmi-small-sweep\n"),
        "{array}"
    );
    assert!(array.contains(" --quiet sweep "), "{array}");
    assert!(
        array.contains("--shard \"${SLURM_ARRAY_TASK_ID}/3\""),
        "{array}"
    );
    for p in [
        "controller.mmi.base.proximity=0.6:0.8:2",
        "controller.mmi.actuator.proximity=0.5:0.7:2",
    ] {
        assert!(array.contains(&format!("--param '{p}'")), "{array}");
    }
    let merge = std::fs::read_to_string(job.join("merge.sbatch")).unwrap();
    for i in 0..3 {
        assert!(
            merge.contains(&format!("sweep-part-{i}-of-3.json")),
            "{merge}"
        );
    }

    // every task, then the merge, run by bash from an empty folder as Slurm would
    let run_in = |script: &Path, task: Option<usize>| bash_in(script, task, Some(t.path()));
    for task in 0..3 {
        run_in(&job.join("array.sbatch"), Some(task));
    }
    run_in(&job.join("merge.sbatch"), None);
    assert!(
        !t.path().join("PWNED").exists(),
        "the --set value was executed"
    );

    let whole = t.path().join("whole");
    let mut a = vec![
        "--quiet",
        "sweep",
        "tests/data/small.toml",
        "--plant",
        "rigid",
        "--runs",
        "2",
        "--no-figures",
        "--set",
        set,
    ];
    a.extend(grid);
    a.push("--out");
    let o = mmi().args(&a).arg(&whole).output().unwrap();
    assert_ok(&o);
    assert_same_files(
        &whole,
        &job.join("result"),
        &["sweep.csv", "sweep.json"],
        "the job array",
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(job.join("result/sweep.json")).unwrap())
            .unwrap();
    assert_eq!(
        v["set"],
        serde_json::json!([set]),
        "the --set value was altered"
    );
}

#[test]
fn compare_job_array_then_merge_equals_one_machine() {
    let t = tempfile::tempdir().unwrap();
    let job = t.path().join("job");
    let o = mmi()
        .args([
            "--quiet",
            "slurm",
            "tests/data/small.toml",
            "--command",
            "compare",
            "--controllers",
            "mmi,pd",
            "--shards",
            "3",
            "--plant",
            "rigid",
            "--reference",
            "rectangular",
            "--out",
        ])
        .arg(&job)
        .output()
        .unwrap();
    assert_ok(&o);
    let array = std::fs::read_to_string(job.join("array.sbatch")).unwrap();
    assert!(array.contains("#SBATCH --array=0-2\n"), "{array}");
    assert!(array.contains(" compare "), "{array}");
    assert!(array.contains("--controllers mmi,pd"), "{array}");
    assert!(
        array.contains("--shard \"${SLURM_ARRAY_TASK_ID}/3\""),
        "{array}"
    );
    for task in 0..3 {
        bash(&job.join("array.sbatch"), Some(task));
    }
    bash(&job.join("merge.sbatch"), None);
    let whole = t.path().join("whole");
    let o = mmi()
        .args([
            "--quiet",
            "compare",
            "tests/data/small.toml",
            "--controllers",
            "mmi,pd",
            "--plant",
            "rigid",
            "--reference",
            "rectangular",
            "--no-figures",
            "--out",
        ])
        .arg(&whole)
        .output()
        .unwrap();
    assert_ok(&o);
    assert_same_files(
        &whole,
        &job.join("result"),
        &["compare.json", "runs-mmi.csv", "runs-pd.csv"],
        "the job array",
    );
}

#[test]
fn fragility_job_array_then_merge_equals_one_machine() {
    // plain Monte Carlo levels split by run ranges over 3 tasks, the margin run whole in task 0
    let t = tempfile::tempdir().unwrap();
    let job = t.path().join("job");
    let flags = [
        "--levels",
        "1,4",
        "--runs",
        "12",
        "--method",
        "mc",
        "--margin-budget",
        "5",
        "--plant",
        "rigid",
        "--seed",
        "5",
    ];
    let o = mmi()
        .args([
            "--quiet",
            "slurm",
            "tests/data/small.toml",
            "--command",
            "fragility",
            "--shards",
            "3",
        ])
        .args(flags)
        .arg("--out")
        .arg(&job)
        .output()
        .unwrap();
    assert_ok(&o);
    let array = std::fs::read_to_string(job.join("array.sbatch")).unwrap();
    assert!(array.contains("#SBATCH --array=0-2\n"), "{array}");
    assert!(array.contains(" fragility "), "{array}");
    assert!(
        array.contains("--levels 1,4 --runs 12 --method mc --margin-budget 5"),
        "{array}"
    );
    assert!(array.contains("--seed 5"), "{array}");
    for task in 0..3 {
        bash(&job.join("array.sbatch"), Some(task));
    }
    let merge = std::fs::read_to_string(job.join("merge.sbatch")).unwrap();
    assert!(merge.contains("fragility-part-2-of-3.json"), "{merge}");
    bash(&job.join("merge.sbatch"), None);
    let whole = t.path().join("whole");
    let o = mmi()
        .args(["--quiet", "fragility", "tests/data/small.toml"])
        .args(flags)
        .arg("--out")
        .arg(&whole)
        .output()
        .unwrap();
    assert_ok(&o);
    assert_same_files(
        &whole,
        &job.join("result"),
        &["fragility.json"],
        "the job array",
    );
    // the fragility flags belong to --command fragility, its bad input is refused now
    let bad: [(&[&str], &str); 5] = [
        (
            &["--command", "check", "--shards", "2", "--levels", "1"],
            "--levels belongs to --command fragility",
        ),
        (
            &["--command", "check", "--shards", "2", "--seed", "3"],
            "--seed belongs to --command sensitivity or --command fragility",
        ),
        (
            &["--command", "fragility", "--shards", "2"],
            "needs --levels",
        ),
        (
            &[
                "--command",
                "fragility",
                "--shards",
                "2",
                "--levels",
                "1,0.5",
            ],
            "increasing",
        ),
        (
            &[
                "--command",
                "fragility",
                "--shards",
                "4",
                "--levels",
                "1",
                "--method",
                "subset",
                "--margin-budget",
                "5",
            ],
            "more shards than the fragility's 2 work units",
        ),
    ];
    assert_refused(t.path(), &bad);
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
            "check",
            "--controllers",
            "pd",
            "--shards",
            "2",
            "--out",
        ])
        .arg(t.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--controllers belongs to --command compare"),
        "{err}"
    );
    let bad: [(&[&str], &str); 5] = [
        // the sequential --runs auto cannot be split into array tasks
        (
            &["--command", "check", "--shards", "2", "--runs", "auto"],
            "--runs auto is a sequential rule",
        ),
        // a sweep flag with check
        (
            &[
                "--command",
                "check",
                "--shards",
                "2",
                "--param",
                "sim.duration=1:2:2",
            ],
            "--param belongs to --command sweep",
        ),
        // a sweep without ranges
        (
            &["--command", "sweep", "--shards", "2"],
            "at least one --param",
        ),
        // more shards than points
        (
            &[
                "--command",
                "sweep",
                "--shards",
                "3",
                "--param",
                "sim.duration=1:2:2",
            ],
            "more shards than the sweep's 2 points",
        ),
        // a bad path is found now, not in the array tasks
        (
            &[
                "--command",
                "sweep",
                "--shards",
                "2",
                "--param",
                "sim.durration=1:2:2",
            ],
            "unknown field `durration`",
        ),
    ];
    assert_refused(t.path(), &bad);
}
