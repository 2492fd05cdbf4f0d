//! What a sweep varies: the `--param` / `[[sweep]]` ranges ([`ParamSpec`]), their grid or
//! Sobol points, the [`SweepSpec`] a sweep runs, and the dotted-path editing of an
//! experiment's TOML value that makes a point ([`set_path`], [`get_path`]). These live with
//! the configuration because the experiment file's `[[sweep]]` tables are validated with them.
use super::ConfigError;
use super::{PlantKind, ReferenceKind};
use serde::{Deserialize, Serialize};

/// One `--param` range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamSpec {
    /// Dotted path into the experiment file (`controller.mmi.base.proximity`).
    pub path: String,
    /// First value (may exceed `stop`: a descending range).
    pub start: f64,
    /// Last value.
    pub stop: f64,
    /// Points of the range (`None` for a Sobol range `NAME=START:STOP`).
    pub n: Option<usize>,
}

impl ParamSpec {
    /// Parse `NAME=START:STOP:N` (grid) or, with `sobol`, `NAME=START:STOP`.
    pub fn parse(s: &str, sobol: bool) -> Result<Self, ConfigError> {
        let form = if sobol {
            "NAME=START:STOP"
        } else {
            "NAME=START:STOP:N"
        };
        let bad =
            |why: String| ConfigError::Spec(format!("--param {s:?}: {why} (expected {form})"));
        let (name, range) = s.split_once('=').ok_or_else(|| bad("no `=`".into()))?;
        let name = name.trim();
        if name.is_empty() || name.split('.').any(|p| p.trim().is_empty()) {
            return Err(bad("empty name or empty path segment".into()));
        }
        let parts: Vec<&str> = range.split(':').map(str::trim).collect();
        let want = if sobol { 2 } else { 3 };
        if parts.len() != want {
            return Err(bad(format!(
                "{} field(s) after `=`, {want} wanted",
                parts.len()
            )));
        }
        let num = |what: &str, t: &str| -> Result<f64, ConfigError> {
            match t.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(bad(format!("{what} {t:?} is not a finite number"))),
            }
        };
        let start = num("START", parts[0])?;
        let stop = num("STOP", parts[1])?;
        let n = if sobol {
            None
        } else {
            let n: usize = parts[2]
                .parse()
                .map_err(|_| bad(format!("N {:?} is not a whole number", parts[2])))?;
            if n < 1 {
                return Err(bad("N must be at least 1".into()));
            }
            if n == 1 && start != stop {
                return Err(bad("N = 1 needs START = STOP".into()));
            }
            Some(n)
        };
        Ok(Self {
            path: name.to_string(),
            start,
            stop,
            n,
        })
    }

    /// The values of a grid range: `n` evenly spaced from `start` to `stop` (both included).
    pub fn values(&self) -> Vec<f64> {
        let n = self.n.unwrap_or(1);
        if n == 1 {
            return vec![self.start];
        }
        (0..n)
            .map(|i| {
                if i == n - 1 {
                    self.stop
                } else {
                    self.start + (self.stop - self.start) * i as f64 / (n - 1) as f64
                }
            })
            .collect()
    }
}

/// The points of a sweep: the Cartesian product of the grid ranges (the last parameter varies
/// fastest), or `m` Sobol points scaled into the ranges (seeded from `seed`).
pub fn points(specs: &[ParamSpec], sobol: Option<usize>, seed: u64) -> Vec<Vec<f64>> {
    if let Some(m) = sobol {
        let seed = (seed ^ (seed >> 32)) as u32;
        return (0..m)
            .map(|i| {
                specs
                    .iter()
                    .enumerate()
                    .map(|(j, p)| {
                        let u = sobol_burley::sample(i as u32, j as u32, seed) as f64;
                        p.start + (p.stop - p.start) * u
                    })
                    .collect()
            })
            .collect();
    }
    let mut out: Vec<Vec<f64>> = vec![Vec::new()];
    for p in specs {
        let vals = p.values();
        out = out
            .into_iter()
            .flat_map(|pre| {
                vals.iter().map(move |&v| {
                    let mut q = pre.clone();
                    q.push(v);
                    q
                })
            })
            .collect();
    }
    out
}

fn keys_of(t: &toml::Table) -> String {
    t.keys().cloned().collect::<Vec<_>>().join(", ")
}

/// Set the field at dotted `path` of `root` from the text `value`, read according to the
/// field's present type (float, integer, boolean or string). Errors name the path and, for an
/// unknown name, the names that exist at that level.
pub fn set_path(root: &mut toml::Value, path: &str, value: &str) -> Result<(), ConfigError> {
    let segs: Vec<&str> = path.split('.').collect();
    let mut cur = root;
    for (i, seg) in segs.iter().enumerate() {
        let done = segs[..i].join(".");
        let here = if done.is_empty() {
            "the experiment".to_string()
        } else {
            format!("`{done}`")
        };
        let table = match cur {
            toml::Value::Table(t) => t,
            _ => {
                return Err(ConfigError::Spec(format!(
                    "{path}: {here} is not a table, it has no field `{seg}`"
                )))
            }
        };
        if !table.contains_key(*seg) {
            return Err(ConfigError::Spec(format!(
                "{path}: unknown field `{seg}` in {here} (fields: {})",
                keys_of(table)
            )));
        }
        cur = table.get_mut(*seg).expect("checked");
    }
    let bad = |kind: &str| {
        ConfigError::Spec(format!(
            "{path}: {value:?} is not a valid {kind} for this field"
        ))
    };
    let new = match cur {
        toml::Value::Float(_) => {
            toml::Value::Float(value.trim().parse::<f64>().map_err(|_| bad("number"))?)
        }
        toml::Value::Integer(_) => {
            let v: f64 = value.trim().parse().map_err(|_| bad("whole number"))?;
            if v.fract() != 0.0 || v.abs() > 9.0e15 {
                return Err(bad("whole number"));
            }
            toml::Value::Integer(v as i64)
        }
        toml::Value::Boolean(_) => {
            toml::Value::Boolean(value.trim().parse::<bool>().map_err(|_| bad("boolean"))?)
        }
        toml::Value::String(_) => toml::Value::String(value.to_string()),
        _ => {
            return Err(ConfigError::Spec(format!(
                "{path}: is a table or an array, not a single value"
            )))
        }
    };
    *cur = new;
    Ok(())
}

/// The value at dotted `path`, if there is one.
pub fn get_path<'a>(root: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
    path.split('.')
        .try_fold(root, |v, seg| v.as_table()?.get(seg))
}

/// What a sweep runs at every point.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepSpec {
    /// The ranges.
    pub params: Vec<ParamSpec>,
    /// Sobol points instead of the grid.
    pub sobol: Option<usize>,
    /// Runs per point (`None`: the experiment's `check.runs`).
    pub runs: Option<usize>,
    /// Plant.
    pub plant: PlantKind,
    /// Reference.
    pub reference: ReferenceKind,
}
