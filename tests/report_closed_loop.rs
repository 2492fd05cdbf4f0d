//! The metrics and the figures on a real closed loop: the rigid plant of `paper.toml` under a
//! test-local PD on the cart (this branch has no MMI controller), through `sim::simulate`.
//! Guards the wiring of `Trace`, `compute` and `write_run` with the types the simulation
//! really produces.
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::controller::{Controller, Measurement, Reference, Signals};
use mmi_workbench::plant::rigid::RigidPlant;
use mmi_workbench::plant::Plant;
use mmi_workbench::report::run::{write_run, RunReport};
use mmi_workbench::sim::metrics::compute;
use mmi_workbench::sim::{simulate, SimSetup, Trace};

/// Cart PD towards the prescribed tip position, saturated.
struct CartPd {
    kp: f64,
    kd: f64,
    u_max: f64,
    sig: Signals,
}

impl Controller for CartPd {
    fn name(&self) -> &'static str {
        "test-pd"
    }
    fn reset(&mut self) {
        self.sig = Signals::default();
    }
    fn step(&mut self, k: usize, m: &Measurement, r: &Reference) -> f64 {
        let _ = k;
        let y_d = r.value(m.t);
        let raw = self.kp * (y_d - m.x) - self.kd * m.xd;
        self.sig = Signals {
            y_f: y_d,
            x_d: y_d,
            f_d: raw,
            f_f: raw,
            u_raw: raw,
            ..Default::default()
        };
        raw.clamp(-self.u_max, self.u_max)
    }
    fn signals(&self) -> Signals {
        self.sig
    }
}

fn run(kind: ReferenceKind) -> (Experiment, Reference, Trace) {
    let exp = crate::util::paper();
    let reference = exp.reference(kind).unwrap();
    let mut plant = RigidPlant::new(exp.plant.clone(), exp.sim.sample_period, exp.sim.substeps);
    plant.reset(&exp.sim.initial);
    let mut pd = CartPd {
        kp: 1800.0,
        kd: 160.0,
        u_max: exp.plant.u_max,
        sig: Signals::default(),
    };
    let setup = SimSetup {
        sample_period: exp.sim.sample_period,
        n_samples: exp.n_samples(),
        reference: reference.clone(),
        sensors: exp.sensors,
        gauge_coeffs: None,
        stations: (0..=10)
            .map(|i| i as f64 * 0.1 * exp.plant.length)
            .collect(),
        pulses: vec![],
        divergence_bound: exp.sim.divergence_bound_m,
        noise_seed: 1,
    };
    let trace = simulate(&mut plant, &mut pd, &setup);
    (exp, reference, trace)
}

#[test]
fn closed_loop_metrics_and_figures() {
    let out = std::env::var_os("MMI_FIGURE_DIR").map(std::path::PathBuf::from);
    let tmp = tempfile::tempdir().unwrap();
    for kind in [ReferenceKind::Harmonic, ReferenceKind::Rectangular] {
        let (exp, reference, trace) = run(kind);
        assert_eq!(trace.stop.label(), "horizon");
        let f1 = exp.plant.rigid_omega() / (2.0 * std::f64::consts::PI);
        let m = compute(&trace, &reference, &exp.metrics, f1, exp.plant.u_max);
        let rms = m.tip_rms_error_m.unwrap();
        let max = m.tip_max_error_m.unwrap();
        assert!(rms > 0.0 && rms <= max, "{m:?}");
        // a cart PD leaves the tip mode to ring: some residual, but bounded by the deflection
        let resid = m.residual_vibration_m.unwrap();
        let w_max = trace.samples.iter().map(|s| s.w.abs()).fold(0.0, f64::max);
        assert!(resid > 0.0 && resid < w_max, "{resid} vs {w_max}");
        assert!(m.peak_command_n.unwrap() <= exp.plant.u_max);
        match kind {
            ReferenceKind::Rectangular => {
                assert_eq!(m.jumps_evaluated, 13);
                let ts = m.settling_time_s.expect("the PD settles every jump");
                assert!(ts > 0.05 && ts < 0.714, "{ts}");
                assert!(m.overshoot_fraction.unwrap() < 0.5);
            }
            _ => {
                assert_eq!(m.settling_time_s, None);
                assert_eq!(m.overshoot_fraction, None);
                assert_eq!(m.jumps_evaluated, 0);
            }
        }
        let dir = out
            .as_ref()
            .map_or_else(|| tmp.path().to_path_buf(), |d| d.to_path_buf())
            .join(format!("rigid-pd-{}", reference.name()));
        let files = write_run(
            &dir,
            &RunReport {
                trace: &trace,
                metrics: &m,
                u_max: exp.plant.u_max,
                fig2_lam: 1.0,
                title: format!("rigid plant, cart PD, {}", reference.name()),
                size: (1400, 1000),
                fig6_instants: None,
            },
        )
        .unwrap();
        // no gauge estimate without calibration: Figure 7 is skipped, the rest drawn
        assert_eq!(files.figures.len(), 3);
        assert_eq!(files.skipped.len(), 1);
    }
}
