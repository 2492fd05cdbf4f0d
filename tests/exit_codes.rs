//! The exit code comes from the error's type (docs/architecture.md, "Errors"): 2 for bad input
//! (a file, a field, a flag, a refused `--out`), 1 for anything else; through the binary and
//! through the chain of typed errors the layers build.
use crate::util::mmi_output;
use mmi_workbench::commands::{exit_code, InputError};
use mmi_workbench::controller::ControllerError;
use mmi_workbench::error::ExitStatus;
use mmi_workbench::io::IoError;
use mmi_workbench::montecarlo::{McError, StepContext};
use mmi_workbench::sim::SimError;

fn paper_with(from: &str, to: &str) -> String {
    let text = std::fs::read_to_string("experiments/paper.toml").unwrap();
    assert!(text.contains(from), "paper.toml has no {from:?}");
    text.replacen(from, to, 1)
}

#[test]
fn a_bad_field_exits_2_naming_the_file_and_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad-period.toml");
    std::fs::write(
        &file,
        paper_with("sample_period = 0.001", "sample_period = -0.001"),
    )
    .unwrap();
    let o = mmi_output(&["modes", file.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bad-period.toml") && err.contains("sim.sample_period"),
        "{err}"
    );
}

#[test]
fn an_io_error_writing_exits_1_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    // the output folder's parent is a regular file: creating it fails (not the user's flag
    // refused, an operation of the file system that failed)
    let out = file.join("out");
    let o = mmi_output(&[
        "simulate",
        "experiments/paper.toml",
        "--plant",
        "rigid",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("creating") && err.contains("a-file"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a folder");
}

#[test]
fn a_refused_out_folder_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let o = mmi_output(&[
        "simulate",
        "experiments/paper.toml",
        "--plant",
        "rigid",
        "--out",
        file.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("is a file, not a folder"), "{err}");
}

#[test]
fn the_outermost_typed_error_decides_through_its_chain() {
    // bad input stays bad input when a step names it and the command adds context
    let input: Result<(), McError> = Err(McError::Input("--levels: empty".into()));
    let e = anyhow::Error::new(input.step("the fragility levels").unwrap_err()).context("mmi x");
    assert_eq!(exit_code(&e), 2);
    assert_eq!(
        format!("{e:#}"),
        "mmi x: the fragility levels: --levels: empty"
    );

    // a design that fails is not the user's input
    let design = SimError::Controller {
        step: "designing the LQR",
        source: ControllerError::Design("R is singular".into()),
    };
    assert!(!design.is_user_input());
    let e = anyhow::Error::new(McError::from(design));
    assert_eq!(exit_code(&e), 1);
    assert_eq!(format!("{e:#}"), "designing the LQR: R is singular");

    let refused = McError::Io(IoError::Refused("--out x is a file".into()));
    assert_eq!(refused.exit_code(), 2);
    let failed = McError::Failed("a Monte Carlo thread panicked".into());
    assert_eq!(exit_code(&anyhow::Error::new(failed)), 1);
    assert_eq!(
        exit_code(&anyhow::Error::new(InputError("--runs".into()))),
        2
    );
    // an error no layer typed
    assert_eq!(exit_code(&anyhow::anyhow!("something else")), 1);
}

#[test]
fn a_missing_experiment_exits_2_and_says_its_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("missing.toml");
    let o = mmi_output(&["modes", file.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("missing.toml: cannot read"), "{err}");
    // the cause is in the message, not repeated by the printed chain of sources
    assert_eq!(err.matches("(os error 2)").count(), 1, "{err}");
}
