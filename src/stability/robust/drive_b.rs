//! Level B over the box: the module maps evaluated on the recorded states of the runs
//! (snapshots), and on each draw's own states ([`level_b_on_draws`]).
use super::*;
use crate::controller::mmi::TipTracks;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// What a level-B box point's evaluation folds its snapshots into.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Fold {
    /// A module's `(min, max)` of `alpha_B` over the `alpha` snapshots.
    Alpha(Module),
    /// A module's `max |beta_B|` over the `beta` snapshots (the second value unused).
    Beta(Module),
}

/// The folds of level B's box points, shared by every search of one [`level_b`] call: the
/// inf and the sup search of a module evaluate the same vertices, random samples and starts
/// (one seed), the margin's bisection the nominal point and the boxes' shared points again,
/// and a coordinate search steps back onto points it has evaluated. A fold depends only on
/// the plant's parameters (to the bit) and on the snapshot set, so a value taken from the
/// memo is the value the evaluation would give, whichever thread computed it first.
#[derive(Default)]
struct PointMemo {
    map: Mutex<HashMap<PointKey, (f64, f64)>>,
}

/// A [`PointMemo`] key: the plant's parameter bits ([`PhysicalParams::bits`]) and the fold.
type PointKey = ([u64; 21], Fold);

impl PointMemo {
    /// The fold `what` at the plant `p`: from the memo, or `compute`d (outside the lock; two
    /// threads asking for one new point both compute it, with the same result).
    fn get(
        &self,
        p: &PhysicalParams,
        what: Fold,
        compute: impl FnOnce() -> (f64, f64),
    ) -> (f64, f64) {
        let key = (p.bits(), what);
        if let Some(&v) = self.map.lock().ok().as_ref().and_then(|m| m.get(&key)) {
            return v;
        }
        let v = compute();
        if let Ok(mut m) = self.map.lock() {
            m.insert(key, v);
        }
        v
    }
}

/// The objective of level B's inf (`take_max` false) or sup search of a module over box `b`:
/// [`alpha_b_extreme`] at the plant of box point `x`.
#[allow(clippy::too_many_arguments)]
fn alpha_b_objective<'a>(
    module: Module,
    b: &'a ParamBox,
    p0: &'a PhysicalParams,
    snaps: &'a [Snapshot],
    setup: &'a SimSetup,
    lb: &'a LevelBOptions,
    memo: &'a PointMemo,
    take_max: bool,
) -> impl Fn(&[f64]) -> f64 + Sync + 'a {
    move |x: &[f64]| {
        let p = b.apply(p0, x);
        let (lo, hi) = memo.get(&p, Fold::Alpha(module), || {
            alpha_b_range(module, &p, snaps, setup, lb)
        });
        if take_max {
            hi
        } else {
            lo
        }
    }
}

/// Level-B `(min, max)` of a module's `alpha_B` over the snapshots at the plant `p`: each
/// the fold of [`alpha_b_extreme`] (the same values in the same order).
fn alpha_b_range(
    module: Module,
    p: &PhysicalParams,
    snaps: &[Snapshot],
    setup: &SimSetup,
    lb: &LevelBOptions,
) -> (f64, f64) {
    // only the module's perturbed steps (level_b::Part): the same value as alpha_b's field
    let part = if module == Module::Base {
        level_b::Part::AlphaX
    } else {
        level_b::Part::AlphaF
    };
    level_b::alpha_b_parts_with_params(p, snaps, &setup.reference, setup.sample_period, lb, part)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), a| {
            (lo.min(a), hi.max(a))
        })
}

/// Level-B extreme of a module over the snapshots at box point `x` (the fold
/// [`alpha_b_range`] reproduces; kept as its reference in the tests).
#[cfg(test)]
fn alpha_b_extreme(
    module: Module,
    p: &PhysicalParams,
    snaps: &[Snapshot],
    setup: &SimSetup,
    lb: &LevelBOptions,
    take_max: bool,
) -> f64 {
    let mut v = if take_max {
        f64::NEG_INFINITY
    } else {
        f64::INFINITY
    };
    // only the module's perturbed steps (level_b::Part): the same value as alpha_b's field
    let part = if module == Module::Base {
        level_b::Part::AlphaX
    } else {
        level_b::Part::AlphaF
    };
    for s in snaps {
        let a = level_b::alpha_b_part_with_params(
            p,
            s,
            &setup.reference,
            setup.sample_period,
            lb,
            part,
        );
        v = if take_max { v.max(a) } else { v.min(a) };
    }
    v
}

fn beta_b_max(
    module: Module,
    p: &PhysicalParams,
    snaps: &[Snapshot],
    setup: &SimSetup,
    lb: &LevelBOptions,
) -> f64 {
    let part = if module == Module::Base {
        level_b::Part::BetaX
    } else {
        level_b::Part::BetaF
    };
    level_b::alpha_b_parts_with_params(p, snaps, &setup.reference, setup.sample_period, lb, part)
        .fold(0.0, f64::max)
}

/// Level B for both modules: over the box at the nominal run's snapshots, and per draw.
///
/// `in_envelope` (per draw: base, actuator), when given, restricts
/// [`ModuleBound::empirical_max`] to the draws that stayed in the envelope (level A's).
pub fn level_b(
    pbox: &ParamBox,
    runs: &Runs,
    opts: &RobustOptions,
    in_envelope: Option<&[(bool, bool)]>,
) -> Result<
    (
        ModuleBounds,
        LevelBRuns,
        Option<ModuleMargins>,
        CoordBox,
        usize,
    ),
    RobustError,
> {
    let p0 = runs.p0;
    let t_s = runs.setup.sample_period;
    let lb = opts.level_b;
    let mut plant0 = RigidPlant::new(p0.clone(), t_s, lb.substeps);
    crate::plant::Plant::reset(&mut plant0, &runs.initial);
    // the nominal run and the draws' runs share one tip-reference track (`TipTracks`); the
    // finite differences step copies that hold step 1's two rows instead of the track
    // (`copy_for_two_steps`: with the track itself, its reference count, copied millions of
    // times by both threads, cost more than the track saved)
    let mut ctrl = MmiController::new(runs.mmi.clone(), p0, t_s);
    ctrl.set_tip_tracks(Arc::new(TipTracks::new(runs.setup.n_samples)));
    let snaps = level_b::nominal_snapshots(&plant0, &ctrl, runs.setup, opts.t_from, opts.stride_b)?;
    let snaps_beta = if opts.stride_b_beta == opts.stride_b {
        snaps.clone()
    } else {
        level_b::nominal_snapshots(&plant0, &ctrl, runs.setup, opts.t_from, opts.stride_b_beta)?
    };
    if snaps.is_empty() || snaps_beta.is_empty() {
        return Err(RobustError::EmptyEnvelope {
            what: "level-B snapshots",
        });
    }
    let memo = PointMemo::default();
    // per run, on its own states
    let per_run = || -> Vec<Result<RunB, RobustError>> {
        runs.draws
            .par_iter()
            .with_max_len(1)
            .map(|(p, tr)| {
                let mut pl = RigidPlant::new(p.clone(), t_s, lb.substeps);
                crate::plant::Plant::reset(&mut pl, &runs.initial);
                level_b::run_alpha_b(
                    &pl,
                    &ctrl,
                    runs.setup,
                    runs.rigid_traces.then_some(tr),
                    opts.t_from,
                    opts.stride_run_b,
                    &lb,
                )
            })
            .collect()
    };
    let bound_for = |module: Module,
                     b: &ParamBox|
     -> Result<(SearchResult, SearchResult), RobustError> {
        let objective =
            |take_max| alpha_b_objective(module, b, p0, &snaps, runs.setup, &lb, &memo, take_max);
        let (inf, sup) = rayon::join(
            || search::minimize(&objective(false), &b.lo, &b.hi, &opts.search_b),
            || search::maximize(&objective(true), &b.lo, &b.hi, &opts.search_b),
        );
        Ok((inf?, sup?))
    };
    // a module's searches (alpha's inf and sup, beta's sup) and its envelope of |s|
    let searches_of =
        |module: Module| -> Result<(SearchResult, SearchResult, SearchResult, f64), RobustError> {
            let (bounds, beta) = rayon::join(
                || bound_for(module, pbox),
                || {
                    search::maximize(
                        &|x: &[f64]| {
                            let p = pbox.apply(p0, x);
                            memo.get(&p, Fold::Beta(module), || {
                                (beta_b_max(module, &p, &snaps_beta, runs.setup, &lb), 0.0)
                            })
                            .0
                        },
                        &pbox.lo,
                        &pbox.hi,
                        &opts.search_b,
                    )
                },
            );
            let (inf, sup) = bounds?;
            let beta = beta?;
            let part = if module == Module::Base {
                level_b::Part::SxNow
            } else {
                level_b::Part::SfNow
            };
            let s_env = level_b::alpha_b_parts_with_params(
                p0,
                &snaps_beta,
                &runs.setup.reference,
                t_s,
                &lb,
                part,
            )
            .fold(0.0, f64::max);
            Ok((inf, sup, beta, s_env))
        };
    let margin_of = |module: Module| -> Result<Margin, RobustError> {
        let cap = opts.margin_max.min(0.999 * pbox.sign_preserving_limit());
        let sup_first = std::cell::Cell::new(false);
        // a module failing at the nominal plant fails for every box about it
        let nominal = |take_max| {
            alpha_b_objective(module, pbox, p0, &snaps, runs.setup, &lb, &memo, take_max)(
                &pbox.nominal,
            )
        };
        search::bisect_margin_from_nominal(
            verdict(nominal(false), nominal(true)),
            |f| {
                let b = pbox.scaled(f)?;
                let (inf, sup) = (
                    alpha_b_objective(module, &b, p0, &snaps, runs.setup, &lb, &memo, false),
                    alpha_b_objective(module, &b, p0, &snaps, runs.setup, &lb, &memo, true),
                );
                search::box_verdict(&inf, &sup, &b.lo, &b.hi, &opts.search_b, &sup_first)
            },
            cap,
            opts.margin_tol.max(1e-2),
        )
    };
    // the draws' own runs, both modules' searches and both margins side by side (each is
    // deterministic, so the results do not depend on the threads); errors in the serial order
    let (per_run, ((sb, sa), margins)) = rayon::join(per_run, || {
        rayon::join(
            || {
                rayon::join(
                    || searches_of(Module::Base),
                    || searches_of(Module::Actuator),
                )
            },
            || {
                opts.level_b_margin.then(|| {
                    rayon::join(|| margin_of(Module::Base), || margin_of(Module::Actuator))
                })
            },
        )
    });
    let mut runs_b = Vec::with_capacity(per_run.len());
    for r in per_run {
        runs_b.push(match r {
            Ok(v) => Some(v),
            Err(RobustError::EmptyEnvelope { .. }) => None,
            Err(e) => return Err(e),
        });
    }
    let inside = |i: usize, m: Module| {
        in_envelope.is_none_or(|f| {
            f.get(i)
                .is_some_and(|&(b, a)| if m == Module::Base { b } else { a })
        })
    };
    let emp = |m: Module, only_inside: bool| {
        runs_b
            .iter()
            .enumerate()
            .filter(|(i, _)| !only_inside || inside(*i, m))
            .filter_map(|(_, r)| r.as_ref())
            .map(|r| {
                if m == Module::Base {
                    r.resid_x_max
                } else {
                    r.resid_f_max
                }
            })
            .reduce(f64::max)
    };

    let mut out = Vec::new();
    for (module, searched) in [(Module::Base, sb), (Module::Actuator, sa)] {
        let (inf, sup, beta, s_env) = searched?;
        let bound = ultimate_bound(inf.value, sup.value, beta.value);
        let w = binding(&inf, &sup);
        out.push(ModuleBound {
            alpha_inf: inf.value,
            alpha_sup: sup.value,
            beta_sup: beta.value,
            bound,
            empirical_max: emp(module, true),
            empirical_max_all: emp(module, false),
            draws_in_envelope: (0..runs.draws.len()).filter(|&i| inside(i, module)).count(),
            pass: verdict(inf.value, sup.value),
            beta_sup_box: None,
            bound_box: None,
            s_envelope: s_env,
            ball_inside: bound.map(|r| r <= s_env),
            worst_case: pbox.point(&w.argmax),
            worst_alpha: w.value,
            sampling_alpha: (inf.sampling_value, sup.sampling_value),
        });
    }
    let actuator = out
        .pop()
        .ok_or(RobustError::EmptyEnvelope { what: "modules" })?;
    let base = out
        .pop()
        .ok_or(RobustError::EmptyEnvelope { what: "modules" })?;
    let margins = match margins {
        Some((base, actuator)) => Some(ModuleMargins {
            base: base?,
            actuator: actuator?,
        }),
        None => None,
    };
    let lbr = LevelBRuns {
        base_pass: runs_b
            .iter()
            .flatten()
            .filter(|r| r.alpha_x.1 < 1.0)
            .count(),
        actuator_pass: runs_b
            .iter()
            .flatten()
            .filter(|r| r.alpha_f.1 < 1.0)
            .count(),
        runs: runs_b,
    };
    let states: Vec<[f64; 6]> = snaps.iter().map(|s| s.state).collect();
    let sbox = coord_box(["x", "xd", "y", "yd", "f", "fd"], &states);
    Ok((
        ModuleBounds { base, actuator },
        lbr,
        margins,
        sbox,
        snaps.len(),
    ))
}

/// One draw for [`level_b_on_draws`]: its parameters, initial conditions and reference.
#[derive(Clone, Debug)]
pub struct DrawB {
    /// The plant's actual parameters.
    pub params: PhysicalParams,
    /// Initial conditions.
    pub initial: crate::plant::InitialConditions,
    /// Its reference.
    pub reference: crate::controller::Reference,
}

/// Level B on each draw's own states: the closed loop of the experiment replayed on the rigid
/// design plant with the draw's parameters, initial conditions and reference (noise-free, as
/// the rest of Theorem 2), `alpha_B` at every `opts.stride_run_b`-th sample from `opts.t_from`
/// on ([`level_b::run_alpha_b`]). In draw order; `None` for a draw whose replay ended before
/// any instant could be evaluated. The draws run in parallel.
pub fn level_b_on_draws(
    exp: &crate::config::Experiment,
    draws: &[DrawB],
    opts: &RobustOptions,
) -> Result<Vec<Option<RunB>>, RobustError> {
    opts.validate()?;
    let t_s = exp.sim.sample_period;
    let substeps = exp.sim.rigid_substeps.unwrap_or(exp.sim.substeps);
    let lb = LevelBOptions {
        substeps,
        ..opts.level_b
    };
    let mut ctrl = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t_s);
    ctrl.set_tip_tracks(Arc::new(TipTracks::new(exp.n_samples())));
    let results: Vec<Result<RunB, RobustError>> = draws
        .par_iter()
        .with_max_len(1)
        .map(|d| {
            let setup = SimSetup {
                sample_period: t_s,
                n_samples: exp.n_samples(),
                reference: d.reference.clone(),
                sensors: exp.sensors,
                gauge_coeffs: None,
                stations: vec![],
                pulses: vec![],
                divergence_bound: exp.sim.divergence_bound_m,
                noise_seed: exp.seed,
            };
            let mut pl = RigidPlant::new(d.params.clone(), t_s, substeps);
            crate::plant::Plant::reset(&mut pl, &d.initial);
            level_b::run_alpha_b(
                &pl,
                &ctrl,
                &setup,
                None,
                opts.t_from,
                opts.stride_run_b,
                &lb,
            )
        })
        .collect();
    results
        .into_iter()
        .map(|r| match r {
            Ok(v) => Ok(Some(v)),
            Err(RobustError::EmptyEnvelope { .. }) => Ok(None),
            Err(e) => Err(e),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The memoized objective gives the bits of the unmemoized fold ([`alpha_b_extreme`]) at
    /// every box point, whether the memo is cold or already holds the point (from the other
    /// search direction, or from the same one), and the two folds of one plant are kept
    /// apart.
    #[test]
    fn the_memoized_objective_gives_the_folds_bits() {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .expect("paper.toml");
        let t = exp.sim.sample_period;
        let setup = SimSetup {
            sample_period: t,
            n_samples: 1200,
            reference: exp
                .reference(crate::config::ReferenceKind::Harmonic)
                .expect("reference"),
            sensors: exp.sensors,
            gauge_coeffs: None,
            stations: vec![],
            pulses: vec![],
            divergence_bound: 50.0,
            noise_seed: 1,
        };
        let lb = LevelBOptions {
            substeps: 2,
            ..LevelBOptions::default()
        };
        let mut plant = RigidPlant::new(exp.plant.clone(), t, lb.substeps);
        crate::plant::Plant::reset(&mut plant, &exp.sim.initial);
        let ctrl = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t);
        let snaps = level_b::nominal_snapshots(&plant, &ctrl, &setup, 0.5, 100).expect("snaps");
        assert!(snaps.len() >= 5);
        let pbox = ParamBox::from_percent(
            &exp.plant,
            &[("cart_mass", 20.0), ("k1", 30.0), ("act_omega", 15.0)],
        )
        .expect("box");
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let mut points = vec![pbox.nominal.clone(), pbox.lo.clone(), pbox.hi.clone()];
        for _ in 0..4 {
            points.push(
                (0..3)
                    .map(|i| rng.random_range(pbox.lo[i]..=pbox.hi[i]))
                    .collect(),
            );
        }
        let memo = PointMemo::default();
        for module in [Module::Base, Module::Actuator] {
            for x in &points {
                let p = pbox.apply(&exp.plant, x);
                for take_max in [false, true, false] {
                    let want = alpha_b_extreme(module, &p, &snaps, &setup, &lb, take_max);
                    let got = alpha_b_objective(
                        module, &pbox, &exp.plant, &snaps, &setup, &lb, &memo, take_max,
                    )(x);
                    assert_eq!(got.to_bits(), want.to_bits(), "{module:?} {x:?} {take_max}");
                }
            }
        }
        // the parts with one plant for all snapshots against a plant per snapshot
        for part in [
            level_b::Part::BetaX,
            level_b::Part::BetaF,
            level_b::Part::SxNow,
            level_b::Part::SfNow,
        ] {
            for x in &points[..3] {
                let p = pbox.apply(&exp.plant, x);
                let got: Vec<u64> =
                    level_b::alpha_b_parts_with_params(&p, &snaps, &setup.reference, t, &lb, part)
                        .map(f64::to_bits)
                        .collect();
                let want: Vec<u64> = snaps
                    .iter()
                    .map(|s| {
                        level_b::alpha_b_part_with_params(&p, s, &setup.reference, t, &lb, part)
                            .to_bits()
                    })
                    .collect();
                assert_eq!(got, want, "{part:?} {x:?}");
            }
        }
        // the other fold of a plant already in the memo is computed, not read
        let p = pbox.apply(&exp.plant, &pbox.nominal);
        let beta = memo.get(&p, Fold::Beta(Module::Base), || (-3.5, 0.0));
        assert_eq!(beta, (-3.5, 0.0));
        assert_ne!(
            memo.get(&p, Fold::Alpha(Module::Base), || (9.0, 9.0)),
            (9.0, 9.0)
        );
    }
}
