//! The baselines against analytic results: the ZV/ZVD impulses cancel the modelled mode (and ZVD
//! is the more robust to a frequency error), the Riccati solver against hand-solved cases, and
//! the shaped PD and the LQR on the nominal rigid plant of paper.toml against the linear theory
//! and the project's ground-truth bounds.
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::ReferenceKind;
use mmi_workbench::controller::lqr::{
    dare_residual, discretize, lqr_gain, rigid_linear_model, solve_dare, LqrController,
};
use mmi_workbench::controller::pd::PdParams;
use mmi_workbench::controller::shaper::{ShapedPd, ShaperKind, ShaperParams};
use mmi_workbench::controller::Reference;
use mmi_workbench::sim::metrics::Metrics;
use mmi_workbench::sim::run::RunContext;
use mmi_workbench::sim::Trace;
use nalgebra::DMatrix;
use std::f64::consts::PI;
use std::sync::OnceLock;

/// paper.toml with the PD family pinned to the soft, overdamped hand-tuned loop these tests'
/// linear theory describes (kp 400 N/m, kd 120 N s/m, the shaped mode 25 Hz / 1.5 %, the same
/// loop for ZV and ZVD; docs/baselines.md): the tuned sets of paper.toml (`mmi tune`,
/// underdamped, one per controller) are judged by `mmi compare`, not here. The LQR is
/// paper.toml's.
fn ctx() -> &'static RunContext {
    static CTX: OnceLock<RunContext> = OnceLock::new();
    CTX.get_or_init(|| {
        let mut exp = crate::util::paper();
        exp.controller.pd = PdParams {
            kp: 400.0,
            kd: 120.0,
        };
        exp.controller.shaper = ShaperParams {
            frequency_hz: Some(25.0),
            damping: Some(0.015),
        };
        exp.controller.zv = None;
        exp.controller.zvd = None;
        RunContext::new(&exp, false).unwrap()
    })
}

fn run_ref(controller: ControllerKind, reference: Reference) -> (Trace, Metrics) {
    let c = ctx();
    let setup = c.setup(reference, vec![], 1);
    c.run(PlantKind::Rigid, controller, &c.exp.plant, &setup)
        .unwrap()
}

fn run(controller: ControllerKind, kind: ReferenceKind) -> (Trace, Metrics) {
    run_ref(controller, ctx().exp.reference(kind).unwrap())
}

// ---------------------------------------------------------------------------------------------
// input shaping

/// The residual vibration of the mode `(omega, zeta)` driven by `u(t)` = the shaper's shaped
/// version of a 1 m step at `t = 0+`: `y'' = -2 zeta omega y' + omega^2 (u - y)` (the beam tip
/// on a spring to a prescribed support, the support damping left out so that the shaped steps
/// need no impulses), exact zero-order-hold steps of 1 us. Max `|y - 1|` after the last impulse.
fn residual(shaper: &ShapedPd, omega: f64, zeta: f64) -> f64 {
    let r = Reference::Rectangular {
        amplitude: 1.0,
        omega: 0.5, // first jump back at 6.3 s: one step in the window
    };
    let dt = 1e-6;
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -omega * omega, -2.0 * zeta * omega]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, omega * omega]);
    let (ad, bd) = discretize(&a, &b, dt);
    let t_last = shaper.impulses().last().unwrap().0;
    let mut s = nalgebra::DVector::from_row_slice(&[0.0, 0.0]);
    let mut worst: f64 = 0.0;
    let n = (0.6 / dt) as usize;
    for k in 0..n {
        let t = k as f64 * dt;
        // the value the shaped staircase holds over [t, t + dt) (midpoint: away from a step)
        let u = shaper.shaped(&r, t + 0.5 * dt).0;
        s = &ad * &s + &bd * u;
        if t > t_last + 1e-3 {
            worst = worst.max((s[0] - 1.0).abs());
        }
    }
    worst
}

/// A shaper of `kind` on the nominal rigid beam mode of paper.toml (the code default), and that
/// mode.
fn nominal_shaper(kind: ShaperKind) -> (ShapedPd, f64, f64) {
    let e = &ctx().exp;
    let p = &e.plant;
    let omega = (p.k_e() / p.m_e()).sqrt();
    let zeta = p.c_e() / (2.0 * (p.k_e() * p.m_e()).sqrt());
    let s = ShapedPd::new(
        kind,
        &ShaperParams::default(),
        e.controller.pd,
        p,
        e.sim.sample_period,
    )
    .unwrap();
    (s, omega, zeta)
}

#[test]
fn shaped_step_leaves_under_one_percent_of_the_unshaped_vibration() {
    let (zv, omega, zeta) = nominal_shaper(ShaperKind::Zv);
    let (zvd, ..) = nominal_shaper(ShaperKind::Zvd);
    // unshaped: the step itself (a "shaper" with one impulse of 1 is the limit zeta -> 1 of
    // nothing we have, so drive the mode directly with the step through a zero-length shaper)
    let unshaped = {
        let dt = 1e-6;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -omega * omega, -2.0 * zeta * omega]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, omega * omega]);
        let (ad, bd) = discretize(&a, &b, dt);
        let mut s = nalgebra::DVector::from_row_slice(&[0.0, 0.0]);
        let mut worst: f64 = 0.0;
        for k in 0..(0.6 / dt) as usize {
            s = &ad * &s + &bd * 1.0;
            if k as f64 * dt > zvd.impulses()[2].0 + 1e-3 {
                worst = worst.max((s[0] - 1.0).abs());
            }
        }
        worst
    };
    // the first overshoot of a 1.5 %-damped mode after one period is ~0.9 of the step
    assert!(unshaped > 0.8, "unshaped residual {unshaped}");
    let r_zv = residual(&zv, omega, zeta);
    let r_zvd = residual(&zvd, omega, zeta);
    assert!(r_zv < 0.01 * unshaped, "ZV {r_zv} vs unshaped {unshaped}");
    assert!(
        r_zvd < 0.01 * unshaped,
        "ZVD {r_zvd} vs unshaped {unshaped}"
    );
}

#[test]
fn zvd_is_more_robust_to_a_ten_percent_frequency_error_than_zv() {
    let (zv, omega, zeta) = nominal_shaper(ShaperKind::Zv);
    let (zvd, ..) = nominal_shaper(ShaperKind::Zvd);
    for f in [0.9, 1.1] {
        let r_zv = residual(&zv, f * omega, zeta);
        let r_zvd = residual(&zvd, f * omega, zeta);
        // the sensitivity curves: ZV ~ |cos(pi f / 2)| = 0.156, ZVD ~ cos^2 = 0.024 (undamped)
        let zv_theory = (PI * f / 2.0).cos().abs();
        assert!(
            (r_zv - zv_theory).abs() < 0.25 * zv_theory,
            "ZV at {f}: {r_zv} vs ~{zv_theory}"
        );
        assert!(
            r_zvd < 0.5 * r_zv,
            "ZVD {r_zvd} not more robust than ZV {r_zv} at {f} omega"
        );
    }
}

#[test]
fn shaped_reference_is_the_weighted_sum_of_delayed_references() {
    let (zvd, ..) = nominal_shaper(ShaperKind::Zvd);
    let imp = zvd.impulses().to_vec();
    let r = Reference::Harmonic {
        amplitude: 0.7,
        omega: 4.398,
    };
    for &t in &[0.0, 0.01, 0.04, 0.07, 1.2345] {
        let want: f64 = imp
            .iter()
            .map(|&(ti, a)| {
                a * if t - ti < 0.0 {
                    0.0
                } else {
                    0.7 * (4.398 * (t - ti)).sin()
                }
            })
            .sum();
        let got = zvd.shaped(&r, t).0;
        assert!((got - want).abs() < 1e-14, "t {t}: {got} vs {want}");
    }
}

// ---------------------------------------------------------------------------------------------
// shaped PD on the rigid plant

/// The linear prediction of the harmonic tip RMS error of a PD loop on the total mass `M`
/// (`M x'' = kp (r - x) + kd (r' - x') - k1 x - c1 x' + D0`, the beam quasi-rigid at 0.7 Hz)
/// fed the shaped reference `S(s) y_d`: the harmonic part `|1 - S T| W0 / sqrt 2` and the offset
/// `D0 / (kp + k1)`.
fn pd_rms_prediction(imp: &[(f64, f64)], kp: f64, kd: f64) -> f64 {
    let e = &ctx().exp;
    let p = &e.plant;
    let w = e.reference.omega;
    let m = p.m_total();
    // T(jw) = (kd jw + kp) / (-m w^2 + (kd + c1) jw + kp + k1), complex arithmetic by hand
    let (nr, ni) = (kp, kd * w);
    let (dr, di) = (kp + p.k1 - m * w * w, (kd + p.c1) * w);
    let den = dr * dr + di * di;
    let (tr, ti) = ((nr * dr + ni * di) / den, (ni * dr - nr * di) / den);
    // S(jw) = sum a e^{-j w t_i}
    let (sr, si) = imp.iter().fold((0.0, 0.0), |(a, b), &(t, amp)| {
        (a + amp * (w * t).cos(), b - amp * (w * t).sin())
    });
    let (str_, sti) = (sr * tr - si * ti, sr * ti + si * tr);
    let harmonic = ((1.0 - str_).powi(2) + sti * sti).sqrt() * e.reference.amplitude / 2f64.sqrt();
    let offset = p.d0 / (kp + p.k1);
    (harmonic * harmonic + offset * offset).sqrt()
}

#[test]
fn shaped_pd_tracks_the_harmonic_as_the_linear_theory_predicts() {
    for (kind, ck) in [
        (ShaperKind::Zv, ControllerKind::Zv),
        (ShaperKind::Zvd, ControllerKind::Zvd),
    ] {
        let e = &ctx().exp;
        // the shaper's own section when the experiment has one (as the run uses it)
        let own = if kind == ShaperKind::Zv {
            e.controller.zv
        } else {
            e.controller.zvd
        };
        let (shaper, pd) = own.map_or((e.controller.shaper, e.controller.pd), |o| o.split());
        let s = ShapedPd::new(kind, &shaper, pd, &e.plant, e.sim.sample_period).unwrap();
        let predicted = pd_rms_prediction(s.impulses(), pd.kp, pd.kd);
        let (tr, m) = run(ck, ReferenceKind::Harmonic);
        assert!(!tr.stop.diverged(), "{kind:?} diverged");
        let rms = m.tip_rms_error_m.unwrap();
        // 10 %: the nonlinear foundation and D3 x'^3 the linear prediction leaves out
        assert!(
            (rms - predicted).abs() < 0.1 * predicted,
            "{kind:?}: tip RMS {rms} m, linear theory {predicted} m"
        );
        assert!(m.saturated_fraction.unwrap() == 0.0);
    }
}

#[test]
fn shaped_pd_settles_a_step_and_damps_the_rectangle_vibration() {
    // a 1 m step at 0.5 s, held 9.5 s: the PD loop's slow pole (about -3.7 rad/s, the loop is
    // overdamped) settles to the 2 % band (20 mm, the D0 offset 12 mm inside it) in about 1.3 s
    let step = Reference::Table {
        t: vec![0.0, 0.5, 0.5, 10.0],
        y: vec![0.0, 0.0, 1.0, 1.0],
    };
    let (_, pd) = run(ControllerKind::Pd, ReferenceKind::Rectangular);
    for ck in [ControllerKind::Zv, ControllerKind::Zvd] {
        let (tr, m) = run_ref(ck, step.clone());
        assert!(!tr.stop.diverged());
        let st = m.settling_time_s.expect("the step settles");
        assert!(st < 2.0, "{ck:?}: settling {st} s");
        let ov = m.overshoot_fraction.unwrap();
        assert!(ov <= 0.02, "{ck:?}: overshoot {ov}");
        // on the rectangle the shaper removes most of the PD loop's residual vibration
        let (tr, m) = run(ck, ReferenceKind::Rectangular);
        assert!(!tr.stop.diverged());
        let (r, r_pd) = (
            m.residual_vibration_m.unwrap(),
            pd.residual_vibration_m.unwrap(),
        );
        assert!(r < 0.2 * r_pd, "{ck:?}: residual {r} m vs PD {r_pd} m");
        assert!(m.overshoot_fraction.unwrap() <= 0.02);
    }
}

// ---------------------------------------------------------------------------------------------
// Riccati and LQR

#[test]
fn scalar_riccati_matches_the_closed_form() {
    // x+ = a x + b u, cost q x^2 + r u^2: b^2 P^2 + (r (1 - a^2) - q b^2) P - q r = 0
    for &(a, b, q, r) in &[
        (1.2, 0.5, 1.0, 2.0),
        (0.9, 2.0, 3.0, 0.1),
        (-1.5, 1.0, 0.5, 4.0),
    ] {
        let bq: f64 = r * (1.0 - a * a) - q * b * b;
        let p = (-bq + (bq * bq + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
        let k = a * b * p / (r + b * b * p);
        let m = |v: f64| DMatrix::from_element(1, 1, v);
        let ps = solve_dare(&m(a), &m(b), &m(q), &m(r)).unwrap();
        let ks = lqr_gain(&m(a), &m(b), &m(r), &ps).unwrap();
        assert!(
            (ps[(0, 0)] - p).abs() < 1e-10 * p,
            "P {} vs {p}",
            ps[(0, 0)]
        );
        assert!(
            (ks[(0, 0)] - k).abs() < 1e-10 * k.abs(),
            "K {} vs {k}",
            ks[(0, 0)]
        );
        assert!((a - b * k).abs() < 1.0, "closed loop stable");
    }
}

#[test]
fn decoupled_two_state_riccati_is_two_scalar_ones() {
    // diagonal A, B = I, Q, R diagonal: P diagonal with the scalar solutions
    let a = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[1.1, 0.5]));
    let b = DMatrix::identity(2, 2);
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[2.0, 1.0]));
    let r = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[1.0, 3.0]));
    let p = solve_dare(&a, &b, &q, &r).unwrap();
    for (i, (ai, qi, ri)) in [(1.1, 2.0, 1.0), (0.5, 1.0, 3.0)].into_iter().enumerate() {
        let bq: f64 = ri * (1.0 - ai * ai) - qi;
        let pi = (-bq + (bq * bq + 4.0 * qi * ri).sqrt()) / 2.0;
        assert!((p[(i, i)] - pi).abs() < 1e-10 * pi);
    }
    assert!(p[(0, 1)].abs() < 1e-12 && p[(1, 0)].abs() < 1e-12);
}

#[test]
fn zero_order_hold_of_the_double_integrator() {
    let t = 0.01;
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let (ad, bd) = discretize(&a, &b, t);
    let want_a = [1.0, t, 0.0, 1.0];
    let want_b = [t * t / 2.0, t];
    for i in 0..2 {
        for j in 0..2 {
            assert!((ad[(i, j)] - want_a[2 * i + j]).abs() < 1e-15);
        }
        assert!((bd[(i, 0)] - want_b[i]).abs() < 1e-15);
    }
}

#[test]
fn unstabilizable_riccati_is_an_error_not_a_panic() {
    let m = |v: f64| DMatrix::from_element(1, 1, v);
    // unstable and no input: no stabilizing solution
    assert!(solve_dare(&m(2.0), &m(0.0), &m(1.0), &m(1.0)).is_err());
    assert!(solve_dare(&m(1.0), &m(1.0), &m(1.0), &m(0.0)).is_err());
}

#[test]
fn six_state_design_residual_is_tiny_and_the_loop_is_stable() {
    let e = &ctx().exp;
    let w = &e.controller.lqr;
    let (a, b) = rigid_linear_model(&e.plant);
    let (ad, bd) = discretize(&a, &b, e.sim.sample_period);
    // Q written out element by element: the tip y (state 2), its rate (3), and the
    // deflection y - x (states 2 and 0): q_d (y - x)^2 = q_d (y^2 - 2 x y + x^2)
    let mut q = DMatrix::zeros(6, 6);
    q[(2, 2)] = w.q_tip + w.q_deflection;
    q[(0, 0)] = w.q_deflection;
    q[(0, 2)] = -w.q_deflection;
    q[(2, 0)] = -w.q_deflection;
    q[(3, 3)] = w.q_tip_rate;
    assert_eq!(
        (w.q_deflection_rate, w.q_force, w.q_force_rate),
        (0.0, 0.0, 0.0),
        "this test writes Q for the tip, its rate and the deflection only"
    );
    let r = DMatrix::from_element(1, 1, w.r);
    let p = solve_dare(&ad, &bd, &q, &r).unwrap();
    let res = dare_residual(&ad, &bd, &q, &r, &p);
    assert!(res < 1e-10, "relative residual {res}");
    // P symmetric positive semi-definite
    assert!((&p - p.transpose()).norm() < 1e-9 * p.norm());
    assert!(p.clone().symmetric_eigen().eigenvalues.min() > -1e-9 * p.norm());
    // the controller's gain is this one
    let k = lqr_gain(&ad, &bd, &r, &p).unwrap();
    let c = LqrController::new(w, &e.plant, e.sim.sample_period).unwrap();
    for (i, g) in c.gain().iter().enumerate() {
        assert!((g - k[(0, i)]).abs() < 1e-6 * k.norm(), "K[{i}]");
    }
    let rho = (&ad - &bd * &k)
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    assert!(rho < 1.0, "spectral radius {rho}");
}

#[test]
fn lqr_meets_the_ground_truth_bounds_on_the_nominal_rigid_plant() {
    let (tr, m) = run(ControllerKind::Lqr, ReferenceKind::Harmonic);
    assert!(!tr.stop.diverged());
    let rms = m.tip_rms_error_m.unwrap();
    assert!(rms <= 1e-3, "harmonic tip RMS {rms} m");
    assert!(m.saturated_fraction.unwrap() <= 0.01);
    let (tr, m) = run(ControllerKind::Lqr, ReferenceKind::Rectangular);
    assert!(!tr.stop.diverged());
    assert_eq!(m.jumps_unsettled, 0);
    let st = m.settling_time_s.unwrap();
    assert!(st <= 0.6, "settling {st} s");
    let ov = m.overshoot_fraction.unwrap();
    assert!(ov <= 0.02, "overshoot {ov}");
    let resid = m.residual_vibration_m.unwrap();
    assert!(resid <= 2e-4, "residual {resid} m");
    let sat = m.saturated_fraction.unwrap();
    assert!(sat <= 0.01, "saturated {sat}");
    let u_max = ctx().exp.plant.u_max;
    assert!(tr.samples.iter().all(|s| s.u.abs() <= u_max));
}

#[test]
fn lqr_disturbance_estimate_removes_the_d0_offset() {
    // a constant reference at 0: with the estimate the tip rests at 0; without it the static
    // balance F = k1 x0 - D0, u = F = -(K_x + K_y) x0 - K_F F gives
    // x0 = D0 (1 + K_F) / (K_x + K_y + k1 (1 + K_F))
    let hold = Reference::Table {
        t: vec![0.0, 10.0],
        y: vec![0.0, 0.0],
    };
    let (tr, _) = run_ref(ControllerKind::Lqr, hold.clone());
    let y_end = tr.samples.last().unwrap().y;
    assert!(y_end.abs() < 1e-5, "offset with the estimate {y_end} m");
    let e = &ctx().exp;
    let mut w = e.controller.lqr;
    w.disturbance_tau = 0.0;
    let c = LqrController::new(&w, &e.plant, e.sim.sample_period).unwrap();
    let g = c.gain();
    let want = e.plant.d0 * (1.0 + g[4]) / (g[0] + g[2] + e.plant.k1 * (1.0 + g[4]));
    let mut exp = e.clone();
    exp.controller.lqr = w;
    let ctx2 = RunContext::new(&exp, false).unwrap();
    let setup = ctx2.setup(hold, vec![], 1);
    let (tr, _) = ctx2
        .run(PlantKind::Rigid, ControllerKind::Lqr, &exp.plant, &setup)
        .unwrap();
    let y_end = tr.samples.last().unwrap().y;
    assert!(
        (y_end - want).abs() < 0.02 * want,
        "offset without the estimate {y_end} m vs the static balance {want} m"
    );
}
