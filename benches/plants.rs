//! One 10 s open-loop run (10000 samples of a harmonic command, paper.toml's `T` and
//! substeps) on the rigid plant and on the FE plant; the Monte Carlo scale rests on these.
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use mmi_workbench::config::Experiment;
use mmi_workbench::plant::fe::{FeModel, FePlant};
use mmi_workbench::plant::rigid::RigidPlant;
use mmi_workbench::plant::Plant;

fn run(plant: &mut impl Plant, n: usize, t_s: f64) -> f64 {
    plant.reset(&Default::default());
    let mut acc = 0.0;
    for k in 0..n {
        let t = k as f64 * t_s;
        plant.advance(black_box(300.0 * (4.398 * t).sin()), 0.0);
        acc += plant.outputs().tip_deflection();
    }
    acc
}

fn plants(c: &mut Criterion) {
    let exp = Experiment::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/experiments/paper.toml"
    )))
    .expect("experiments/paper.toml");
    let (t_s, sub) = (exp.sim.sample_period, exp.sim.substeps);
    let n = (10.0 / t_s).round() as usize;
    let mut rigid = RigidPlant::new(
        exp.plant.clone(),
        t_s,
        exp.sim.rigid_substeps.unwrap_or(sub),
    );
    c.bench_function("rigid_10s", |b| b.iter(|| run(&mut rigid, n, t_s)));
    let model = FeModel::build(&exp.plant, &exp.fe).expect("FE model");
    let mut fe = FePlant::new(exp.plant.clone(), &exp.fe, t_s, sub).expect("FE plant");
    let modes = fe.modes();
    c.bench_function(&format!("fe_10s_{modes}_modes"), |b| {
        b.iter(|| run(&mut fe, n, t_s))
    });
    c.bench_function("fe_model_build_100_elements", |b| {
        b.iter(|| FeModel::build(black_box(&exp.plant), &exp.fe).expect("FE model"))
    });
    c.bench_function("fe_model_build_lowest_8_of_200", |b| {
        b.iter(|| FeModel::build_lowest(black_box(&exp.plant), &exp.fe, 8).expect("FE model"))
    });
    c.bench_function(&format!("fe_plant_from_model_{modes}_modes"), |b| {
        b.iter(|| FePlant::from_model(&model, modes, t_s, sub).expect("FE plant"))
    });
}

criterion_group!(benches, plants);
criterion_main!(benches);
