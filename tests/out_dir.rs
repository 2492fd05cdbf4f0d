//! `--out` never destroys what mmi did not write (issue 13, src/io/out.rs): a user's folder
//! and a regular file are refused with exit 2 by every command and survive byte for byte; mmi's
//! own previous output is replaced; an interrupted command (a killed `mmi run`, a stale staging
//! folder, a previous output left aside) leaves the previous output intact and nothing hidden
//! behind the next command; shards add their parts to a shared folder without touching a
//! user's file.
use crate::util::mmi_output as mmi;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SMALL: &str = "tests/data/small.toml";
const MARKER: &str = ".mmi-output";

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Hidden entries of `dir` (what an interrupted or careless command leaves behind).
fn hidden(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

/// Every file under `dir` with its bytes, sorted (for "untouched" comparisons).
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    fn go(base: &Path, d: &Path, out: &mut Vec<(PathBuf, Vec<u8>)>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                go(base, &p, out);
            } else {
                out.push((
                    p.strip_prefix(base).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    let mut out = Vec::new();
    go(dir, dir, &mut out);
    out.sort();
    out
}

fn marker(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(MARKER)).unwrap()).unwrap()
}

/// A damped oscillation as a CSV `mmi analyze` reads.
fn series(path: &Path) {
    let mut t = String::from("t,e\n");
    for k in 0..400 {
        let x = k as f64 * 1e-3;
        t += &format!("{x},{}\n", (-3.0 * x).exp() * (40.0 * x).sin());
    }
    std::fs::write(path, t).unwrap();
}

/// The two check parts of a 2-run rigid check (for merge).
fn check_parts(dir: &Path) -> (PathBuf, PathBuf) {
    for i in 0..2 {
        ok(&mmi(&[
            "--quiet",
            "check",
            SMALL,
            "--runs",
            "2",
            "--plant",
            "rigid",
            "--shard",
            &format!("{i}/2"),
            "--out",
            s(dir),
        ]));
    }
    std::fs::copy(SMALL, dir.join("experiment.toml")).unwrap();
    (dir.join("part-0-of-2.json"), dir.join("part-1-of-2.json"))
}

/// Every command whose `--out` is a whole folder, with tiny run counts; `{}` is the `--out`.
fn folder_commands(work: &Path) -> Vec<(&'static str, Vec<String>)> {
    let csv = work.join("series.csv");
    series(&csv);
    let (p0, p1) = check_parts(&work.join("parts"));
    let v = |a: &[&str]| a.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    vec![
        ("run", v(&["run", SMALL])),
        (
            "simulate",
            v(&["simulate", SMALL, "--plant", "rigid", "--no-figures"]),
        ),
        (
            "check",
            v(&[
                "check",
                SMALL,
                "--runs",
                "2",
                "--plant",
                "rigid",
                "--no-figures",
            ]),
        ),
        (
            "compare",
            v(&[
                "compare",
                SMALL,
                "--runs",
                "2",
                "--plant",
                "rigid",
                "--controllers",
                "mmi,pd",
                "--no-figures",
            ]),
        ),
        (
            "sweep",
            v(&[
                "sweep",
                SMALL,
                "--runs",
                "2",
                "--plant",
                "rigid",
                "--param",
                "controller.mmi.base.proximity=0.7:0.8:2",
                "--no-figures",
            ]),
        ),
        (
            "analyze",
            v(&["analyze", "--input", s(&csv), "--module", "out=e"]),
        ),
        ("merge", v(&["merge", "--no-figures", s(&p0), s(&p1)])),
    ]
}

fn with_out(args: &[String], out: &Path) -> Vec<String> {
    let mut a = vec!["--quiet".to_string()];
    a.extend(args.iter().cloned());
    a.push("--out".into());
    a.push(s(out).into());
    a
}

fn run_args(a: &[String]) -> Output {
    let r: Vec<&str> = a.iter().map(|x| x.as_str()).collect();
    mmi(&r)
}

#[test]
fn a_user_folder_and_a_regular_file_are_refused_by_every_command() {
    let t = tempfile::tempdir().unwrap();
    let work = t.path().join("work");
    std::fs::create_dir_all(&work).unwrap();
    let cmds = folder_commands(&work);
    for (name, args) in &cmds {
        // a user's folder: exit 2, named with what is in the way, every file survives
        let user = t.path().join(format!("thesis-{name}"));
        std::fs::create_dir_all(user.join("figures")).unwrap();
        std::fs::write(user.join("thesis.tex"), "\\documentclass{article}").unwrap();
        std::fs::write(user.join("figures/plot.pdf"), "%PDF").unwrap();
        let before = snapshot(&user);
        let o = run_args(&with_out(args, &user));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains(s(&user)) && err.contains("thesis.tex"),
            "{name}: {err}"
        );
        assert_eq!(snapshot(&user), before, "{name} changed the user's folder");
        assert!(
            hidden(t.path()).is_empty(),
            "{name}: {:?}",
            hidden(t.path())
        );

        // a regular file (`--out README.md`): exit 2, the file untouched, nothing hidden
        let file = t.path().join(format!("README-{name}.md"));
        std::fs::write(&file, "# my readme\n").unwrap();
        let o = run_args(&with_out(args, &file));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains("is a file"), "{name}: {err}");
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "# my readme\n");
        assert!(
            hidden(t.path()).is_empty(),
            "{name}: {:?}",
            hidden(t.path())
        );
    }
}

#[test]
fn every_command_replaces_its_own_previous_output() {
    let t = tempfile::tempdir().unwrap();
    let work = t.path().join("work");
    std::fs::create_dir_all(&work).unwrap();
    for (name, args) in folder_commands(&work) {
        if name == "run" {
            continue; // a_previous_report_is_replaced_by_mmi_run
        }
        let out = t.path().join(format!("out-{name}"));
        ok(&run_args(&with_out(&args, &out)));
        let m = marker(&out);
        assert_eq!(m["tool"], "mmi-workbench");
        assert_eq!(m["command"], name);
        let listed: Vec<String> = m["files"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f.as_str().unwrap().to_string())
            .collect();
        let mut files: Vec<String> = snapshot(&out)
            .into_iter()
            .map(|(p, _)| p.to_string_lossy().into_owned())
            .filter(|p| p != MARKER)
            .collect();
        files.sort();
        assert_eq!(listed, files, "{name}: the marker lists every file");
        // an own file of the earlier output that the new one does not write goes
        std::fs::write(out.join("stale.txt"), "old").unwrap();
        let mut m = m;
        m["files"].as_array_mut().unwrap().push("stale.txt".into());
        std::fs::write(out.join(MARKER), m.to_string()).unwrap();
        ok(&run_args(&with_out(&args, &out)));
        assert!(!out.join("stale.txt").exists(), "{name}");
        assert!(out.join(MARKER).exists(), "{name}");
        assert!(
            hidden(t.path()).is_empty(),
            "{name}: {:?}",
            hidden(t.path())
        );
        // a user's file put into it since: refused, kept
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        let o = run_args(&with_out(&args, &out));
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains("notes.txt"), "{name}: {}", stderr(&o));
        assert_eq!(
            std::fs::read_to_string(out.join("notes.txt")).unwrap(),
            "mine"
        );
    }
}

#[test]
fn a_previous_report_is_replaced_by_mmi_run() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("report");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("index.html"), "old page").unwrap();
    std::fs::write(out.join("old-figure.png"), "old").unwrap();
    std::fs::write(
        out.join(MARKER),
        r#"{"tool":"mmi-workbench","command":"run","format":1,"files":["index.html","old-figure.png"]}"#,
    )
    .unwrap();
    ok(&mmi(&["--quiet", "run", SMALL, "--out", s(&out)]));
    assert!(!out.join("old-figure.png").exists());
    assert_ne!(
        std::fs::read_to_string(out.join("index.html")).unwrap(),
        "old page"
    );
    let m = marker(&out);
    assert_eq!(m["command"], "run");
    let files: Vec<&str> = m["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for f in ["index.html", "summary.json", "experiment.toml"] {
        assert!(files.contains(&f), "{f} not in {files:?}");
    }
    assert!(hidden(t.path()).is_empty(), "{:?}", hidden(t.path()));
}

#[test]
fn an_interrupted_run_leaves_the_previous_report_and_nothing_hidden() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("report");
    let args = [
        "--quiet",
        "simulate",
        SMALL,
        "--plant",
        "rigid",
        "--no-figures",
    ];
    let mut a = args.to_vec();
    a.extend(["--out", s(&out)]);
    ok(&mmi(&a));
    let previous = snapshot(&out);

    // a killed `mmi run`: the previous output is untouched, its staging folder marked
    let staging = t.path().join(".report.mmi-partial");
    let mut child = Command::new(env!("CARGO_BIN_EXE_mmi"))
        .args(["--quiet", "run", SMALL, "--out", s(&out)])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !staging.join(MARKER).exists() {
        assert!(t0.elapsed().as_secs() < 60, "no staging folder after 60 s");
        assert!(child.try_wait().unwrap().is_none(), "mmi run ended early");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    let st = child.wait().unwrap();
    assert!(!st.success(), "mmi run finished before it was killed");
    assert_eq!(snapshot(&out), previous, "the previous output changed");
    assert!(staging.exists());

    // the next command removes the marked staging folder and leaves nothing hidden
    let names = |d: &Path| snapshot(d).into_iter().map(|(p, _)| p).collect::<Vec<_>>();
    let previous_names = names(&out);
    ok(&mmi(&a));
    assert!(hidden(t.path()).is_empty(), "{:?}", hidden(t.path()));
    assert_eq!(names(&out), previous_names);

    // killed between the two renames: the previous output aside, none in place; the next
    // command puts it back (then replaces it), nothing hidden left
    let old = t.path().join(".report.mmi-old");
    std::fs::rename(&out, &old).unwrap();
    ok(&mmi(&a));
    assert_eq!(names(&out), previous_names);
    assert!(hidden(t.path()).is_empty(), "{:?}", hidden(t.path()));
    let previous = snapshot(&out);

    // an unmarked folder under the staging name is not mmi's: refused, kept
    std::fs::create_dir_all(&staging).unwrap();
    std::fs::write(staging.join("mine.txt"), "user").unwrap();
    let o = mmi(&a);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(staging.join("mine.txt")).unwrap(),
        "user"
    );
    assert_eq!(snapshot(&out), previous);
}

#[test]
fn shards_and_slurm_add_files_but_never_overwrite_a_users() {
    let t = tempfile::tempdir().unwrap();
    // a shard writes its part into a folder that holds a user's file; the file survives
    let parts = t.path().join("parts");
    std::fs::create_dir_all(&parts).unwrap();
    std::fs::write(parts.join("notes.txt"), "mine").unwrap();
    let (p0, _) = check_parts(&parts);
    assert!(p0.exists());
    assert_eq!(
        std::fs::read_to_string(parts.join("notes.txt")).unwrap(),
        "mine"
    );
    let m = marker(&parts);
    assert_eq!(
        m["files"],
        serde_json::json!(["part-0-of-2.json", "part-1-of-2.json"])
    );
    // a re-run of a shard replaces its own part
    check_parts(&parts);
    // a shard's part name taken by a user's file: exit 2, the file kept
    for (cmd, name, extra) in [
        ("check", "part-0-of-2.json", vec![]),
        (
            "compare",
            "compare-part-0-of-2.json",
            vec!["--controllers", "mmi"],
        ),
        (
            "sweep",
            "sweep-part-0-of-2.json",
            vec!["--param", "controller.mmi.base.proximity=0.7:0.8:2"],
        ),
    ] {
        let d = t.path().join(format!("user-{cmd}"));
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(name), "mine").unwrap();
        let mut a = vec!["--quiet", cmd, SMALL, "--runs", "2", "--plant", "rigid"];
        a.extend(extra);
        a.extend(["--shard", "0/2", "--out", s(&d)]);
        let o = mmi(&a);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {}", stderr(&o));
        assert!(stderr(&o).contains(name), "{cmd}: {}", stderr(&o));
        assert_eq!(std::fs::read_to_string(d.join(name)).unwrap(), "mine");
        // --out a regular file
        let f = t.path().join(format!("file-{cmd}"));
        std::fs::write(&f, "x").unwrap();
        let a2: Vec<&str> = a[..a.len() - 1].iter().copied().chain([s(&f)]).collect();
        let o = mmi(&a2);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {}", stderr(&o));
        assert_eq!(std::fs::read_to_string(&f).unwrap(), "x");
    }
    // the parts folder is shared: a merge never replaces it
    let o = mmi(&[
        "--quiet",
        "merge",
        "--no-figures",
        s(&parts),
        "--out",
        s(&parts),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(p0.exists());

    // mmi slurm: into a user's folder is fine, but not over the user's submit.sh
    let job = t.path().join("job");
    std::fs::create_dir_all(&job).unwrap();
    std::fs::write(job.join("thesis.tex"), "mine").unwrap();
    let slurm = |out: &Path| {
        mmi(&[
            "--quiet",
            "slurm",
            SMALL,
            "--command",
            "check",
            "--shards",
            "2",
            "--out",
            s(out),
        ])
    };
    ok(&slurm(&job));
    assert_eq!(
        std::fs::read_to_string(job.join("thesis.tex")).unwrap(),
        "mine"
    );
    ok(&slurm(&job)); // its own scripts: rewritten
    let job2 = t.path().join("job2");
    std::fs::create_dir_all(&job2).unwrap();
    std::fs::write(job2.join("submit.sh"), "echo mine").unwrap();
    let o = slurm(&job2);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("submit.sh"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(job2.join("submit.sh")).unwrap(),
        "echo mine"
    );
    let f = t.path().join("slurm-file");
    std::fs::write(&f, "x").unwrap();
    assert_eq!(slurm(&f).status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(&f).unwrap(), "x");
}
