//! The Monte Carlo path of `mmi check` on paper.toml with the FE plant: one run (draw, FE build
//! of the kept modes, plain and pulsed simulation, metrics, decay test, the paper's per-run
//! criteria, pooling into the Theorem 1 accumulators), and a batch of 40 runs on 1 and on 2
//! threads (the speedup of the second core; `benches/scale.sh` measures the whole command), and
//! the fixed cost of the command: the pilot and Theorem 2.
use criterion::{criterion_group, criterion_main, Criterion};
use mmi_workbench::cli::{ControllerKind, PlantKind};
use mmi_workbench::config::{Experiment, ReferenceKind};
use mmi_workbench::montecarlo::check::{pilot, theorem2, CheckSpec};
use mmi_workbench::montecarlo::runner::Batch;
use mmi_workbench::sim::run::RunContext;
use mmi_workbench::stability::theorem1::Pooled;
use rayon::prelude::*;

const BATCH: usize = 40;

fn montecarlo(c: &mut Criterion) {
    let exp = Experiment::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/experiments/paper.toml"
    )))
    .expect("experiments/paper.toml");
    let ctx = RunContext::new(&exp, false).expect("context");
    let spec = CheckSpec {
        plant: PlantKind::Fe,
        reference: ReferenceKind::Harmonic,
        controller: ControllerKind::Mmi,
        runs: 10_000,
    };
    let limits = pilot(&ctx, &spec).expect("pilot");
    let reference = exp.reference(spec.reference).expect("reference");
    let batch = Batch::new(&ctx, spec.plant, spec.controller, reference, spec.runs);
    let ck = &exp.check;
    let empty = Pooled::new(limits).expect("accumulators");
    // one run as `run_part` does it: simulate and reduce, then pool the plain run's samples
    let one = |i: usize, pool: &mut Pooled| -> bool {
        let o = batch.run(i).expect("run");
        pool.add_trace(
            &o.plain,
            ck.window,
            &o.reference,
            ck.ground_truth.settle_max_s,
            exp.metrics.t_start,
        )
        .expect("pooling");
        o.record.theorem1
    };
    let mut i = 0;
    let mut pool = empty.clone();
    c.bench_function("montecarlo_run_fe", |b| {
        b.iter(|| {
            i += 1;
            one(i % spec.runs, &mut pool)
        })
    });
    let mut g = c.benchmark_group("montecarlo_batch_fe");
    g.sample_size(10);
    for threads in [1, 2] {
        let tp = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        g.bench_function(format!("{BATCH}_runs_{threads}_threads"), |b| {
            b.iter(|| {
                tp.install(|| {
                    (0..BATCH)
                        .into_par_iter()
                        .fold(
                            || (empty.clone(), 0usize),
                            |(mut p, n), i| {
                                let pass = one(i, &mut p);
                                (p, n + pass as usize)
                            },
                        )
                        .map(|(_, n)| n)
                        .sum::<usize>()
                })
            })
        });
    }
    g.finish();
    // the fixed cost of `mmi check`: the pilot (the nominal run and 16 plain runs) and
    // Theorem 2 (levels A and B over the box, level-B margins, 20 draws), on the threads rayon
    // has (RAYON_NUM_THREADS)
    let mut g = c.benchmark_group("montecarlo_fixed_fe");
    g.sample_size(10);
    g.bench_function("pilot", |b| b.iter(|| pilot(&ctx, &spec).expect("pilot")));
    g.bench_function("theorem2", |b| {
        b.iter(|| theorem2(&ctx, &spec).expect("Theorem 2").pass)
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = montecarlo
}
criterion_main!(benches);
