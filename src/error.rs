//! What every layer's error type shares: whether bad input from the user (a file, a field, a
//! flag, a value out of range) caused it. [`crate::cli::main_entry`] asks the typed error of the
//! layer that raised it (the outermost one in the chain, which asks the errors it wraps): exit
//! code 2 for bad input, 1 for anything else.

/// The exit code an error maps to: 2 for bad input, 1 for anything else.
pub trait ExitStatus {
    /// Bad input from the user (a file, a field, a flag): exit code 2.
    fn is_user_input(&self) -> bool;

    /// The process exit code: 2 for bad input, 1 for anything else.
    fn exit_code(&self) -> u8 {
        if self.is_user_input() {
            2
        } else {
            1
        }
    }
}
