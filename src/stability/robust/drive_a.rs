//! Level A over the box: `[inf alpha, sup alpha]` and `sup |beta|` of the design model's maps,
//! the ultimate bound, the verdict and the robustness margin.
use super::*;

/// `sup |beta| / (1 - sup |alpha|)` when the contraction holds.
pub fn ultimate_bound(alpha_inf: f64, alpha_sup: f64, beta_sup: f64) -> Option<f64> {
    let a = alpha_inf.abs().max(alpha_sup.abs());
    (a < 1.0).then(|| beta_sup / (1.0 - a))
}

/// The verdict `-1 < inf alpha <= sup alpha < 1`.
pub fn verdict(alpha_inf: f64, alpha_sup: f64) -> bool {
    -1.0 < alpha_inf && alpha_inf <= alpha_sup && alpha_sup < 1.0
}

/// `[inf, sup]` of `f` over the box, with both search results.
pub fn alpha_range<F: Fn(&[f64]) -> f64 + Sync>(
    f: &F,
    pbox: &ParamBox,
    opts: &SearchOptions,
) -> Result<(SearchResult, SearchResult), RobustError> {
    let inf = search::minimize(f, &pbox.lo, &pbox.hi, opts)?;
    let sup = search::maximize(f, &pbox.lo, &pbox.hi, opts)?;
    Ok((inf, sup))
}

/// Level-A `alpha` of a module at box point `x`, extreme over the states (`max` or `min`).
fn alpha_a(
    module: Module,
    pbox: &ParamBox,
    p0: &PhysicalParams,
    d: &Design,
    base: &level_a::BaseAlphaStates,
    x: &[f64],
    take_max: bool,
) -> f64 {
    let p = pbox.apply(p0, x);
    match module {
        Module::Base => level_a::BaseAlpha::new(&p, p0, d).extreme(base, take_max),
        Module::Actuator => level_a::actuator_alpha(&p, p0, d),
    }
}

/// Level-A margin of a module: bisection on the box scaling (0 without a search when the
/// verdict fails at the nominal point).
pub fn level_a_margin(
    module: Module,
    pbox: &ParamBox,
    p0: &PhysicalParams,
    d: &Design,
    base: &[BaseState],
    opts: &RobustOptions,
) -> Result<Margin, RobustError> {
    let cap = opts.margin_max.min(0.999 * pbox.sign_preserving_limit());
    let base = &level_a::BaseAlphaStates::new(base, p0, d);
    let nominal = |take_max| alpha_a(module, pbox, p0, d, base, &pbox.nominal, take_max);
    let sup_first = std::cell::Cell::new(false);
    search::bisect_margin_from_nominal(
        verdict(nominal(false), nominal(true)),
        |factor| {
            let b = pbox.scaled(factor)?;
            search::box_verdict(
                &|x: &[f64]| alpha_a(module, &b, p0, d, base, x, false),
                &|x: &[f64]| alpha_a(module, &b, p0, d, base, x, true),
                &b.lo,
                &b.hi,
                &opts.search,
                &sup_first,
            )
        },
        cap,
        opts.margin_tol,
    )
}

pub(super) fn coord_box<const N: usize>(names: [&str; N], pts: &[[f64; N]]) -> CoordBox {
    let mut lo = vec![f64::INFINITY; N];
    let mut hi = vec![f64::NEG_INFINITY; N];
    for p in pts {
        for i in 0..N {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    CoordBox {
        names: names.iter().map(|s| s.to_string()).collect(),
        lo,
        hi,
    }
}

pub(super) fn in_box(b: &CoordBox, a: &[f64], slack: f64) -> bool {
    a.iter().enumerate().all(|(i, &v)| {
        let w = slack * (b.hi[i] - b.lo[i]) + 1e-12 * (b.lo[i].abs() + b.hi[i].abs());
        v >= b.lo[i] - w && v <= b.hi[i] + w
    })
}

/// The binding side of `[inf, sup]`: the search result whose `|alpha|` is nearest 1.
pub(super) fn binding<'a>(inf: &'a SearchResult, sup: &'a SearchResult) -> &'a SearchResult {
    if 1.0 + inf.value < 1.0 - sup.value {
        inf
    } else {
        sup
    }
}

/// A nominal run and the Monte Carlo draws the analysis reads.
pub struct Runs<'a> {
    /// Nominal parameters (the controller's model).
    pub p0: &'a PhysicalParams,
    /// The MMI parameter set.
    pub mmi: &'a MmiParams,
    /// The loop's setup (reference, sample period, sensors).
    pub setup: &'a SimSetup,
    /// The plant's initial conditions.
    pub initial: crate::plant::InitialConditions,
    /// The nominal run's trace.
    pub nominal: &'a Trace,
    /// Draws: their true parameters and traces (same setup).
    pub draws: &'a [(PhysicalParams, Trace)],
    /// The traces come from the rigid plant (level B per run then checks its replay against
    /// them); false for another plant (FE), whose draws level B replays on the rigid plant.
    pub rigid_traces: bool,
}

/// Level A for both modules over the box (with the states of the nominal run as `Z`).
pub fn level_a(
    pbox: &ParamBox,
    runs: &Runs,
    opts: &RobustOptions,
) -> Result<(ModuleBounds, ModuleMargins, Envelope), RobustError> {
    let p0 = runs.p0;
    let t_s = runs.setup.sample_period;
    let db = Design::base(runs.mmi, t_s);
    let da = Design::actuator(runs.mmi, t_s);
    let zb = level_a::base_states(runs.nominal, runs.mmi, p0, opts.t_from, opts.stride_a)?;
    let za = level_a::actuator_states(runs.nominal, runs.mmi, p0, opts.t_from, opts.stride_a)?;
    if zb.is_empty() || za.is_empty() {
        return Err(RobustError::EmptyEnvelope {
            what: "level-A states",
        });
    }
    let bb: Vec<[f64; BaseState::N]> = zb.iter().map(|z| z.to_array()).collect();
    let ba: Vec<[f64; ActuatorState::N]> = za.iter().map(|z| z.to_array()).collect();
    let base_box = coord_box(BaseState::NAMES, &bb);
    let actuator_box = coord_box(ActuatorState::NAMES, &ba);

    // draws: residuals on their own states, and whether those stayed in the envelope box
    // (in envelope, all) per module
    let mut emp = [(None::<f64>, None::<f64>); 2];
    let mut in_env = (0usize, 0usize);
    let mut flags = Vec::with_capacity(runs.draws.len());
    for (p, tr) in runs.draws {
        // a draw that diverged before it had states is counted outside the envelope, never
        // aborts the analysis
        let (Ok(sb), Ok(sa)) = (
            level_a::base_states(tr, runs.mmi, p, opts.t_from, opts.stride_a),
            level_a::actuator_states(tr, runs.mmi, p, opts.t_from, opts.stride_a),
        ) else {
            flags.push((false, false));
            continue;
        };
        let rb = sb
            .iter()
            .map(|z| (z.s_next_residual(p, p0, &db)).abs())
            .fold(0.0, f64::max);
        let ra = sa
            .iter()
            .map(|z| (z.s_next_residual(p, p0, &da)).abs())
            .fold(0.0, f64::max);
        let slack = opts.envelope_slack;
        let ib = sb.iter().all(|z| in_box(&base_box, &z.to_array(), slack));
        let ia = sa
            .iter()
            .all(|z| in_box(&actuator_box, &z.to_array(), slack));
        let upd = |e: &mut (Option<f64>, Option<f64>), r: f64, inside: bool| {
            e.1 = Some(e.1.unwrap_or(0.0).max(r));
            if inside {
                e.0 = Some(e.0.unwrap_or(0.0).max(r));
            }
        };
        upd(&mut emp[0], rb, ib);
        upd(&mut emp[1], ra, ia);
        flags.push((ib, ia));
        in_env.0 += usize::from(ib);
        in_env.1 += usize::from(ia);
    }

    let (zb, za) = (&zb, &za);
    let bound_of = |module: Module| -> Result<ModuleBound, RobustError> {
        let d = if module == Module::Base { db } else { da };
        let d = &d;
        // the four searches of a module are independent: side by side (each is deterministic,
        // so the results do not depend on which thread ran it)
        let zs = &level_a::BaseAlphaStates::new(zb, p0, d);
        let zbeta = &level_a::BaseBetaStates::new(zb, p0, d);
        let zabeta = &level_a::ActuatorBetaStates::new(za, p0, d);
        let alpha = |take_max| move |x: &[f64]| alpha_a(module, pbox, p0, d, zs, x, take_max);
        let beta_at = |p: &PhysicalParams| -> f64 {
            match module {
                Module::Base => level_a::BaseMap::new(p, p0, d).beta_max_abs(zbeta),
                Module::Actuator => zabeta.beta_max_abs(p, p0, d),
            }
        };
        let beta_in_box = || -> Result<Option<f64>, RobustError> {
            if !opts.box_envelope {
                return Ok(None);
            }
            let cb = if module == Module::Base {
                &base_box
            } else {
                &actuator_box
            };
            let np = pbox.dim();
            let lo: Vec<f64> = pbox.lo.iter().chain(&cb.lo).copied().collect();
            let hi: Vec<f64> = pbox.hi.iter().chain(&cb.hi).copied().collect();
            let f = |x: &[f64]| -> f64 {
                let p = pbox.apply(p0, &x[..np]);
                match module {
                    Module::Base => {
                        level_a::base_beta(&p, p0, d, &BaseState::from_array(&x[np..])).abs()
                    }
                    Module::Actuator => {
                        level_a::actuator_beta(&p, p0, d, &ActuatorState::from_array(&x[np..]))
                            .abs()
                    }
                }
            };
            Ok(Some(search::maximize(&f, &lo, &hi, &opts.search)?.value))
        };
        let ((inf, sup), (beta, beta_box)) = rayon::join(
            || {
                rayon::join(
                    || search::minimize(&alpha(false), &pbox.lo, &pbox.hi, &opts.search),
                    || search::maximize(&alpha(true), &pbox.lo, &pbox.hi, &opts.search),
                )
            },
            || {
                rayon::join(
                    || {
                        search::maximize(
                            &|x: &[f64]| beta_at(&pbox.apply(p0, x)),
                            &pbox.lo,
                            &pbox.hi,
                            &opts.search,
                        )
                    },
                    beta_in_box,
                )
            },
        );
        let (inf, sup, beta) = (inf?, sup?, beta?);
        // never below the visited states: they lie in the box
        let beta_box = beta_box?.map(|v| v.max(beta.value));
        let s_env = match module {
            Module::Base => zb.iter().map(|z| z.s.abs()).fold(0.0, f64::max),
            Module::Actuator => za.iter().map(|z| z.s.abs()).fold(0.0, f64::max),
        };
        let bound = ultimate_bound(inf.value, sup.value, beta.value);
        let w = binding(&inf, &sup);
        Ok(ModuleBound {
            alpha_inf: inf.value,
            alpha_sup: sup.value,
            beta_sup: beta.value,
            bound,
            empirical_max: emp[usize::from(module == Module::Actuator)].0,
            empirical_max_all: emp[usize::from(module == Module::Actuator)].1,
            draws_in_envelope: if module == Module::Base {
                in_env.0
            } else {
                in_env.1
            },
            pass: verdict(inf.value, sup.value),
            beta_sup_box: beta_box,
            bound_box: beta_box.and_then(|b| ultimate_bound(inf.value, sup.value, b)),
            s_envelope: s_env,
            ball_inside: bound.map(|r| r <= s_env),
            worst_case: pbox.point(&w.argmax),
            worst_alpha: w.value,
            sampling_alpha: (inf.sampling_value, sup.sampling_value),
        })
    };
    let margin_of = |module: Module| {
        let d = if module == Module::Base { db } else { da };
        level_a_margin(module, pbox, p0, &d, zb, opts)
    };
    // the two modules' bounds and margins side by side; errors reported in the serial order
    let ((base, actuator), (mb, ma)) = rayon::join(
        || rayon::join(|| bound_of(Module::Base), || bound_of(Module::Actuator)),
        || rayon::join(|| margin_of(Module::Base), || margin_of(Module::Actuator)),
    );
    let (base, actuator) = (base?, actuator?);
    let margins = ModuleMargins {
        base: mb?,
        actuator: ma?,
    };
    let env = Envelope {
        level_a_states: zb.len(),
        level_b_states: 0,
        t_from: opts.t_from,
        base_box,
        actuator_box,
        draws_in_box: in_env,
        draw_in_envelope: flags,
        level_b_state_box: None,
    };
    Ok((ModuleBounds { base, actuator }, margins, env))
}

impl BaseState {
    /// `s(k+1) - alpha(p, z) s(k)` with `s(k+1)` from the level-A map (equal to the recorded
    /// one on the draw's own states).
    pub fn s_next_residual(&self, p: &PhysicalParams, p0: &PhysicalParams, d: &Design) -> f64 {
        level_a::base_beta(p, p0, d, self)
    }
}

impl ActuatorState {
    /// `s(k+1) - alpha(p) s(k)` (see [`BaseState::s_next_residual`]).
    pub fn s_next_residual(&self, p: &PhysicalParams, p0: &PhysicalParams, d: &Design) -> f64 {
        level_a::actuator_beta(p, p0, d, self)
    }
}
