//! The error every layer may raise for bad input from the user (a file, a column, a flag, a
//! value out of range): [`crate::cli::main_entry`] maps it, like [`crate::config::ConfigError`],
//! to exit code 2; any other error is exit code 1.

/// Bad input from the user (a file, a column, a flag): exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);
