//! The layer rules of `docs/architecture.md`, checked on the source: imports point one way,
//! bottom to top (io, error, config; plant and controller; sim; stats; stability; montecarlo;
//! report; commands, cli). A `crate::LAYER` path in a module's code (comments and `#[cfg(test)]`
//! blocks aside) that the rules forbid fails, unless the file is in [`KNOWN`], the list of
//! exceptions still to be moved (each names why it is there). The list may only shrink: a file
//! listed that no longer breaks the rule fails too, so the list stays true.
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// (module folder under src/, the layers it must not import).
const RULES: &[(&str, &[&str])] = &[
    (
        "io",
        &[
            "cli",
            "commands",
            "config",
            "plant",
            "controller",
            "sim",
            "stats",
            "stability",
            "montecarlo",
            "report",
        ],
    ),
    (
        "config",
        &[
            "cli",
            "commands",
            "sim",
            "stats",
            "stability",
            "montecarlo",
            "report",
        ],
    ),
    (
        "plant",
        &[
            "cli",
            "commands",
            "sim",
            "stats",
            "stability",
            "montecarlo",
            "report",
        ],
    ),
    (
        "controller",
        &[
            "cli",
            "commands",
            "sim",
            "stats",
            "stability",
            "montecarlo",
            "report",
        ],
    ),
    (
        "sim",
        &[
            "cli",
            "commands",
            "stats",
            "stability",
            "montecarlo",
            "report",
        ],
    ),
    (
        "stats",
        &[
            "cli",
            "commands",
            "plant",
            "controller",
            "sim",
            "stability",
            "montecarlo",
            "report",
        ],
    ),
    ("stability", &["cli", "commands", "montecarlo", "report"]),
    ("montecarlo", &["cli", "commands", "report"]),
    ("report", &["cli", "commands"]),
];

/// Files that still break a rule, with the reason; to be emptied (issue 16).
const KNOWN: &[(&str, &str)] = &[
    // empty: every layer rule holds (issue 16)
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The layers a file's code names as `crate::LAYER`, comments and test modules left out.
fn imported_layers(text: &str) -> BTreeSet<String> {
    let mut layers = BTreeSet::new();
    for line in text.lines() {
        let code = line.trim_start();
        if code.starts_with("#[cfg(test)]") {
            break;
        }
        if code.starts_with("//") {
            continue;
        }
        let code = code.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + 7..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                layers.insert(name);
            }
        }
        // `use crate::{a, b::c}` groups
        if let Some(i) = code.find("crate::{") {
            for part in code[i + 8..].split(',') {
                let name: String = part
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                layers.insert(name);
            }
        }
    }
    layers
}

#[test]
fn imports_point_one_way() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut broken = Vec::new();
    let mut known_seen = BTreeSet::new();
    for (module, forbidden) in RULES {
        let mut files = Vec::new();
        rust_files(&root.join("src").join(module), &mut files);
        assert!(!files.is_empty(), "no source under src/{module}");
        for f in files {
            let rel = f
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            let layers = imported_layers(&std::fs::read_to_string(&f).unwrap());
            for l in forbidden.iter().filter(|l| layers.contains(**l)) {
                if KNOWN.contains(&(rel.as_str(), l)) {
                    known_seen.insert((rel.clone(), l.to_string()));
                } else {
                    broken.push(format!("{rel} imports crate::{l}"));
                }
            }
        }
    }
    assert!(
        broken.is_empty(),
        "layer rules broken:\n{}",
        broken.join("\n")
    );
    let stale: Vec<_> = KNOWN
        .iter()
        .filter(|(f, l)| !known_seen.contains(&(f.to_string(), l.to_string())))
        .collect();
    assert!(
        stale.is_empty(),
        "listed as known exceptions but no longer breaking a rule (remove them): {stale:?}"
    );
}

#[test]
fn the_import_scanner_sees_paths_and_groups() {
    let t = "use crate::cli::X;\n// crate::report in a comment\nuse crate::{sim, stats::kde1};\nlet a = crate::io::f(); // crate::plant\n#[cfg(test)]\nmod tests { use crate::montecarlo; }\n";
    let got = imported_layers(t);
    let want: BTreeSet<String> = ["cli", "sim", "stats", "io"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(got, want);
}

/// Where `anyhow` may be named (docs/architecture.md, "Errors"): the command layer only.
const ANYHOW_ALLOWED: &[&str] = &["src/commands/", "src/cli.rs", "src/main.rs"];

/// The lines of `text` whose code (comments left out, test modules included) names `anyhow`.
fn anyhow_lines(text: &str) -> Vec<usize> {
    text.lines()
        .enumerate()
        .filter(|(_, line)| {
            let code = line.trim_start();
            !code.starts_with("//") && code.split("//").next().unwrap_or("").contains("anyhow")
        })
        .map(|(i, _)| i + 1)
        .collect()
}

#[test]
fn anyhow_only_in_the_command_layer() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    let mut broken = Vec::new();
    let mut allowed_seen = 0;
    for f in files {
        let rel = f
            .strip_prefix(root)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        let lines = anyhow_lines(&std::fs::read_to_string(&f).unwrap());
        if ANYHOW_ALLOWED.iter().any(|a| rel.starts_with(a)) {
            allowed_seen += lines.len();
        } else if !lines.is_empty() {
            broken.push(format!("{rel}: lines {lines:?}"));
        }
    }
    assert!(
        broken.is_empty(),
        "`anyhow` outside the command layer (return the layer's typed error instead):\n{}",
        broken.join("\n")
    );
    // the scan reads the files it should: the command layer does use anyhow
    assert!(
        allowed_seen > 0,
        "no `anyhow` found even in the command layer"
    );
}

#[test]
fn the_anyhow_scanner_skips_comments_only() {
    let t = "//! anyhow in a doc\nuse anyhow::Context;\nlet x = 1; // anyhow here\n#[cfg(test)]\nfn f() -> anyhow::Result<()> {}\n";
    assert_eq!(anyhow_lines(t), vec![2, 5]);
}
