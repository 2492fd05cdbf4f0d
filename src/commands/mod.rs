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

/// Bad input the command layer itself finds (a flag combination, a missing `--param`, an
/// unreadable sample file): exit code 2. The library layers raise their own typed errors.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

impl crate::error::ExitStatus for InputError {
    fn is_user_input(&self) -> bool {
        true
    }
}

/// The exit code of a failed command (2 for bad input, 1 for anything else), decided by the
/// outermost typed error in the chain (which asks the errors it wraps); an error no layer
/// typed (a plain `anyhow!` message) is exit code 1.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    e.chain().find_map(layer_exit_code).unwrap_or(1)
}

/// The exit code of `e` when it is one of the layers' error types.
fn layer_exit_code(e: &(dyn std::error::Error + 'static)) -> Option<u8> {
    use crate::error::ExitStatus;
    fn code<T: ExitStatus + std::error::Error + 'static>(
        e: &(dyn std::error::Error + 'static),
    ) -> Option<u8> {
        e.downcast_ref::<T>().map(ExitStatus::exit_code)
    }
    code::<InputError>(e)
        .or_else(|| code::<crate::montecarlo::McError>(e))
        .or_else(|| code::<crate::report::ReportError>(e))
        .or_else(|| code::<crate::sim::SimError>(e))
        .or_else(|| code::<crate::stability::RobustError>(e))
        .or_else(|| code::<crate::stats::StatsError>(e))
        .or_else(|| code::<crate::controller::ControllerError>(e))
        .or_else(|| code::<crate::plant::fe::FeError>(e))
        .or_else(|| code::<crate::config::ConfigError>(e))
        .or_else(|| code::<crate::io::IoError>(e))
}
