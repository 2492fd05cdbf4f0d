//! The statistics engine against what it must show: accuracy against the exact direct-sum
//! oracle, bandwidth rules against their formulas, ISJ against the AMISE-optimal bandwidth,
//! masses and highest-density regions against closed forms, and the properties (mass one,
//! non-negative, counts sum to n, exact merges) under proptest.
use mmi_workbench::stats::bandwidth::{scott_factor, silverman_factor};
use mmi_workbench::stats::exact::{density1, density2};
use mmi_workbench::stats::kde1::GridSpec1;
use mmi_workbench::stats::kde2::GridSpec2;
use mmi_workbench::stats::{
    kde1, kde2, Accumulator1, Accumulator2, BandwidthRule, Bounds, Grid1, Grid2, Histogram1, Kde1,
    Kde1Options, Kde2, Kde2Options, StatsError,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;
use std::f64::consts::PI;

fn rng(seed: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed)
}

fn normal(n: usize, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    (0..n).map(|_| r.sample::<f64, _>(StandardNormal)).collect()
}

/// Two-component normal mixture: `(weight, mean, sd)` each.
const BIMODAL: [(f64, f64, f64); 2] = [(0.6, -2.0, 0.5), (0.4, 1.5, 1.0)];

fn mixture(n: usize, seed: u64, comp: &[(f64, f64, f64)]) -> Vec<f64> {
    let mut r = rng(seed);
    (0..n)
        .map(|_| {
            let u: f64 = r.random();
            let z: f64 = r.sample(StandardNormal);
            let mut acc = 0.0;
            for &(w, m, s) in comp {
                acc += w;
                if u < acc {
                    return m + s * z;
                }
            }
            let (_, m, s) = comp[comp.len() - 1];
            m + s * z
        })
        .collect()
}

fn correlated(n: usize, seed: u64, sx: f64, sy: f64, rho: f64) -> (Vec<f64>, Vec<f64>) {
    let mut r = rng(seed);
    let mut xs = Vec::with_capacity(n);
    let mut ys = Vec::with_capacity(n);
    for _ in 0..n {
        let a: f64 = r.sample(StandardNormal);
        let b: f64 = r.sample(StandardNormal);
        xs.push(0.3 + sx * a);
        ys.push(-0.2 + sy * (rho * a + (1.0 - rho * rho).sqrt() * b));
    }
    (xs, ys)
}

/// Max error over the output grid, relative to the exact peak.
fn rel_err_1d(k: &Kde1, xs: &[f64], ws: Option<&[f64]>, bounds: Bounds) -> f64 {
    let pts = k.grid().points();
    let exact = density1(xs, ws, k.bandwidth().h, bounds, &pts);
    let got = k.values();
    let peak = exact.iter().cloned().fold(0.0, f64::max);
    got.iter()
        .zip(&exact)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / peak
}

#[test]
fn accuracy_1d_normal_n1e5() {
    let xs = normal(100_000, 1);
    for rule in [BandwidthRule::Scott, BandwidthRule::Isj] {
        let opts = Kde1Options {
            rule,
            ..Default::default()
        };
        let k = kde1(&xs, None, &opts, &GridSpec1::default()).unwrap();
        let e = rel_err_1d(&k, &xs, None, Bounds::default());
        eprintln!(
            "1-D normal {rule:?}: h = {:.5}, max error / peak = {e:.2e}",
            k.bandwidth().h
        );
        assert!(e <= 1e-4, "{rule:?}: {e:e}");
    }
}

#[test]
fn accuracy_1d_bimodal_n1e5() {
    let xs = mixture(100_000, 2, &BIMODAL);
    for rule in [
        BandwidthRule::Scott,
        BandwidthRule::Silverman,
        BandwidthRule::Isj,
    ] {
        let opts = Kde1Options {
            rule,
            ..Default::default()
        };
        let k = kde1(&xs, None, &opts, &GridSpec1::default()).unwrap();
        let e = rel_err_1d(&k, &xs, None, Bounds::default());
        eprintln!(
            "1-D bimodal {rule:?}: h = {:.5}, max error / peak = {e:.2e}",
            k.bandwidth().h
        );
        assert!(e <= 1e-4, "{rule:?}: {e:e}");
    }
}

#[test]
fn accuracy_1d_weighted_and_reflected() {
    let n = 20_000;
    let raw = normal(n, 3);
    let xs: Vec<f64> = raw.iter().map(|x| x.abs()).collect();
    let mut r = rng(4);
    let ws: Vec<f64> = (0..n).map(|_| 0.2 + r.random::<f64>()).collect();
    let bounds = Bounds {
        lower: Some(0.0),
        upper: None,
    };
    let opts = Kde1Options {
        bounds,
        ..Default::default()
    };
    let k = kde1(&xs, Some(&ws), &opts, &GridSpec1::default()).unwrap();
    assert_eq!(k.grid().lo(), 0.0);
    let e = rel_err_1d(&k, &xs, Some(&ws), bounds);
    eprintln!("1-D weighted, reflected at 0: max error / peak = {e:.2e}");
    assert!(e <= 1e-4, "{e:e}");
    // The grid is the bulk's (0.1 % / 99.9 % quantiles plus 5 bandwidths, binned 5 more):
    // the mass on it is 1 less the samples left outside, up to the kernels' tails.
    let m = k.mass(0.0, f64::INFINITY);
    assert!((m + k.outside_fraction() - 1.0).abs() < 1e-4, "{m}");
}

#[test]
fn accuracy_2d_correlated_n1e5() {
    let (xs, ys) = correlated(100_000, 5, 1.0, 2.0, 0.8);
    let k = kde2(
        &xs,
        &ys,
        None,
        &Kde2Options::default(),
        &GridSpec2::default(),
    )
    .unwrap();
    let g = *k.grid();
    let v = k.values();
    let ny = g.y.nodes();
    // Every fourth row and column of the 256 x 256 output (4096 points): the direct sum over all
    // 65536 would take minutes; the subset crosses the peak, the flanks and the tails.
    let idx: Vec<(usize, usize)> = (0..g.x.nodes())
        .step_by(4)
        .flat_map(|i| (0..ny).step_by(4).map(move |j| (i, j)))
        .collect();
    let pts: Vec<(f64, f64)> = idx.iter().map(|&(i, j)| (g.x.x(i), g.y.x(j))).collect();
    let exact = density2(&xs, &ys, None, k.bandwidth().cov, &pts);
    let peak = exact.iter().cloned().fold(0.0, f64::max);
    let err = idx
        .iter()
        .zip(&exact)
        .map(|(&(i, j), e)| (v[i * ny + j] - e).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "2-D correlated (rho 0.8): H = {:?}, max error / peak = {:.2e}",
        k.bandwidth().cov,
        err / peak
    );
    assert!(err / peak <= 2e-4, "{:e}", err / peak);
}

fn two_pass(xs: &[f64], ws: Option<&[f64]>) -> (f64, f64, f64) {
    let w = |i: usize| ws.map_or(1.0, |w| w[i]);
    let sw: f64 = (0..xs.len()).map(w).sum();
    let sw2: f64 = (0..xs.len()).map(|i| w(i) * w(i)).sum();
    let mean = (0..xs.len()).map(|i| w(i) * xs[i]).sum::<f64>() / sw;
    let ss: f64 = (0..xs.len()).map(|i| w(i) * (xs[i] - mean).powi(2)).sum();
    (mean, ss / (sw - sw2 / sw), sw * sw / sw2)
}

#[test]
fn bandwidth_rules_equal_formulas() {
    let xs = mixture(100_000, 6, &BIMODAL);
    let mut r = rng(7);
    let ws: Vec<f64> = (0..xs.len()).map(|_| r.random::<f64>() * 2.0).collect();
    for weights in [None, Some(ws.as_slice())] {
        let (_, var, neff) = two_pass(&xs, weights);
        let n = if weights.is_some() {
            neff
        } else {
            xs.len() as f64
        };
        let cases = [
            (BandwidthRule::Scott, n.powf(-0.2), 1.0),
            (BandwidthRule::Silverman, (n * 3.0 / 4.0).powf(-0.2), 1.0),
            (BandwidthRule::Factor(0.37), 0.37, 1.0),
            (BandwidthRule::Scott, n.powf(-0.2) * 0.5, 0.5),
        ];
        for (rule, factor, adjust) in cases {
            let opts = Kde1Options {
                rule,
                adjust,
                ..Default::default()
            };
            let k = kde1(&xs, weights, &opts, &GridSpec1::default()).unwrap();
            let b = k.bandwidth();
            assert!(
                (b.factor / factor - 1.0).abs() < 1e-12,
                "{rule:?}: {} vs {factor}",
                b.factor
            );
            let h = factor * var.sqrt();
            assert!(
                (b.h / h - 1.0).abs() < 1e-12,
                "{rule:?} weighted {}: {} vs {h}",
                weights.is_some(),
                b.h
            );
            if weights.is_some() {
                assert!((k.neff() / neff - 1.0).abs() < 1e-12);
            }
        }
    }
    assert!((scott_factor(1e4, 2) - 1e4f64.powf(-1.0 / 6.0)).abs() < 1e-15);
    assert!((silverman_factor(1e4, 2) - 1e4f64.powf(-1.0 / 6.0)).abs() < 1e-15);
}

#[test]
fn bandwidth_matrix_is_factor_squared_times_covariance() {
    let (xs, ys) = correlated(50_000, 8, 0.5, 3.0, -0.6);
    let n = xs.len() as f64;
    let mx = xs.iter().sum::<f64>() / n;
    let my = ys.iter().sum::<f64>() / n;
    let cxx = xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>() / (n - 1.0);
    let cyy = ys.iter().map(|y| (y - my).powi(2)).sum::<f64>() / (n - 1.0);
    let cxy = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>()
        / (n - 1.0);
    for (rule, f) in [
        (BandwidthRule::Scott, n.powf(-1.0 / 6.0)),
        (BandwidthRule::Silverman, n.powf(-1.0 / 6.0)),
        (BandwidthRule::Factor(0.2), 0.2),
    ] {
        let opts = Kde2Options {
            rule,
            adjust: 1.5,
            ..Default::default()
        };
        let k = kde2(
            &xs,
            &ys,
            None,
            &opts,
            &GridSpec2 {
                points: 64,
                ..Default::default()
            },
        )
        .unwrap();
        let b = k.bandwidth();
        let f = f * 1.5;
        assert!((b.factor / f - 1.0).abs() < 1e-12);
        let want = [[f * f * cxx, f * f * cxy], [f * f * cxy, f * f * cyy]];
        let pairs = b.cov.iter().flatten().zip(want.iter().flatten());
        for (k, (got, w)) in pairs.enumerate() {
            assert!(
                (got / w - 1.0).abs() < 1e-12,
                "{rule:?} H entry {k}: {got} vs {w}"
            );
        }
    }
}

/// `R(f'')` of a normal mixture, exactly: `sum_ij w_i w_j phi''''_{s_i^2 + s_j^2}(m_i - m_j)`.
fn roughness_f2(comp: &[(f64, f64, f64)]) -> f64 {
    let mut r = 0.0;
    for &(wi, mi, si) in comp {
        for &(wj, mj, sj) in comp {
            let v = si * si + sj * sj;
            let x = mi - mj;
            let phi = (-0.5 * x * x / v).exp() / (2.0 * PI * v).sqrt();
            r += wi * wj * phi * (x.powi(4) - 6.0 * x * x * v + 3.0 * v * v) / v.powi(4);
        }
    }
    r
}

/// AMISE-optimal Gaussian-kernel bandwidth `(R(K) / (n R(f'')))^(1/5)`, `R(K) = 1 / (2 sqrt(pi))`.
fn amise_h(n: f64, comp: &[(f64, f64, f64)]) -> f64 {
    (1.0 / (2.0 * PI.sqrt() * n * roughness_f2(comp))).powf(0.2)
}

#[test]
fn amise_reference_is_right_for_a_normal() {
    // Silverman's normal reference: (4 / 3n)^(1/5) sigma.
    let h = amise_h(1e5, &[(1.0, 0.0, 2.0)]);
    assert!((h / ((4.0 / 3e5f64).powf(0.2) * 2.0) - 1.0).abs() < 1e-12);
}

#[test]
fn isj_within_3_percent_of_amise_optimal() {
    let normal_c = [(1.0, 0.0, 1.0)];
    for (name, comp) in [("normal", &normal_c[..]), ("bimodal", &BIMODAL[..])] {
        for (n, seed) in [(100_000usize, 11u64), (1_000_000, 12), (10_000_000, 13)] {
            let xs = mixture(n, seed, comp);
            let opts = Kde1Options {
                rule: BandwidthRule::Isj,
                ..Default::default()
            };
            let k = kde1(&xs, None, &opts, &GridSpec1::default()).unwrap();
            let h = k.bandwidth().h;
            let h0 = amise_h(n as f64, comp);
            eprintln!(
                "ISJ {name} n = {n}: h = {h:.6}, AMISE-optimal {h0:.6}, ratio {:.4}",
                h / h0
            );
            assert!((h / h0 - 1.0).abs() < 0.03, "{name} n {n}: {h} vs {h0}");
        }
    }
}

#[test]
fn quantiles_from_binned_grid() {
    let xs = normal(100_000, 14);
    let g = Grid1::new(-6.0, 6.0, 4001).unwrap();
    let mut acc = Accumulator1::new(g);
    acc.par_extend(&xs, None).unwrap();
    let mut sorted = xs.clone();
    sorted.sort_by(f64::total_cmp);
    let q90 = sorted[(0.9 * xs.len() as f64) as usize];
    let mut abs: Vec<f64> = xs.iter().map(|x| x.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let a90 = abs[(0.9 * xs.len() as f64) as usize];
    let step = g.step();
    assert!(
        (acc.quantile(0.9).unwrap() - q90).abs() < 2.0 * step,
        "{} {q90}",
        acc.quantile(0.9).unwrap()
    );
    assert!((acc.abs_quantile(0.9, 0.0).unwrap() - a90).abs() < 2.0 * step);
    assert!(matches!(
        acc.quantile(1.5),
        Err(StatsError::InvalidProbability(_))
    ));
}

#[test]
fn quadrant_masses_and_hdr_of_a_correlated_normal() {
    let rho: f64 = 0.7;
    let (xs, ys) = correlated(200_000, 15, 1.0, 1.0, rho);
    let (xs, ys): (Vec<f64>, Vec<f64>) =
        xs.iter().zip(&ys).map(|(x, y)| (x - 0.3, y + 0.2)).unzip();
    let k: Kde2 = kde2(
        &xs,
        &ys,
        None,
        &Kde2Options::default(),
        &GridSpec2::default(),
    )
    .unwrap();
    // The estimate of normal data is close to the normal with covariance S + H.
    let h = k.bandwidth().cov;
    let s = [
        [1.0 + h[0][0], rho + h[0][1]],
        [rho + h[1][0], 1.0 + h[1][1]],
    ];
    let r = s[0][1] / (s[0][0] * s[1][1]).sqrt();
    let q = k.quadrant_masses(0.0, 0.0);
    let want_pp = 0.25 + r.asin() / (2.0 * PI);
    let want_pm = 0.25 - r.asin() / (2.0 * PI);
    for (got, want) in q.iter().zip([want_pp, want_pm, want_pp, want_pm]) {
        assert!((got - want).abs() < 5e-3, "{q:?} vs {want_pp} / {want_pm}");
    }
    // 1 less the samples left outside the binning grid (the bulk's range plus 10 bandwidths)
    let qs = q.iter().sum::<f64>();
    assert!((qs + k.outside_fraction() - 1.0).abs() < 1e-4, "{qs}");
    let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
    for p in [0.5, 0.9] {
        let (areas, level) = k.hdr_area_by_quadrant(p, 0.0, 0.0).unwrap();
        let area = 2.0 * PI * det.sqrt() * -(1.0 - p).ln();
        let lvl = (1.0 - p) / (2.0 * PI * det.sqrt());
        let total: f64 = areas.iter().sum();
        eprintln!(
            "HDR {p}: area {total:.4} (normal {area:.4}), level {level:.5} ({lvl:.5}), {areas:?}"
        );
        assert!((total / area - 1.0).abs() < 0.02);
        assert!((level / lvl - 1.0).abs() < 0.02);
        // Positive correlation: the region leans into the ++ and -- quadrants.
        assert!(areas[0] > areas[1] && areas[2] > areas[3]);
    }
}

#[test]
fn accumulator_path_matches_data_path() {
    // A Monte Carlo study bins runs into a fixed grid and asks for the estimate at the end.
    let xs = mixture(50_000, 16, &BIMODAL);
    let g = Grid1::new(-6.0, 7.0, 4097).unwrap();
    let mut acc = Accumulator1::new(g);
    for run in xs.chunks(1000) {
        let mut a = Accumulator1::new(g);
        a.extend(run).unwrap();
        acc.merge(&a).unwrap();
    }
    let k = Kde1::from_accumulator(&acc, &Kde1Options::default()).unwrap();
    let e = rel_err_1d(&k, &xs, None, Bounds::default());
    eprintln!(
        "accumulator path, resolution h/step = {:.1}: max error / peak = {e:.2e}",
        k.resolution()
    );
    assert!(e < 1e-4);
    let x = 0.123;
    let exact = density1(&xs, None, k.bandwidth().h, Bounds::default(), &[x])[0];
    assert!((k.eval(x) - exact).abs() < 1e-4 * k.values().iter().cloned().fold(0.0, f64::max));
}

#[test]
fn bad_samples_are_errors() {
    let o = Kde1Options::default();
    let s = GridSpec1::default();
    assert!(matches!(
        kde1(&[1.0], None, &o, &s),
        Err(StatsError::TooFewSamples { n: 1, .. })
    ));
    assert!(matches!(
        kde1(&[2.0, 2.0, 2.0], None, &o, &s),
        Err(StatsError::ZeroVariance { .. })
    ));
    assert!(matches!(
        kde1(&[1.0, f64::NAN], None, &o, &s),
        Err(StatsError::NonFinite { index: 1, .. })
    ));
    let line: Vec<f64> = (0..10).map(f64::from).collect();
    assert!(matches!(
        kde2(
            &line,
            &line,
            None,
            &Kde2Options::default(),
            &GridSpec2::default()
        ),
        Err(StatsError::SingularCovariance { .. })
    ));
    let isj = Kde2Options {
        rule: BandwidthRule::Isj,
        ..Default::default()
    };
    assert!(matches!(
        kde2(&line, &line, None, &isj, &GridSpec2::default()),
        Err(StatsError::IsjIn2d)
    ));
}

fn sample_strategy() -> impl Strategy<Value = Vec<f64>> {
    (2usize..300, 0.01f64..100.0, -50.0f64..50.0)
        .prop_flat_map(|(n, scale, shift)| {
            prop::collection::vec(-1.0f64..1.0, n)
                .prop_map(move |v| v.iter().map(|x| shift + scale * x * x.abs()).collect())
        })
        .prop_filter("needs spread", |v: &Vec<f64>| {
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            hi - lo > 1e-6 * (hi.abs() + lo.abs() + 1.0)
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn kde1_has_unit_mass_and_is_non_negative(xs in sample_strategy(), adjust in 0.3f64..3.0, points in 16usize..600) {
        let opts = Kde1Options { adjust, ..Default::default() };
        let k = kde1(&xs, None, &opts, &GridSpec1 { points, ..Default::default() }).unwrap();
        let (g, d) = k.fine();
        prop_assert!(d.iter().all(|v| *v >= 0.0));
        let m = k.mass(g.lo(), g.hi());
        prop_assert!((m - 1.0).abs() < 1e-6, "mass {}", m);
    }

    #[test]
    fn kde2_has_unit_mass_and_is_non_negative(xs in sample_strategy(), seed in 0u64..1000) {
        // Two points always lie on a line (singular covariance, rejected by design).
        prop_assume!(xs.len() >= 3);
        let mut r = rng(seed);
        let ys: Vec<f64> = xs.iter().map(|x| 0.5 * x + r.sample::<f64, _>(StandardNormal)).collect();
        let k = kde2(&xs, &ys, None, &Kde2Options::default(), &GridSpec2 { points: 48, ..Default::default() });
        // near-collinear or constant samples are rejected by design (typed errors), not estimated
        if let Err(e) = &k {
            prop_assume!(!matches!(e, mmi_workbench::stats::StatsError::SingularCovariance { .. } | mmi_workbench::stats::StatsError::ZeroVariance { .. }));
        }
        let k = k.unwrap();
        let (g, d) = k.fine();
        prop_assert!(d.iter().all(|v| *v >= 0.0));
        let m: f64 = d.iter().sum::<f64>() * g.cell_area();
        prop_assert!((m - 1.0).abs() < 1e-6, "mass {}", m);
    }

    #[test]
    fn histogram_counts_sum_to_n(xs in prop::collection::vec(-10.0f64..10.0, 0..500), bins in 1usize..50) {
        let mut h = Histogram1::new(-5.0, 5.0, bins).unwrap();
        h.extend(&xs, None).unwrap();
        prop_assert_eq!(h.n(), xs.len() as u64);
        let inside = xs.iter().filter(|x| (-5.0..=5.0).contains(*x)).count() as u64;
        prop_assert_eq!(h.counts().iter().sum::<u64>(), inside);
        let dens: f64 = h.densities().iter().sum::<f64>() * h.width();
        if !xs.is_empty() {
            prop_assert!((dens - inside as f64 / xs.len() as f64).abs() < 1e-9);
        }
    }

    #[test]
    fn merge_is_bit_identical_to_one_accumulator(
        a in prop::collection::vec((-3.0f64..3.0, 0.0f64..2.0), 0..300),
        b in prop::collection::vec((-3.0f64..3.0, 0.0f64..2.0), 0..300),
    ) {
        let g = Grid1::new(-2.5, 2.5, 101).unwrap();
        let (ax, aw): (Vec<f64>, Vec<f64>) = a.iter().cloned().unzip();
        let (bx, bw): (Vec<f64>, Vec<f64>) = b.iter().cloned().unzip();
        let mut acc_a = Accumulator1::new(g);
        acc_a.extend_weighted(&ax, &aw).unwrap();
        let mut acc_b = Accumulator1::new(g);
        acc_b.extend_weighted(&bx, &bw).unwrap();
        let mut together = Accumulator1::new(g);
        together.extend_weighted(&[bx.clone(), ax.clone()].concat(), &[bw.clone(), aw.clone()].concat()).unwrap();
        let mut ab = acc_a.clone();
        ab.merge(&acc_b).unwrap();
        let mut ba = acc_b.clone();
        ba.merge(&acc_a).unwrap();
        prop_assert_eq!(&ab, &together);
        prop_assert_eq!(&ba, &together);
        // Through JSON, as shards do.
        let back: Accumulator1 = serde_json::from_str(&serde_json::to_string(&acc_b).unwrap()).unwrap();
        let mut via_json = acc_a.clone();
        via_json.merge(&back).unwrap();
        prop_assert_eq!(&via_json, &together);

        let g2 = Grid2::new(g, Grid1::new(-1.0, 2.0, 33).unwrap());
        let mut p = Accumulator2::new(g2);
        p.extend(&ax, &aw, Some(&aw)).unwrap();
        let mut q = Accumulator2::new(g2);
        q.extend(&bx, &bw, Some(&bw)).unwrap();
        let mut all = Accumulator2::new(g2);
        all.extend(&[bx.clone(), ax.clone()].concat(), &[bw.clone(), aw.clone()].concat(), Some(&[bw, aw].concat())).unwrap();
        p.merge(&q).unwrap();
        prop_assert_eq!(&p, &all);
    }
}

#[test]
fn parallel_binning_is_bit_identical_to_sequential() {
    let xs = normal(300_000, 17);
    let ys = normal(300_000, 18);
    let g = Grid1::new(-4.0, 4.0, 513).unwrap();
    let mut seq = Accumulator1::new(g);
    seq.extend(&xs).unwrap();
    let mut par = Accumulator1::new(g);
    par.par_extend(&xs, None).unwrap();
    assert_eq!(seq, par);
    let g2 = Grid2::new(g, g);
    let mut s2 = Accumulator2::new(g2);
    s2.extend(&xs, &ys, None).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let mut p2 = Accumulator2::new(g2);
    pool.install(|| p2.par_extend(&xs, &ys, None)).unwrap();
    assert_eq!(s2, p2);
    // Reverse order of the same samples: floating-point sums would differ in the last bits.
    let rx: Vec<f64> = xs.iter().rev().cloned().collect();
    let mut rev = Accumulator1::new(g);
    rev.extend(&rx).unwrap();
    assert_eq!(rev, seq);
}

#[test]
fn accuracy_2d_reflected_at_a_bound() {
    // |x| against the exact reflection estimate f(x, y) + f(-x, y), f the direct sum.
    let (xs, ys) = correlated(20_000, 19, 1.0, 1.0, 0.5);
    let xs: Vec<f64> = xs.iter().map(|x| x.abs()).collect();
    let bounds = [
        Bounds {
            lower: Some(0.0),
            upper: None,
        },
        Bounds::default(),
    ];
    let opts = Kde2Options {
        bounds,
        ..Default::default()
    };
    let k = kde2(
        &xs,
        &ys,
        None,
        &opts,
        &GridSpec2 {
            points: 64,
            ..Default::default()
        },
    )
    .unwrap();
    let g = *k.grid();
    assert_eq!(g.x.lo(), 0.0);
    let (fg, fd) = k.fine();
    let mass: f64 = fd.iter().sum::<f64>() * fg.cell_area();
    // The bound row carries half a cell of the Riemann sum.
    let edge: f64 = fd[..fg.y.nodes()].iter().sum::<f64>() * fg.cell_area() * 0.5;
    assert!((mass - edge - 1.0).abs() < 1e-3, "{mass} {edge}");
    let pts: Vec<(f64, f64)> = (0..64)
        .step_by(2)
        .flat_map(|i| (0..64).step_by(2).map(move |j| (i, j)))
        .map(|(i, j)| (g.x.x(i), g.y.x(j)))
        .collect();
    let mirrored: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (-x, y)).collect();
    let h = k.bandwidth().cov;
    let a = density2(&xs, &ys, None, h, &pts);
    let b = density2(&xs, &ys, None, h, &mirrored);
    let exact: Vec<f64> = a.iter().zip(&b).map(|(p, q)| p + q).collect();
    let v = k.values();
    let peak = exact.iter().cloned().fold(0.0, f64::max);
    let mut err: f64 = 0.0;
    for (n, &(x, y)) in pts.iter().enumerate() {
        let i = ((x - g.x.lo()) / g.x.step()).round() as usize;
        let j = ((y - g.y.lo()) / g.y.step()).round() as usize;
        err = err.max((v[i * 64 + j] - exact[n]).abs());
    }
    eprintln!("2-D reflected: max error / peak = {:.2e}", err / peak);
    assert!(err / peak < 2e-4, "{:e}", err / peak);
}
