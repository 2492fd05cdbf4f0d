//! Helpers shared by the integration tests (one binary, `tests/tests.rs`): the `mmi` binary,
//! the experiment files, the SVG counting of the figure tests, and the assertions the
//! command-line tests repeat.
use mmi_workbench::config::Experiment;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `mmi` binary this test build made, as a command to add arguments to.
pub fn mmi() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mmi"))
}

/// Run `mmi` with `args` and collect its output.
pub fn mmi_output(args: &[&str]) -> Output {
    mmi().args(args).output().expect("run mmi")
}

/// Assert that a command succeeded, showing its standard error if not.
pub fn assert_ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Assert that the files `names` are byte-identical in folders `a` and `b` (`what`: which
/// run `b` is, for the message).
pub fn assert_same_files(a: &Path, b: &Path, names: &[&str], what: &str) {
    for f in names {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} of {what} differs from one machine"
        );
    }
}

/// A file of the crate (`experiments/paper.toml`, `tests/data/small.toml`), as an absolute
/// path.
pub fn crate_file(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// The experiment `experiments/NAME.toml`, validated.
pub fn experiment(name: &str) -> Experiment {
    let p = crate_file(&format!("experiments/{name}.toml"));
    Experiment::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `experiments/paper.toml`, validated.
pub fn paper() -> Experiment {
    experiment("paper")
}

/// `experiments/prototype.toml`, validated.
pub fn prototype() -> Experiment {
    experiment("prototype")
}

/// `tests/data/small.toml`, validated.
pub fn small() -> Experiment {
    let p = crate_file("tests/data/small.toml");
    Experiment::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The SVG counting of the figure tests.
pub mod svg {
    /// Elements `<tag` of an SVG.
    pub fn count(svg: &str, tag: &str) -> usize {
        svg.matches(&format!("<{tag}")).count()
    }

    /// Polylines with at least `min_points` points: the data curves (grid lines and legend
    /// samples have two).
    pub fn curves(svg: &str, min_points: usize) -> usize {
        svg.split("<polyline")
            .skip(1)
            .filter(|el| {
                el.split("points=\"")
                    .nth(1)
                    .and_then(|p| p.split('"').next())
                    .is_some_and(|p| p.split_whitespace().count() >= min_points)
            })
            .count()
    }

    /// Text elements of an SVG (`>label<` of each `<text ...>label</text>`), entities
    /// decoded.
    pub fn texts(svg: &str) -> Vec<String> {
        let mut out = Vec::new();
        let mut rest = svg;
        while let Some(i) = rest.find("<text") {
            rest = &rest[i..];
            let Some(a) = rest.find('>') else { break };
            let Some(b) = rest.find("</text>") else { break };
            let raw = rest[a + 1..b].trim();
            out.push(
                raw.replace("&lt;", "<")
                    .replace("&gt;", ">")
                    .replace("&quot;", "\"")
                    .replace("&apos;", "'")
                    .replace("&#39;", "'")
                    .replace("&amp;", "&"),
            );
            rest = &rest[b..];
        }
        out
    }
}
