//! One 10 s closed-loop run of paper.toml (MMI controller, harmonic reference, recording
//! included) on each plant, and one Monte Carlo run of `mmi check` (draw, FE build of the
//! kept modes, plain and pulsed simulation, metrics).
use criterion::{criterion_group, criterion_main, Criterion};
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::montecarlo::runner::Batch;
use mmi_workbench::sim::run::RunContext;
use mmi_workbench::sim::{simulate, simulate_pair, Pulse};

fn closed_loop(c: &mut Criterion) {
    let exp = Experiment::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/experiments/paper.toml"
    )))
    .expect("experiments/paper.toml");
    let ctx = RunContext::new(&exp, false).expect("context");
    let mut setup = ctx.setup(exp.reference(ReferenceKind::Harmonic).unwrap(), vec![], 1);
    setup.stations.clear();
    for plant in [PlantKind::Rigid, PlantKind::Fe] {
        let mut p = ctx.plant(plant, &exp.plant).unwrap();
        let mut ctl = ctx.controller(ControllerKind::Mmi);
        c.bench_function(&format!("closed_loop_{}_10s", plant.as_str()), |b| {
            b.iter(|| {
                p.reset(&exp.sim.initial);
                simulate(p.as_mut(), ctl.as_mut(), &setup).samples.len()
            })
        });
    }
    // The rigid run at 10 RK4 substeps per sample (paper.toml has 2): the setting of issue 17's
    // comparison "for the same work" against the numba reference at 10 substeps
    // (`python3 benches/python/rigid_mmi_numba.py 10 50`).
    let mut exp10 = exp.clone();
    exp10.sim.rigid_substeps = Some(10);
    let ctx10 = RunContext::new(&exp10, false).expect("context");
    let mut p = ctx10.plant(PlantKind::Rigid, &exp10.plant).unwrap();
    let mut ctl = ctx10.controller(ControllerKind::Mmi);
    c.bench_function("closed_loop_rigid_10s_10substeps", |b| {
        b.iter(|| {
            p.reset(&exp.sim.initial);
            simulate(p.as_mut(), ctl.as_mut(), &setup).samples.len()
        })
    });
    // The rigid run and a copy of it with a cart pulse at t = 1 s, stepped side by side in one
    // thread (`simulate_pair`: the two loops' chains of RK4 stages and divisions overlap). Its
    // time against twice `closed_loop_rigid_10s` says how much of one run is waiting on its
    // serial chain rather than executing.
    let mut p = ctx.plant(PlantKind::Rigid, &exp.plant).unwrap();
    let mut ctl = ctx.controller(ControllerKind::Mmi);
    let pulses = [Pulse {
        t: 1.0,
        duration: 0.005,
        force: 50.0,
    }];
    let init = exp.sim.initial;
    c.bench_function("closed_loop_rigid_10s_pair", |b| {
        b.iter(|| {
            p.reset(&init);
            let (a, b) = simulate_pair(p.as_mut(), ctl.as_mut(), &setup, &pulses, &|p| {
                p.reset(&init)
            });
            a.samples.len() + b.samples.len()
        })
    });
    let batch = Batch::new(
        &ctx,
        PlantKind::Fe,
        ControllerKind::Mmi,
        setup.reference.clone(),
        1000,
    );
    let mut i = 0;
    c.bench_function("check_run_fe_plain_and_pulsed", |b| {
        b.iter(|| {
            i += 1;
            batch.run(i % 1000).unwrap().record.theorem1
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = closed_loop
}
criterion_main!(benches);
