//! One 10 s closed-loop run of paper.toml (MMI controller, harmonic reference, recording
//! included) on each plant, and one Monte Carlo run of `mmi check` (draw, FE build of the
//! kept modes, plain and pulsed simulation, metrics).
use criterion::{criterion_group, criterion_main, Criterion};
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::montecarlo::runner::Batch;
use mmi_workbench::sim::run::RunContext;
use mmi_workbench::sim::simulate;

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
