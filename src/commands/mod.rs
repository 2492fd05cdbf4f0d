//! The command layer: one file per subcommand. Each handler loads the experiment, calls the
//! domain modules, shows progress and writes its output folder through [`crate::io::out`]; this
//! is the only layer that knows the command line's argument types and `anyhow`.
pub mod analyze;
pub mod check;
pub mod compare;
pub mod fragility;
pub mod kde;
pub mod merge;
pub mod modes;
pub mod progress;
pub mod run;
pub mod sensitivity;
pub mod simulate;
pub mod slurm;
pub mod sweep;
pub mod tune;
pub mod worst;
