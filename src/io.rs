//! Atomic output: every file the workbench writes goes to a temporary sibling first and is
//! renamed into place, so an interrupted run never leaves a half-written file. Output folders
//! (`--out`) go through [`out`]: nothing the tool did not write is ever removed or overwritten.
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

pub mod out;

/// Errors of the io layer: an output folder refused, a file operation that failed.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// An output folder (`--out`) refused: a file, a folder holding what the tool did not
    /// write, a marker that is not the tool's (bad input: exit code 2).
    #[error("{0}")]
    Refused(String),
    /// A file or folder operation failed; `action` names it and the path ("writing PATH").
    #[error("{action}")]
    Fs {
        /// What was being done, with the path.
        action: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A folder's marker lock held by another command for too long.
    #[error("{} held for over 2 minutes", path.display())]
    LockHeld {
        /// The lock folder.
        path: PathBuf,
    },
    /// A marker or JSON file could not be encoded.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

impl crate::error::ExitStatus for IoError {
    /// Bad input from the user (exit code 2): a refused output folder.
    fn is_user_input(&self) -> bool {
        matches!(self, IoError::Refused(_))
    }
}

/// `.fs_context(|| "writing PATH")`: an [`std::io::Error`] named by what was being done.
pub trait FsContext<T> {
    /// Wrap the error as [`IoError::Fs`] with the action `f()` names.
    fn fs_context(self, f: impl FnOnce() -> String) -> Result<T, IoError>;
}

impl<T> FsContext<T> for std::io::Result<T> {
    fn fs_context(self, f: impl FnOnce() -> String) -> Result<T, IoError> {
        self.map_err(|source| IoError::Fs {
            action: f(),
            source,
        })
    }
}

/// Write `bytes` to `path` atomically (temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(d) = dir {
        fs::create_dir_all(d)?;
    }
    let tmp = tmp_sibling(path);
    {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    fs::rename(&tmp, path)
}

/// Write a string atomically.
pub fn write_atomic_str(path: &Path, text: &str) -> std::io::Result<()> {
    write_atomic(path, text.as_bytes())
}

/// Serialize `value` as pretty JSON (with a final newline) and write it atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> std::io::Result<()> {
    let mut s = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
    s.push('\n');
    write_atomic_str(path, &s)
}

fn tmp_sibling(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a/b.txt");
        write_atomic_str(&p, "one").unwrap();
        write_atomic_str(&p, "two").unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "two");
        let names: Vec<_> = fs::read_dir(p.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }
}
