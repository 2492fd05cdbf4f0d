//! The finite-element beam plant against analytic results: frequencies against the exact
//! frequency equation, the static tip-load shape and its curvature, energy conservation,
//! convergence in the step, the modal model with all modes against the full FE model
//! integrated directly, the actuator against the rigid plant's, and the gauge estimate (P21).
use crate::util::paper;
use mmi_workbench::plant::fe::{
    calibrate_gauges_with, choose_modes, exact_frequencies_hz, FeError, FeModel, FeOptions, FePlant,
};
use mmi_workbench::plant::rigid::RigidPlant;
use mmi_workbench::plant::{InitialConditions, PhysicalParams, Plant};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

fn opts(elements: usize, modes: usize) -> FeOptions {
    FeOptions {
        elements,
        modes,
        mode_tolerance: 1e-4,
        gauge_elements: [30.min(elements), 70.min(elements)],
    }
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// Paper plant with every force on the cart switched off and no damping.
fn conservative(mut p: PhysicalParams) -> PhysicalParams {
    p.beam_damping = 0.0;
    for v in [
        &mut p.k1, &mut p.k3, &mut p.c1, &mut p.c2, &mut p.c3, &mut p.d0, &mut p.d3,
    ] {
        *v = 0.0;
    }
    p
}

#[test]
fn frequencies_match_the_exact_equation_and_the_rigid_equivalent() {
    let exp = paper();
    let model = FeModel::build(&exp.plant, &exp.fe).unwrap();
    let fe = model.frequencies_hz();
    let exact = exact_frequencies_hz(&exp.plant, 3);
    // the values SPEC section 6 quotes for the defaults
    for (e, want) in exact.iter().zip([15.666, 148.66, 461.70]) {
        assert!(
            (e - want).abs() < 5e-3 * want.max(1.0) / 100.0 + 5e-3,
            "{e} vs {want}"
        );
    }
    for i in 0..3 {
        let rel = (fe[i] - exact[i]).abs() / exact[i];
        assert!(
            rel < 1e-3,
            "mode {}: FE {} exact {} ({rel:e})",
            i + 1,
            fe[i],
            exact[i]
        );
    }
    let rigid = exp.plant.rigid_omega() / (2.0 * PI);
    assert!(
        (rigid - fe[0]).abs() / fe[0] < 0.02,
        "rigid {rigid} vs {}",
        fe[0]
    );
}

#[test]
fn exact_equation_without_tip_mass_gives_the_textbook_cantilever_roots() {
    // B_n = 1.8751, 4.6941, 7.8548 for the bare cantilever (1 + cos B cosh B = 0)
    let mut p = paper().plant;
    p.tip_mass = 0.0;
    let scale = (p.ei() / (p.mass_per_length() * p.length.powi(4))).sqrt();
    let f = exact_frequencies_hz(&p, 3);
    for (fi, b) in f.iter().zip([1.875_104_07, 4.694_091_13, 7.854_757_44]) {
        let want = b * b * scale / (2.0 * PI);
        assert!((fi - want).abs() / want < 1e-8, "{fi} vs {want}");
    }
}

#[test]
fn static_tip_load_shape_and_gauge_strains_are_the_cubic_cantilever() {
    // all modes of a 20-element beam: the projection of the static shape is exact
    let exp = paper();
    let fe = opts(20, 0);
    let model = FeModel::build(&exp.plant, &fe).unwrap();
    let mut plant = FePlant::from_model(&model, model.dofs(), 1e-3, 1).unwrap();
    let w0 = 2e-3;
    plant.reset(&InitialConditions {
        x0: 0.0,
        v0: 0.0,
        w0,
    });
    let l = exp.plant.length;
    let s: Vec<f64> = (0..=40).map(|i| i as f64 * l / 40.0 + 0.003).collect();
    let mut w = vec![0.0; s.len()];
    plant.deflection_at(&s, &mut w);
    for (si, wi) in s.iter().zip(&w) {
        let si = si.min(l);
        let want = w0 * si * si * (3.0 * l - si) / (2.0 * l * l * l);
        assert!((wi - want).abs() < 1e-9 * w0, "w({si}) = {wi}, want {want}");
    }
    assert!((plant.outputs().tip_deflection() - w0).abs() < 1e-12);
    // gauge j on element j: mean curvature 3 w0 (L - s_mid) / L^3, strain (d/2) of it
    let le = l / 20.0;
    let g = plant.outputs().gauges;
    for (k, &j) in fe.gauge_elements.iter().enumerate() {
        let s_mid = (j as f64 - 0.5) * le;
        let want = 0.5 * exp.plant.diameter * 3.0 * w0 * (l - s_mid) / l.powi(3);
        assert!(
            (g[k] - want).abs() < 1e-9 * want.abs(),
            "gauge {k}: {} vs {want}",
            g[k]
        );
    }
}

#[test]
fn undamped_free_vibration_conserves_energy() {
    let exp = paper();
    let p = conservative(exp.plant.clone());
    let model = FeModel::build(&p, &exp.fe).unwrap();
    let mut plant = FePlant::from_model(&model, 5, 1e-3, 10).unwrap();
    plant.reset(&InitialConditions {
        x0: 0.0,
        v0: 0.1,
        w0: 5e-3,
    });
    let e0 = plant.total_energy();
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        plant.advance(0.0, 0.0);
        worst = worst.max((plant.total_energy() - e0).abs() / e0);
    }
    assert!(worst < 1e-6, "energy drift {worst:e}");
    // the beam did vibrate and exchange momentum with the cart (the test is not vacuous)
    assert!(plant.outputs().tip_deflection().abs() < 5e-3);

    // with damping the same run must lose energy
    let mut pd = p.clone();
    pd.beam_damping = 0.015;
    let model = FeModel::build(&pd, &exp.fe).unwrap();
    let mut plant = FePlant::from_model(&model, 5, 1e-3, 10).unwrap();
    plant.reset(&InitialConditions {
        x0: 0.0,
        v0: 0.1,
        w0: 5e-3,
    });
    let e0 = plant.total_energy();
    for _ in 0..1000 {
        plant.advance(0.0, 0.0);
    }
    assert!(plant.total_energy() < 0.99 * e0);
}

/// Tip deflection per sample of a 10 s run: the cart under a PD force on the harmonic
/// reference of paper.toml (speeds ~3 m/s, so the nonlinear base forces matter).
fn forced_tip(plant: &mut impl Plant, n: usize, t_s: f64) -> Vec<f64> {
    plant.reset(&InitialConditions::default());
    (0..n)
        .map(|k| {
            let t = k as f64 * t_s;
            let o = plant.outputs();
            let r = 0.7 * (4.398 * t).sin();
            plant.advance(
                400.0 * (r - o.x) - 120.0 * o.xd + 50.0 * (2.0 * PI * 16.0 * t).sin(),
                0.0,
            );
            plant.outputs().tip_deflection()
        })
        .collect()
}

#[test]
fn halving_the_step_changes_the_tip_rms_by_less_than_1e_6() {
    let exp = paper();
    let model = FeModel::build(&exp.plant, &exp.fe).unwrap();
    let t_s = exp.sim.sample_period;
    let n = (10.0 / t_s) as usize;
    let a = forced_tip(
        &mut FePlant::from_model(&model, 5, t_s, 10).unwrap(),
        n,
        t_s,
    );
    let b = forced_tip(
        &mut FePlant::from_model(&model, 5, t_s, 20).unwrap(),
        n,
        t_s,
    );
    let (ra, rb) = (rms(&a), rms(&b));
    assert!(ra > 1e-4, "the run must deflect the beam: tip RMS {ra}");
    assert!((ra - rb).abs() / rb < 1e-6, "tip RMS {ra} vs {rb}");
    // stronger: the whole series agrees
    let d: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x - y).collect();
    assert!(rms(&d) / rb < 1e-5, "series difference {:e}", rms(&d) / rb);
}

/// The full FE model (cart + every beam dof, physical damping equal to the modal damping),
/// integrated directly by RK4 at a step far below the highest mode's period.
struct FullFe {
    p: PhysicalParams,
    minv: DMatrix<f64>,
    k: DMatrix<f64>,
    c: DMatrix<f64>,
    nf: usize,
}

impl FullFe {
    fn new(model: &FeModel) -> Self {
        let p = model.params().clone();
        let m = model.mass_matrix();
        let nf = m.nrows();
        let b = model.coupling();
        let mut mc = DMatrix::<f64>::zeros(nf + 1, nf + 1);
        mc[(0, 0)] = p.cart_mass + model.beam_and_tip_mass();
        for i in 0..nf {
            mc[(0, i + 1)] = b[i];
            mc[(i + 1, 0)] = b[i];
            for j in 0..nf {
                mc[(i + 1, j + 1)] = m[(i, j)];
            }
        }
        let phi = model.shapes();
        let z = DMatrix::from_diagonal(&DVector::from_iterator(
            nf,
            model.omegas().iter().map(|w| 2.0 * p.beam_damping * w),
        ));
        let mp = m * phi;
        let c = &mp * z * mp.transpose();
        Self {
            minv: mc.try_inverse().unwrap(),
            k: model.stiffness_matrix().clone(),
            c,
            nf,
            p,
        }
    }

    /// State `[x, w.., x', w'.., F, F']`.
    fn rhs(&self, s: &DVector<f64>, u: f64) -> DVector<f64> {
        let nf = self.nf;
        let n1 = nf + 1;
        let mut out = DVector::zeros(s.len());
        out.rows_mut(0, n1).copy_from(&s.rows(n1, n1));
        let (x, xd, f, fd) = (s[0], s[n1], s[2 * n1], s[2 * n1 + 1]);
        let mut force = DVector::zeros(n1);
        force[0] = f - self.p.foundation_force(x, xd) + self.p.disturbance(xd);
        let el = -(&self.k * s.rows(1, nf)) - &self.c * s.rows(n1 + 1, nf);
        force.rows_mut(1, nf).copy_from(&el);
        out.rows_mut(n1, n1).copy_from(&(&self.minv * force));
        let wa = self.p.act_omega;
        out[2 * n1] = fd;
        out[2 * n1 + 1] = wa * wa * (u - f) - 2.0 * self.p.act_zeta * wa * fd;
        out
    }
}

/// Largest tip difference over peak tip deflection between the modal plant with every mode
/// (stepped at `T / substeps`) and the full FE model (RK4 at `omega_max h = 0.3`), 0.2 s of a
/// harmonic plus step command.
fn modal_vs_full(p: &PhysicalParams, substeps: usize) -> f64 {
    let model = FeModel::build(p, &opts(8, 0)).unwrap();
    let full = FullFe::new(&model);
    let t_s = 1e-3;
    let mut plant = FePlant::from_model(&model, model.dofs(), t_s, substeps).unwrap();
    plant.reset(&InitialConditions::default());
    let w_max = model.omegas().last().unwrap();
    let sub = ((w_max * t_s) / 0.3).ceil() as usize;
    let h = t_s / sub as f64;
    let nf = model.dofs();
    let mut s = DVector::<f64>::zeros(2 * (nf + 1) + 2);
    let (mut worst, mut peak): (f64, f64) = (0.0, 0.0);
    for k in 0..200 {
        let t = k as f64 * t_s;
        let u = 300.0 * (2.0 * PI * 12.0 * t).sin() + if t > 0.05 { 200.0 } else { 0.0 };
        plant.advance(u, 0.0);
        for _ in 0..sub {
            let k1 = full.rhs(&s, u);
            let k2 = full.rhs(&(&s + &k1 * (0.5 * h)), u);
            let k3 = full.rhs(&(&s + &k2 * (0.5 * h)), u);
            let k4 = full.rhs(&(&s + &k3 * h), u);
            s += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        let tip_full = s[nf - 1];
        let o = plant.outputs();
        worst = worst.max((o.tip_deflection() - tip_full).abs());
        peak = peak.max(tip_full.abs());
        assert!(
            (o.x - s[0]).abs() < 1e-9 + 1e-5 * s[0].abs(),
            "cart {} vs {}",
            o.x,
            s[0]
        );
    }
    assert!(peak > 1e-4, "the run must deflect the beam: {peak}");
    worst / peak
}

#[test]
fn modal_model_with_all_modes_equals_the_full_fe_model() {
    // linear base forces: the modal transition is exact, only RK4's error remains
    let mut lin = paper().plant;
    lin.k3 = 0.0;
    lin.c2 = 0.0;
    lin.c3 = 0.0;
    lin.d3 = 0.0;
    let e = modal_vs_full(&lin, 10);
    assert!(e < 1e-8, "linear base forces: modal vs full {e:e}");
    // the paper's nonlinear base forces: the difference is the second-order hold of the
    // nonlinear force over a substep, and shrinks as such
    let p = paper().plant;
    let (e10, e20) = (modal_vs_full(&p, 10), modal_vs_full(&p, 20));
    assert!(e10 < 1e-5, "nonlinear: modal vs full {e10:e}");
    let order = (e10 / e20).log2();
    assert!(
        (1.7..2.3).contains(&order),
        "{e10:e} -> {e20:e}: order {order}"
    );
}

#[test]
fn actuator_matches_the_rigid_plant_and_respects_the_hard_stop() {
    let exp = paper();
    let model = FeModel::build(&exp.plant, &exp.fe).unwrap();
    let mut fe = FePlant::from_model(&model, 5, 1e-3, 10).unwrap();
    let mut rigid = RigidPlant::new(exp.plant.clone(), 1e-3, 10);
    for k in 0..300 {
        let u = if k < 100 { 5000.0 } else { -800.0 };
        fe.advance(u, 0.0);
        rigid.advance(u, 0.0);
        let (a, b) = (fe.outputs(), rigid.outputs());
        assert_eq!(a.u_applied, 3000.0f64.min(u.abs()) * u.signum());
        assert!((a.f - b.f).abs() < 1e-6 * 3000.0, "F {} vs {}", a.f, b.f);
    }
    let mut p = exp.plant.clone();
    p.f_max = 1000.0;
    let model = FeModel::build(&p, &exp.fe).unwrap();
    let mut fe = FePlant::from_model(&model, 5, 1e-3, 10).unwrap();
    let mut hit = false;
    for _ in 0..100 {
        fe.advance(3000.0, 0.0);
        let o = fe.outputs();
        assert!(o.f.abs() <= 1000.0);
        hit |= o.f == 1000.0 && o.fd == 0.0;
    }
    assert!(hit, "the hard stop was never reached");
}

#[test]
fn reported_acceleration_is_the_derivative_of_the_velocity() {
    let exp = paper();
    let model = FeModel::build(&exp.plant, &exp.fe).unwrap();
    // sampled at 1e-5 s, far below the 1.6 kHz period of mode 5, so the trapezoid is accurate
    let mut plant = FePlant::from_model(&model, 5, 1e-5, 1).unwrap();
    for k in 0..5000 {
        let before = plant.outputs();
        plant.advance(200.0 * (k as f64 * 1e-4).sin() + 100.0, 2.0);
        let after = plant.outputs();
        let fd = (after.xd - before.xd) / 1e-5;
        let mid = 0.5 * (after.xdd + before.xdd);
        if k > 10 {
            assert!(
                (fd - mid).abs() < 1e-3 * mid.abs().max(1.0),
                "{fd} vs {mid}"
            );
        }
    }
}

#[test]
fn mode_count_is_the_first_converged_one() {
    let exp = paper();
    let model = FeModel::build(&exp.plant, &exp.fe).unwrap();
    let c = choose_modes(&model, 1e-4, exp.sim.sample_period, exp.sim.substeps).unwrap();
    let row = |m: usize| c.table.iter().find(|r| r.modes == m).unwrap();
    assert!(row(c.chosen + 1).rel_change < 1e-4);
    assert!(row(c.chosen).rel_change >= 1e-4);
    assert_eq!(c.chosen, 5, "{:#?}", c.table);
    // a looser tolerance keeps fewer modes
    let loose = choose_modes(&model, 1e-2, 1e-3, 10).unwrap();
    assert!(loose.chosen < c.chosen);
}

#[test]
fn gauge_estimate_validates_on_an_independent_run() {
    let exp = paper();
    let model = FeModel::build(&exp.plant, &exp.fe).unwrap();
    let cal = calibrate_gauges_with(&model, 5, 1e-3, 10, 7).unwrap();
    let v = cal.validation;
    assert!(v.r2 >= 0.999, "validation R^2 {}", v.r2);
    assert!(
        v.bias.abs() < 0.01 * v.rms_tip,
        "bias {} vs RMS tip {}",
        v.bias,
        v.rms_tip
    );
    assert!(v.rms_tip > 1e-4, "the validation run must deflect the beam");
    assert_eq!(cal.true_tip.len(), cal.estimated_tip.len());
    // static reading: a tip load's linear curvature gives the tip from two gauges exactly,
    // so the fitted gauge coefficients are close to the static ones
    assert!(cal.fit.r2 >= 0.999);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let exp = paper();
    let model = FeModel::build(&exp.plant, &exp.fe).unwrap();
    assert!(matches!(
        FePlant::from_model(&model, 0, 1e-3, 10),
        Err(FeError::ModeCount {
            requested: 0,
            available: 200
        })
    ));
    assert!(matches!(
        FePlant::from_model(&model, 201, 1e-3, 10),
        Err(FeError::ModeCount { .. })
    ));
    assert!(matches!(
        FePlant::from_model(&model, 5, -1e-3, 10),
        Err(FeError::Invalid { .. })
    ));
    assert!(FePlant::from_model(&model, 5, 1e-3, 0).is_err());
    let mut p = exp.plant.clone();
    p.youngs_modulus = -1.0;
    let e = FeModel::build(&p, &exp.fe).unwrap_err();
    assert!(e.to_string().contains("youngs_modulus"), "{e}");
    p.youngs_modulus = f64::NAN;
    assert!(FeModel::build(&p, &exp.fe).is_err());
    assert!(FeModel::build(&exp.plant, &opts(0, 0)).is_err());
    let mut o = opts(100, 0);
    o.gauge_elements = [0, 70];
    assert!(FeModel::build(&exp.plant, &o).is_err());
    assert!(choose_modes(&model, 0.0, 1e-3, 10).is_err());
}

#[test]
fn plant_and_model_can_be_shared_with_rayon() {
    fn send<T: Send>() {}
    fn send_sync<T: Send + Sync>() {}
    send::<FePlant>();
    send_sync::<FeModel>();
}

/// Largest difference (scaled per signal) between `advance` and `advance_substepwise` over a
/// 3 s run that hits a 600 N force bound; also returns how many samples sat on the bound.
fn per_sample_vs_substeps(modes: usize, substeps: usize) -> (f64, usize) {
    let mut p = paper().plant;
    p.f_max = 600.0;
    let model = FeModel::build(&p, &paper().fe).unwrap();
    let mut a = FePlant::from_model(&model, modes, 1e-3, substeps).unwrap();
    let mut b = a.clone();
    let ic = InitialConditions {
        x0: 0.3,
        v0: -0.5,
        w0: 1e-3,
    };
    a.reset(&ic);
    b.reset(&ic);
    let (mut worst, mut clamped) = (0.0f64, 0usize);
    for k in 0..3000 {
        let t = k as f64 * 1e-3;
        let o = a.outputs();
        let u = 400.0 * (0.7 * (4.398 * t).sin() - o.x) - 120.0 * o.xd
            + if k % 700 < 40 { 900.0 } else { 0.0 };
        let f_ext = if k % 500 < 5 { 1.0 } else { 0.0 };
        a.advance(u, f_ext);
        b.advance_substepwise(u, f_ext);
        let (oa, ob) = (a.outputs(), b.outputs());
        clamped += (ob.f.abs() == p.f_max) as usize;
        for (x, y, scale) in [
            (oa.x, ob.x, 1.0),
            (oa.xd, ob.xd, 1.0),
            (oa.tip_deflection(), ob.tip_deflection(), 1e-3),
            (oa.f, ob.f, 600.0),
            (oa.xdd, ob.xdd, 100.0),
        ] {
            worst = worst.max((x - y).abs() / scale);
        }
    }
    (worst, clamped)
}

#[test]
fn per_sample_form_equals_the_substep_path() {
    // `advance` composes the substeps over a sample; `advance_substepwise` steps them one by
    // one. Same scheme: equal to round-off, hard stop included (the fast path must fall back),
    // for the padded sizes and the generic ones (2 x 40 node rows, 20 modes)
    for (modes, substeps) in [(5, 10), (5, 1), (3, 7), (5, 40), (20, 10)] {
        let (worst, clamped) = per_sample_vs_substeps(modes, substeps);
        assert!(clamped > 0, "the hard stop must engage in this run");
        assert!(
            worst < 1e-9,
            "{modes} modes, {substeps} substeps: {worst:e}"
        );
    }
}

#[test]
fn deflection_along_the_span_ends_at_the_tip_and_starts_at_the_clamp() {
    let exp = paper();
    let model = FeModel::build(&exp.plant, &exp.fe).unwrap();
    let mut plant = FePlant::from_model(&model, 5, 1e-3, 10).unwrap();
    for k in 0..137 {
        plant.advance(if k < 20 { 1500.0 } else { -300.0 }, 0.0);
    }
    let mut w = [0.0; 3];
    plant.deflection_at(&[0.0, 0.5, exp.plant.length], &mut w);
    let tip = plant.outputs().tip_deflection();
    assert!(tip.abs() > 1e-4, "the beam must be deflected: {tip}");
    assert_eq!(w[0], 0.0);
    assert!(
        (w[2] - tip).abs() < 1e-15 + 1e-12 * tip.abs(),
        "{} vs {tip}",
        w[2]
    );
    // mid-span between clamp and tip, on the same side as the tip for a first-mode-dominated shape
    assert!(w[1] * tip > 0.0 && w[1].abs() < tip.abs());
}

#[test]
fn lowest_modes_by_subspace_iteration_equal_the_dense_solution() {
    let exp = paper();
    let full = FeModel::build(&exp.plant, &exp.fe).unwrap();
    let low = FeModel::build_lowest(&exp.plant, &exp.fe, 8).unwrap();
    assert_eq!(low.modes_available(), 8);
    for i in 0..8 {
        let (a, b) = (full.omegas()[i], low.omegas()[i]);
        // the dense solver's round-off on the lowest eigenvalues is ~4e-8 (its matrix spans
        // omega_1^2 .. omega_200^2, 10 decades); inverse iteration resolves them better
        assert!((a - b).abs() < 1e-7 * a, "mode {}: {a} vs {b}", i + 1);
        let (pa, pb) = (full.participation()[i], low.participation()[i]);
        assert!(
            (pa - pb).abs() < 1e-8 * pa.abs(),
            "G_{}: {pa} vs {pb}",
            i + 1
        );
        let d = (full.shapes().column(i) - low.shapes().column(i)).amax();
        assert!(
            d < 1e-7 * full.shapes().column(i).amax(),
            "shape {}: {d:e}",
            i + 1
        );
    }
    // and the plants built from them agree
    let mut a = FePlant::from_model(&full, 5, 1e-3, 10).unwrap();
    let mut b = FePlant::from_model(&low, 5, 1e-3, 10).unwrap();
    let ta = forced_tip(&mut a, 2000, 1e-3);
    let tb = forced_tip(&mut b, 2000, 1e-3);
    let d: Vec<f64> = ta.iter().zip(&tb).map(|(x, y)| x - y).collect();
    // the dense model's 4e-8 frequency error, accumulated as phase over 2 s
    assert!(rms(&d) < 1e-5 * rms(&ta), "{:e}", rms(&d) / rms(&ta));
    let exact = exact_frequencies_hz(&exp.plant, 3);
    for (f, e) in low.frequencies_hz().iter().zip(&exact) {
        // consistent-mass FE frequencies bound the exact ones from above (Rayleigh-Ritz); the
        // discretization error at 100 elements is ~2e-8 by mode 3, round-off ~2e-9
        let rel = (f - e) / e;
        assert!(
            (-1e-8..1e-7).contains(&rel),
            "subspace {f} vs exact {e}: {rel:e}"
        );
    }
    // every count works (a regression: 3 modes once lost rank in the Ritz projection)
    for count in 1..=20 {
        let m = FeModel::build_lowest(&exp.plant, &exp.fe, count)
            .unwrap_or_else(|e| panic!("{count}: {e}"));
        for i in 0..count {
            let (a, b) = (full.omegas()[i], m.omegas()[i]);
            assert!(
                (a - b).abs() < 1e-7 * a,
                "{count} modes, mode {}: {a} vs {b}",
                i + 1
            );
        }
    }
    assert!(FeModel::build_lowest(&exp.plant, &exp.fe, 0).is_err());
    assert!(FePlant::from_model(&low, 9, 1e-3, 10).is_err());
}

#[test]
fn plant_from_the_experiment_keeps_the_converged_count() {
    let exp = paper();
    let plant = FePlant::new(exp.plant.clone(), &exp.fe, 1e-3, 10).unwrap();
    assert_eq!(plant.modes(), 5);
    assert!((plant.step() - 1e-4).abs() < 1e-18);
    let mut fixed = exp.fe.clone();
    fixed.modes = 3;
    assert_eq!(
        FePlant::new(exp.plant.clone(), &fixed, 1e-3, 10)
            .unwrap()
            .modes(),
        3
    );
    fixed.modes = 201;
    assert!(matches!(
        FePlant::new(exp.plant, &fixed, 1e-3, 10),
        Err(FeError::ModeCount { requested: 201, .. })
    ));
}

#[test]
fn perturbed_plants_build_and_match_their_exact_frequencies() {
    // the Monte Carlo path: +/-10 % on the masses, E and damping (SPEC section 6)
    use rand::{Rng, SeedableRng};
    let exp = paper();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    for _ in 0..20 {
        let mut p = exp.plant.clone();
        for name in [
            "cart_mass",
            "beam_mass",
            "tip_mass",
            "youngs_modulus",
            "beam_damping",
        ] {
            *p.get_mut(name).unwrap() *= rng.random_range(0.9..1.1);
        }
        let model = FeModel::build_lowest(&p, &exp.fe, 8).unwrap();
        let exact = exact_frequencies_hz(&p, 3);
        for (f, e) in model.frequencies_hz().iter().zip(&exact) {
            assert!((f - e).abs() < 1e-6 * e, "{f} vs {e} for {p:?}");
        }
        let mut plant = FePlant::from_model(&model, 5, 1e-3, 10).unwrap();
        let tip = forced_tip(&mut plant, 500, 1e-3);
        assert!(tip.iter().all(|w| w.is_finite()));
    }
}
