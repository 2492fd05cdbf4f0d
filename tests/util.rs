//! Helpers shared by the integration tests (one binary, `tests/tests.rs`).
use std::process::{Command, Output};

/// The `mmi` binary this test build made, as a command to add arguments to.
pub fn mmi() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mmi"))
}

/// Run `mmi` with `args` and collect its output.
pub fn mmi_output(args: &[&str]) -> Output {
    mmi().args(args).output().expect("run mmi")
}
