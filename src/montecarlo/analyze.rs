//! `mmi analyze`: the paper's Theorem 1 criteria (SPEC 3a) on a recorded time series, from a
//! real rig or another simulator. Each `--module NAME=ERRCOL[,RATECOL]` names an error column
//! and optionally its rate; without a rate column the rate is the controller's low-pass
//! derivative ([`LowPassDerivative`], time constant `--tau`, default one sample period) of the
//! error. The grid limits come from the bulk of the data (robust quantiles and bandwidths, times `--margin`),
//! the samples are pooled into a [`ModuleAccum`] and judged by [`theorem1::criteria`].
use crate::controller::generalized::LowPassDerivative;
use crate::montecarlo::{McError, McResult, StepContext as _};
use crate::stability::theorem1::{self, ModuleAccum, ModuleCriteria, ModuleLimits};
use serde::Serialize;
use std::path::Path;

/// One `--module` specification.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ModuleSpec {
    /// The module's name in the report.
    pub name: String,
    /// Error column.
    pub error: String,
    /// Rate column (`None`: the low-pass derivative of the error).
    pub rate: Option<String>,
}

impl ModuleSpec {
    /// Parse `NAME=ERRCOL[,RATECOL]`.
    pub fn parse(s: &str) -> Result<Self, McError> {
        let bad = |why: &str| {
            McError::Input(format!(
                "--module {s:?}: {why} (expected NAME=ERRCOL[,RATECOL])"
            ))
        };
        let (name, cols) = s.split_once('=').ok_or_else(|| bad("no `=`"))?;
        let cols: Vec<&str> = cols.split(',').map(str::trim).collect();
        if name.trim().is_empty() || cols.iter().any(|c| c.is_empty()) || cols.len() > 2 {
            return Err(bad("empty name or column, or more than two columns"));
        }
        Ok(Self {
            name: name.trim().to_string(),
            error: cols[0].to_string(),
            rate: cols.get(1).map(|c| c.to_string()),
        })
    }
}

/// A numeric table read from a CSV file with a header row.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows of values (`rows[i][j]` is column `j` of data row `i`).
    pub rows: Vec<Vec<String>>,
}

/// Read a CSV with a header row (cells kept as text; columns are parsed on demand).
pub fn read_table(path: &Path) -> Result<Table, McError> {
    let file = std::fs::File::open(path)
        .map_err(|e| McError::Input(format!("{}: cannot read: {e}", path.display())))?;
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(file);
    let header: Vec<String> = r
        .headers()
        .map_err(|e| McError::Input(format!("{}: bad header: {e}", path.display())))?
        .iter()
        .map(str::to_string)
        .collect();
    let mut rows = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let rec = rec
            .map_err(|e| McError::Input(format!("{}: data row {}: {e}", path.display(), i + 1)))?;
        rows.push(rec.iter().map(str::to_string).collect());
    }
    Ok(Table { header, rows })
}

impl Table {
    /// The values of column `name`; errors name the file, the column and the data row
    /// (numbered from 1, the header not counted).
    pub fn column(&self, file: &Path, name: &str) -> Result<Vec<f64>, McError> {
        let j = self.header.iter().position(|h| h == name).ok_or_else(|| {
            McError::Input(format!(
                "{}: no column `{name}` (columns: {})",
                file.display(),
                self.header.join(", ")
            ))
        })?;
        self.rows
            .iter()
            .enumerate()
            .map(|(i, row)| {
                let cell = row.get(j).map(String::as_str).unwrap_or("");
                cell.parse::<f64>().map_err(|_| {
                    McError::Input(format!(
                        "{}: column `{name}`, data row {}: {cell:?} is not a number",
                        file.display(),
                        i + 1
                    ))
                })
            })
            .collect()
    }
}

/// The result of one module.
#[derive(Clone, Debug, Serialize)]
pub struct ModuleResult {
    /// The spec.
    pub spec: ModuleSpec,
    /// The grid limits used.
    pub limits: ModuleLimits,
    /// Samples pooled (finite pairs).
    pub samples: usize,
    /// The criteria.
    pub criteria: ModuleCriteria,
}

/// The rate of `e` by the low-pass derivative at period `dt`, time constant `tau`.
pub fn lowpass_rate(e: &[f64], tau: f64, dt: f64) -> Vec<f64> {
    let mut d = LowPassDerivative::new(tau, dt);
    e.iter().map(|&z| d.update(z)).collect()
}

/// The criteria of one module from its error and rate samples: limits from the bulk
/// ([`ModuleLimits::robust`], the 0.1 % and 99.9 % quantiles widened by 5 robust bandwidths for
/// the output box, another 5 for the binning grid) times `margin`, all finite pairs pooled.
pub fn analyze_pairs(
    e: &[f64],
    r: &[f64],
    margin: f64,
) -> Result<(ModuleLimits, usize, ModuleCriteria), crate::stats::StatsError> {
    let (es, rs): (Vec<f64>, Vec<f64>) = e
        .iter()
        .zip(r)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(&a, &b)| (a, b))
        .unzip();
    let l = ModuleLimits::robust(&es, &rs, theorem1::CUT);
    let limits = ModuleLimits {
        e_max: l.e_max * margin,
        r_max: l.r_max * margin,
        e_out: l.e_out * margin,
        r_out: l.r_out * margin,
    };
    let mut acc = ModuleAccum::new(limits)?;
    let mut n = 0;
    for (&a, &b) in e.iter().zip(r) {
        if a.is_finite() && b.is_finite() {
            acc.add(a, b)?;
            n += 1;
        }
    }
    Ok((limits, n, theorem1::criteria(&acc, 0.95)?))
}

/// The JSON entry of a module: the keys of `check.json`'s modules.
pub fn module_json(m: &ModuleResult) -> serde_json::Value {
    let c = &m.criteria;
    serde_json::json!({
        "error_column": m.spec.error,
        "rate_column": m.spec.rate,
        "rate": if m.spec.rate.is_some() { "column" } else { "lowpass_derivative" },
        "limits": m.limits,
        "n": m.samples,
        "samples": c.samples,
        "r_cross": c.r_cross,
        "spread_ratio_e": c.spread_ratio_e,
        "spread_ratio_rate": c.spread_ratio_rate,
        "area_stable": c.area_stable,
        "area_unstable": c.area_unstable,
        "quadrant_mass": c.quadrant_mass,
        "property1": c.property1,
        "property2": c.property2,
        "area_test": c.area_test,
        "pass": c.pass,
    })
}

/// Analyze a table: the modules of `specs`, time column `time`, derivative time constant `tau`
/// (`None`: one sample period), limit margin `margin`, samples pooled from `t_start` on.
pub fn analyze_table(
    table: &Table,
    file: &Path,
    time: &str,
    specs: &[ModuleSpec],
    tau: Option<f64>,
    margin: f64,
    t_start: Option<f64>,
) -> McResult<(f64, Vec<ModuleResult>)> {
    if table.rows.len() < 2 {
        return Err(McError::Input(format!(
            "{}: {} data row(s), at least 2 needed",
            file.display(),
            table.rows.len()
        )));
    }
    let t = table.column(file, time)?;
    for k in 1..t.len() {
        if t[k].partial_cmp(&t[k - 1]) != Some(std::cmp::Ordering::Greater) {
            return Err(McError::Input(format!(
                "{}: column `{time}`, data row {}: time {} does not increase (previous {})",
                file.display(),
                k + 1,
                t[k],
                t[k - 1]
            )));
        }
    }
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    let tau = tau.unwrap_or(dt);
    if !(tau.is_finite() && tau >= 0.0) {
        return Err(McError::Input(format!(
            "--tau {tau}: must be a finite number >= 0"
        )));
    }
    if !(margin.is_finite() && margin >= 1.0) {
        return Err(McError::Input(format!(
            "--margin {margin}: must be a finite number >= 1"
        )));
    }
    let first = match t_start {
        None => 0,
        Some(ts) if ts.is_finite() => t.partition_point(|&x| x < ts),
        Some(ts) => return Err(McError::Input(format!("--t-start {ts}: must be finite"))),
    };
    if t.len() - first < 2 {
        return Err(McError::Input(format!(
            "{}: fewer than 2 samples at t >= {}",
            file.display(),
            t_start.unwrap_or(f64::NEG_INFINITY)
        )));
    }
    let mut out = Vec::new();
    for s in specs {
        let e = table.column(file, &s.error)?;
        let mut r = match &s.rate {
            Some(c) => table.column(file, c)?,
            None => lowpass_rate(&e, tau, dt),
        };
        let e = &e[first..];
        r.drain(..first);
        let finite = e
            .iter()
            .zip(&r)
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .count();
        if finite < 2 {
            return Err(McError::Input(format!(
                "{}: module {} ({}): {finite} finite (error, rate) pair(s), at least 2 needed",
                file.display(),
                s.name,
                s.error
            )));
        }
        let (limits, samples, criteria) = analyze_pairs(e, &r, margin)
            .with_step(|| format!("the criteria of module {}", s.name))?;
        out.push(ModuleResult {
            spec: s.clone(),
            limits,
            samples,
            criteria,
        });
    }
    Ok((dt, out))
}

/// The printed table, one line per module.
pub fn table_text(results: &[ModuleResult]) -> String {
    let mut s = String::from(
        "module        samples    r_cross      S_e     S_de    area_s    area_u  P1  P2  area paper\n",
    );
    let yn = |b: bool| if b { "yes" } else { "no" };
    for m in results {
        let c = &m.criteria;
        s.push_str(&format!(
            "{:<12} {:>8} {:>10.3e} {:>8.3} {:>8.3} {:>9.3e} {:>9.3e} {:>3} {:>3} {:>5} {}\n",
            m.spec.name,
            m.samples,
            c.r_cross,
            c.spread_ratio_e,
            c.spread_ratio_rate,
            c.area_stable,
            c.area_unstable,
            yn(c.property1),
            yn(c.property2),
            yn(c.area_test),
            if c.pass { "pass" } else { "fail" }
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_module_specs() {
        let m = ModuleSpec::parse("base=e_base,de_base").unwrap();
        assert_eq!(m.rate.as_deref(), Some("de_base"));
        let m = ModuleSpec::parse("out=e").unwrap();
        assert_eq!(m.rate, None);
        for bad in ["x", "=e", "x=", "x=a,", "x=a,b,c"] {
            assert!(ModuleSpec::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn lowpass_rate_of_a_ramp_approaches_its_slope() {
        let e: Vec<f64> = (0..200).map(|k| 0.5 * k as f64 * 0.01).collect();
        let r = lowpass_rate(&e, 0.01, 0.01);
        assert_eq!(r[0], 0.0);
        assert!((r[199] - 0.5).abs() < 1e-9, "{}", r[199]);
    }
}
