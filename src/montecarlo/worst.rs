//! `mmi worst` (issue 15, docs/worst.md): the plant of the uncertainty box with the lowest
//! robustness score rho, by falsification (a search), with plain Monte Carlo as the yardstick;
//! and what the fragility curve shares with it (uncertainty levels, the limit state).
//!
//! The search is generic ([`crate::stability::falsify`]); this module gives it its limit-state
//! function: one simulation (plain run and pulsed twin) of the plant at a unit-cube point,
//! reduced to rho. The command (flags, figure, output folder) is [`crate::commands::worst`].
use super::runner::{Batch, RunOutput};
use super::sampling::{mix64, Sampler};
use super::uncertainty::Uncertainty;
use crate::config::{ControllerKind, PlantKind, ReferenceKind};
use crate::montecarlo::{McError, McResult};
use crate::sim::run::RunContext;
use crate::stability::falsify::{falsify, FalsifyOptions};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// The run index whose sensor noise and pulse times every plant of the search (and of its
/// Monte Carlo yardstick) is simulated with: common random numbers, so that rho is a
/// deterministic function of the plant alone.
pub const SEARCH_NUISANCE: usize = 0;

/// A context at an uncertainty level: the shared context with its experiment's uncertainty
/// scaled (input error when the level is refused).
pub fn context_at(ctx: &RunContext, level: f64) -> McResult<RunContext> {
    let u = ctx
        .exp
        .uncertainty
        .at_level(level)
        .map_err(|why| McError::Input(format!("{}: {why}", ctx.exp.path.display())))?;
    let mut c = ctx.clone();
    c.exp.uncertainty = u;
    Ok(c)
}

/// rho of one simulation; a plant that cannot be built scores NaN (never a failure, never the
/// worst), a diverged one -10.
pub(crate) fn rho_of(r: McResult<RunOutput>) -> f64 {
    match r {
        Ok(o) => o.record.robustness,
        Err(_) => f64::NAN,
    }
}

/// The plant values at a unit-cube point, by uncertainty name.
pub fn values_at(u: &Uncertainty, x: &[f64]) -> BTreeMap<String, f64> {
    u.items
        .iter()
        .zip(x)
        .map(|(it, &xi)| (it.name.clone(), it.dist.at(xi, it.nominal)))
        .collect()
}

/// The Monte Carlo yardstick's part of `worst.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct McSummary {
    /// Lowest rho of the draws.
    pub score: f64,
    /// Some draw fails.
    pub fails: bool,
    /// 1-based index of the first failing draw.
    pub first_failure_at: Option<usize>,
}

/// One parameter of the worst plant.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WorstParam {
    /// Uncertainty name (`plant.k1`, ...).
    pub name: String,
    /// Value.
    pub value: f64,
    /// Nominal value.
    pub nominal: f64,
    /// The box at the level (for unbounded distributions: [`super::uncertainty::Dist::bounds`]).
    pub range: (f64, f64),
    /// Unit-cube coordinate.
    pub unit: f64,
    /// `low` or `high` when the coordinate sits on a face of the box, else null.
    pub face: Option<&'static str>,
}

/// `worst.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WorstReport {
    /// Simulation budget.
    pub budget: usize,
    /// Simulations the search spent (the yardstick's are not counted).
    pub simulations: usize,
    /// Lowest rho found.
    pub score: f64,
    /// `score <= 0`.
    pub fails: bool,
    /// The worst plant: uncertainty name -> value.
    pub params: BTreeMap<String, f64>,
    /// 1-based index of the first failing simulation of the search.
    pub first_failure_at: Option<usize>,
    /// Plain Monte Carlo of `budget` simulations with the same seed.
    pub monte_carlo: McSummary,
    /// The names of the parameters on a face of the box.
    pub at_face: Vec<String>,
    /// The parameters in detail.
    pub table: Vec<WorstParam>,
    /// The search ended on the yardstick's best plant (its last simulation, reserved for it).
    pub from_yardstick: bool,
    /// Uncertainty level.
    pub level: f64,
    /// Plant.
    pub plant: PlantKind,
    /// Reference name.
    pub reference: String,
    /// Master seed.
    pub seed: u64,
}

/// What [`worst`] searches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorstSpec {
    /// Simulations.
    pub budget: usize,
    /// Plant.
    pub plant: PlantKind,
    /// Reference.
    pub reference: ReferenceKind,
    /// Level.
    pub level: f64,
    /// Stop at the first failure (the margin's bisection), without the yardstick.
    pub stop_at_failure: bool,
}

/// Search the box at `spec.level` for the lowest rho; returns the report and the worst plant's
/// plain trace (Figure 8).
///
/// The budget: the search (Sobol starts, then the pattern search) gets `budget - 1`
/// simulations; the last one is reserved for the yardstick's best plant, simulated only when
/// the search's own best is not lower. All plants share the nuisance of run
/// [`SEARCH_NUISANCE`], so that plant is scored exactly as the yardstick scored it, and the
/// search's `score` is never higher than plain Monte Carlo's at the same budget, at the price of
/// at most one of the budget's simulations (then `from_yardstick` is true and
/// `first_failure_at` can only be the budget itself through it).
pub fn worst(
    ctx: &RunContext,
    spec: &WorstSpec,
    quiet: bool,
) -> McResult<(WorstReport, Option<crate::sim::Trace>)> {
    if spec.budget == 0 {
        return Err(McError::Input("--budget must be at least 1".into()));
    }
    let c = context_at(ctx, spec.level)?;
    let e = &c.exp;
    let reference = e.reference(spec.reference)?;
    let batch = Batch::new(
        &c,
        spec.plant,
        ControllerKind::Mmi,
        reference.clone(),
        spec.budget,
    );
    let dim = e.uncertainty.dim();
    let f = |x: &[f64]| rho_of(batch.run_at(x, SEARCH_NUISANCE));
    // the yardstick: the experiment's sampler, `budget` draws
    let (mc, mc_best) = if spec.stop_at_failure {
        (
            McSummary {
                score: f64::NAN,
                fails: false,
                first_failure_at: None,
            },
            None,
        )
    } else {
        if !quiet {
            eprintln!(
                "worst: Monte Carlo yardstick, {} simulations ...",
                spec.budget
            );
        }
        let sampler = Sampler::new(e.uncertainty.sampler, e.seed, spec.budget, dim);
        let pts: Vec<Vec<f64>> = (0..spec.budget).map(|i| sampler.point(i)).collect();
        let vals: Vec<f64> = pts.par_iter().with_max_len(1).map(|x| f(x)).collect();
        let first = vals.iter().position(|&v| v <= 0.0).map(|i| i + 1);
        let best = (0..vals.len())
            .filter(|&i| !vals[i].is_nan())
            .min_by(|&a, &b| vals[a].total_cmp(&vals[b]));
        let score = best.map_or(f64::NAN, |i| vals[i]);
        (
            McSummary {
                score,
                fails: score <= 0.0,
                first_failure_at: first,
            },
            best.map(|i| (pts[i].clone(), vals[i])),
        )
    };
    if !quiet {
        eprintln!("worst: search, at most {} simulations ...", spec.budget);
    }
    let own = if spec.stop_at_failure {
        spec.budget
    } else {
        spec.budget - 1
    };
    let opts = FalsifyOptions {
        budget: own,
        stop_at_failure: spec.stop_at_failure,
        seed: (mix64(e.seed ^ 0x15) & 0xffff_ffff) as u32,
        ..Default::default()
    };
    let mut r = falsify(&f, dim, &opts);
    let mut from_yardstick = false;
    if let Some((x, v)) = mc_best {
        if r.evaluations == 0 || v < r.best || r.best.is_nan() {
            // the reserved last simulation
            let v2 = f(&x);
            r.evaluations += 1;
            if v2 <= 0.0 && r.first_failure_at.is_none() {
                r.first_failure_at = Some(r.evaluations);
            }
            r.best = v2;
            r.argmin = x;
            from_yardstick = true;
            debug_assert!(v2.to_bits() == v.to_bits() || v2.is_nan());
        }
    }
    let trace = if r.argmin.is_empty() {
        None
    } else {
        batch
            .run_at(&r.argmin, SEARCH_NUISANCE)
            .ok()
            .map(|o| o.plain)
    };
    let table: Vec<WorstParam> = e
        .uncertainty
        .items
        .iter()
        .zip(&r.argmin)
        .map(|(it, &x)| WorstParam {
            name: it.name.clone(),
            value: it.dist.at(x, it.nominal),
            nominal: it.nominal,
            range: it.dist.bounds(it.nominal),
            unit: x,
            face: if x <= 0.0 {
                Some("low")
            } else if x >= 1.0 {
                Some("high")
            } else {
                None
            },
        })
        .collect();
    let report = WorstReport {
        budget: spec.budget,
        simulations: r.evaluations,
        score: r.best,
        fails: r.best <= 0.0,
        params: values_at(&e.uncertainty, &r.argmin),
        first_failure_at: r.first_failure_at,
        monte_carlo: mc,
        at_face: table
            .iter()
            .filter(|p| p.face.is_some())
            .map(|p| p.name.clone())
            .collect(),
        table,
        from_yardstick,
        level: spec.level,
        plant: spec.plant,
        reference: reference.name().to_string(),
        seed: e.seed,
    };
    Ok((report, trace))
}

/// The parameter table of the worst plant, for the terminal.
pub fn worst_table(r: &WorstReport) -> String {
    let mut s = format!(
        "worst plant (level {}, {} plant, {} reference): rho = {:.4} ({}), {} of {} simulations; \
         first failure at {}\nplain Monte Carlo, {} draws: rho = {:.4}, first failure at {}\n",
        r.level,
        r.plant.as_str(),
        r.reference,
        r.score,
        if r.fails { "fails" } else { "passes" },
        r.simulations,
        r.budget,
        r.first_failure_at.map_or("none".into(), |i| i.to_string()),
        r.budget,
        r.monte_carlo.score,
        r.monte_carlo
            .first_failure_at
            .map_or("none".into(), |i| i.to_string()),
    );
    s += &format!(
        "{:<24} {:>14} {:>14} {:>30}  face\n",
        "parameter", "value", "nominal", "range"
    );
    for p in &r.table {
        s += &format!(
            "{:<24} {:>14.6e} {:>14.6e} {:>14.6e}..{:<14.6e}  {}\n",
            p.name,
            p.value,
            p.nominal,
            p.range.0,
            p.range.1,
            p.face.unwrap_or("")
        );
    }
    s
}
