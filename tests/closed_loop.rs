//! The closed loop on paper.toml, nominal plants, against the core issue's bounds: the FE plant
//! adds the modes the design ignores.
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::ReferenceKind;
use mmi_workbench::sim::metrics::Metrics;
use mmi_workbench::sim::run::RunContext;
use mmi_workbench::sim::Trace;
use std::sync::OnceLock;

fn ctx() -> &'static RunContext {
    static CTX: OnceLock<RunContext> = OnceLock::new();
    CTX.get_or_init(|| {
        let exp = crate::util::paper();
        RunContext::new(&exp, false).unwrap()
    })
}

fn run(plant: PlantKind, controller: ControllerKind, kind: ReferenceKind) -> (Trace, Metrics) {
    let c = ctx();
    let setup = c.setup(c.exp.reference(kind).unwrap(), vec![], 1);
    c.run(plant, controller, &c.exp.plant, &setup).unwrap()
}

#[test]
fn fe_harmonic_tracks_within_a_millimetre() {
    let (tr, m) = run(PlantKind::Fe, ControllerKind::Mmi, ReferenceKind::Harmonic);
    assert!(!tr.stop.diverged());
    let rms = m.tip_rms_error_m.unwrap();
    assert!(rms <= 1e-3, "harmonic tip RMS error after 2 s: {rms} m");
    let resid = m.residual_vibration_m.unwrap();
    assert!(resid <= 2e-4, "residual vibration {resid}");
    let sat = m.saturated_fraction.unwrap();
    assert!(sat <= 0.01, "saturated fraction {sat}");
    let umax = m.peak_command_n.unwrap();
    assert!(umax <= ctx().exp.plant.u_max);
}

#[test]
fn fe_rectangle_settles_fast_without_overshoot() {
    let (tr, m) = run(
        PlantKind::Fe,
        ControllerKind::Mmi,
        ReferenceKind::Rectangular,
    );
    assert!(!tr.stop.diverged());
    assert!(
        m.jumps_evaluated >= 13,
        "{} jumps evaluated",
        m.jumps_evaluated
    );
    assert_eq!(m.jumps_unsettled, 0);
    let st = m.settling_time_s.unwrap();
    assert!(st <= 0.6, "settling time {st} s");
    let ov = m.overshoot_fraction.unwrap();
    assert!(ov <= 0.02, "overshoot {ov}");
    let resid = m.residual_vibration_m.unwrap();
    assert!(resid <= 2e-4, "residual vibration {resid} m");
    let sat = m.saturated_fraction.unwrap();
    assert!(sat <= 0.01, "saturated fraction {sat}");
    // the command never beyond its bound
    let u_max = ctx().exp.plant.u_max;
    assert!(tr.samples.iter().all(|s| s.u.abs() <= u_max));
}

#[test]
fn mmi_residual_vibration_at_least_five_times_below_pd() {
    for kind in [ReferenceKind::Harmonic, ReferenceKind::Rectangular] {
        let (_, mmi) = run(PlantKind::Fe, ControllerKind::Mmi, kind);
        let (_, pd) = run(PlantKind::Fe, ControllerKind::Pd, kind);
        let (a, b) = (
            mmi.residual_vibration_m.unwrap(),
            pd.residual_vibration_m.unwrap(),
        );
        assert!(5.0 * a <= b, "{kind:?}: MMI residual {a} vs PD {b}");
    }
}

#[test]
fn halving_the_plant_step_changes_the_tip_rms_by_less_than_1e_6() {
    // the convergence of the fixed-step integration, on the FE closed loop
    let c = ctx();
    let mut fine = c.clone();
    fine.exp.sim.substeps *= 2;
    let rms = |cx: &RunContext| {
        let setup = cx.setup(
            cx.exp.reference(ReferenceKind::Harmonic).unwrap(),
            vec![],
            1,
        );
        let (tr, _) = cx
            .run(PlantKind::Fe, ControllerKind::Mmi, &cx.exp.plant, &setup)
            .unwrap();
        let v: Vec<f64> = tr.samples.iter().map(|s| s.w).collect();
        (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
    };
    let (a, b) = (rms(c), rms(&fine));
    assert!(
        ((a - b) / a).abs() < 1e-6,
        "tip RMS {a} vs {b} with dt halved"
    );
    let (ra, rb) = {
        let mut rf = c.clone();
        rf.exp.sim.rigid_substeps =
            Some(2 * c.exp.sim.rigid_substeps.unwrap_or(c.exp.sim.substeps));
        let r = |cx: &RunContext| {
            let setup = cx.setup(
                cx.exp.reference(ReferenceKind::Harmonic).unwrap(),
                vec![],
                1,
            );
            let (tr, _) = cx
                .run(PlantKind::Rigid, ControllerKind::Mmi, &cx.exp.plant, &setup)
                .unwrap();
            let v: Vec<f64> = tr.samples.iter().map(|s| s.w).collect();
            (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
        };
        (r(c), r(&rf))
    };
    assert!(
        ((ra - rb) / ra).abs() < 1e-6,
        "rigid tip RMS {ra} vs {rb} with dt halved"
    );
}

#[test]
fn an_absurd_gain_diverges_with_the_diverged_stop_reason() {
    let mut c = ctx().clone();
    // a base sliding slope of 1e9 with the saturations lifted: the loop gain explodes
    c.exp.controller.mmi.base.slope = 1e9;
    c.exp.plant.u_max = 1e9;
    c.exp.plant.f_max = 1e9;
    let setup = c.setup(c.exp.reference(ReferenceKind::Harmonic).unwrap(), vec![], 1);
    let (tr, m) = c
        .run(PlantKind::Rigid, ControllerKind::Mmi, &c.exp.plant, &setup)
        .unwrap();
    assert!(tr.stop.diverged(), "stop {:?}", tr.stop);
    assert_eq!(m.stop, "diverged");
    assert!(m.diverged_at_s.is_some());
    assert!(tr.stop.to_string().contains("diverged at t ="));
}

#[test]
fn sensor_noise_and_quantization_reach_the_controller_and_the_loop_still_tracks() {
    let mut c = ctx().clone();
    c.exp.sensors.quantization.w = 1e-5;
    c.exp.sensors.noise.x = 1e-6;
    let setup = c.setup(c.exp.reference(ReferenceKind::Harmonic).unwrap(), vec![], 7);
    let (tr, m) = c
        .run(PlantKind::Fe, ControllerKind::Mmi, &c.exp.plant, &setup)
        .unwrap();
    // every fed-back tip deflection is on the quantization grid
    for s in &tr.samples {
        let q = s.w_meas / 1e-5;
        assert!(
            (q - q.round()).abs() < 1e-6,
            "w_meas {} not quantized",
            s.w_meas
        );
    }
    assert!(
        tr.samples.iter().any(|s| s.w_meas != s.w),
        "quantization had no effect"
    );
    assert!(
        m.tip_rms_error_m.unwrap() <= 1e-3,
        "rms {:?}",
        m.tip_rms_error_m
    );
    // the same noise seed gives the same run; another seed another one
    let (tr2, _) = c
        .run(PlantKind::Fe, ControllerKind::Mmi, &c.exp.plant, &setup)
        .unwrap();
    assert_eq!(tr.samples.last().unwrap().y, tr2.samples.last().unwrap().y);
    let other = c.setup(c.exp.reference(ReferenceKind::Harmonic).unwrap(), vec![], 8);
    let (tr3, _) = c
        .run(PlantKind::Fe, ControllerKind::Mmi, &c.exp.plant, &other)
        .unwrap();
    assert_ne!(tr.samples.last().unwrap().y, tr3.samples.last().unwrap().y);
}
