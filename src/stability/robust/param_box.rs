//! The uncertainty box of Theorem 2 and the analysis' typed errors.
use super::*;

/// Errors of the robust-stability analysis, with the numbers that caused them.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RobustError {
    /// A parameter name that [`PhysicalParams`] does not have.
    #[error("unknown physical parameter `{name}`")]
    UnknownParameter {
        /// The name given.
        name: String,
    },
    /// A box bound that is not finite or not ordered `lo <= nominal <= hi`.
    #[error("bad bound for `{name}`: lo = {lo}, hi = {hi} (need finite lo <= nominal <= hi)")]
    BadBound {
        /// Parameter or coordinate.
        name: String,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// Vectors whose lengths must agree.
    #[error("{what}: expected length {expected}, got {got}")]
    LengthMismatch {
        /// What was compared.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A scaling factor that is negative or not finite.
    #[error("bad box scaling factor {factor} (need finite and >= 0)")]
    BadFactor {
        /// The factor given.
        factor: f64,
    },
    /// Every objective evaluation returned NaN or infinity.
    #[error("no finite objective value in {evaluations} evaluations")]
    NoFiniteValue {
        /// Evaluations made.
        evaluations: usize,
    },
    /// A trace too short for the one-step maps.
    #[error("trace has {len} samples, need at least {need}")]
    TraceTooShort {
        /// Samples in the trace.
        len: usize,
        /// Samples needed.
        need: usize,
    },
    /// No state to evaluate.
    #[error("empty envelope: no {what} to evaluate (check t_from and the run length)")]
    EmptyEnvelope {
        /// What was empty.
        what: &'static str,
    },
    /// Level B replays the loop and needs noise-free true-state sensors.
    #[error("level B needs noise-free, unquantized sensors with the true tip deflection")]
    UnsupportedSensors,
    /// An analysis option out of its range.
    #[error("option `{name}` = {value}: {reason}")]
    BadOption {
        /// Option name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// The rule it breaks.
        reason: &'static str,
    },
    /// The experiment could not give the reference asked for.
    #[error("experiment: {reason}")]
    Experiment {
        /// Why.
        reason: String,
    },
    /// The replayed loop left the recorded trace.
    #[error(
        "replay differs from the trace at t = {t} s: x' recorded {recorded}, replayed {replayed}"
    )]
    ReplayMismatch {
        /// Time, s.
        t: f64,
        /// Recorded cart velocity, m/s.
        recorded: f64,
        /// Replayed cart velocity, m/s.
        replayed: f64,
    },
}

impl crate::error::ExitStatus for RobustError {
    /// Never (as today: exit code 1).
    fn is_user_input(&self) -> bool {
        false
    }
}

/// The uncertainty box `P`: per uncertain physical parameter its nominal value and bounds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamBox {
    /// Parameter names (as in [`PhysicalParams::NAMES`]).
    pub names: Vec<String>,
    /// Nominal values (the controller's).
    pub nominal: Vec<f64>,
    /// Lower bounds.
    pub lo: Vec<f64>,
    /// Upper bounds.
    pub hi: Vec<f64>,
}

impl ParamBox {
    /// A box from explicit bounds, validated.
    pub fn new(
        names: Vec<String>,
        nominal: Vec<f64>,
        lo: Vec<f64>,
        hi: Vec<f64>,
    ) -> Result<Self, RobustError> {
        let b = Self {
            names,
            nominal,
            lo,
            hi,
        };
        b.validate()?;
        Ok(b)
    }

    /// `nominal * (1 +- percent / 100)` for every `(name, percent)`, nominal from `base`.
    pub fn from_percent(base: &PhysicalParams, spec: &[(&str, f64)]) -> Result<Self, RobustError> {
        let mut names = Vec::new();
        let (mut nominal, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new());
        for &(name, pct) in spec {
            let v = base
                .get(name)
                .ok_or_else(|| RobustError::UnknownParameter {
                    name: name.to_string(),
                })?;
            let w = (v * pct / 100.0).abs();
            names.push(name.to_string());
            nominal.push(v);
            lo.push(v - w);
            hi.push(v + w);
        }
        Self::new(names, nominal, lo, hi)
    }

    /// The same percentage on every name.
    pub fn uniform_percent(
        base: &PhysicalParams,
        names: &[&str],
        pct: f64,
    ) -> Result<Self, RobustError> {
        let spec: Vec<(&str, f64)> = names.iter().map(|&n| (n, pct)).collect();
        Self::from_percent(base, &spec)
    }

    /// Check names, lengths and `lo <= nominal <= hi`, all finite.
    pub fn validate(&self) -> Result<(), RobustError> {
        let n = self.names.len();
        for (what, len) in [
            ("box nominal", self.nominal.len()),
            ("box lo", self.lo.len()),
            ("box hi", self.hi.len()),
        ] {
            if len != n {
                return Err(RobustError::LengthMismatch {
                    what,
                    expected: n,
                    got: len,
                });
            }
        }
        let probe = PhysicalParams::NAMES;
        for i in 0..n {
            if !probe.contains(&self.names[i].as_str()) {
                return Err(RobustError::UnknownParameter {
                    name: self.names[i].clone(),
                });
            }
            let (l, v, h) = (self.lo[i], self.nominal[i], self.hi[i]);
            if !(l.is_finite() && v.is_finite() && h.is_finite() && l <= v && v <= h) {
                return Err(RobustError::BadBound {
                    name: self.names[i].clone(),
                    lo: l,
                    hi: h,
                });
            }
        }
        Ok(())
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.names.len()
    }

    /// The box scaled about its nominal point by `factor` (0: the point, 1: the box itself).
    pub fn scaled(&self, factor: f64) -> Result<Self, RobustError> {
        if !(factor.is_finite() && factor >= 0.0) {
            return Err(RobustError::BadFactor { factor });
        }
        let lo = (0..self.dim())
            .map(|i| self.nominal[i] - factor * (self.nominal[i] - self.lo[i]))
            .collect();
        let hi = (0..self.dim())
            .map(|i| self.nominal[i] + factor * (self.hi[i] - self.nominal[i]))
            .collect();
        Ok(Self {
            lo,
            hi,
            ..self.clone()
        })
    }

    /// The largest scaling that keeps every bound on the nominal value's side of zero (a mass
    /// or stiffness scaled through zero is no longer a plant).
    pub fn sign_preserving_limit(&self) -> f64 {
        let mut lim = f64::INFINITY;
        for i in 0..self.dim() {
            let v = self.nominal[i];
            let w = if v > 0.0 {
                v - self.lo[i]
            } else {
                self.hi[i] - v
            };
            if v != 0.0 && w > 0.0 {
                lim = lim.min(v.abs() / w);
            }
        }
        lim
    }

    /// `base` with the box's parameters set to `x`.
    pub fn apply(&self, base: &PhysicalParams, x: &[f64]) -> PhysicalParams {
        let mut p = base.clone();
        for (name, &v) in self.names.iter().zip(x) {
            if let Some(slot) = p.get_mut(name) {
                *slot = v;
            }
        }
        p
    }

    /// The named parameter point `x` (worst cases).
    pub fn point(&self, x: &[f64]) -> BTreeMap<String, f64> {
        self.names.iter().cloned().zip(x.iter().copied()).collect()
    }

    /// Is `p` inside the box (every named parameter within its bounds)?
    pub fn contains(&self, p: &PhysicalParams) -> bool {
        (0..self.dim()).all(|i| {
            p.get(&self.names[i])
                .is_some_and(|v| v >= self.lo[i] && v <= self.hi[i])
        })
    }
}
