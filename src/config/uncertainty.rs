//! Uncertainty specifications: per uncertain quantity a distribution (fixed, uniform, normal,
//! truncated normal, log-normal), applied to the physical parameters (equation and primitive
//! ones alike), the initial conditions and the reference. Every distribution is sampled through
//! its inverse CDF from a point of the unit cube, so pseudo-random, Latin-hypercube and Sobol
//! samplers all share one path.
use crate::config::ConfigError;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};
use std::collections::BTreeMap;
use std::path::Path;

/// A distribution as written in the experiment file, e.g. `{ dist = "uniform", pct = 10 }`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawDist {
    /// `fixed`, `uniform`, `normal`, `truncated_normal`, `log_normal`.
    pub dist: String,
    /// Half-width of a uniform, or standard deviation of a normal, in percent of the nominal.
    #[serde(default)]
    pub pct: Option<f64>,
    /// Explicit lower bound (uniform, truncated normal).
    #[serde(default)]
    pub lo: Option<f64>,
    /// Explicit upper bound (uniform, truncated normal).
    #[serde(default)]
    pub hi: Option<f64>,
    /// Standard deviation in the quantity's units (normal, truncated normal).
    #[serde(default)]
    pub sd: Option<f64>,
    /// Log-space standard deviation (log-normal with median at the nominal).
    #[serde(default)]
    pub sigma: Option<f64>,
}

/// A validated distribution around a nominal value.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "dist", rename_all = "snake_case")]
pub enum Dist {
    /// Always the nominal value.
    Fixed,
    /// Uniform on `[lo, hi]`.
    Uniform {
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// Normal.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sd: f64,
    },
    /// Normal truncated to `[lo, hi]`.
    TruncatedNormal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sd: f64,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// `nominal * exp(sigma z)`, z standard normal (median at the nominal).
    LogNormal {
        /// Median.
        median: f64,
        /// Log-space standard deviation.
        sigma: f64,
    },
}

fn std_normal() -> Normal {
    Normal::new(0.0, 1.0).expect("unit normal")
}

impl Dist {
    /// The value at unit-cube coordinate `u` in (0, 1) (inverse CDF).
    pub fn at(&self, u: f64, nominal: f64) -> f64 {
        // keep away from 0 and 1, where the normal quantile is infinite
        let u = u.clamp(1e-12, 1.0 - 1e-12);
        match *self {
            Dist::Fixed => nominal,
            Dist::Uniform { lo, hi } => lo + (hi - lo) * u,
            Dist::Normal { mean, sd } => mean + sd * std_normal().inverse_cdf(u),
            Dist::TruncatedNormal { mean, sd, lo, hi } => {
                let n = std_normal();
                let (a, b) = (n.cdf((lo - mean) / sd), n.cdf((hi - mean) / sd));
                (mean + sd * n.inverse_cdf(a + (b - a) * u)).clamp(lo, hi)
            }
            Dist::LogNormal { median, sigma } => {
                median * (sigma * std_normal().inverse_cdf(u)).exp()
            }
        }
    }

    /// The bounds of the distribution's support used as the uncertainty box of Theorem 2
    /// (unbounded distributions: mean +/- 3 sd, or the 0.135 % / 99.865 % quantiles).
    pub fn bounds(&self, nominal: f64) -> (f64, f64) {
        match *self {
            Dist::Fixed => (nominal, nominal),
            Dist::Uniform { lo, hi } | Dist::TruncatedNormal { lo, hi, .. } => (lo, hi),
            Dist::Normal { mean, sd } => (mean - 3.0 * sd, mean + 3.0 * sd),
            Dist::LogNormal { median, sigma } => {
                (median * (-3.0 * sigma).exp(), median * (3.0 * sigma).exp())
            }
        }
    }

    /// Validate a raw distribution for the quantity `field` with nominal value `nominal`.
    pub fn from_raw(
        raw: &RawDist,
        nominal: f64,
        field: &str,
        file: &Path,
    ) -> Result<Self, ConfigError> {
        let fail = |what: &str, value: String, reason: &str| ConfigError::Invalid {
            file: file.to_path_buf(),
            field: format!("{field}.{what}"),
            value,
            reason: reason.to_string(),
        };
        let pct_sd = |pct: Option<f64>, sd: Option<f64>| -> Result<f64, ConfigError> {
            match (pct, sd) {
                (Some(p), None) if p.is_finite() && p > 0.0 => Ok(p / 100.0 * nominal.abs()),
                (None, Some(s)) if s.is_finite() && s > 0.0 => Ok(s),
                (Some(p), None) => Err(fail("pct", p.to_string(), "must be > 0")),
                (None, Some(s)) => Err(fail("sd", s.to_string(), "must be > 0")),
                _ => Err(fail(
                    "sd",
                    "(both or neither)".into(),
                    "give exactly one of `pct` and `sd`",
                )),
            }
        };
        let d = match raw.dist.as_str() {
            "fixed" => Dist::Fixed,
            "uniform" => match (raw.pct, raw.lo, raw.hi) {
                (Some(p), None, None) => {
                    if !(p.is_finite() && p > 0.0 && p < 100.0) {
                        return Err(fail("pct", p.to_string(), "must lie in (0, 100)"));
                    }
                    let h = p / 100.0 * nominal.abs();
                    Dist::Uniform {
                        lo: nominal - h,
                        hi: nominal + h,
                    }
                }
                (None, Some(lo), Some(hi)) => {
                    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                        return Err(fail("lo", lo.to_string(), "needs finite lo < hi"));
                    }
                    Dist::Uniform { lo, hi }
                }
                _ => {
                    return Err(fail(
                        "pct",
                        format!("{:?}", raw.pct),
                        "a uniform takes either `pct` or both `lo` and `hi`",
                    ))
                }
            },
            "normal" => Dist::Normal {
                mean: nominal,
                sd: pct_sd(raw.pct, raw.sd)?,
            },
            "truncated_normal" => {
                let sd = pct_sd(raw.pct, raw.sd)?;
                let (lo, hi) = match (raw.lo, raw.hi) {
                    (Some(lo), Some(hi)) if lo < hi && lo <= nominal && nominal <= hi => (lo, hi),
                    (lo, hi) => {
                        return Err(fail(
                            "lo",
                            format!("{lo:?}..{hi:?}"),
                            "a truncated normal needs lo < hi around the nominal",
                        ))
                    }
                };
                Dist::TruncatedNormal {
                    mean: nominal,
                    sd,
                    lo,
                    hi,
                }
            }
            "log_normal" => match raw.sigma {
                Some(s) if s.is_finite() && s > 0.0 => {
                    if nominal <= 0.0 {
                        return Err(fail(
                            "dist",
                            raw.dist.clone(),
                            "a log-normal needs a positive nominal",
                        ));
                    }
                    Dist::LogNormal {
                        median: nominal,
                        sigma: s,
                    }
                }
                s => {
                    return Err(fail(
                        "sigma",
                        format!("{s:?}"),
                        "a log-normal needs sigma > 0",
                    ))
                }
            },
            other => {
                return Err(fail(
                    "dist",
                    format!("{other:?}"),
                    "unknown distribution (fixed, uniform, normal, truncated_normal, log_normal)",
                ))
            }
        };
        Ok(d)
    }
}

/// Which unit-cube sampler draws the runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SamplerKind {
    /// Independent pseudo-random points, run i from seed (master, i).
    #[default]
    Random,
    /// Latin hypercube over the batch (one stratum per run and dimension).
    Lhs,
    /// Owen-scrambled Sobol points (sobol_burley).
    Sobol,
}

/// The `[uncertainty]` section as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawUncertainty {
    /// The sampler.
    #[serde(default)]
    pub sampler: SamplerKind,
    /// Per physical parameter (names of `[plant]`), a distribution.
    #[serde(default)]
    pub params: BTreeMap<String, RawDist>,
    /// Initial conditions `x0`, `v0`, `w0`.
    #[serde(default)]
    pub initial: BTreeMap<String, RawDist>,
    /// Reference `amplitude`, `omega`.
    #[serde(default)]
    pub reference: BTreeMap<String, RawDist>,
}

/// One uncertain quantity: where it goes and how it is drawn.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Uncertain {
    /// Dotted name: `plant.<param>`, `initial.<x0|v0|w0>`, `reference.<amplitude|omega>`.
    pub name: String,
    /// Nominal value.
    pub nominal: f64,
    /// Distribution.
    pub dist: Dist,
}

/// The validated uncertainty: the non-fixed quantities, in a fixed (sorted) order that defines
/// the unit-cube dimensions.
#[derive(Clone, Debug, PartialEq, Serialize, Default)]
pub struct Uncertainty {
    /// The sampler.
    pub sampler: SamplerKind,
    /// The uncertain quantities (dimension order).
    pub items: Vec<Uncertain>,
}

impl Uncertainty {
    /// Validate against the nominal experiment values.
    pub fn from_raw(
        raw: &RawUncertainty,
        plant: &crate::plant::PhysicalParams,
        initial: &crate::plant::InitialConditions,
        reference: &crate::config::ReferenceConfig,
        file: &Path,
    ) -> Result<Self, ConfigError> {
        let mut items = Vec::new();
        for (name, d) in &raw.params {
            let field = format!("uncertainty.params.{name}");
            let nominal = plant.get(name).ok_or_else(|| ConfigError::Invalid {
                file: file.to_path_buf(),
                field: field.clone(),
                value: name.clone(),
                reason: format!(
                    "not a plant parameter (one of {})",
                    crate::plant::PhysicalParams::NAMES.join(", ")
                ),
            })?;
            push(
                &mut items,
                format!("plant.{name}"),
                nominal,
                Dist::from_raw(d, nominal, &field, file)?,
            );
        }
        for (name, d) in &raw.initial {
            let field = format!("uncertainty.initial.{name}");
            let nominal = match name.as_str() {
                "x0" => initial.x0,
                "v0" => initial.v0,
                "w0" => initial.w0,
                _ => {
                    return Err(ConfigError::Invalid {
                        file: file.to_path_buf(),
                        field,
                        value: name.clone(),
                        reason: "initial conditions are x0, v0, w0".into(),
                    })
                }
            };
            push(
                &mut items,
                format!("initial.{name}"),
                nominal,
                Dist::from_raw(d, nominal, &field, file)?,
            );
        }
        for (name, d) in &raw.reference {
            let field = format!("uncertainty.reference.{name}");
            let nominal = match name.as_str() {
                "amplitude" => reference.amplitude,
                "omega" => reference.omega,
                _ => {
                    return Err(ConfigError::Invalid {
                        file: file.to_path_buf(),
                        field,
                        value: name.clone(),
                        reason: "randomized reference quantities are amplitude and omega".into(),
                    })
                }
            };
            push(
                &mut items,
                format!("reference.{name}"),
                nominal,
                Dist::from_raw(d, nominal, &field, file)?,
            );
        }
        if items.len() > 256 {
            return Err(ConfigError::Invalid {
                file: file.to_path_buf(),
                field: "uncertainty".into(),
                value: items.len().to_string(),
                reason: "at most 256 uncertain quantities".into(),
            });
        }
        Ok(Self {
            sampler: raw.sampler,
            items,
        })
    }

    /// Number of unit-cube dimensions.
    pub fn dim(&self) -> usize {
        self.items.len()
    }

    /// The uncertainty at `level` (issue 15): every spread scaled by the factor about its
    /// nominal value, 1 the configured spread. A uniform's half-widths (each side separately),
    /// a normal's standard deviation, a truncated normal's sd and bounds, a log-normal's sigma.
    /// Refused (`Err` with the reason) when the level is not finite and positive, or when it
    /// would give a physical parameter or a reference quantity with a positive nominal a
    /// non-positive value inside the box of [`Dist::bounds`] (mean +/- 3 sd for a normal).
    pub fn at_level(&self, level: f64) -> Result<Self, String> {
        if !(level.is_finite() && level > 0.0) {
            return Err(format!("level {level}: must be finite and > 0"));
        }
        let mut out = self.clone();
        for it in &mut out.items {
            let n = it.nominal;
            let s = |x: f64| n + level * (x - n);
            it.dist = match it.dist {
                Dist::Fixed => Dist::Fixed,
                Dist::Uniform { lo, hi } => Dist::Uniform {
                    lo: s(lo),
                    hi: s(hi),
                },
                Dist::Normal { mean, sd } => Dist::Normal {
                    mean,
                    sd: sd * level,
                },
                Dist::TruncatedNormal { mean, sd, lo, hi } => Dist::TruncatedNormal {
                    mean,
                    sd: sd * level,
                    lo: s(lo),
                    hi: s(hi),
                },
                Dist::LogNormal { median, sigma } => Dist::LogNormal {
                    median,
                    sigma: sigma * level,
                },
            };
            let positive = it.name.starts_with("plant.") || it.name.starts_with("reference.");
            let (lo, _) = it.dist.bounds(n);
            if positive && n > 0.0 && lo <= 0.0 {
                return Err(format!(
                    "level {level} gives {} a non-positive value ({lo} at the low end of its \
                     range; nominal {n})",
                    it.name
                ));
            }
        }
        Ok(out)
    }
}

fn push(items: &mut Vec<Uncertain>, name: String, nominal: f64, dist: Dist) {
    if dist != Dist::Fixed {
        items.push(Uncertain {
            name,
            nominal,
            dist,
        });
    }
}

/// Check the uncertainty levels of a fragility curve: at least one, finite, positive,
/// increasing, each one a level the uncertainty can be scaled to ([`Uncertainty::at_level`]).
pub fn check_levels(levels: &[f64], u: &Uncertainty) -> Result<(), String> {
    if levels.is_empty() {
        return Err("at least one level is needed".into());
    }
    for (i, &l) in levels.iter().enumerate() {
        if !(l.is_finite() && l > 0.0) {
            return Err(format!("level {l}: levels must be finite and > 0"));
        }
        if i > 0 && l <= levels[i - 1] {
            return Err(format!(
                "levels must be increasing ({} then {l})",
                levels[i - 1]
            ));
        }
        u.at_level(l)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_cdfs_hit_their_quantiles() {
        let u = Dist::Uniform { lo: 1.0, hi: 3.0 };
        assert_eq!(u.at(0.25, 2.0), 1.5);
        let n = Dist::Normal { mean: 2.0, sd: 0.5 };
        assert!((n.at(0.841344746, 2.0) - 2.5).abs() < 1e-6);
        let t = Dist::TruncatedNormal {
            mean: 0.0,
            sd: 1.0,
            lo: -1.0,
            hi: 1.0,
        };
        assert!((t.at(0.5, 0.0)).abs() < 1e-9);
        assert!(t.at(1e-9, 0.0) >= -1.0 && t.at(1.0 - 1e-9, 0.0) <= 1.0);
        let l = Dist::LogNormal {
            median: 2.0,
            sigma: 0.1,
        };
        assert!((l.at(0.5, 2.0) - 2.0).abs() < 1e-12);
        assert!((l.at(0.841344746, 2.0) - 2.0 * 0.1f64.exp()).abs() < 1e-6);
    }

    fn one(dist: Dist, nominal: f64) -> Uncertainty {
        Uncertainty {
            sampler: SamplerKind::Random,
            items: vec![Uncertain {
                name: "plant.k1".into(),
                nominal,
                dist,
            }],
        }
    }

    #[test]
    fn levels_scale_the_spread_about_the_nominal() {
        let u = one(Dist::Uniform { lo: 0.9, hi: 1.1 }, 1.0);
        let d = u.at_level(2.0).unwrap().items[0].dist;
        match d {
            Dist::Uniform { lo, hi } => {
                assert!((lo - 0.8).abs() < 1e-12 && (hi - 1.2).abs() < 1e-12)
            }
            other => panic!("{other:?}"),
        }
        let u = one(Dist::Normal { mean: 1.0, sd: 0.1 }, 1.0);
        assert_eq!(
            u.at_level(2.0).unwrap().items[0].dist,
            Dist::Normal { mean: 1.0, sd: 0.2 }
        );
        assert_eq!(u.at_level(1.0).unwrap(), u);
    }

    #[test]
    fn levels_that_make_a_parameter_non_positive_are_refused() {
        let u = one(Dist::Uniform { lo: 0.9, hi: 1.1 }, 1.0);
        assert!(u.at_level(9.9).is_ok());
        assert!(u.at_level(10.5).is_err());
        assert!(u.at_level(0.0).is_err());
        assert!(u.at_level(-1.0).is_err());
        assert!(u.at_level(f64::NAN).is_err());
        // a normal: its box is mean +/- 3 sd
        let u = one(Dist::Normal { mean: 1.0, sd: 0.1 }, 1.0);
        assert!(u.at_level(3.0).is_ok());
        assert!(u.at_level(3.4).is_err());
        // a log-normal never reaches 0
        let u = one(
            Dist::LogNormal {
                median: 1.0,
                sigma: 0.5,
            },
            1.0,
        );
        assert!(u.at_level(50.0).is_ok());
    }

    #[test]
    fn raw_distributions_are_checked() {
        let p = Path::new("e.toml");
        let bad = RawDist {
            dist: "uniform".into(),
            pct: Some(150.0),
            ..Default::default()
        };
        assert!(Dist::from_raw(&bad, 1.0, "x", p).is_err());
        let bad = RawDist {
            dist: "gamma".into(),
            ..Default::default()
        };
        assert!(Dist::from_raw(&bad, 1.0, "x", p).is_err());
        let ok = RawDist {
            dist: "uniform".into(),
            pct: Some(10.0),
            ..Default::default()
        };
        assert_eq!(
            Dist::from_raw(&ok, 2.0, "x", p).unwrap(),
            Dist::Uniform { lo: 1.8, hi: 2.2 }
        );
    }
}
