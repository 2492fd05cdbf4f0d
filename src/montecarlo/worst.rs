//! `mmi worst` and `mmi fragility` (issue 15, docs/worst.md): the plant of the uncertainty box
//! with the lowest robustness score rho (falsification by search, plain Monte Carlo as the
//! yardstick), and P(fail) against the uncertainty level (plain Monte Carlo with the
//! Clopper-Pearson interval, subset simulation for rare failures) with the Theorem 1 margin.
//!
//! The search and subset simulation are generic ([`crate::stability::falsify`],
//! [`crate::stats::subset`]); this module gives them their limit-state function: one
//! simulation (plain run and pulsed twin) of the plant at a unit-cube point, reduced to rho.
use super::robustness::DIVERGED;
use super::runner::{Batch, RunOutput};
use super::sampling::{mix64, Sampler};
use super::uncertainty::Uncertainty;
use crate::cli::{FragilityArgs, WorstArgs};
use crate::config::{ControllerKind, PlantKind};
use crate::config::{Experiment, ReferenceKind};
use crate::error::InputError;
use crate::sim::run::RunContext;
use crate::stability::falsify::{falsify, FalsifyOptions};
use crate::stats::subset::{subset_simulation, SubsetOptions};
use anyhow::Context as _;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The run index whose sensor noise and pulse times every plant of the search (and of its
/// Monte Carlo yardstick) is simulated with: common random numbers, so that rho is a
/// deterministic function of the plant alone.
pub const SEARCH_NUISANCE: usize = 0;

/// Subset simulation stops after this many conditional levels (then `P < p0^8 = 1e-8`).
pub const SUBSET_MAX_LEVELS: usize = 8;
/// Subset simulation's conditional probability.
pub const SUBSET_P0: f64 = 0.1;
/// `auto` switches to subset simulation below this many plain Monte Carlo failures.
pub const AUTO_MIN_FAILURES: usize = 10;
/// Bisection steps of the margin between the last level without and the first with a failure.
pub const MARGIN_STEPS: usize = 3;

/// Check a list of levels: non-empty, each finite and positive, strictly increasing, and each
/// acceptable to the uncertainty ([`Uncertainty::at_level`]).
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

/// The output folder of these commands (one place, like `mmi check`'s).
pub fn prepare_out(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}

/// A context at an uncertainty level: the shared context with its experiment's uncertainty
/// scaled (input error when the level is refused).
pub fn context_at(ctx: &RunContext, level: f64) -> anyhow::Result<RunContext> {
    let u = ctx
        .exp
        .uncertainty
        .at_level(level)
        .map_err(|why| InputError(format!("{}: {why}", ctx.exp.path.display())))?;
    let mut c = ctx.clone();
    c.exp.uncertainty = u;
    Ok(c)
}

/// rho of one simulation; a plant that cannot be built scores NaN (never a failure, never the
/// worst), a diverged one -10.
fn rho_of(r: anyhow::Result<RunOutput>) -> f64 {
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
) -> anyhow::Result<(WorstReport, Option<crate::sim::Trace>)> {
    if spec.budget == 0 {
        return Err(InputError("--budget must be at least 1".into()).into());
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
        let vals: Vec<f64> = pts.par_iter().map(|x| f(x)).collect();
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

/// Write `worst.json` and Figure 8 of the worst plant (`worst_fig8.png/.svg`); the stems
/// written.
pub fn write_worst(
    dir: &Path,
    r: &WorstReport,
    trace: Option<&crate::sim::Trace>,
    u_max: f64,
    figures: bool,
) -> anyhow::Result<Vec<String>> {
    prepare_out(dir)?;
    crate::io::write_json(&dir.join("worst.json"), r)
        .with_context(|| format!("writing {}", dir.join("worst.json").display()))?;
    let mut stems = Vec::new();
    if let (true, Some(tr)) = (figures, trace) {
        let fig = crate::report::figures::Fig8Time {
            trace: tr,
            opts: crate::report::figures::Fig8Options {
                u_max,
                title: format!(
                    "worst plant ({}, {}, level {}, rho {:.3}): tracking (Figure 8)",
                    r.plant.as_str(),
                    r.reference,
                    r.level,
                    r.score
                ),
                ..Default::default()
            },
        };
        crate::report::plot::save_both(dir, "worst_fig8", (1100, 760), &fig)?;
        stems.push("worst_fig8".to_string());
    }
    Ok(stems)
}

/// `mmi worst`.
pub fn run_worst(args: &WorstArgs, quiet: bool) -> anyhow::Result<()> {
    let mut exp = Experiment::load(&args.experiment)?;
    if let Some(s) = args.seed {
        exp.seed = s;
    }
    if args.budget == 0 {
        return Err(InputError("--budget must be at least 1".into()).into());
    }
    if args.reference == ReferenceKind::File {
        return Err(
            InputError("mmi worst runs the harmonic or the rectangular reference".into()).into(),
        );
    }
    exp.uncertainty
        .at_level(args.level)
        .map_err(|why| InputError(format!("--level: {why}")))?;
    // --out checked before the runs (crate::io::out)
    let staged = crate::io::out::OutDir::prepare(&args.out, "worst")?;
    let ctx = RunContext::new(&exp, false)?;
    let spec = WorstSpec {
        budget: args.budget,
        plant: args.plant,
        reference: args.reference,
        level: args.level,
        stop_at_failure: false,
    };
    let (r, trace) = worst(&ctx, &spec, quiet)?;
    write_worst(
        staged.path(),
        &r,
        trace.as_ref(),
        exp.plant.u_max,
        !args.no_figures,
    )?;
    let out = staged.finish()?;
    print!("{}", worst_table(&r));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// The method of a fragility level.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Plain Monte Carlo.
    Mc,
    /// Subset simulation.
    Subset,
    /// Plain Monte Carlo, then subset simulation below [`AUTO_MIN_FAILURES`] failures.
    Auto,
}

impl Method {
    /// Parse `mc`, `subset`, `auto`.
    pub fn parse(s: &str) -> Result<Self, InputError> {
        match s {
            "mc" => Ok(Method::Mc),
            "subset" => Ok(Method::Subset),
            "auto" => Ok(Method::Auto),
            o => Err(InputError(format!(
                "--method {o:?}: one of mc, subset, auto"
            ))),
        }
    }
}

/// One level of `fragility.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FragilityLevel {
    /// Uncertainty level.
    pub level: f64,
    /// `mc` or `subset` (the method that gave `p_fail`).
    pub method: &'static str,
    /// Simulations spent on the level (for `auto`, plain Monte Carlo's included).
    pub runs: usize,
    /// Failing simulations (subset: among the last subset level's samples).
    pub failures: usize,
    /// The estimate (subset with `upper_bound`: the bound).
    pub p_fail: f64,
    /// Its 95 % interval.
    pub p_fail_ci: (f64, f64),
    /// Subset simulation reached no threshold at 0: `P < p_fail`.
    pub upper_bound: bool,
    /// Subset simulation's coefficient of variation (null for Monte Carlo).
    pub cov: Option<f64>,
    /// Plain Monte Carlo's failures and runs when `auto` switched to subset simulation.
    pub monte_carlo: Option<(usize, usize)>,
}

/// The margin of `fragility.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Margin {
    /// The largest level at which the search found no failing plant (null: one at every level
    /// tried).
    pub level: Option<f64>,
    /// The search's budget at each level tried.
    pub budget: usize,
    /// The smallest level at which it found one (null: none at any level).
    pub found_at: Option<f64>,
    /// Every level tried and whether a failing plant was found, in order.
    pub tried: Vec<(f64, bool)>,
    /// The sentence.
    pub text: String,
}

/// `fragility.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FragilityReport {
    /// The levels, in the order given.
    pub levels: Vec<FragilityLevel>,
    /// The Theorem 1 margin (null when not computed).
    pub margin: Option<Margin>,
    /// Plant.
    pub plant: PlantKind,
    /// Reference name.
    pub reference: String,
    /// Master seed.
    pub seed: u64,
}

/// What [`fragility`] computes.
#[derive(Clone, Debug, PartialEq)]
pub struct FragilitySpec {
    /// Levels (checked by [`check_levels`]).
    pub levels: Vec<f64>,
    /// Simulations per level (per subset level).
    pub runs: usize,
    /// Method.
    pub method: Method,
    /// Plant.
    pub plant: PlantKind,
    /// Reference.
    pub reference: ReferenceKind,
    /// Budget of each search of the margin (0: no margin).
    pub margin_budget: usize,
}

/// Plain Monte Carlo at a level: failures and runs (the runs of `mmi check` at level 1, each
/// with its own nuisance).
fn mc_level(c: &RunContext, spec: &FragilitySpec) -> anyhow::Result<usize> {
    let reference = c.exp.reference(spec.reference)?;
    let batch = Batch::new(c, spec.plant, ControllerKind::Mmi, reference, spec.runs);
    let fails: Vec<bool> = (0..spec.runs)
        .into_par_iter()
        .map(|i| batch.run(i).map(|o| o.record.robustness <= 0.0))
        .collect::<anyhow::Result<_>>()?;
    Ok(fails.iter().filter(|&&f| f).count())
}

/// Subset simulation at a level: the plant at `u = Phi(z)`, simulated with the nuisance
/// (sensor noise, pulse times) of run [`SEARCH_NUISANCE`] like the search's plants, so that the
/// limit state is a deterministic function of the plant that the Markov chains can follow. (A
/// nuisance drawn per sample, from a hash of `z`, estimates the same probability as plain Monte
/// Carlo in principle, but the chains then stall: each move redraws the pulse times, which move
/// rho as much as the plant does; measured in docs/worst.md.)
fn subset_level(
    c: &RunContext,
    spec: &FragilitySpec,
    seed: u64,
) -> anyhow::Result<crate::stats::subset::SubsetResult> {
    let reference = c.exp.reference(spec.reference)?;
    let batch = Batch::new(c, spec.plant, ControllerKind::Mmi, reference, spec.runs);
    let phi = statrs::distribution::Normal::new(0.0, 1.0)?;
    let g = |z: &[f64]| -> f64 {
        use statrs::distribution::ContinuousCDF;
        let u: Vec<f64> = z.iter().map(|&zi| phi.cdf(zi)).collect();
        let v = rho_of(batch.run_at(&u, SEARCH_NUISANCE));
        if v.is_nan() {
            DIVERGED
        } else {
            v
        }
    };
    Ok(subset_simulation(
        &g,
        c.exp.uncertainty.dim(),
        &SubsetOptions {
            n: spec.runs,
            p0: SUBSET_P0,
            max_levels: SUBSET_MAX_LEVELS,
            seed,
            confidence: 0.95,
        },
    ))
}

/// The fragility curve and the margin.
pub fn fragility(
    ctx: &RunContext,
    spec: &FragilitySpec,
    quiet: bool,
) -> anyhow::Result<FragilityReport> {
    check_levels(&spec.levels, &ctx.exp.uncertainty)
        .map_err(|w| InputError(format!("--levels: {w}")))?;
    if spec.runs == 0 {
        return Err(InputError("--runs must be at least 1".into()).into());
    }
    let mut levels = Vec::new();
    for &level in &spec.levels {
        let c = context_at(ctx, level)?;
        let seed = mix64(c.exp.seed ^ level.to_bits());
        let mut mc = None;
        if spec.method != Method::Subset {
            if !quiet {
                eprintln!(
                    "fragility: level {level}, Monte Carlo, {} runs ...",
                    spec.runs
                );
            }
            let k = mc_level(&c, spec)?;
            mc = Some(k);
            if spec.method == Method::Mc || k >= AUTO_MIN_FAILURES {
                let ci = crate::stats::binomial::clopper_pearson(k as u64, spec.runs as u64, 0.95);
                levels.push(FragilityLevel {
                    level,
                    method: "mc",
                    runs: spec.runs,
                    failures: k,
                    p_fail: k as f64 / spec.runs as f64,
                    p_fail_ci: ci,
                    upper_bound: false,
                    cov: None,
                    monte_carlo: None,
                });
                continue;
            }
        }
        if !quiet {
            eprintln!(
                "fragility: level {level}, subset simulation, {} samples per level ...",
                spec.runs
            );
        }
        let s = subset_level(&c, spec, seed)?;
        let spent_mc = mc.map_or(0, |_| spec.runs);
        levels.push(FragilityLevel {
            level,
            method: "subset",
            runs: s.evaluations + spent_mc,
            failures: s.failures,
            p_fail: s.p,
            p_fail_ci: s.ci,
            upper_bound: s.upper_bound,
            cov: s.cov.is_finite().then_some(s.cov),
            monte_carlo: mc.map(|k| (k, spec.runs)),
        });
    }
    let margin = if spec.margin_budget > 0 {
        Some(margin(ctx, spec, quiet)?)
    } else {
        None
    };
    Ok(FragilityReport {
        levels,
        margin,
        plant: spec.plant,
        reference: ctx.exp.reference(spec.reference)?.name().to_string(),
        seed: ctx.exp.seed,
    })
}

/// The margin: the search (stopping at its first failure) at each level in turn until one
/// fails, then [`MARGIN_STEPS`] bisection steps between the last level without a failure (or 0,
/// the nominal plant) and the first with one.
pub fn margin(ctx: &RunContext, spec: &FragilitySpec, quiet: bool) -> anyhow::Result<Margin> {
    let mut tried = Vec::new();
    let found = |level: f64, tried: &mut Vec<(f64, bool)>| -> anyhow::Result<bool> {
        if !quiet {
            eprintln!(
                "margin: search at level {level}, budget {} ...",
                spec.margin_budget
            );
        }
        let (r, _) = worst(
            ctx,
            &WorstSpec {
                budget: spec.margin_budget,
                plant: spec.plant,
                reference: spec.reference,
                level,
                stop_at_failure: true,
            },
            true,
        )?;
        tried.push((level, r.fails));
        Ok(r.fails)
    };
    let (mut lo, mut hi): (Option<f64>, Option<f64>) = (None, None);
    for &l in &spec.levels {
        if found(l, &mut tried)? {
            hi = Some(l);
            break;
        }
        lo = Some(l);
    }
    if let Some(mut h) = hi {
        for _ in 0..MARGIN_STEPS {
            let mid = 0.5 * (lo.unwrap_or(0.0) + h);
            if found(mid, &mut tried)? {
                h = mid;
                hi = Some(mid);
            } else {
                lo = Some(mid);
            }
        }
    }
    let b = spec.margin_budget;
    let text = match (lo, hi) {
        (Some(x), Some(y)) => {
            format!("no failure found up to level {x} with budget {b}; one found at level {y}")
        }
        (Some(x), None) => format!("no failure found up to level {x} with budget {b}"),
        (None, Some(y)) => {
            format!("a failing plant found at every level tried with budget {b}, down to level {y}")
        }
        (None, None) => "no level tried".into(),
    };
    Ok(Margin {
        level: lo,
        budget: b,
        found_at: hi,
        tried,
        text,
    })
}

/// The fragility table for the terminal.
pub fn fragility_table(r: &FragilityReport) -> String {
    let mut s = format!(
        "fragility ({} plant, {} reference)\n{:>8} {:>7} {:>8} {:>9} {:>11}  95 % interval\n",
        r.plant.as_str(),
        r.reference,
        "level",
        "method",
        "runs",
        "failures",
        "P(fail)"
    );
    for l in &r.levels {
        s += &format!(
            "{:>8} {:>7} {:>8} {:>9} {}{:>10.3e}  [{:.3e}, {:.3e}]\n",
            l.level,
            l.method,
            l.runs,
            l.failures,
            if l.upper_bound { "<" } else { " " },
            l.p_fail,
            l.p_fail_ci.0,
            l.p_fail_ci.1
        );
    }
    if let Some(m) = &r.margin {
        s += &format!("margin: {}\n", m.text);
    }
    s
}

/// Write `fragility.json` and the curve (`fragility.png/.svg`); the stems written.
pub fn write_fragility(
    dir: &Path,
    r: &FragilityReport,
    figures: bool,
) -> anyhow::Result<Vec<String>> {
    prepare_out(dir)?;
    crate::io::write_json(&dir.join("fragility.json"), r)
        .with_context(|| format!("writing {}", dir.join("fragility.json").display()))?;
    let mut stems = Vec::new();
    if figures {
        let fig = crate::report::fragility_figs::FragilityCurve {
            levels: r.levels.iter().map(|l| l.level).collect(),
            p: r.levels.iter().map(|l| l.p_fail).collect(),
            ci: r.levels.iter().map(|l| l.p_fail_ci).collect(),
            upper_bound: r.levels.iter().map(|l| l.upper_bound).collect(),
            title: format!(
                "P(fail) against the uncertainty level ({} plant, {} reference)",
                r.plant.as_str(),
                r.reference
            ),
        };
        crate::report::plot::save_both(dir, "fragility", (1100, 700), &fig)?;
        stems.push("fragility".to_string());
    }
    Ok(stems)
}

/// `mmi fragility`.
pub fn run_fragility(args: &FragilityArgs, quiet: bool) -> anyhow::Result<()> {
    let mut exp = Experiment::load(&args.experiment)?;
    if let Some(s) = args.seed {
        exp.seed = s;
    }
    let method = Method::parse(&args.method)?;
    let runs = args.runs.unwrap_or(exp.check.runs);
    if runs == 0 {
        return Err(InputError("--runs must be at least 1".into()).into());
    }
    if args.reference == ReferenceKind::File {
        return Err(InputError(
            "mmi fragility runs the harmonic or the rectangular reference".into(),
        )
        .into());
    }
    check_levels(&args.levels, &exp.uncertainty)
        .map_err(|w| InputError(format!("--levels: {w}")))?;
    // --out checked before the runs (crate::io::out)
    let staged = crate::io::out::OutDir::prepare(&args.out, "fragility")?;
    let ctx = RunContext::new(&exp, false)?;
    let spec = FragilitySpec {
        levels: args.levels.clone(),
        runs,
        method,
        plant: args.plant,
        reference: args.reference,
        margin_budget: args.margin_budget,
    };
    let r = fragility(&ctx, &spec, quiet)?;
    write_fragility(staged.path(), &r, !args.no_figures)?;
    let out = staged.finish()?;
    print!("{}", fragility_table(&r));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
