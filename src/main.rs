//! The `mmi` binary: parse, run, map errors to exit codes. Everything else is in the library.
use std::process::ExitCode;

fn main() -> ExitCode {
    mmi_workbench::cli::main_entry()
}
