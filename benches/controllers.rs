//! One control step of every controller (MMI, PD, ZV, ZVD, LQR, MPC) on paper.toml: the cost
//! per sample the Monte Carlo comparison pays ~10,000 times per simulation. Each controller runs a nominal closed loop on
//! the rigid plant, warmed up over 500 samples; the timed part is the `step` call only (the
//! plant advance between two steps is outside the timer). The loop restarts at the end of the
//! 10 s run, so the rectangular case averages over its jumps (constrained QPs) and holds.
//! Built with `--features osqp`, the MPC cases run a second time with OSQP as the QP solver
//! (`step_mpc_osqp_*`), side by side with the default Clarabel ones in the same run.
use criterion::{criterion_group, criterion_main, Criterion};
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::controller::mpc::{MpcController, MpcParams, QpSolver};
use mmi_workbench::controller::{Controller, Measurement, Reference};
use mmi_workbench::sim::run::RunContext;
use std::time::{Duration, Instant};

fn controllers(c: &mut Criterion) {
    let exp = Experiment::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/experiments/paper.toml"
    )))
    .expect("experiments/paper.toml");
    let ctx = RunContext::new(&exp, false).expect("context");
    let n = exp.n_samples();
    // the aggressive case of tests/mpc.rs: a 3 m rectangle, weights that keep the bounds active
    // on ~70 % of the samples (a QP solve almost every sample)
    let aggressive_p = MpcParams {
        q_tip: 1e8,
        q_tip_rate: 0.0,
        r_rate: 1e-6,
        ..exp.controller.mpc
    };
    let aggressive = MpcController::new(&aggressive_p, &exp.plant, exp.sim.sample_period).unwrap();
    let big = Reference::Rectangular {
        amplitude: 3.0,
        omega: exp.reference.omega,
    };
    let mut cases: Vec<(String, Box<dyn Controller>, Reference)> = Vec::new();
    for (reference, rname) in [
        (ReferenceKind::Harmonic, "harmonic"),
        (ReferenceKind::Rectangular, "rectangular"),
    ] {
        for kind in ControllerKind::ALL {
            cases.push((
                format!("step_{}_{rname}", kind.as_str()),
                ctx.controller(kind),
                exp.reference(reference).unwrap(),
            ));
        }
    }
    cases.push((
        "step_mpc_aggressive_3m_rectangle".to_string(),
        Box::new(aggressive),
        big.clone(),
    ));
    if QpSolver::Osqp.available() {
        let osqp = |p: &MpcParams| {
            let p = MpcParams {
                solver: QpSolver::Osqp,
                ..*p
            };
            MpcController::new(&p, &exp.plant, exp.sim.sample_period).unwrap()
        };
        for (reference, rname) in [
            (ReferenceKind::Harmonic, "harmonic"),
            (ReferenceKind::Rectangular, "rectangular"),
        ] {
            cases.push((
                format!("step_mpc_osqp_{rname}"),
                Box::new(osqp(&exp.controller.mpc)),
                exp.reference(reference).unwrap(),
            ));
        }
        cases.push((
            "step_mpc_osqp_aggressive_3m_rectangle".to_string(),
            Box::new(osqp(&aggressive_p)),
            big,
        ));
    }
    for (name, mut ctl, r) in cases {
        let mut plant = ctx.plant(PlantKind::Rigid, &exp.plant).unwrap();
        ctl.reset();
        let mut k = 0usize;
        let mut one = |timed: bool| -> Duration {
            if k == n {
                k = 0;
                plant.reset(&exp.sim.initial);
                ctl.reset();
            }
            let o = plant.outputs();
            let m = Measurement::exact(k as f64 * exp.sim.sample_period, &o);
            let t0 = timed.then(Instant::now);
            let u = ctl.step(k, &m, &r);
            let dt = t0.map_or(Duration::ZERO, |t0| t0.elapsed());
            plant.advance(std::hint::black_box(u), 0.0);
            k += 1;
            dt
        };
        for _ in 0..500 {
            one(false);
        }
        c.bench_function(&name, |b| {
            b.iter_custom(|iters| (0..iters).map(|_| one(true)).sum())
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = controllers
}
criterion_main!(benches);
