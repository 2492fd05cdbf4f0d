//! Theorem 2 (SPEC section 4) against known answers: the search on cases with an analytic worst
//! case and never below sampling, the margin against the closed forms of docs/theorem2.md, the
//! level-A closed forms against finite differences of the implemented maps, the level-A split
//! reproducing recorded traces, and level B on the rigid design plant.
use crate::util::prototype as paper;
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::controller::mmi::{MmiController, MmiParams};
use mmi_workbench::plant::rigid::RigidPlant;
use mmi_workbench::plant::{PhysicalParams, Plant};
use mmi_workbench::sim::{simulate, SimSetup, Trace};
use mmi_workbench::stability::level_a::{self, BaseState, Design};
use mmi_workbench::stability::level_b::{self, LevelBOptions};
use mmi_workbench::stability::robust::{self, Module, RobustOptions, Runs};
use mmi_workbench::stability::search::{self, SearchOptions};
use mmi_workbench::stability::{ParamBox, RobustError};
use rand::{Rng, SeedableRng};

const UNCERTAIN: [&str; 14] = [
    "cart_mass",
    "tip_mass",
    "beam_mass",
    "youngs_modulus",
    "beam_damping",
    "k1",
    "k3",
    "c1",
    "c2",
    "c3",
    "d0",
    "d3",
    "act_zeta",
    "act_omega",
];

fn setup(exp: &Experiment, duration: f64) -> SimSetup {
    SimSetup {
        sample_period: exp.sim.sample_period,
        n_samples: (duration / exp.sim.sample_period).round() as usize,
        reference: exp.reference(ReferenceKind::Harmonic).unwrap(),
        sensors: exp.sensors,
        gauge_coeffs: None,
        stations: vec![],
        pulses: vec![],
        divergence_bound: 50.0,
        noise_seed: 1,
    }
}

fn run(exp: &Experiment, p: &PhysicalParams, mmi: &MmiParams, su: &SimSetup) -> Trace {
    let mut plant = RigidPlant::new(p.clone(), exp.sim.sample_period, exp.sim.substeps);
    plant.reset(&exp.sim.initial);
    let mut c = MmiController::new(mmi.clone(), &exp.plant, exp.sim.sample_period);
    simulate(&mut plant, &mut c, su)
}

fn draw(exp: &Experiment, pct: f64, rng: &mut rand_pcg::Pcg64Mcg) -> PhysicalParams {
    let mut p = exp.plant.clone();
    for n in UNCERTAIN {
        *p.get_mut(n).unwrap() *= 1.0 + rng.random_range(-pct..pct);
    }
    p
}

fn quick() -> SearchOptions {
    SearchOptions {
        starts: 8,
        evals_per_start: 300,
        max_vertex_dim: 0,
        samples: 2048,
        ..SearchOptions::default()
    }
}

// A monotone objective (increasing in some coordinates, decreasing in others, nonlinear) has
// its max on a known vertex: the local search alone, vertices off, must find it.
#[test]
fn search_finds_the_analytic_vertex() {
    let lo = [-1.0, 0.0, 2.0, -3.0, 0.5, -0.2];
    let hi = [1.0, 4.0, 3.0, -1.0, 0.9, 0.7];
    let f =
        |x: &[f64]| x[0].exp() - x[1].powi(3) + x[2] * 2.0 - (x[3] * 0.1).atan() + x[4].ln() - x[5];
    let want = [hi[0], lo[1], hi[2], lo[3], hi[4], lo[5]];
    let r = search::maximize(&f, &lo, &hi, &quick()).unwrap();
    assert_eq!(r.argmax, want.to_vec(), "argmax {:?}", r.argmax);
    assert!((r.search_value - f(&want)).abs() < 1e-12);
    // sampling alone does not reach a vertex in 6 dimensions: the search does the work
    assert!(r.sampling_value < f(&want) - 1e-3);
    // and the minimum sits on the opposite vertex
    let m = search::minimize(&f, &lo, &hi, &quick()).unwrap();
    let opp = [lo[0], hi[1], lo[2], hi[3], lo[4], hi[5]];
    assert_eq!(m.argmax, opp.to_vec());
    assert!((m.value - f(&opp)).abs() < 1e-12);
}

// With vertices enumerated, an affine objective's max is exactly the best vertex.
#[test]
fn vertex_enumeration_is_exact_on_affine() {
    let lo = [0.0; 5];
    let hi = [1.0; 5];
    let c = [0.3, -2.0, 1.5, -0.1, 0.7];
    let f = |x: &[f64]| x.iter().zip(c).map(|(a, b)| a * b).sum::<f64>();
    let opts = SearchOptions {
        max_vertex_dim: 8,
        ..quick()
    };
    let r = search::maximize(&f, &lo, &hi, &opts).unwrap();
    assert!((r.vertex_value.unwrap() - 2.5).abs() < 1e-15);
    assert!((r.value - 2.5).abs() < 1e-15);
}

// The search never reports less than dense random sampling, also sampling it did not see
// (another seed, more points) on a multimodal objective.
#[test]
fn search_never_below_sampling() {
    let lo = [-2.0; 4];
    let hi = [2.0; 4];
    let f = |x: &[f64]| {
        x.iter()
            .map(|v| (3.0 * v).sin() * (-0.2 * v * v).exp())
            .sum::<f64>()
            + 0.3 * (x[0] * x[1]).cos()
    };
    let r = search::maximize(&f, &lo, &hi, &quick()).unwrap();
    assert!(r.value >= r.sampling_value);
    assert!(r.value >= r.search_value);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(99);
    let mut best = f64::NEG_INFINITY;
    for _ in 0..200_000 {
        let x: Vec<f64> = (0..4).map(|i| rng.random_range(lo[i]..hi[i])).collect();
        best = best.max(f(&x));
    }
    assert!(
        r.value >= best - 1e-9,
        "search {} < sampling {best}",
        r.value
    );
}

// Determinism: the same seed gives the same result whatever the thread schedule.
#[test]
fn search_is_deterministic() {
    let f = |x: &[f64]| (x[0] * 5.0).sin() + x[1] * x[2];
    let lo = [0.0, -1.0, -1.0];
    let hi = [1.0, 1.0, 1.0];
    let a = search::maximize(&f, &lo, &hi, &quick()).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let b = pool.install(|| search::maximize(&f, &lo, &hi, &quick()).unwrap());
    assert_eq!(a, b);
}

// The searches that stop at a level: below the level, exactly the full search's result; at or
// above it, `None` (and the full search does reach it), with fewer calls; and the box verdict
// built on them equals the verdict of the full inf and sup searches, either side first.
#[test]
fn stopped_searches_decide_as_the_full_ones() {
    use std::cell::Cell;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let f = |x: &[f64]| (x[0] * 5.0).sin() + x[1] * x[2];
    let lo = [0.0, -1.0, -1.0];
    let hi = [1.0, 1.0, 1.0];
    let opts = quick();
    let full_max = search::maximize(&f, &lo, &hi, &opts).unwrap();
    let full_min = search::minimize(&f, &lo, &hi, &opts).unwrap();
    assert_eq!(
        search::maximize_below(&f, &lo, &hi, &opts, full_max.value + 1e-9).unwrap(),
        Some(full_max.clone())
    );
    assert_eq!(
        search::minimize_above(&f, &lo, &hi, &opts, full_min.value - 1e-9).unwrap(),
        Some(full_min.clone())
    );
    let calls = AtomicUsize::new(0);
    let counted = |x: &[f64]| {
        calls.fetch_add(1, Ordering::Relaxed);
        f(x)
    };
    assert_eq!(
        search::maximize_below(&counted, &lo, &hi, &opts, 0.5 * full_max.value).unwrap(),
        None
    );
    let stopped = calls.load(Ordering::Relaxed);
    assert!(
        stopped < full_max.evaluations / 2,
        "{stopped} calls of {}",
        full_max.evaluations
    );
    assert_eq!(
        search::minimize_above(&f, &lo, &hi, &opts, full_min.value).unwrap(),
        None,
        "a tie at the level is reached"
    );
    // the box verdict: f scaled so that its range crosses -1 or 1 or neither
    for (scale, shift) in [(0.3, 0.0), (0.6, 0.5), (0.6, -0.5), (2.0, 0.0), (0.45, 0.2)] {
        let g = |x: &[f64]| scale * f(x) + shift;
        let want = {
            let i = search::minimize(&g, &lo, &hi, &opts).unwrap();
            let s = search::maximize(&g, &lo, &hi, &opts).unwrap();
            robust::verdict(i.value, s.value)
        };
        for first in [false, true] {
            let side = Cell::new(first);
            let got = search::box_verdict(&g, &g, &lo, &hi, &opts, &side).unwrap();
            assert_eq!(got, want, "scale {scale} shift {shift} sup first {first}");
        }
    }
    // the side that failed is searched first next time
    let side = Cell::new(false);
    let up = |x: &[f64]| 0.6 * f(x) + 0.5;
    assert!(!search::box_verdict(&up, &up, &lo, &hi, &opts, &side).unwrap());
    assert!(side.get(), "the sup failed: searched first next");
    let down = |x: &[f64]| 0.6 * f(x) - 0.5;
    assert!(!search::box_verdict(&down, &down, &lo, &hi, &opts, &side).unwrap());
    assert!(!side.get(), "the inf failed: searched first next");
}

// The evaluations a search reports are the calls it made, also when the random samples are not
// a whole number of the sampler's chunks (300 = 256 + 44) and vertices are enumerated.
#[test]
fn search_reports_the_evaluations_it_made() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let calls = AtomicUsize::new(0);
    let f = |x: &[f64]| {
        calls.fetch_add(1, Ordering::Relaxed);
        (x[0] * 3.0).sin() + x[1] * x[1] - x[2]
    };
    let lo = [0.0, -1.0, -1.0];
    let hi = [1.0, 1.0, 2.0];
    for (samples, max_vertex_dim) in [(300, 0), (2048, 0), (300, 8), (1, 0)] {
        calls.store(0, Ordering::Relaxed);
        let opts = SearchOptions {
            samples,
            max_vertex_dim,
            ..quick()
        };
        let r = search::maximize(&f, &lo, &hi, &opts).unwrap();
        assert_eq!(
            r.evaluations,
            calls.load(Ordering::Relaxed),
            "samples {samples}, vertices up to dimension {max_vertex_dim}"
        );
        assert!(r.evaluations >= samples);
    }
}

#[test]
fn search_rejects_bad_bounds_and_nan() {
    let f = |_: &[f64]| 0.0;
    assert!(matches!(
        search::maximize(&f, &[1.0], &[0.0], &quick()),
        Err(RobustError::BadBound { .. })
    ));
    assert!(matches!(
        search::maximize(&f, &[0.0, 0.0], &[1.0], &quick()),
        Err(RobustError::LengthMismatch { .. })
    ));
    assert!(matches!(
        search::maximize(&|_: &[f64]| f64::NAN, &[0.0], &[1.0], &quick()),
        Err(RobustError::NoFiniteValue { .. })
    ));
}

#[test]
fn param_box_rules() {
    let exp = paper();
    let b = ParamBox::uniform_percent(&exp.plant, &["cart_mass", "act_omega"], 10.0).unwrap();
    assert_eq!(b.lo, vec![0.9, 157.079 * 0.9]);
    let s = b.scaled(2.5).unwrap();
    assert!((s.lo[0] - 0.75).abs() < 1e-12 && (s.hi[0] - 1.25).abs() < 1e-12);
    assert!((b.sign_preserving_limit() - 10.0).abs() < 1e-9);
    assert!(matches!(
        ParamBox::uniform_percent(&exp.plant, &["no_such"], 10.0),
        Err(RobustError::UnknownParameter { .. })
    ));
    assert!(matches!(b.scaled(-1.0), Err(RobustError::BadFactor { .. })));
    assert!(matches!(
        ParamBox::new(vec!["k1".into()], vec![3.0], vec![3.5], vec![4.0]),
        Err(RobustError::BadBound { .. })
    ));
    assert!(matches!(
        ParamBox::new(vec!["k1".into()], vec![3.0], vec![], vec![4.0]),
        Err(RobustError::LengthMismatch { .. })
    ));
    let json = serde_json::to_string(&b).unwrap();
    assert_eq!(serde_json::from_str::<ParamBox>(&json).unwrap(), b);
}

/// The nominal plant without velocity-dependent forces: the base's alpha is then
/// state-independent and the closed forms of docs/theorem2.md are exact.
fn undamped(p: &PhysicalParams) -> PhysicalParams {
    let mut q = p.clone();
    q.beam_damping = 0.0;
    q.c1 = 0.0;
    q.c2 = 0.0;
    q.c3 = 0.0;
    q.d3 = 0.0;
    q
}

// Margin of the base at level A against its closed form (A5): alpha reaches -1 when m_b has
// dropped by the fraction (1 + rho) / (2 + 1.5 L T); with the SPEC's Euler form (L T -> 0,
// here L = 0) by (1 + rho) / 2. Cart and beam mass both +-f, so m_b scales with them.
#[test]
fn base_margin_matches_closed_form() {
    let exp = paper();
    let p0 = undamped(&exp.plant);
    let f = 0.1;
    let pbox =
        ParamBox::uniform_percent(&p0, &["cart_mass", "beam_mass", "k1", "d0"], 100.0 * f).unwrap();
    let opts = RobustOptions {
        search: SearchOptions {
            max_vertex_dim: 4,
            ..quick()
        },
        margin_tol: 1e-6,
        ..RobustOptions::default()
    };
    let z = [BaseState::default()];
    for slope in [exp.controller.mmi.base.slope, 0.0] {
        let d = Design {
            slope,
            proximity: exp.controller.mmi.base.proximity,
            t: exp.sim.sample_period,
        };
        let c = 1.5 * slope * d.t;
        let want = (1.0 + d.proximity) / (2.0 + c) / f;
        let m = robust::level_a_margin(Module::Base, &pbox, &p0, &d, &z, &opts).unwrap();
        assert!(!m.capped);
        assert!(
            (m.factor - want).abs() < 1e-4 * want,
            "L = {slope}: margin {} vs closed form {want}",
            m.factor
        );
        if slope == 0.0 {
            // and there the SPEC's form itself reaches -1
            let q = pbox.apply(&p0, &pbox.scaled(want).unwrap().lo);
            assert!((level_a::base_alpha_euler(&q, &p0, d.proximity) + 1.0).abs() < 1e-9);
        }
    }
}

// Actuator margin: alpha_F(wa, za) of (B3) reaches +-1 where a 1-D root search on the closed
// form says (wa only uncertain, za nominal: alpha_F is a quadratic in wa / wa0).
#[test]
fn actuator_margin_matches_closed_form() {
    let exp = paper();
    let p0 = exp.plant.clone();
    let d = Design::actuator(&exp.controller.mmi, exp.sim.sample_period);
    let f = 0.1;
    let pbox = ParamBox::uniform_percent(&p0, &["act_omega"], 100.0 * f).unwrap();
    // alpha(r) = 1 - (1 - rho) r^2 + c (1 - r^2) + 3 T za0 wa0 (r^2 - r), r = wa / wa0
    let (rho, c, k) = (
        d.proximity,
        1.5 * d.slope * d.t,
        3.0 * d.t * p0.act_zeta * p0.act_omega,
    );
    let alpha = |r: f64| 1.0 - (1.0 - rho) * r * r + c * (1.0 - r * r) + k * (r * r - r);
    // r > 1 drives alpha down to -1 first (the small-r side is bounded by r > 0)
    let (mut a, mut b) = (1.0, 5.0);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if alpha(m) > -1.0 {
            a = m
        } else {
            b = m
        }
    }
    let r_hi = a;
    let mut lo_fail = f64::INFINITY;
    // does alpha reach +1 for r in (0, 1)? alpha(0) = 1 + c > 1, so yes, at the root below 1
    let (mut a2, mut b2) = (1e-9, 1.0);
    if alpha(a2) >= 1.0 {
        for _ in 0..200 {
            let m = 0.5 * (a2 + b2);
            if alpha(m) >= 1.0 {
                a2 = m
            } else {
                b2 = m
            }
        }
        lo_fail = (1.0 - b2) / f;
    }
    let want = ((r_hi - 1.0) / f).min(lo_fail);
    let opts = RobustOptions {
        search: SearchOptions {
            max_vertex_dim: 4,
            ..quick()
        },
        margin_tol: 1e-7,
        ..RobustOptions::default()
    };
    let m = robust::level_a_margin(Module::Actuator, &pbox, &p0, &d, &[], &opts).unwrap();
    assert!(
        (m.factor - want).abs() < 1e-4 * want,
        "margin {} vs {want}",
        m.factor
    );
}

// The level-A closed forms (A3), (B3) against central differences of the implemented maps,
// at recorded states of a +-10 % draw and at parameters elsewhere in the box.
#[test]
fn level_a_alpha_closed_forms_match_finite_differences() {
    let exp = paper();
    let su = setup(&exp, 1.0);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let p_run = draw(&exp, 0.1, &mut rng);
    let tr = run(&exp, &p_run, &exp.controller.mmi, &su);
    let t = exp.sim.sample_period;
    let db = Design::base(&exp.controller.mmi, t);
    let da = Design::actuator(&exp.controller.mmi, t);
    let zb = level_a::base_states(&tr, &exp.controller.mmi, &p_run, 0.2, 37).unwrap();
    let za = level_a::actuator_states(&tr, &exp.controller.mmi, &p_run, 0.2, 37).unwrap();
    assert!(zb.len() > 10 && za.len() > 10);
    for i in 0..8 {
        let p = draw(&exp, 0.3, &mut rng);
        for z in zb.iter().skip(i).step_by(3) {
            let h = 1e-4 * (1.0 + z.s.abs());
            let fd = (level_a::base_map(&p, &exp.plant, &db, z, z.s + h)
                - level_a::base_map(&p, &exp.plant, &db, z, z.s - h))
                / (2.0 * h);
            let cf = level_a::base_alpha(&p, &exp.plant, &db, z);
            assert!((fd - cf).abs() < 1e-7, "base: fd {fd} closed {cf}");
        }
        let a0 = level_a::actuator_alpha(&p, &exp.plant, &da);
        for z in za.iter().skip(i).step_by(3) {
            let h = 1e-3 * (1.0 + z.s.abs());
            let fd = (level_a::actuator_map(&p, &exp.plant, &da, z, z.s + h)
                - level_a::actuator_map(&p, &exp.plant, &da, z, z.s - h))
                / (2.0 * h);
            assert!((fd - a0).abs() < 1e-7, "actuator: fd {fd} closed {a0}");
        }
    }
    // at the nominal point alpha is the designed proximity, plus for the base the disturbance
    // the controller ignores: 1.5 T (-3 D3 x'^2) / m_b
    for z in &zb {
        let xd = z.x_d_rate + z.s - db.slope * z.e;
        let want = db.proximity - 4.5 * t * exp.plant.d3 * xd * xd / exp.plant.m_b();
        assert!((level_a::base_alpha(&exp.plant, &exp.plant, &db, z) - want).abs() < 1e-12);
    }
    assert!((level_a::actuator_alpha(&exp.plant, &exp.plant, &da) - da.proximity).abs() < 1e-12);
}

// The split is exact on a draw's own states: alpha s(k) + beta reproduces the recorded
// s(k+1) (with the explicit remainders), for both modules.
#[test]
fn level_a_split_reproduces_the_trace() {
    let exp = paper();
    let su = setup(&exp, 1.0);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(11);
    let p = draw(&exp, 0.1, &mut rng);
    let tr = run(&exp, &p, &exp.controller.mmi, &su);
    let t = exp.sim.sample_period;
    let db = Design::base(&exp.controller.mmi, t);
    let da = Design::actuator(&exp.controller.mmi, t);
    let zb = level_a::base_states(&tr, &exp.controller.mmi, &p, 0.0, 1).unwrap();
    let za = level_a::actuator_states(&tr, &exp.controller.mmi, &p, 0.0, 1).unwrap();
    let pb = level_a::s_pairs(&tr, Module::Base, 0.0, 1);
    let pa = level_a::s_pairs(&tr, Module::Actuator, 0.0, 1);
    assert_eq!(zb.len(), pb.len());
    let (mut wb, mut wa) = (0.0f64, 0.0f64);
    for (z, &(s, s1)) in zb.iter().zip(&pb) {
        assert_eq!(z.s, s);
        let pred = level_a::base_alpha(&p, &exp.plant, &db, z) * s
            + level_a::base_beta(&p, &exp.plant, &db, z);
        wb = wb.max((pred - s1).abs() / (1.0 + s1.abs()));
    }
    for (z, &(s, s1)) in za.iter().zip(&pa) {
        let pred = level_a::actuator_alpha(&p, &exp.plant, &da) * s
            + level_a::actuator_beta(&p, &exp.plant, &da, z);
        wa = wa.max((pred - s1).abs() / (1.0 + s1.abs()));
    }
    assert!(wb < 1e-8, "base split error {wb}");
    assert!(wa < 1e-8, "actuator split error {wa}");
}

// Level B on the rigid design plant at the nominal parameters: alpha_B inside (-1, 1) at the
// nominal run's states, and the replay of a run matches its trace.
#[test]
fn level_b_nominal_inside_unit_interval() {
    let exp = paper();
    let su = setup(&exp, 1.5);
    let t = exp.sim.sample_period;
    let lb = LevelBOptions {
        substeps: exp.sim.substeps,
        ..LevelBOptions::default()
    };
    let mut plant = RigidPlant::new(exp.plant.clone(), t, exp.sim.substeps);
    plant.reset(&exp.sim.initial);
    let ctrl = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t);
    let snaps = level_b::nominal_snapshots(&plant, &ctrl, &su, 0.5, 25).unwrap();
    assert!(snaps.len() >= 30);
    for s in &snaps {
        let st = level_b::alpha_b_with_params(&exp.plant, s, &su.reference, t, &lb);
        assert!(
            st.alpha_x > -1.0 && st.alpha_x < 1.0,
            "alpha_x {} at k {}",
            st.alpha_x,
            s.k
        );
        assert!(
            st.alpha_f > -1.0 && st.alpha_f < 1.0,
            "alpha_f {} at k {}",
            st.alpha_f,
            s.k
        );
    }
    let tr = run(&exp, &exp.plant, &exp.controller.mmi, &su);
    let r = level_b::run_alpha_b(&plant, &ctrl, &su, Some(&tr), 0.5, 25, &lb).unwrap();
    assert!(r.instants >= 30);
    assert!(r.alpha_x.1 < 1.0 && r.alpha_x.0 > -1.0);
    // a replay with a different plant is caught, not silently analysed
    let mut other = RigidPlant::new(
        draw(&exp, 0.1, &mut rand_pcg::Pcg64Mcg::seed_from_u64(5)),
        t,
        10,
    );
    other.reset(&exp.sim.initial);
    assert!(matches!(
        level_b::run_alpha_b(&other, &ctrl, &su, Some(&tr), 0.5, 25, &lb),
        Err(RobustError::ReplayMismatch { .. })
    ));
}

// The whole analysis on a short run with a few draws: every number finite, the nominal
// verdicts pass, the report serialises, the empirical residual is what beta bounds.
#[test]
fn analyze_small() {
    let exp = paper();
    let su = setup(&exp, 1.2);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(21);
    let nominal = run(&exp, &exp.plant, &exp.controller.mmi, &su);
    let mut draws: Vec<(PhysicalParams, Trace)> = (0..3)
        .map(|_| {
            let p = draw(&exp, 0.1, &mut rng);
            let tr = run(&exp, &p, &exp.controller.mmi, &su);
            (p, tr)
        })
        .collect();
    // a draw that "diverged" after three samples: skipped, not an error
    let mut short = draws[0].clone();
    short.1.samples.truncate(3);
    draws.push(short);
    let pbox = ParamBox::uniform_percent(&exp.plant, &UNCERTAIN, 10.0).unwrap();
    let opts = RobustOptions {
        search: SearchOptions {
            starts: 4,
            evals_per_start: 150,
            samples: 256,
            ..SearchOptions::default()
        },
        search_b: SearchOptions {
            starts: 2,
            evals_per_start: 30,
            samples: 16,
            ..SearchOptions::default()
        },
        t_from: 0.5,
        stride_a: 20,
        stride_b: 200,
        stride_b_beta: 100,
        stride_run_b: 100,
        margin_tol: 1e-2,
        level_b: LevelBOptions {
            substeps: exp.sim.substeps,
            ..LevelBOptions::default()
        },
        ..RobustOptions::default()
    };
    let runs = Runs {
        p0: &exp.plant,
        mmi: &exp.controller.mmi,
        setup: &su,
        initial: exp.sim.initial,
        nominal: &nominal,
        draws: &draws,
        rigid_traces: true,
    };
    let r = robust::analyze(&pbox, &runs, &opts).unwrap();
    for m in [
        &r.level_a.base,
        &r.level_a.actuator,
        &r.level_b.base,
        &r.level_b.actuator,
    ] {
        assert!(m.alpha_inf.is_finite() && m.alpha_sup.is_finite() && m.beta_sup.is_finite());
        assert!(m.alpha_inf <= m.alpha_sup);
        assert!(m.alpha_sup >= m.sampling_alpha.1 && m.alpha_inf <= m.sampling_alpha.0);
    }
    assert!(r.level_a.base.pass && r.level_a.actuator.pass);
    assert!(r.margin.level_a.base.factor > 1.0);
    assert_eq!(r.level_b_runs.runs.len(), 4);
    assert!(r.level_b_runs.runs[..3].iter().all(|x| x.is_some()));
    assert!(r.level_b_runs.runs[3].is_none());
    assert!(!r.envelope.draw_in_envelope[3].0 && !r.envelope.draw_in_envelope[3].1);
    let v = serde_json::to_value(&r).unwrap();
    assert!(v["level_a"]["base"]["alpha_sup"].is_number());
    // deterministic whatever the thread count
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let r1 = pool.install(|| robust::analyze(&pbox, &runs, &opts).unwrap());
    assert_eq!(
        serde_json::to_string(&r).unwrap(),
        serde_json::to_string(&r1).unwrap()
    );
    // the convenience driver simulates the same runs itself and agrees
    let mut short = exp.clone();
    short.sim.duration = 1.2;
    let ps: Vec<PhysicalParams> = draws[..3].iter().map(|(p, _)| p.clone()).collect();
    let r2 = robust::analyze_rigid(&short, ReferenceKind::Harmonic, &pbox, &ps, &opts).unwrap();
    assert_eq!(r2.level_a, r.level_a);
    assert_eq!(r2.level_b, r.level_b);
}

// Level B per run separates the chattering draws from the clean ones (SPEC section 4: 1.18-1.27
// against 0.82-0.97): the prototype controller (experiments/prototype.toml) on eight +-10 % draws
// (drawn as tests/robust_paper.rs draws them: seed 7, of which the 1st, 2nd and 7th chatter),
// full 10 s runs.
#[test]
fn level_b_per_run_separates_chattering_draws() {
    let exp = paper();
    let su = setup(&exp, exp.sim.duration);
    let t = exp.sim.sample_period;
    let lb = LevelBOptions {
        substeps: exp.sim.substeps,
        ..LevelBOptions::default()
    };
    let ctrl = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let (mut n_chat, mut n_clean) = (0, 0);
    for i in 0..8 {
        let p = draw(&exp, 0.1, &mut rng);
        let tr = run(&exp, &p, &exp.controller.mmi, &su);
        let sat = tr
            .samples
            .iter()
            .filter(|s| s.t > 0.5 && s.u_raw.abs() >= exp.plant.u_max)
            .count() as f64
            / tr.samples.len() as f64;
        let mut plant = RigidPlant::new(p, t, exp.sim.substeps);
        plant.reset(&exp.sim.initial);
        let r = level_b::run_alpha_b(&plant, &ctrl, &su, Some(&tr), 0.5, 40, &lb).unwrap();
        let chatters = sat > 0.01;
        assert_eq!(
            chatters,
            r.alpha_x.1 > 1.0,
            "draw {i}: saturated {sat:.3}, max alpha_B {:.3}",
            r.alpha_x.1
        );
        if chatters {
            n_chat += 1;
        } else {
            n_clean += 1;
        }
    }
    assert!(
        n_chat >= 2 && n_clean >= 2,
        "{n_chat} chattering, {n_clean} clean"
    );
}

// The level-B central difference is converged: a ten times smaller step changes alpha_B by
// less than 1e-4 at every nominal snapshot.
#[test]
fn level_b_finite_difference_converged() {
    let exp = paper();
    let su = setup(&exp, 1.5);
    let t = exp.sim.sample_period;
    let lb = LevelBOptions {
        substeps: exp.sim.substeps,
        ..LevelBOptions::default()
    };
    let small = LevelBOptions {
        eps_velocity: lb.eps_velocity / 10.0,
        eps_force_rate: lb.eps_force_rate / 10.0,
        ..lb
    };
    let mut plant = RigidPlant::new(exp.plant.clone(), t, exp.sim.substeps);
    plant.reset(&exp.sim.initial);
    let ctrl = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t);
    for s in level_b::nominal_snapshots(&plant, &ctrl, &su, 0.5, 50).unwrap() {
        let a = level_b::alpha_b_with_params(&exp.plant, &s, &su.reference, t, &lb);
        let b = level_b::alpha_b_with_params(&exp.plant, &s, &su.reference, t, &small);
        assert!(
            (a.alpha_x - b.alpha_x).abs() < 1e-4,
            "{} vs {}",
            a.alpha_x,
            b.alpha_x
        );
        assert!(
            (a.alpha_f - b.alpha_f).abs() < 1e-4,
            "{} vs {}",
            a.alpha_f,
            b.alpha_f
        );
    }
}

// The searches evaluate only the finite-difference steps one number needs
// (`level_b::alpha_b_part`): every part is bit-identical to the same number of `alpha_b`, on
// the nominal plant and on a plant far from it.
#[test]
fn level_b_parts_equal_the_full_step_bit_for_bit() {
    use level_b::Part;
    let exp = paper();
    let su = setup(&exp, 1.5);
    let t = exp.sim.sample_period;
    let lb = LevelBOptions {
        substeps: exp.sim.rigid_substeps.unwrap_or(exp.sim.substeps),
        ..LevelBOptions::default()
    };
    let mut plant = RigidPlant::new(exp.plant.clone(), t, lb.substeps);
    plant.reset(&exp.sim.initial);
    let ctrl = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t);
    let mut other = exp.plant.clone();
    other.cart_mass *= 1.1;
    other.act_omega *= 0.9;
    other.c2 *= 1.1;
    let snaps = level_b::nominal_snapshots(&plant, &ctrl, &su, 0.5, 100).unwrap();
    assert!(snaps.len() >= 5);
    for p in [&exp.plant, &other] {
        for s in &snaps {
            let st = level_b::alpha_b_with_params(p, s, &su.reference, t, &lb);
            let part = |part| level_b::alpha_b_part_with_params(p, s, &su.reference, t, &lb, part);
            let pairs = [
                (Part::AlphaX, st.alpha_x),
                (Part::AlphaF, st.alpha_f),
                (Part::BetaX, st.beta_x().abs()),
                (Part::BetaF, st.beta_f().abs()),
                (Part::SxNow, st.s_x.0.abs()),
                (Part::SfNow, st.s_f.0.abs()),
            ];
            for (which, full) in pairs {
                assert_eq!(
                    part(which).to_bits(),
                    full.to_bits(),
                    "{which:?} at k = {}",
                    s.k
                );
            }
        }
    }
}

// The margin bisection on a verdict with a known threshold `t` (holds iff factor <= t): the
// factor it returns passes, lies within the relative tolerance below `t` (the contract of
// `margin_tol`), and the evaluations are those of halving [0, max] until the interval is at
// most `rel_tol` times its upper end: 1 + the smallest n with max / 2^n <= rel_tol * t (the
// upper end is above t, so that n is sufficient, and max / 2^(n-1) > rel_tol * (t + max / 2^(n-1))
// for these t, so it is necessary). Small thresholds, where a tolerance taken absolute or
// divided by the upper end would stop far too early or too late.
#[test]
fn margin_bisection_reaches_its_relative_tolerance() {
    let max = 1.0;
    let rel_tol = 1e-3;
    for t in [0.05, 0.0123, 0.0371, 0.43] {
        let mut calls = 0usize;
        let m = search::bisect_margin(
            |f| {
                calls += 1;
                Ok(f <= t)
            },
            max,
            rel_tol,
        )
        .unwrap();
        assert!(!m.capped);
        assert_eq!(m.evaluations, calls);
        assert!(m.factor <= t, "t {t}: factor {} fails", m.factor);
        assert!(
            t - m.factor <= rel_tol * t,
            "t {t}: factor {} is not within {rel_tol} of t",
            m.factor
        );
        let n = (max / (rel_tol * t)).log2().ceil() as usize;
        // both sides of the count, checked here rather than assumed
        assert!(max / 2f64.powi(n as i32) <= rel_tol * t);
        let w = max / 2f64.powi(n as i32 - 1);
        assert!(w > rel_tol * (t + w));
        assert_eq!(m.evaluations, 1 + n, "t {t}");
    }
    // a verdict that holds at the largest scaling: capped, one evaluation
    let m = search::bisect_margin(|_| Ok(true), 2.5, rel_tol).unwrap();
    assert!(m.capped && m.factor == 2.5 && m.evaluations == 1);
    assert!(matches!(
        search::bisect_margin(|_| Ok(true), 0.0, rel_tol),
        Err(RobustError::BadFactor { .. })
    ));
}

/// The closed form (A3) of `level_a::base_alpha` as it was written before `BaseAlpha` moved
/// its parameter-only part out of the state loop: the reference for the bits.
fn base_alpha_reference(p: &PhysicalParams, p0: &PhysicalParams, d: &Design, z: &BaseState) -> f64 {
    let dxd = |q: &PhysicalParams, x: f64, xd: f64, with_dist: bool| {
        let found = q.c1 + 2.0 * q.c2 * xd.abs() + q.c3 * (x * x - q.x_v * q.x_v);
        let dist = if with_dist {
            -3.0 * q.d3 * xd * xd
        } else {
            0.0
        };
        -q.c_e() - found + dist
    };
    let (l, t) = (d.slope, d.t);
    let m_b = p.m_b();
    let mu = p0.m_b() / m_b;
    let xd = z.x_d_rate + z.s - d.slope * z.e;
    let dg = dxd(p, z.x, xd, true) - dxd(p0, z.x, xd, false);
    1.0 - (1.0 - d.proximity) * mu + 1.5 * l * t * (1.0 - mu) + 1.5 * t * dg / m_b
}

/// `level_a::base_map` as it was written before `BaseMap` moved `k_e`, `c_e` and `m_b` out of
/// the state loop: the reference for the bits.
fn base_map_reference(
    p: &PhysicalParams,
    p0: &PhysicalParams,
    d: &Design,
    z: &BaseState,
    s: f64,
) -> f64 {
    let forces = |q: &PhysicalParams, x: f64, xd: f64, y: f64, yd: f64, with_dist: bool| {
        let dd = y - x;
        let beam = q.k_e() * dd + q.c_e() * (yd - xd) + q.k_e3 * dd * dd * dd;
        let dist = if with_dist { q.disturbance(xd) } else { 0.0 };
        beam - q.foundation_force(x, xd) + dist
    };
    let ab2 = |z: f64, f: f64, f_prev: f64, t: f64| z + t * (1.5 * f - 0.5 * f_prev);
    let (l, t) = (d.slope, d.t);
    let (m_b0, m_b) = (p0.m_b(), p.m_b());
    let xd = z.x_d_rate + s - d.slope * z.e;
    let rest0 = forces(p0, z.x, xd, z.y, z.yd, false) / m_b0;
    let ax_prev0 = (forces(p0, z.x_prev, z.xd_prev, z.y_prev, z.yd_prev, false) + z.f_prev) / m_b0;
    let e_next = z.e + t * (1.5 * (xd - z.x_d_rate) - 0.5 * (z.xd_prev - z.x_d_rate_prev));
    let x_d_rate_next = ab2(z.x_d_rate, z.x_d_acc, z.x_d_acc_prev, t);
    let a = xd + t * (1.5 * rest0 - 0.5 * ax_prev0) - x_d_rate_next + l * e_next;
    let f_d = (d.proximity * s - a) / (1.5 * t / m_b0);
    let acc = (f_d + z.input_dev + forces(p, z.x, xd, z.y, z.yd, true)) / m_b;
    let acc_prev = (z.f_prev + forces(p, z.x_prev, z.xd_prev, z.y_prev, z.yd_prev, true)) / m_b;
    let xd_next = ab2(xd, acc, acc_prev, t);
    xd_next - x_d_rate_next + l * e_next + z.ref_rem + z.hold_rem
}

#[test]
fn base_map_prepared_gives_the_closed_forms_bits() {
    let exp = paper();
    let p0 = exp.plant.clone();
    let d = Design::base(&exp.controller.mmi, exp.sim.sample_period);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(29);
    let mut u = |a: f64| rng.random_range(-a..a);
    for _ in 0..50 {
        let mut p = p0.clone();
        for n in UNCERTAIN {
            *p.get_mut(n).unwrap() *= 1.0 + u(0.3);
        }
        let map = level_a::BaseMap::new(&p, &p0, &d);
        for _ in 0..40 {
            let z = BaseState {
                s: u(0.5),
                e: u(0.05),
                x: u(0.2),
                y: u(0.2),
                yd: u(1.0),
                x_prev: u(0.2),
                xd_prev: u(1.0),
                y_prev: u(0.2),
                yd_prev: u(1.0),
                f_prev: u(50.0),
                x_d_rate: u(1.0),
                x_d_acc: u(5.0),
                x_d_rate_prev: u(1.0),
                x_d_acc_prev: u(5.0),
                ref_rem: u(1e-3),
                input_dev: u(5.0),
                hold_rem: u(1e-3),
            };
            let s = u(0.5);
            let want = base_map_reference(&p, &p0, &d, &z, s);
            assert_eq!(map.map(&z, s).to_bits(), want.to_bits(), "{z:?}");
            assert_eq!(
                level_a::base_map(&p, &p0, &d, &z, s).to_bits(),
                want.to_bits()
            );
            let beta = base_map_reference(&p, &p0, &d, &z, z.s)
                - base_alpha_reference(&p, &p0, &d, &z) * z.s;
            assert_eq!(map.beta(&z).to_bits(), beta.to_bits());
            assert_eq!(
                level_a::base_beta(&p, &p0, &d, &z).to_bits(),
                beta.to_bits()
            );
        }
    }
}

#[test]
fn base_alpha_prepared_gives_the_closed_forms_bits() {
    let exp = paper();
    let p0 = exp.plant.clone();
    let d = Design::base(&exp.controller.mmi, exp.sim.sample_period);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(23);
    let mut q = p0.clone();
    q.x_v = 0.013; // x_v is not among the uncertain parameters: give it a value of its own
    for (i, base) in [p0.clone(), q].into_iter().enumerate() {
        for _ in 0..50 {
            let mut e = exp.clone();
            e.plant = base.clone();
            let p = draw(&e, 0.3, &mut rng);
            let alpha = level_a::BaseAlpha::new(&p, &p0, &d);
            for _ in 0..40 {
                let z = BaseState {
                    s: rng.random_range(-0.5..0.5),
                    e: rng.random_range(-0.05..0.05),
                    x: rng.random_range(-0.2..0.2),
                    x_d_rate: rng.random_range(-1.0..1.0),
                    ..BaseState::default()
                };
                let want = base_alpha_reference(&p, &p0, &d, &z);
                assert_eq!(alpha.at(&z).to_bits(), want.to_bits(), "case {i}, {z:?}");
                assert_eq!(
                    level_a::base_alpha(&p, &p0, &d, &z).to_bits(),
                    want.to_bits()
                );
            }
        }
    }
    // the terms that depend on the state are exercised: alpha is not constant over states
    let z = |xd: f64| BaseState {
        x_d_rate: xd,
        x: 0.1,
        ..BaseState::default()
    };
    let (a, b) = (
        base_alpha_reference(&p0, &p0, &d, &z(0.5)),
        base_alpha_reference(&p0, &p0, &d, &z(-0.2)),
    );
    assert_ne!(a, b, "the disturbance's D3 term makes alpha depend on x'");
}

#[test]
fn margin_from_a_failing_nominal_is_zero_without_a_search() {
    let rel_tol = 1e-3;
    // a condition failing at every scaling, the nominal included: the plain bisection halves
    // towards 0 through dozens of verdicts and ends at 0; the nominal check ends there at once
    let mut plain_calls = 0usize;
    let plain = search::bisect_margin(
        |_| {
            plain_calls += 1;
            Ok(false)
        },
        8.0,
        rel_tol,
    )
    .unwrap();
    assert!(
        plain_calls > 40,
        "the plain bisection took {plain_calls} verdicts"
    );
    let mut calls = 0usize;
    let m = search::bisect_margin_from_nominal(
        false,
        |_| {
            calls += 1;
            Ok(false)
        },
        8.0,
        rel_tol,
    )
    .unwrap();
    assert_eq!(calls, 0, "no box verdict when the nominal fails");
    assert_eq!(
        (m.factor, m.capped, m.evaluations),
        (plain.factor, false, 0)
    );
    assert_eq!(m.factor, 0.0);
    // a nominal that holds: exactly the plain bisection, factor and count
    for t in [0.0123, 0.43, 3.0] {
        let a = search::bisect_margin(|f| Ok(f <= t), 2.5, rel_tol).unwrap();
        let b = search::bisect_margin_from_nominal(true, |f| Ok(f <= t), 2.5, rel_tol).unwrap();
        assert_eq!(
            (a.factor.to_bits(), a.capped, a.evaluations),
            (b.factor.to_bits(), b.capped, b.evaluations),
            "t {t}"
        );
    }
    assert!(matches!(
        search::bisect_margin_from_nominal(false, |_| Ok(true), 0.0, rel_tol),
        Err(RobustError::BadFactor { .. })
    ));
}

#[test]
fn verdict_and_bound_edges() {
    assert!(robust::verdict(-0.99, 0.99));
    assert!(!robust::verdict(-1.0, 0.5));
    assert!(!robust::verdict(0.2, 1.0));
    assert!(!robust::verdict(0.6, 0.5));
    assert_eq!(robust::ultimate_bound(-0.5, 0.75, 2.0), Some(8.0));
    assert!((robust::ultimate_bound(-0.8, 0.5, 2.0).unwrap() - 10.0).abs() < 1e-12);
    assert_eq!(robust::ultimate_bound(0.0, 1.0, 2.0), None);
}

// On the real level-A map: without velocity-dependent forces the base's alpha_x is monotone
// in m_b (A3), so its sup over the box is the heavy-base vertex (cart and beam mass at their
// upper bounds) whatever the other parameters, and its inf the light one. Vertices off: the
// local search must get there.
#[test]
fn level_a_base_worst_case_is_the_heavy_vertex() {
    let exp = paper();
    let p0 = undamped(&exp.plant);
    let names = [
        "k1",
        "cart_mass",
        "tip_mass",
        "beam_mass",
        "act_omega",
        "d0",
    ];
    let pbox = ParamBox::uniform_percent(&p0, &names, 10.0).unwrap();
    let d = Design::base(&exp.controller.mmi, exp.sim.sample_period);
    let z = BaseState::default();
    let f = |x: &[f64]| level_a::base_alpha(&pbox.apply(&p0, x), &p0, &d, &z);
    let sup = search::maximize(&f, &pbox.lo, &pbox.hi, &quick()).unwrap();
    let inf = search::minimize(&f, &pbox.lo, &pbox.hi, &quick()).unwrap();
    let (c, rho) = (1.5 * d.slope * d.t, d.proximity);
    let closed = |m_b: f64| 1.0 + c - p0.m_b() / m_b * (1.0 - rho + c);
    assert!(
        (sup.value - closed(1.1 * p0.m_b())).abs() < 1e-12,
        "sup {}",
        sup.value
    );
    assert!(
        (inf.value - closed(0.9 * p0.m_b())).abs() < 1e-12,
        "inf {}",
        inf.value
    );
    assert_eq!(sup.argmax[1], pbox.hi[1]);
    assert_eq!(sup.argmax[3], pbox.hi[3]);
    assert_eq!(inf.argmax[1], pbox.lo[1]);
    assert_eq!(inf.argmax[3], pbox.lo[3]);
}

// One test per option rule.
#[test]
fn robust_options_rules() {
    assert!(RobustOptions::default().validate().is_ok());
    let bad = |f: fn(&mut RobustOptions), name: &str| {
        let mut o = RobustOptions::default();
        f(&mut o);
        match o.validate() {
            Err(RobustError::BadOption { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        }
    };
    bad(|o| o.level_b.eps_velocity = 0.0, "level_b.eps_velocity");
    bad(
        |o| o.level_b.eps_force_rate = f64::NAN,
        "level_b.eps_force_rate",
    );
    bad(|o| o.margin_max = -1.0, "margin_max");
    bad(|o| o.margin_tol = 0.0, "margin_tol");
    bad(|o| o.search.step_tol = 0.0, "search.step_tol");
    bad(|o| o.search_b.step_tol = f64::INFINITY, "search_b.step_tol");
    bad(|o| o.envelope_slack = -0.1, "envelope_slack");
    bad(|o| o.t_from = f64::NAN, "t_from");
    bad(|o| o.level_b.substeps = 0, "level_b.substeps");
}

/// `BaseAlpha::extreme` (the division once, at the extreme `dg`, and the states' nominal part
/// prepared once) gives the bits of folding `BaseAlpha::at` over the states, for both
/// extremes: on random draws and states (some with a NaN velocity), on no state, and through
/// its per-state path for a plant whose `m_b` is not positive.
#[test]
fn base_alpha_extreme_is_the_fold_of_at() {
    let exp = paper();
    let p0 = exp.plant.clone();
    let d = Design::base(&exp.controller.mmi, exp.sim.sample_period);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(29);
    let fold = |a: &level_a::BaseAlpha, z: &[BaseState], take_max: bool| {
        let init = if take_max {
            f64::NEG_INFINITY
        } else {
            f64::INFINITY
        };
        z.iter()
            .map(|z| a.at(z))
            .fold(init, |x, y| if take_max { x.max(y) } else { x.min(y) })
    };
    let mut negative = p0.clone();
    negative.cart_mass = -50.0;
    assert!(negative.m_b() < 0.0);
    let mut distinct = std::collections::HashSet::new();
    for trial in 0..60 {
        let p = if trial == 59 {
            negative.clone()
        } else {
            draw(&exp, 0.3, &mut rng)
        };
        let alpha = level_a::BaseAlpha::new(&p, &p0, &d);
        let n = if trial == 0 { 0 } else { 50 };
        let states: Vec<BaseState> = (0..n)
            .map(|i| BaseState {
                s: rng.random_range(-0.5..0.5),
                e: rng.random_range(-0.05..0.05),
                x: rng.random_range(-0.2..0.2),
                x_d_rate: if i % 17 == 3 {
                    f64::NAN
                } else {
                    rng.random_range(-1.0..1.0)
                },
                ..BaseState::default()
            })
            .collect();
        let prepared = level_a::BaseAlphaStates::new(&states, &p0, &d);
        assert_eq!(prepared.len(), n);
        for take_max in [false, true] {
            let want = fold(&alpha, &states, take_max);
            let got = alpha.extreme(&prepared, take_max);
            assert_eq!(
                got.to_bits(),
                want.to_bits(),
                "trial {trial}, max {take_max}"
            );
            distinct.insert(got.to_bits());
        }
    }
    assert!(distinct.len() > 100, "{}", distinct.len());
}

/// `BaseMap::beta_max_abs` (each state's nominal half prepared once) gives the bits of folding
/// `|BaseMap::beta|` over the states: random draws and states with every field set, some with
/// a NaN, and no state at all.
#[test]
fn base_beta_prepared_max_is_the_fold_of_beta() {
    let exp = paper();
    let p0 = exp.plant.clone();
    let d = Design::base(&exp.controller.mmi, exp.sim.sample_period);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(31);
    let mut distinct = std::collections::HashSet::new();
    for trial in 0..40 {
        let p = draw(&exp, 0.3, &mut rng);
        let map = level_a::BaseMap::new(&p, &p0, &d);
        let n = if trial == 0 { 0 } else { 30 };
        let mut r = |a: f64| rng.random_range(-a..a);
        let states: Vec<BaseState> = (0..n)
            .map(|i| BaseState {
                s: r(0.5),
                e: r(0.05),
                x: r(0.2),
                y: r(0.2),
                yd: r(1.0),
                x_prev: r(0.2),
                xd_prev: if i % 11 == 4 { f64::NAN } else { r(1.0) },
                y_prev: r(0.2),
                yd_prev: r(1.0),
                f_prev: r(50.0),
                x_d_rate: r(1.0),
                x_d_rate_prev: r(1.0),
                x_d_acc: r(5.0),
                x_d_acc_prev: r(5.0),
                input_dev: r(2.0),
                ref_rem: r(1e-3),
                hold_rem: r(1e-3),
            })
            .collect();
        let want = states.iter().map(|z| map.beta(z).abs()).fold(0.0, f64::max);
        let got = map.beta_max_abs(&level_a::BaseBetaStates::new(&states, &p0, &d));
        assert_eq!(got.to_bits(), want.to_bits(), "trial {trial}");
        distinct.insert(got.to_bits());
    }
    assert!(distinct.len() > 30, "{}", distinct.len());
}

/// The actuator's level-A map as written before its halves were split out (the code the
/// prepared states replaced), the reference of the test below.
fn actuator_map_as_written(
    p: &PhysicalParams,
    p0: &PhysicalParams,
    d: &Design,
    z: &level_a::ActuatorState,
    s: f64,
) -> f64 {
    let ab2 = |z: f64, f: f64, f_prev: f64, t: f64| z + t * (1.5 * f - 0.5 * f_prev);
    let (l, t) = (d.slope, d.t);
    let (wa0, za0, wa, za) = (p0.act_omega, p0.act_zeta, p.act_omega, p.act_zeta);
    let fd = z.f_f_rate + s - l * z.e;
    let f_next = ab2(z.f, fd, z.fd_prev, t);
    let fdd_free0 = -wa0 * wa0 * z.f - 2.0 * za0 * wa0 * fd;
    let fdd_prev0 = -wa0 * wa0 * z.f_prev - 2.0 * za0 * wa0 * z.fd_prev + wa0 * wa0 * z.u_prev;
    let a_f =
        fd + t * (1.5 * fdd_free0 - 0.5 * fdd_prev0) - z.f_f_rate_next + l * (f_next - z.f_f_next);
    let u_raw = (d.proximity * s - a_f) / (1.5 * t * wa0 * wa0);
    let u = u_raw + z.sat_dev;
    let fdd = wa * wa * (u - z.f) - 2.0 * za * wa * fd;
    let u_prev = z.u_prev.clamp(-p.u_max, p.u_max);
    let fdd_prev = wa * wa * (u_prev - z.f_prev) - 2.0 * za * wa * z.fd_prev;
    let fd_next = ab2(fd, fdd, fdd_prev, t);
    fd_next - z.f_f_rate_next + l * (f_next - z.f_f_next) + z.hold_rem
}

/// `ActuatorBetaStates::beta_max_abs` (each state's nominal half prepared once, alpha once per
/// plant) and `actuator_beta` give the bits of the map as written: random draws and states,
/// commands past the bound, some NaN, and no state at all.
#[test]
fn actuator_beta_prepared_max_is_the_fold_of_the_written_map() {
    let exp = paper();
    let p0 = exp.plant.clone();
    let d = Design::actuator(&exp.controller.mmi, exp.sim.sample_period);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(37);
    let mut distinct = std::collections::HashSet::new();
    for trial in 0..40 {
        let p = draw(&exp, 0.3, &mut rng);
        let n = if trial == 0 { 0 } else { 30 };
        let mut r = |a: f64| rng.random_range(-a..a);
        let states: Vec<level_a::ActuatorState> = (0..n)
            .map(|i| level_a::ActuatorState {
                s: r(50.0),
                e: r(5.0),
                f: r(500.0),
                f_prev: r(500.0),
                fd_prev: if i % 13 == 5 { f64::NAN } else { r(1e4) },
                u_prev: r(1.5 * p0.u_max),
                f_f_rate: r(1e4),
                f_f_next: r(500.0),
                f_f_rate_next: r(1e4),
                sat_dev: r(20.0),
                hold_rem: r(1.0),
            })
            .collect();
        let alpha = level_a::actuator_alpha(&p, &p0, &d);
        let written =
            |z: &level_a::ActuatorState| actuator_map_as_written(&p, &p0, &d, z, z.s) - alpha * z.s;
        for z in &states {
            let (a, b) = (level_a::actuator_beta(&p, &p0, &d, z), written(z));
            assert!(a.to_bits() == b.to_bits() || a.is_nan() && b.is_nan());
        }
        let want = states.iter().map(|z| written(z).abs()).fold(0.0, f64::max);
        let got = level_a::ActuatorBetaStates::new(&states, &p0, &d).beta_max_abs(&p, &p0, &d);
        assert_eq!(got.to_bits(), want.to_bits(), "trial {trial}");
        distinct.insert(got.to_bits());
    }
    assert!(distinct.len() > 30, "{}", distinct.len());
}
