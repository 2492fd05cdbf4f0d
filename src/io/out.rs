//! Output folders that never destroy what the workbench did not write.
//!
//! Every folder the workbench writes carries a marker file, [`MARKER`] (`.mmi-output`, JSON:
//! `{"tool": "mmi-workbench", "command": "run", "format": 1, "shared": false, "files": [...]}`),
//! listing the files the tool wrote there (paths relative to the folder, `/`-separated). The
//! marker is what makes a folder, or a file in it, the tool's own: nothing else is ever removed
//! or overwritten.
//!
//! Two kinds of output folder:
//!
//! - [`OutDir`]: the command's whole output is one folder, replaced atomically (`mmi run`,
//!   `simulate`, `check`, `compare`, `sweep`, `merge`, `analyze`, and new commands of that
//!   shape). The command writes into a hidden staging sibling (`.NAME.mmi-partial`, marked from
//!   the start) and [`OutDir::finish`] swaps it into place. The existing folder is replaced only
//!   when it is empty or holds the tool's marker and nothing the marker does not list; else
//!   [`OutDir::prepare`] refuses (exit 2, naming the folder and a few entries in the way), before
//!   any work is done. A command that fails (or unwinds) removes its staging folder; one that is
//!   killed leaves it, marked, and the next command on the same folder removes it; a kill
//!   between the two renames of the swap leaves the previous folder aside as `.NAME.mmi-old`,
//!   which the next command puts back (or removes, when the new one is already in place).
//!   Either way the previous output stays intact until the new one is complete.
//!
//!   ```no_run
//!   # fn main() -> Result<(), Box<dyn std::error::Error>> {
//!   use mmi_workbench::io::out::OutDir;
//!   let out = OutDir::prepare(std::path::Path::new("results"), "sensitivity")?;
//!   mmi_workbench::io::write_json(&out.path().join("sensitivity.json"), &42)?;
//!   let done = out.finish()?; // the marker lists every file under the staging folder
//!   println!("wrote {}", done.display());
//!   # Ok(()) }
//!   ```
//!
//! - [`SharedDir`]: a folder several commands (or several shards of one) add files to: the parts
//!   of `--shard i/n` runs, the scripts of `mmi slurm`. Any existing folder is accepted; each
//!   file is written atomically, and an existing file only when the marker lists it (so a
//!   shard re-run replaces its own part, never a user's file). The marker is updated under a
//!   lock (the folder `.mmi-output.lock`, made with `mkdir`), so shards writing into one folder
//!   at the same time all get listed. A shared
//!   folder is never replaced by an [`OutDir`] (it holds inputs of a merge).
//!
//!   ```no_run
//!   # fn main() -> Result<(), Box<dyn std::error::Error>> {
//!   use mmi_workbench::io::out::SharedDir;
//!   let dir = SharedDir::open(std::path::Path::new("parts"), "check", &["part-0-of-2.json"])?;
//!   let path = dir.write_json("part-0-of-2.json", &42)?;
//!   # let _ = path; Ok(()) }
//!   ```
//!
//! For either, `--out` naming a regular file is refused (exit 2). Refusals are
//! [`IoError::Refused`] (exit code 2).
use crate::io::{FsContext as _, IoError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

/// The results of this module: an [`IoError`] on failure.
type Result<T, E = IoError> = std::result::Result<T, E>;

/// The marker's file name, in every output folder.
pub const MARKER: &str = ".mmi-output";
/// The `tool` field of the marker.
pub const TOOL: &str = "mmi-workbench";
/// The marker's format version.
pub const FORMAT: u32 = 1;

/// The content of [`MARKER`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Marker {
    /// Always [`TOOL`].
    pub tool: String,
    /// The command that wrote the folder (for a shared folder: the one that created it).
    pub command: String,
    /// [`FORMAT`].
    pub format: u32,
    /// A [`SharedDir`] (files added by several commands), never replaced as a whole.
    #[serde(default)]
    pub shared: bool,
    /// The tool's own files, relative to the folder, `/`-separated, sorted.
    #[serde(default)]
    pub files: Vec<String>,
}

impl Marker {
    fn new(command: &str, shared: bool, files: Vec<String>) -> Self {
        Marker {
            tool: TOOL.into(),
            command: command.into(),
            format: FORMAT,
            shared,
            files,
        }
    }

    fn to_text(&self) -> Result<String> {
        let mut s = serde_json::to_string_pretty(self)?;
        s.push('\n');
        Ok(s)
    }
}

/// The marker of `dir`: `Ok(None)` when there is none (or it is not the tool's).
pub fn read_marker(dir: &Path) -> Option<Marker> {
    let text = fs::read_to_string(dir.join(MARKER)).ok()?;
    parse_marker(&text)
}

fn parse_marker(text: &str) -> Option<Marker> {
    serde_json::from_str::<Marker>(text)
        .ok()
        .filter(|m| m.tool == TOOL)
}

fn refuse(msg: String) -> IoError {
    IoError::Refused(msg)
}

/// `--out` resolved: a symbolic link followed, `.` and `..` made a named folder.
fn resolve(path: &Path) -> Result<PathBuf> {
    if path.as_os_str().is_empty() {
        return Err(refuse("--out is empty: give a folder".into()));
    }
    let named = path.file_name().is_some_and(|n| n != "." && n != "..");
    let is_link = fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
    if is_link || (!named && path.exists()) {
        return fs::canonicalize(path)
            .map_err(|e| refuse(format!("--out {}: cannot resolve: {e}", path.display())));
    }
    if !named {
        return Err(refuse(format!(
            "--out {}: give a folder by its name",
            path.display()
        )));
    }
    Ok(path.to_path_buf())
}

/// Refuse a regular file (or anything else that is not a folder) at `dir`.
fn refuse_non_folder(dir: &Path) -> Result<()> {
    match fs::metadata(dir) {
        Ok(m) if !m.is_dir() => Err(refuse(format!(
            "--out {} is a file, not a folder: this command writes a folder of files; give a \
             new or empty folder (the file is left alone)",
            dir.display()
        ))),
        _ => Ok(()),
    }
}

/// Up to `n` entries of `names` for a message, with how many more.
fn few(names: &[String], n: usize) -> String {
    let mut s = names
        .iter()
        .take(n)
        .map(|x| x.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > n {
        s += &format!(" and {} more", names.len() - n);
    }
    s
}

/// Every file under `dir` (recursively), relative and `/`-separated, sorted; the marker of
/// `dir` itself excluded. Directories are not listed (an empty one holds nothing to lose).
fn walk(dir: &Path) -> std::io::Result<Vec<String>> {
    fn go(base: &Path, dir: &Path, out: &mut Vec<String>) -> std::io::Result<()> {
        for e in fs::read_dir(dir)? {
            let e = e?;
            let p = e.path();
            if e.file_type()?.is_dir() {
                go(base, &p, out)?;
            } else {
                let rel = p.strip_prefix(base).unwrap_or(&p);
                out.push(rel.to_string_lossy().replace('\\', "/"));
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    go(dir, dir, &mut out)?;
    out.retain(|f| f != MARKER);
    out.sort();
    Ok(out)
}

/// May the existing folder `dir` be replaced as a whole? `Ok` when it does not exist, is
/// empty, or holds the tool's (unshared) marker and only files it lists.
fn check_replaceable(dir: &Path) -> Result<()> {
    refuse_non_folder(dir)?;
    if !dir.exists() {
        return Ok(());
    }
    let top: Vec<String> = fs::read_dir(dir)
        .fs_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok())
        .map(|e| {
            let mut n = e.file_name().to_string_lossy().into_owned();
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                n.push('/');
            }
            n
        })
        .collect();
    if top.is_empty() {
        return Ok(());
    }
    let Some(marker) = read_marker(dir) else {
        let mut top = top;
        top.sort();
        return Err(refuse(format!(
            "--out {}: the folder is not empty and was not written by mmi (no {MARKER} marker); \
             in the way: {}. Give a new or empty folder (nothing was changed)",
            dir.display(),
            few(&top, 5)
        )));
    };
    if marker.shared {
        return Err(refuse(format!(
            "--out {}: a shared folder (files added by `mmi {}`, e.g. shard parts), never \
             replaced as a whole; give another folder (nothing was changed)",
            dir.display(),
            marker.command
        )));
    }
    let own: BTreeSet<&str> = marker.files.iter().map(|s| s.as_str()).collect();
    let foreign: Vec<String> = walk(dir)
        .fs_context(|| format!("reading {}", dir.display()))?
        .into_iter()
        .filter(|f| !own.contains(f.as_str()))
        .collect();
    if !foreign.is_empty() {
        return Err(refuse(format!(
            "--out {}: an earlier mmi output, but it also holds files mmi did not write: {}. \
             Move them away or give another folder (nothing was changed)",
            dir.display(),
            few(&foreign, 5)
        )));
    }
    Ok(())
}

/// A hidden sibling of `target`: `.NAME.SUFFIX`.
fn sibling(target: &Path, suffix: &str) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    target.with_file_name(format!(".{name}.{suffix}"))
}

/// What a killed command left beside `target`: put the previous folder back (or drop it when
/// the new one is in place) and remove a marked staging folder. Unmarked ones are not ours:
/// an old-aside one is left alone, a staging one refused (it is in the way).
fn recover(target: &Path, staging: &Path, old: &Path) -> Result<()> {
    if old.is_dir() && read_marker(old).is_some() {
        if !target.exists() {
            fs::rename(old, target).fs_context(|| {
                format!(
                    "restoring the previous output {} from {}",
                    target.display(),
                    old.display()
                )
            })?;
        } else {
            fs::remove_dir_all(old).fs_context(|| format!("removing {}", old.display()))?;
        }
    }
    if fs::symlink_metadata(staging).is_ok() {
        if staging.is_dir() && read_marker(staging).is_some() {
            fs::remove_dir_all(staging)
                .fs_context(|| format!("removing the stale {}", staging.display()))?;
        } else {
            return Err(refuse(format!(
                "{} is in the way of the staging folder for --out {} and was not written by mmi; \
                 move it away (nothing was changed)",
                staging.display(),
                target.display()
            )));
        }
    }
    Ok(())
}

/// A whole-folder output, built in a staging sibling and swapped into place by
/// [`OutDir::finish`]. Dropped unfinished (an error, a panic), it removes its staging folder.
#[derive(Debug)]
pub struct OutDir {
    target: PathBuf,
    staging: PathBuf,
    command: String,
    finished: bool,
}

impl OutDir {
    /// Check `target` (see the module doc: refused when a file, or a folder with anything the
    /// tool did not write), clean what an interrupted command left beside it, and create the
    /// staging folder. `command` names the command in the marker (`"run"`, `"check"`, ...).
    pub fn prepare(target: &Path, command: &str) -> Result<Self> {
        let target = resolve(target)?;
        refuse_non_folder(&target)?;
        if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent).fs_context(|| format!("creating {}", parent.display()))?;
        }
        let staging = sibling(&target, "mmi-partial");
        let old = sibling(&target, "mmi-old");
        recover(&target, &staging, &old)?;
        check_replaceable(&target)?;
        fs::create_dir_all(&staging).fs_context(|| format!("creating {}", staging.display()))?;
        let dir = OutDir {
            target,
            staging,
            command: command.into(),
            finished: false,
        };
        // marked from the start: a killed command's staging folder is recognisably ours
        crate::io::write_atomic_str(
            &dir.staging.join(MARKER),
            &Marker::new(command, false, Vec::new()).to_text()?,
        )
        .fs_context(|| format!("writing {}", dir.staging.join(MARKER).display()))?;
        Ok(dir)
    }

    /// Where the command writes its files (the staging folder, until [`OutDir::finish`]).
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The folder the output ends up in (`--out`).
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Write the marker (listing every file under [`OutDir::path`]), then swap the staging
    /// folder into place: the previous output (re-checked: still only the tool's files) is
    /// renamed aside, the new one renamed in, the old one removed. Returns the target.
    pub fn finish(mut self) -> Result<PathBuf> {
        let files =
            walk(&self.staging).fs_context(|| format!("reading {}", self.staging.display()))?;
        crate::io::write_atomic_str(
            &self.staging.join(MARKER),
            &Marker::new(&self.command, false, files).to_text()?,
        )
        .fs_context(|| format!("writing {}", self.staging.join(MARKER).display()))?;
        // someone may have put a file there while the command ran
        check_replaceable(&self.target)?;
        let old = sibling(&self.target, "mmi-old");
        let had_old = self.target.exists();
        if had_old {
            fs::rename(&self.target, &old).fs_context(|| {
                format!(
                    "moving the previous {} aside to {}",
                    self.target.display(),
                    old.display()
                )
            })?;
        }
        if let Err(e) = fs::rename(&self.staging, &self.target) {
            if had_old {
                let _ = fs::rename(&old, &self.target);
            }
            return Err(IoError::Fs {
                action: format!(
                    "renaming {} to {}",
                    self.staging.display(),
                    self.target.display()
                ),
                source: e,
            });
        }
        self.finished = true;
        if had_old {
            fs::remove_dir_all(&old)
                .fs_context(|| format!("removing the previous output {}", old.display()))?;
        }
        Ok(self.target.clone())
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if !self.finished {
            let _ = fs::remove_dir_all(&self.staging);
        }
    }
}

/// An exclusive lock on a folder's marker: the folder `.mmi-output.lock`, made atomically
/// (`mkdir`) and removed on drop. Shards writing into one folder at once take turns (a marker
/// update takes milliseconds); a lock older than a minute was left by a killed command and is
/// broken.
struct MarkerLock(PathBuf);

impl MarkerLock {
    fn take(dir: &Path) -> Result<Self> {
        use std::time::{Duration, Instant};
        let p = dir.join(format!("{MARKER}.lock"));
        let t0 = Instant::now();
        loop {
            match fs::create_dir(&p) {
                Ok(()) => return Ok(MarkerLock(p)),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let stale = fs::metadata(&p)
                        .and_then(|m| m.modified())
                        .ok()
                        .and_then(|m| m.elapsed().ok())
                        .is_some_and(|age| age > Duration::from_secs(60));
                    if stale {
                        let _ = fs::remove_dir(&p);
                    } else if t0.elapsed() > Duration::from_secs(120) {
                        return Err(IoError::LockHeld { path: p });
                    } else {
                        std::thread::sleep(Duration::from_millis(5));
                    }
                }
                Err(e) => {
                    return Err(IoError::Fs {
                        action: format!("creating {}", p.display()),
                        source: e,
                    })
                }
            }
        }
    }
}

impl Drop for MarkerLock {
    fn drop(&mut self) {
        let _ = fs::remove_dir(&self.0);
    }
}

/// A folder files are added to (shard parts, `mmi slurm`'s scripts); see the module doc.
#[derive(Debug)]
pub struct SharedDir {
    dir: PathBuf,
    command: String,
}

impl SharedDir {
    /// Create `dir` if needed and check up front that none of `names` (the files the command
    /// will write, relative to `dir`) is a file the tool did not write. `command` names the
    /// command in the marker when this creates it.
    pub fn open(dir: &Path, command: &str, names: &[&str]) -> Result<Self> {
        let dir = resolve(dir)?;
        refuse_non_folder(&dir)?;
        fs::create_dir_all(&dir).fs_context(|| format!("creating {}", dir.display()))?;
        let d = SharedDir {
            dir,
            command: command.into(),
        };
        let marker = d.with_marker(|m| Ok(m.clone()))?;
        for n in names {
            d.check_own(&marker, n)?;
        }
        Ok(d)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    fn check_own(&self, marker: &Marker, name: &str) -> Result<()> {
        let p = self.dir.join(name);
        if fs::symlink_metadata(&p).is_ok() && !marker.files.iter().any(|f| f == name) {
            return Err(refuse(format!(
                "{} exists and was not written by mmi (not listed in {}); move it away or give \
                 another --out (nothing was changed)",
                p.display(),
                self.dir.join(MARKER).display()
            )));
        }
        if p.is_dir() {
            return Err(refuse(format!(
                "{} is a folder where mmi writes a file; move it away",
                p.display()
            )));
        }
        Ok(())
    }

    /// Run `f` on the marker (created when missing) under the folder's [`MarkerLock`], and
    /// store what `f` leaves in it (atomically: a reader never sees half a marker).
    fn with_marker<T>(
        &self,
        f: impl FnOnce(&mut Marker) -> Result<T, IoError>,
    ) -> Result<T, IoError> {
        let path = self.dir.join(MARKER);
        let _lock = MarkerLock::take(&self.dir)?;
        let text = match fs::read_to_string(&path) {
            Ok(t) => Some(t),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => {
                return Err(IoError::Fs {
                    action: format!("reading {}", path.display()),
                    source: e,
                })
            }
        };
        let mut marker = match &text {
            None => Marker::new(&self.command, true, Vec::new()),
            Some(t) => parse_marker(t).ok_or_else(|| {
                refuse(format!(
                    "{}: not an mmi marker (a {MARKER} file mmi did not write); move it away",
                    path.display()
                ))
            })?,
        };
        let before = marker.clone();
        let out = f(&mut marker)?;
        marker.shared = true;
        marker.files.sort();
        marker.files.dedup();
        if text.is_none() || marker != before {
            crate::io::write_atomic_str(&path, &marker.to_text()?)
                .fs_context(|| format!("writing {}", path.display()))?;
        }
        Ok(out)
    }

    /// Write `bytes` to `name` (relative to the folder) atomically and list it in the marker;
    /// refused when `name` exists and is not the tool's. Returns the file's path.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf> {
        let path = self.dir.join(name);
        self.with_marker(|m| {
            self.check_own(m, name)?;
            crate::io::write_atomic(&path, bytes)
                .fs_context(|| format!("writing {}", path.display()))?;
            m.files.push(name.to_string());
            Ok(())
        })?;
        Ok(path)
    }

    /// [`SharedDir::write`] of a string.
    pub fn write_str(&self, name: &str, text: &str) -> Result<PathBuf> {
        self.write(name, text.as_bytes())
    }

    /// [`SharedDir::write`] of pretty JSON with a final newline.
    pub fn write_json<T: Serialize>(&self, name: &str, value: &T) -> Result<PathBuf> {
        let mut s = serde_json::to_string_pretty(value)?;
        s.push('\n');
        self.write(name, s.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ExitStatus as _;

    fn is_input_error(e: &IoError) -> bool {
        e.is_user_input()
    }

    fn hidden(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect()
    }

    #[test]
    fn replaces_own_output_and_refuses_a_user_folder() {
        let t = tempfile::tempdir().unwrap();
        let out = t.path().join("o");
        let d = OutDir::prepare(&out, "test").unwrap();
        fs::create_dir_all(d.path().join("sub")).unwrap();
        fs::write(d.path().join("sub/a.txt"), "one").unwrap();
        d.finish().unwrap();
        let m = read_marker(&out).unwrap();
        assert_eq!(m.files, vec!["sub/a.txt".to_string()]);
        assert_eq!(m.command, "test");
        // own output: replaced
        let d = OutDir::prepare(&out, "test").unwrap();
        fs::write(d.path().join("b.txt"), "two").unwrap();
        d.finish().unwrap();
        assert!(!out.join("sub/a.txt").exists());
        assert_eq!(fs::read_to_string(out.join("b.txt")).unwrap(), "two");
        assert!(hidden(t.path()).is_empty(), "{:?}", hidden(t.path()));
        // a user's file beside the tool's: refused, untouched
        fs::write(out.join("notes.txt"), "mine").unwrap();
        let e = OutDir::prepare(&out, "test").unwrap_err();
        assert!(
            is_input_error(&e) && format!("{e}").contains("notes.txt"),
            "{e}"
        );
        assert_eq!(fs::read_to_string(out.join("notes.txt")).unwrap(), "mine");
        assert!(hidden(t.path()).is_empty());
    }

    #[test]
    fn unfinished_output_leaves_nothing_and_the_previous_intact() {
        let t = tempfile::tempdir().unwrap();
        let out = t.path().join("o");
        let d = OutDir::prepare(&out, "test").unwrap();
        fs::write(d.path().join("a.txt"), "old").unwrap();
        d.finish().unwrap();
        {
            let d = OutDir::prepare(&out, "test").unwrap();
            fs::write(d.path().join("a.txt"), "new").unwrap();
            // dropped: an error in the command
        }
        assert_eq!(fs::read_to_string(out.join("a.txt")).unwrap(), "old");
        assert!(hidden(t.path()).is_empty(), "{:?}", hidden(t.path()));
    }

    #[test]
    fn a_kill_between_the_renames_is_recovered() {
        let t = tempfile::tempdir().unwrap();
        let out = t.path().join("o");
        let d = OutDir::prepare(&out, "test").unwrap();
        fs::write(d.path().join("a.txt"), "old").unwrap();
        d.finish().unwrap();
        // killed after moving the old one aside, before the new one came in
        let old = sibling(&out, "mmi-old");
        fs::rename(&out, &old).unwrap();
        let d = OutDir::prepare(&out, "test").unwrap();
        assert_eq!(fs::read_to_string(out.join("a.txt")).unwrap(), "old");
        drop(d);
        assert_eq!(fs::read_to_string(out.join("a.txt")).unwrap(), "old");
        assert!(hidden(t.path()).is_empty(), "{:?}", hidden(t.path()));
        // an unmarked folder with the staging name is not ours: refused, untouched
        let staging = sibling(&out, "mmi-partial");
        fs::create_dir_all(&staging).unwrap();
        fs::write(staging.join("x"), "user").unwrap();
        let e = OutDir::prepare(&out, "test").unwrap_err();
        assert!(is_input_error(&e), "{e}");
        assert_eq!(fs::read_to_string(staging.join("x")).unwrap(), "user");
    }

    #[test]
    fn concurrent_writers_are_all_listed() {
        let t = tempfile::tempdir().unwrap();
        let dir = t.path().join("parts");
        std::thread::scope(|sc| {
            for i in 0..8 {
                let dir = &dir;
                sc.spawn(move || {
                    let name = format!("part-{i}-of-8.json");
                    let d = SharedDir::open(dir, "check", &[&name]).unwrap();
                    d.write_str(&name, "{}").unwrap();
                });
            }
        });
        let m = read_marker(&dir).unwrap();
        let want: Vec<String> = (0..8).map(|i| format!("part-{i}-of-8.json")).collect();
        assert_eq!(m.files, want);
        assert!(!dir.join(format!("{MARKER}.lock")).exists());
    }

    #[test]
    fn shared_folder_adds_files_and_refuses_foreign_ones() {
        let t = tempfile::tempdir().unwrap();
        let dir = t.path().join("parts");
        fs::create_dir_all(&dir).unwrap();
        fs::write(dir.join("user.txt"), "mine").unwrap();
        let s = SharedDir::open(&dir, "check", &["p0.json"]).unwrap();
        s.write_str("p0.json", "a").unwrap();
        s.write_str("p0.json", "b").unwrap(); // own: replaced
        assert_eq!(fs::read_to_string(dir.join("p0.json")).unwrap(), "b");
        let e = SharedDir::open(&dir, "check", &["user.txt"]).unwrap_err();
        assert!(is_input_error(&e), "{e}");
        assert!(s.write_str("user.txt", "x").is_err());
        assert_eq!(fs::read_to_string(dir.join("user.txt")).unwrap(), "mine");
        let m = read_marker(&dir).unwrap();
        assert!(m.shared);
        assert_eq!(m.files, vec!["p0.json".to_string()]);
        // never replaced as a whole
        let e = OutDir::prepare(&dir, "merge").unwrap_err();
        assert!(is_input_error(&e), "{e}");
        // a regular file is not a folder
        let f = t.path().join("file");
        fs::write(&f, "x").unwrap();
        assert!(is_input_error(&OutDir::prepare(&f, "t").unwrap_err()));
        assert!(is_input_error(&SharedDir::open(&f, "t", &[]).unwrap_err()));
        assert_eq!(fs::read_to_string(&f).unwrap(), "x");
    }
}
