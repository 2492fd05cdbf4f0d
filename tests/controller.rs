//! The controller's building blocks against their analytic properties, and the MMI loop on the
//! rigid design model against the bounds the prototype reached.
use crate::util::prototype as paper;
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::controller::generalized::{ab2, spow, LowPassDerivative};
use mmi_workbench::controller::mmi::MmiController;
use mmi_workbench::controller::pd::PdController;
use mmi_workbench::controller::{Controller, GParams};
use mmi_workbench::plant::rigid::RigidPlant;
use mmi_workbench::plant::Plant;
use mmi_workbench::sim::{simulate, SimSetup, Trace};
use proptest::prelude::*;

fn g(lam: f64, gam: f64, mu: f64, nu: f64) -> GParams {
    GParams {
        lam,
        gam,
        mu,
        nu,
        h: 0.0,
    }
}

proptest! {
    // G is odd in each argument jointly: G(-e, -r) = -G(e, r).
    #[test]
    fn generalized_error_is_odd(e in -10.0..10.0f64, r in -10.0..10.0f64,
                                gam in 0.2..3.0f64, nu in 0.2..3.0f64) {
        let p = g(2.0, gam, 0.5, nu);
        prop_assert!((p.eval(-e, -r) + p.eval(e, r)).abs() <= 1e-12 * (1.0 + p.eval(e, r).abs()));
    }

    // G is monotone non-decreasing in e (and in r) for any exponent.
    #[test]
    fn generalized_error_is_monotone(e in -10.0..10.0f64, de in 0.0..5.0f64, r in -3.0..3.0f64,
                                     gam in 0.2..3.0f64) {
        let p = g(2.0, gam, 0.5, 1.3);
        prop_assert!(p.eval(e + de, r) >= p.eval(e, r));
        prop_assert!(p.eval(r, e + de) >= p.eval(r, e));
    }

    // Figure 2's three regimes, against the linear law lam e, for 0 < |e| < 1 and |e| > 1.
    #[test]
    fn generalized_error_regimes(e in 0.01..0.99f64, big in 1.01..10.0f64) {
        let lin = g(1.0, 1.0, 0.0, 1.0);
        let sub = g(1.0, 0.6, 0.0, 1.0);
        let sup = g(1.0, 1.5, 0.0, 1.0);
        prop_assert_eq!(lin.eval(e, 0.0), e);
        // gam < 1: small errors already give a large value
        prop_assert!(sub.eval(e, 0.0) > e && sub.eval(big, 0.0) < big);
        // gam > 1: large errors amplified more
        prop_assert!(sup.eval(e, 0.0) < e && sup.eval(big, 0.0) > big);
    }
}

#[test]
fn signed_power_at_zero_and_sign() {
    assert_eq!(spow(0.0, 0.6), 0.0);
    assert_eq!(spow(-4.0, 0.5), -2.0);
    assert_eq!(spow(3.0, 1.0), 3.0);
}

/// Amplitude and phase of the steady response to `sin(w t)` by least squares on sin and cos.
fn gain_phase(w: f64, t: f64, tau: f64) -> (f64, f64) {
    let mut d = LowPassDerivative::new(tau, t);
    let n = 20_000;
    let (mut ss, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..n {
        let tk = k as f64 * t;
        let r = d.update((w * tk).sin());
        if k > n / 2 {
            let (s, c) = ((w * tk).sin(), (w * tk).cos());
            ss += s * s;
            sc += s * c;
            cc += c * c;
            ys += r * s;
            yc += r * c;
        }
    }
    let det = ss * cc - sc * sc;
    let a = (ys * cc - yc * sc) / det;
    let b = (yc * ss - ys * sc) / det;
    (a.hypot(b), b.atan2(a))
}

#[test]
fn low_pass_derivative_matches_its_transfer_functions() {
    let (t, tau) = (1e-3, 1e-3);
    for f_hz in [0.7, 5.0, 25.0] {
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let (gain, phase) = gain_phase(w, t, tau);
        // the exact discrete transfer (1 - z^-1) / ((tau + T) - tau z^-1) at z = e^{jwT}
        let z = num_complex(w * t);
        let (nr, ni) = (1.0 - z.0, -z.1);
        let (dr, di) = ((tau + t) - tau * z.0, -tau * z.1);
        let hd = (
            (nr * dr + ni * di) / (dr * dr + di * di),
            (ni * dr - nr * di) / (dr * dr + di * di),
        );
        assert!((gain - hd.0.hypot(hd.1)).abs() < 1e-6 * gain, "{f_hz} Hz");
        assert!((phase - hd.1.atan2(hd.0)).abs() < 1e-6, "{f_hz} Hz");
        // the continuous s / (tau s + 1), within the backward-Euler error O(w T)
        let gc = w / (1.0 + (w * tau).powi(2)).sqrt();
        let pc = std::f64::consts::FRAC_PI_2 - (w * tau).atan();
        assert!(
            (gain - gc).abs() < 0.6 * w * t * gc,
            "{f_hz} Hz: {gain} vs {gc}"
        );
        assert!(
            (phase - pc).abs() < 0.6 * w * t,
            "{f_hz} Hz: {phase} vs {pc}"
        );
    }
}

/// The update multiplies by the precomputed `1 / (tau + T)`: each rate is the recursion
/// `(tau z'_f(k-1) + z(k) - z(k-1)) / (tau + T)` from the filter's own previous rate to within
/// two roundings of the division's (fails for a reciprocal of `tau` alone, or of `tau + 2 T`).
#[test]
fn low_pass_derivative_is_its_recursion_to_two_roundings() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for (tau, t) in [(1e-3, 1e-3), (2.5e-3, 1e-3), (0.0, 1e-3), (0.013, 2e-4)] {
        let mut d = LowPassDerivative::new(tau, t);
        let (mut z_prev, mut rate_prev) = (rng.random_range(-1.0..1.0), 0.0);
        assert_eq!(d.update(z_prev), 0.0);
        for _ in 0..2000 {
            let z: f64 = z_prev + rng.random_range(-1e-3..1e-3);
            let got = d.update(z);
            let want = (tau * rate_prev + z - z_prev) / (tau + t);
            assert!(
                (got - want).abs() <= 4.5e-16 * want.abs(),
                "tau {tau} T {t}: {got} vs {want}"
            );
            (z_prev, rate_prev) = (z, got);
        }
    }
}

/// e^{-j x} as (re, im).
fn num_complex(x: f64) -> (f64, f64) {
    (x.cos(), -x.sin())
}

#[test]
fn ab2_increment_is_the_formula() {
    assert_eq!(ab2(1.0, 2.0, 4.0, 0.5), 1.0 + 0.5 * (3.0 - 2.0));
}

// `paper()` here is the SPEC's nominal-optimal prototype set (experiments/prototype.toml): on
// the rigid plant it must reproduce the Python prototype's published numbers (0.031 mm
// harmonic RMS, 0.39 s settling, 0 % overshoot).

fn run_rigid(exp: &Experiment, kind: ReferenceKind, c: &mut dyn Controller) -> Trace {
    let mut plant = RigidPlant::new(exp.plant.clone(), exp.sim.sample_period, exp.sim.substeps);
    plant.reset(&exp.sim.initial);
    let setup = SimSetup {
        sample_period: exp.sim.sample_period,
        n_samples: exp.n_samples(),
        reference: exp.reference(kind).unwrap(),
        sensors: exp.sensors,
        gauge_coeffs: None,
        stations: vec![],
        pulses: vec![],
        divergence_bound: exp.sim.divergence_bound_m,
        noise_seed: 1,
    };
    simulate(&mut plant, c, &setup)
}

fn rms_after(tr: &Trace, t0: f64) -> f64 {
    let v: Vec<f64> = tr
        .samples
        .iter()
        .filter(|s| s.t >= t0)
        .map(|s| s.y - s.y_d)
        .collect();
    (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn mmi_tracks_the_harmonic_on_the_rigid_model() {
    let exp = paper();
    let mut c = MmiController::new(
        exp.controller.mmi.clone(),
        &exp.plant,
        exp.sim.sample_period,
    );
    let tr = run_rigid(&exp, ReferenceKind::Harmonic, &mut c);
    assert!(!tr.stop.diverged());
    let rms = rms_after(&tr, 2.0);
    // the Python prototype reached 0.031 mm on this plant (SPEC section 2)
    assert!(
        (2.5e-5..3.7e-5).contains(&rms),
        "harmonic tip RMS error {rms}"
    );
    let umax = tr.samples.iter().map(|s| s.u.abs()).fold(0.0, f64::max);
    assert!(umax < exp.plant.u_max, "peak command {umax}");
    let mut pd = PdController::new(exp.controller.pd, exp.plant.u_max, exp.sim.sample_period);
    let tr_pd = run_rigid(&exp, ReferenceKind::Harmonic, &mut pd);
    assert!(
        rms_after(&tr_pd, 2.0) > 20.0 * rms,
        "MMI must beat PD by far on the harmonic"
    );
}

#[test]
fn mmi_settles_the_rectangle_without_overshoot_on_the_rigid_model() {
    let exp = paper();
    let mut c = MmiController::new(
        exp.controller.mmi.clone(),
        &exp.plant,
        exp.sim.sample_period,
    );
    let r = exp.reference(ReferenceKind::Rectangular).unwrap();
    let tr = run_rigid(&exp, ReferenceKind::Rectangular, &mut c);
    let hold = std::f64::consts::PI / exp.reference.omega;
    let jumps = r.jumps(exp.sim.duration);
    assert!(jumps.len() >= 13);
    for (tj, size) in jumps {
        if tj + hold > exp.sim.duration {
            continue;
        }
        let level = r.value(tj + 1e-9);
        let seg: Vec<_> = tr
            .samples
            .iter()
            .filter(|s| s.t >= tj && s.t < tj + hold)
            .collect();
        let last_out = seg
            .iter()
            .rposition(|s| (s.y - level).abs() > 0.02 * size.abs())
            .map_or(0.0, |i| seg[i].t - tj);
        let over = seg
            .iter()
            .map(|s| (s.y - level) * size.signum())
            .fold(0.0, f64::max);
        assert!(
            (0.35..0.43).contains(&last_out),
            "jump at {tj}: settled after {last_out} s (prototype 0.39 s)"
        );
        assert!(
            over < 0.005 * size.abs(),
            "jump at {tj}: overshoot {over} m"
        );
    }
}
