//! KDE of 10^7 samples, bandwidth included: 1-D on 512 points (Scott and ISJ) and 2-D on
//! 256 x 256 (Scott, full H), plus the 2-D binning alone (moments included). Targets on the 2-core machine: 1-D under
//! 0.2 s, 2-D under 0.35 s.
use criterion::{criterion_group, criterion_main, Criterion};
use mmi_workbench::stats::kde1::GridSpec1;
use mmi_workbench::stats::kde2::GridSpec2;
use mmi_workbench::stats::{
    kde1, kde2, Accumulator2, BandwidthRule, Grid1, Grid2, Kde1Options, Kde2Options,
};
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use std::hint::black_box;
use std::time::Duration;

const N: usize = 10_000_000;

fn data() -> (Vec<f64>, Vec<f64>) {
    let mut r = rand_pcg::Pcg64::seed_from_u64(42);
    let mut xs = Vec::with_capacity(N);
    let mut ys = Vec::with_capacity(N);
    for _ in 0..N {
        let a: f64 = r.sample(StandardNormal);
        let b: f64 = r.sample(StandardNormal);
        // Bimodal in x, correlated with y.
        let x = if r.random::<f64>() < 0.6 {
            -2.0 + 0.5 * a
        } else {
            1.5 + a
        };
        xs.push(x);
        ys.push(0.8 * x + 0.6 * b);
    }
    (xs, ys)
}

fn bench(c: &mut Criterion) {
    let (xs, ys) = data();
    let mut g = c.benchmark_group("kde_1e7");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    for rule in [BandwidthRule::Scott, BandwidthRule::Isj] {
        let opts = Kde1Options {
            rule,
            ..Default::default()
        };
        g.bench_function(format!("1d_512_{rule:?}").to_lowercase(), |b| {
            b.iter(|| kde1(black_box(&xs), None, &opts, &GridSpec1::default()).unwrap())
        });
    }
    g.bench_function("2d_256x256_scott", |b| {
        b.iter(|| {
            kde2(
                black_box(&xs),
                black_box(&ys),
                None,
                &Kde2Options::default(),
                &GridSpec2::default(),
            )
            .unwrap()
        })
    });
    // The size of the internal grid the 256 x 256 estimate bins onto (2 times finer).
    let grid = Grid2::new(
        Grid1::new(-5.0, 6.0, 511).unwrap(),
        Grid1::new(-5.0, 6.0, 511).unwrap(),
    );
    g.bench_function("2d_binning_only_511x511", |b| {
        b.iter(|| {
            let mut a = Accumulator2::new(grid);
            a.par_extend(black_box(&xs), black_box(&ys), None).unwrap();
            a
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
