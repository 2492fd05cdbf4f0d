//! Variance-based global sensitivity, the pure part: the Saltelli design on a scrambled Sobol
//! sequence and the estimators of the first-order (S1) and total (ST) Sobol indices with their
//! bootstrap intervals. Nothing here knows the loop: [`analyze_fn`] runs the whole method on a
//! closure (the known-answer tests use the Ishigami function and linear models).
//!
//! - **Design** (Saltelli 2010): `N` base points of an Owen-scrambled Sobol sequence in `2 d`
//!   dimensions (`sobol_burley`); the first `d` coordinates are the row of matrix `A`, the
//!   last `d` the row of `B`, and `AB_i` is `A` with its column `i` taken from `B`. Base row
//!   `j` is evaluated at `A_j`, `B_j`, `AB_1j .. AB_dj`: simulation `k = j (d + 2) + m` with
//!   `m = 0` for `A`, `1` for `B`, `2 + i` for `AB_i`, `N (d + 2)` in all.
//! - **Estimators**: the outputs are centred on the mean of the `A` and `B` values first (as
//!   SALib does; the indices' expectations are unchanged, their noise is not that of the
//!   mean); `V` is the variance of the `2 N` values of `A` and `B`;
//!   `S1_i = mean_j(f(B)_j (f(AB_i)_j - f(A)_j)) / V` (Saltelli et al. 2010, table 2 (b)),
//!   `ST_i = mean_j((f(A)_j - f(AB_i)_j)^2) / (2 V)` (Jansen 1999, table 2 (f)).
//! - **Intervals**: [`BOOTSTRAP_RESAMPLES`] resamples of the base rows with replacement
//!   (resample `r` drawn from seed `(seed, r)`: the same at any thread count), the indices
//!   recomputed on each, the 2.5 % and 97.5 % percentiles (linear interpolation) as the 95 %
//!   interval.
//! - **Missing values**: a base row with a non-finite value at any of its `d + 2` points (a
//!   diverged simulation) is left out of the estimators of that output, and counted.
//! - **Zero variance**: when `V` is zero (every value the same, to 1e-12 of its size) the
//!   indices are undefined: `None`, with a note, never NaN.
use super::sampling::run_rng;
pub use crate::config::sensitivity::{
    check_params, check_samples, MAX_PARAMS, MAX_SAMPLES, MIN_SAMPLES,
};
use rand::Rng;
use rayon::prelude::*;

/// Bootstrap resamples of the base rows.
pub const BOOTSTRAP_RESAMPLES: usize = 1000;

/// The seed stream of the bootstrap resamples.
const BOOTSTRAP_STREAM: u64 = 5;

/// A Saltelli design: `N` base rows in `d` parameters, `N (d + 2)` points of the unit cube.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Design {
    /// Base samples `N`.
    pub n: usize,
    /// Parameters `d`.
    pub d: usize,
    seed: u32,
}

impl Design {
    /// The design of `n` base samples in `d` parameters, scrambled by `seed`.
    pub fn new(n: usize, d: usize, seed: u64) -> Result<Self, String> {
        check_samples(n)?;
        check_params(d)?;
        Ok(Self {
            n,
            d,
            seed: (seed ^ (seed >> 32)) as u32,
        })
    }

    /// Number of points (simulations): `N (d + 2)`.
    pub fn simulations(&self) -> usize {
        self.n * (self.d + 2)
    }

    /// Point `k` in `[0, 1)^d` (layout in the module documentation).
    pub fn point(&self, k: usize) -> Vec<f64> {
        let (row, m) = (k / (self.d + 2), k % (self.d + 2));
        let coord = |dim: usize| sobol_burley::sample(row as u32, dim as u32, self.seed) as f64;
        (0..self.d)
            .map(|i| {
                let from_b = m == 1 || m == 2 + i;
                coord(if from_b { self.d + i } else { i })
            })
            .collect()
    }
}

/// The indices of one parameter for one output.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[allow(non_snake_case)]
pub struct ParamIndices {
    /// First-order index.
    pub S1: Option<f64>,
    /// Its 95 % bootstrap interval.
    pub S1_ci: Option<[f64; 2]>,
    /// Total-effect index.
    pub ST: Option<f64>,
    /// Its 95 % bootstrap interval.
    pub ST_ci: Option<[f64; 2]>,
}

/// The estimate for one output.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Estimate {
    /// Variance of the output over the `A` and `B` points of the rows used (0 when constant).
    pub variance: f64,
    /// Mean of the output over the same points.
    pub mean: Option<f64>,
    /// Base rows used.
    pub rows: usize,
    /// Base rows left out (a missing value at one of their points).
    pub excluded_rows: usize,
    /// Per parameter, in design order.
    pub params: Vec<ParamIndices>,
    /// Why indices are missing, if they are.
    pub note: Option<String>,
}

/// Point estimates `(S1, ST)` per parameter of the rows `rows` (each a slice of `d + 2`
/// values: A, B, AB_1 .. AB_d), or `None` when the variance is zero.
fn point_estimates<'a>(
    rows: impl Iterator<Item = &'a [f64]> + Clone,
    d: usize,
) -> Option<(Vec<f64>, Vec<f64>, f64, f64)> {
    let (mut s, mut m) = (0.0, 0usize);
    for r in rows.clone() {
        s += r[0] + r[1];
        m += 1;
    }
    if m == 0 {
        return None;
    }
    let mean = s / (2 * m) as f64;
    let mut v = 0.0;
    let mut first = vec![0.0; d];
    let mut total = vec![0.0; d];
    for r in rows {
        let (a, b) = (r[0] - mean, r[1] - mean);
        v += a * a + b * b;
        for i in 0..d {
            let ab = r[2 + i] - mean;
            first[i] += b * (ab - a);
            total[i] += (a - ab) * (a - ab);
        }
    }
    let v = v / (2 * m) as f64;
    // constant to rounding: no variance to share out
    if !(v > (1e-12 * mean.abs()).powi(2) && v > f64::MIN_POSITIVE) {
        return None;
    }
    let mf = m as f64;
    Some((
        first.iter().map(|x| x / mf / v).collect(),
        total.iter().map(|x| x / mf / (2.0 * v)).collect(),
        v,
        mean,
    ))
}

/// The `(S1, ST)` per parameter of one bootstrap resample.
type Resample = (Vec<f64>, Vec<f64>);

/// Percentile `p` of sorted values (linear interpolation between order statistics).
fn percentile(sorted: &[f64], p: f64) -> f64 {
    let h = p * (sorted.len() - 1) as f64;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// The indices of one output from its values at the design's points (`y[k]` at point `k`,
/// `N (d + 2)` values; NaN marks a missing value), with bootstrap intervals seeded by
/// `seed`.
pub fn estimate(y: &[f64], design: &Design, seed: u64) -> Estimate {
    let d = design.d;
    let w = d + 2;
    assert_eq!(y.len(), design.simulations(), "one value per design point");
    let rows: Vec<&[f64]> = y
        .chunks_exact(w)
        .filter(|r| r.iter().all(|v| v.is_finite()))
        .collect();
    let excluded_rows = design.n - rows.len();
    let none = vec![
        ParamIndices {
            S1: None,
            S1_ci: None,
            ST: None,
            ST_ci: None,
        };
        d
    ];
    let Some((s1, st, variance, mean)) = point_estimates(rows.iter().copied(), d) else {
        let note = if rows.is_empty() {
            "no base row with every value present (all excluded): indices undefined".to_string()
        } else {
            "the output does not vary over the design (zero variance): indices undefined"
                .to_string()
        };
        let mean = (!rows.is_empty())
            .then(|| rows.iter().map(|r| r[0] + r[1]).sum::<f64>() / (2 * rows.len()) as f64);
        return Estimate {
            variance: 0.0,
            mean,
            rows: rows.len(),
            excluded_rows,
            params: none,
            note: Some(note),
        };
    };
    let m = rows.len();
    // resample r: base rows drawn with replacement from the seed (seed, r)
    let boot: Vec<Option<Resample>> = (0..BOOTSTRAP_RESAMPLES)
        .into_par_iter()
        .map(|r| {
            let mut rng = run_rng(seed, BOOTSTRAP_STREAM, r as u64);
            let pick: Vec<usize> = (0..m).map(|_| rng.random_range(0..m)).collect();
            point_estimates(pick.iter().map(|&j| rows[j]), d).map(|(a, b, _, _)| (a, b))
        })
        .collect();
    let interval = |get: &dyn Fn(&Resample) -> f64| -> Option<[f64; 2]> {
        let mut v: Vec<f64> = boot.iter().flatten().map(get).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some([percentile(&v, 0.025), percentile(&v, 0.975)])
    };
    let params = (0..d)
        .map(|i| ParamIndices {
            S1: Some(s1[i]),
            S1_ci: interval(&|b| b.0[i]),
            ST: Some(st[i]),
            ST_ci: interval(&|b| b.1[i]),
        })
        .collect();
    let skipped = boot.iter().filter(|b| b.is_none()).count();
    Estimate {
        variance,
        mean: Some(mean),
        rows: m,
        excluded_rows,
        params,
        note: (skipped > 0).then(|| {
            format!("{skipped} of {BOOTSTRAP_RESAMPLES} bootstrap resamples had zero variance and were left out of the intervals")
        }),
    }
}

/// The whole method on a function of the unit cube: evaluate `f` at every point of the
/// design (in parallel, in index order) and estimate. `f` maps a point of `[0, 1)^d` to
/// the output (map the coordinates to the inputs' distributions inside `f`).
pub fn analyze_fn(f: impl Fn(&[f64]) -> f64 + Sync, design: &Design, seed: u64) -> Estimate {
    let y: Vec<f64> = (0..design.simulations())
        .into_par_iter()
        .map(|k| f(&design.point(k)))
        .collect();
    estimate(&y, design, seed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn ishigami(u: &[f64]) -> f64 {
        let x: Vec<f64> = u.iter().map(|&u| -PI + 2.0 * PI * u).collect();
        x[0].sin() + 7.0 * x[1].sin().powi(2) + 0.1 * x[2].powi(4) * x[0].sin()
    }

    fn inside(ci: Option<[f64; 2]>, v: f64) -> bool {
        ci.is_some_and(|[lo, hi]| lo <= v && v <= hi)
    }

    #[test]
    fn ishigami_known_answer() {
        let design = Design::new(1 << 14, 3, 42).unwrap();
        let e = analyze_fn(ishigami, &design, 7);
        let s1 = [0.3139, 0.4424, 0.0];
        let st = [0.5576, 0.4424, 0.2437];
        assert_eq!(e.excluded_rows, 0);
        for i in 0..3 {
            let p = e.params[i];
            let (a, b) = (p.S1.unwrap(), p.ST.unwrap());
            assert!((a - s1[i]).abs() < 0.02, "S1[{i}] = {a}, want {}", s1[i]);
            assert!((b - st[i]).abs() < 0.02, "ST[{i}] = {b}, want {}", st[i]);
            assert!(inside(p.S1_ci, s1[i]), "S1[{i}] interval {:?}", p.S1_ci);
            assert!(inside(p.ST_ci, st[i]), "ST[{i}] interval {:?}", p.ST_ci);
        }
        // the variance of Ishigami: a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2
        let v = 49.0 / 8.0 + 0.1 * PI.powi(4) / 5.0 + 0.01 * PI.powi(8) / 18.0 + 0.5;
        assert!((e.variance - v).abs() / v < 0.02, "{} vs {v}", e.variance);
    }

    #[test]
    fn linear_model_and_an_ignored_parameter() {
        // y = sum a_i x_i, x_i uniform on [lo_i, hi_i]: S1 = ST = a_i^2 var_i / sum
        let a = [1.0, -2.0, 0.5, 0.0];
        let box_: [(f64, f64); 4] = [(0.0, 1.0), (1.0, 2.0), (-3.0, 1.0), (0.0, 10.0)];
        let var: Vec<f64> = (0..4)
            .map(|i| a[i] * a[i] * (box_[i].1 - box_[i].0).powi(2) / 12.0)
            .collect();
        let total: f64 = var.iter().sum();
        let design = Design::new(1 << 12, 4, 3).unwrap();
        let e = analyze_fn(
            |u| {
                (0..4)
                    .map(|i| a[i] * (box_[i].0 + (box_[i].1 - box_[i].0) * u[i]))
                    .sum()
            },
            &design,
            1,
        );
        for (i, (v, p)) in var.iter().zip(&e.params).enumerate() {
            let want = v / total;
            assert!((p.S1.unwrap() - want).abs() < 0.02, "S1[{i}] {:?}", p.S1);
            assert!((p.ST.unwrap() - want).abs() < 0.02, "ST[{i}] {:?}", p.ST);
        }
        // the ignored parameter
        assert!(e.params[3].ST.unwrap() < 0.01);
        assert!(e.params[3].ST_ci.unwrap()[1] < 0.01);
    }

    #[test]
    fn constant_output_has_no_indices_and_no_nan() {
        let design = Design::new(16, 2, 0).unwrap();
        let e = analyze_fn(|_| 0.25, &design, 0);
        assert_eq!(e.variance, 0.0);
        assert!(e.note.is_some());
        assert!(e.params.iter().all(|p| p.S1.is_none() && p.ST_ci.is_none()));
        let j = serde_json::to_string(&e).unwrap();
        assert!(!j.contains("NaN") && j.contains("null"), "{j}");
    }

    #[test]
    fn rows_with_missing_values_are_excluded_and_counted() {
        let design = Design::new(64, 2, 5).unwrap();
        let f = |u: &[f64]| if u[0] > 0.9 { f64::NAN } else { u[0] + u[1] };
        let e = analyze_fn(f, &design, 0);
        assert!(
            e.excluded_rows > 0 && e.excluded_rows < 64,
            "{}",
            e.excluded_rows
        );
        assert_eq!(e.rows + e.excluded_rows, 64);
        assert!(e.params.iter().all(|p| p.S1.is_some_and(f64::is_finite)));
    }

    #[test]
    fn design_layout_and_bad_sizes() {
        let d = Design::new(16, 3, 9).unwrap();
        assert_eq!(d.simulations(), 80);
        let (a, b) = (d.point(5 * 5), d.point(5 * 5 + 1));
        let ab1 = d.point(5 * 5 + 3);
        assert_eq!(ab1, vec![a[0], b[1], a[2]]);
        assert!(a.iter().zip(&b).all(|(x, y)| x != y));
        for bad in [0, 8, 24, 1 << 17] {
            assert!(Design::new(bad, 3, 0).is_err(), "{bad}");
        }
        assert!(Design::new(16, 0, 0).is_err());
        assert!(Design::new(16, 129, 0).is_err());
    }

    #[test]
    fn deterministic_at_any_thread_count() {
        let design = Design::new(256, 3, 11).unwrap();
        let run = |t: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
                .install(|| analyze_fn(ishigami, &design, 3))
        };
        assert_eq!(run(1), run(2));
    }
}
