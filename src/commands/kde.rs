//! `mmi kde`: read a sample (CSV with a header row, or `.npy`), estimate its 1-D or 2-D
//! density, write `x,density` or `x,y,density` atomically, optionally print the bandwidth as
//! JSON. Every problem with the input is an [`InputError`] naming the file, column or row.
use crate::cli::KdeArgs;
use crate::commands::InputError;
use crate::stats::bandwidth::BandwidthRule;
use crate::stats::kde1::{kde1, GridSpec1, Kde1Options};
use crate::stats::kde2::{kde2, GridSpec2, Kde2Options};
use crate::stats::npy::read_npy;
use std::fmt::Write as _;
use std::path::Path;

/// The columns read from the input, with their names for messages.
struct Sample {
    names: Vec<String>,
    cols: Vec<Vec<f64>>,
    weights: Option<Vec<f64>>,
}

fn input_err(msg: String) -> anyhow::Error {
    InputError(msg).into()
}

/// `mmi kde`.
pub fn run_kde(args: &KdeArgs) -> anyhow::Result<()> {
    let file = args.input.display().to_string();
    // `--out` names one file (replaced atomically, as a compiler's `-o`); a folder there is
    // never replaced
    if args.out.is_dir() {
        return Err(input_err(format!(
            "--out {}: is a folder; mmi kde writes one CSV file (give its path)",
            args.out.display()
        )));
    }
    let rule: BandwidthRule = args
        .bandwidth
        .parse()
        .map_err(|e| input_err(format!("--bandwidth `{}`: {e}", args.bandwidth)))?;
    if !(args.adjust.is_finite() && args.adjust > 0.0) {
        return Err(input_err(format!(
            "--adjust {}: must be finite and > 0",
            args.adjust
        )));
    }
    if args.grid < 2 {
        return Err(input_err(format!(
            "--grid {}: need at least 2 points",
            args.grid
        )));
    }
    if args.columns.len() > 2 {
        return Err(input_err(format!(
            "--columns: one or two columns, got {}",
            args.columns.len()
        )));
    }
    let s = load(&args.input, &args.columns, args.weights.as_deref())?;
    let range = match &args.range {
        None => None,
        Some(r) => Some(parse_range(r, s.cols.len())?),
    };
    // Limits that keep memory bounded (the internal grids are finer still).
    let max_grid = if s.cols.len() == 1 { 1 << 20 } else { 2048 };
    if args.grid > max_grid {
        return Err(input_err(format!(
            "--grid {}: at most {max_grid} points {}",
            args.grid,
            if s.cols.len() == 1 {
                "in 1-D"
            } else {
                "per axis in 2-D"
            }
        )));
    }
    let ws = s.weights.as_deref();
    let what = || format!("{file} (columns {})", s.names.join(","));
    let (csv, json) = match s.cols.len() {
        1 => {
            let opts = Kde1Options {
                rule,
                adjust: args.adjust,
                ..Default::default()
            };
            let spec = GridSpec1 {
                points: args.grid,
                range: range.as_ref().map(|r| r[0]),
                ..Default::default()
            };
            let k = kde1(&s.cols[0], ws, &opts, &spec)
                .map_err(|e| input_err(format!("{}: {e}", what())))?;
            let mut out = String::with_capacity(args.grid * 40);
            out.push_str("x,density\n");
            for (x, d) in k.grid().points().iter().zip(k.values()) {
                let _ = writeln!(out, "{},{}", num(*x), num(d));
            }
            let b = k.bandwidth();
            let g = k.grid();
            let mut j = serde_json::json!({
                "n": k.n(),
                "factor": b.factor,
                "h": b.h,
                "rule": b.rule.to_string(),
                "rule_used": b.rule_used.to_string(),
                "outside": k.outside(),
                "outside_fraction": k.outside_fraction(),
                "range": [g.lo(), g.hi()],
            });
            if ws.is_some() {
                j["neff"] = k.neff().into();
            }
            (out, j)
        }
        _ => {
            if rule == BandwidthRule::Isj {
                return Err(input_err(
                    "--bandwidth isj is defined for one column only".into(),
                ));
            }
            let opts = Kde2Options {
                rule,
                adjust: args.adjust,
                ..Default::default()
            };
            let spec = GridSpec2 {
                points: args.grid,
                range: range.as_ref().map(|r| [r[0], r[1]]),
                ..Default::default()
            };
            let k = kde2(&s.cols[0], &s.cols[1], ws, &opts, &spec)
                .map_err(|e| input_err(format!("{}: {e}", what())))?;
            let g = k.grid();
            let (xs, ys) = (g.x.points(), g.y.points());
            let v = k.values();
            let mut out = String::with_capacity(v.len() * 60);
            out.push_str("x,y,density\n");
            for (i, x) in xs.iter().enumerate() {
                for (j, y) in ys.iter().enumerate() {
                    let _ = writeln!(out, "{},{},{}", num(*x), num(*y), num(v[i * ys.len() + j]));
                }
            }
            let b = k.bandwidth();
            let mut j = serde_json::json!({
                "n": k.n(),
                "factor": b.factor,
                "H": b.cov,
                "rule": b.rule.to_string(),
                "rule_used": b.rule_used.to_string(),
                "outside": k.outside(),
                "outside_fraction": k.outside_fraction(),
                "range": [[g.x.lo(), g.x.hi()], [g.y.lo(), g.y.hi()]],
            });
            if ws.is_some() {
                j["neff"] = k.neff().into();
            }
            (out, j)
        }
    };
    crate::io::write_atomic(&args.out, csv.as_bytes())
        .map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", args.out.display()))?;
    if args.json {
        println!("{json}");
    }
    Ok(())
}

/// `--range`: `LO:HI` per column, comma-separated, each finite with `LO < HI`.
fn parse_range(r: &str, columns: usize) -> anyhow::Result<Vec<(f64, f64)>> {
    let parts: Vec<&str> = r.split(',').collect();
    if parts.len() != columns {
        return Err(input_err(format!(
            "--range `{r}`: {} range(s) for {columns} column(s) (expected {})",
            parts.len(),
            if columns == 1 { "LO:HI" } else { "LO:HI,LO:HI" }
        )));
    }
    parts
        .iter()
        .map(|p| {
            let (a, b) = p
                .split_once(':')
                .ok_or_else(|| input_err(format!("--range `{r}`: `{p}` is not LO:HI")))?;
            let num = |t: &str| -> anyhow::Result<f64> {
                match t.trim().parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => Err(input_err(format!(
                        "--range `{r}`: `{t}` is not a finite number"
                    ))),
                }
            };
            let (lo, hi) = (num(a)?, num(b)?);
            if lo >= hi {
                return Err(input_err(format!(
                    "--range `{r}`: need LO < HI, got {lo}:{hi}"
                )));
            }
            Ok((lo, hi))
        })
        .collect()
}

/// Shortest round-trip decimal, in exponent form only where plain form would be long.
fn num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

fn load(path: &Path, columns: &[String], weights: Option<&str>) -> anyhow::Result<Sample> {
    let file = path.display().to_string();
    if !path.exists() {
        return Err(input_err(format!("{file}: no such file")));
    }
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"))
    {
        load_npy(path, columns, weights)
    } else {
        load_csv(path, columns, weights)
    }
}

fn load_npy(path: &Path, columns: &[String], weights: Option<&str>) -> anyhow::Result<Sample> {
    let file = path.display().to_string();
    if weights.is_some() {
        return Err(input_err(format!(
            "{file}: --weights is supported for CSV input only"
        )));
    }
    let a = read_npy(path).map_err(|e| input_err(format!("{file}: {e}")))?;
    let idx: Vec<usize> = if columns.is_empty() {
        if a.cols > 2 {
            return Err(input_err(format!(
                "{file}: {} columns; choose one or two with --columns",
                a.cols
            )));
        }
        (0..a.cols).collect()
    } else {
        columns
            .iter()
            .map(|c| {
                let i: usize = c.trim().parse().map_err(|_| {
                    input_err(format!(
                        "{file}: column `{c}`: .npy columns are indices (0, 1, ..)"
                    ))
                })?;
                if i >= a.cols {
                    return Err(input_err(format!(
                        "{file}: no column {i} (the array has {} columns)",
                        a.cols
                    )));
                }
                Ok(i)
            })
            .collect::<anyhow::Result<_>>()?
    };
    let mut cols = Vec::new();
    for &i in &idx {
        let c = a.column(i).expect("index checked").to_vec();
        if let Some(r) = c.iter().position(|v| !v.is_finite()) {
            return Err(input_err(format!(
                "{file}: row {r} (from 0), column {i}: value {} is not finite",
                c[r]
            )));
        }
        cols.push(c);
    }
    Ok(Sample {
        names: idx.iter().map(|i| i.to_string()).collect(),
        cols,
        weights: None,
    })
}

fn load_csv(path: &Path, columns: &[String], weights: Option<&str>) -> anyhow::Result<Sample> {
    let file = path.display().to_string();
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| input_err(format!("{file}: cannot read: {e}")))?;
    let headers: Vec<String> = rdr
        .headers()
        .map_err(|e| input_err(format!("{file}: bad header row: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    if headers.is_empty() || headers.iter().all(|h| h.is_empty()) {
        return Err(input_err(format!("{file}: empty file or header row")));
    }
    let find = |name: &str| -> anyhow::Result<usize> {
        headers.iter().position(|h| h == name).ok_or_else(|| {
            input_err(format!(
                "{file}: no column `{name}` (columns: {})",
                headers.join(", ")
            ))
        })
    };
    let names: Vec<String> = if columns.is_empty() {
        vec![headers[0].clone()]
    } else {
        columns.to_vec()
    };
    let mut idx = Vec::new();
    for n in &names {
        idx.push(find(n.trim())?);
    }
    let widx = weights.map(find).transpose()?;
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); idx.len()];
    let mut ws = Vec::new();
    for (r, rec) in rdr.records().enumerate() {
        let row = r + 1;
        let rec = rec.map_err(|e| input_err(format!("{file}: data row {row}: {e}")))?;
        let cell = |i: usize, name: &str| -> anyhow::Result<f64> {
            let s = rec.get(i).unwrap_or("");
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(input_err(format!(
                    "{file}: data row {row} (line {}), column `{name}`: `{s}` is not a finite number",
                    rec.position().map_or(row as u64 + 1, |p| p.line())
                ))),
            }
        };
        for (c, (&i, n)) in cols.iter_mut().zip(idx.iter().zip(&names)) {
            c.push(cell(i, n)?);
        }
        if let (Some(i), Some(n)) = (widx, weights) {
            let w = cell(i, n)?;
            if w < 0.0 {
                return Err(input_err(format!(
                    "{file}: data row {row}, weight column `{n}`: {w} is negative"
                )));
            }
            ws.push(w);
        }
    }
    Ok(Sample {
        names,
        cols,
        weights: widx.map(|_| ws),
    })
}
