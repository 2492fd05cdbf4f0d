//! Bounded global search for the sup and inf of Theorem 2: multi-start projected coordinate
//! search from Latin-hypercube starts, every vertex of the box when its dimension allows, and
//! dense random sampling as a cross-check (the result is the best of all three, so the search
//! never reports less than sampling found). Also the bisection of the robustness margin.
//!
//! Why not a crate: argmin (0.11) is well kept, but its derivative-free solvers (Nelder-Mead,
//! particle swarm) are unconstrained or need a hand-made projection, and its executor wants an
//! owned problem type per call; the objectives here are cheap, non-smooth at the box faces
//! (saturation, `|x'|`), and their optima sit on vertices or faces, where a projected
//! coordinate search with step halving is simple, exact on faces and deterministic.
use super::robust::RobustError;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Options of [`maximize`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SearchOptions {
    /// Number of Latin-hypercube starts of the local search.
    pub starts: usize,
    /// Local-search evaluation budget per start.
    pub evals_per_start: usize,
    /// Enumerate every vertex when the dimension is at most this (`2^d` evaluations).
    pub max_vertex_dim: usize,
    /// Number of uniform random samples of the cross-check.
    pub samples: usize,
    /// The local search stops when every step is below this fraction of the box width.
    pub step_tol: f64,
    /// Seed of the starts and the samples.
    pub seed: u64,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            starts: 16,
            evals_per_start: 400,
            max_vertex_dim: 12,
            samples: 4096,
            step_tol: 1e-4,
            seed: 0x5eed_7402,
        }
    }
}

/// The result of a bounded maximization.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SearchResult {
    /// The best value found (max of the local searches, the vertices and the samples).
    pub value: f64,
    /// Where it was found.
    pub argmax: Vec<f64>,
    /// Best of the local searches alone (vertex-started one included).
    pub search_value: f64,
    /// Best vertex (`None` when vertices were not enumerated).
    pub vertex_value: Option<f64>,
    /// Best random sample alone.
    pub sampling_value: f64,
    /// Objective evaluations used.
    pub evaluations: usize,
    /// Evaluations that returned a non-finite value (ignored).
    pub non_finite: usize,
}

fn check_box(lo: &[f64], hi: &[f64]) -> Result<(), RobustError> {
    if lo.len() != hi.len() {
        return Err(RobustError::LengthMismatch {
            what: "search bounds",
            expected: lo.len(),
            got: hi.len(),
        });
    }
    for (i, (&l, &h)) in lo.iter().zip(hi).enumerate() {
        if !(l.is_finite() && h.is_finite() && l <= h) {
            return Err(RobustError::BadBound {
                name: format!("coordinate {i}"),
                lo: l,
                hi: h,
            });
        }
    }
    Ok(())
}

/// Latin-hypercube points in `[lo, hi]`: each coordinate's range cut in `n` strata, each
/// stratum used once.
pub fn latin_hypercube(lo: &[f64], hi: &[f64], n: usize, rng: &mut Pcg64Mcg) -> Vec<Vec<f64>> {
    let d = lo.len();
    let mut pts = vec![vec![0.0; d]; n];
    for j in 0..d {
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let k = rng.random_range(0..=i);
            perm.swap(i, k);
        }
        for (i, p) in pts.iter_mut().enumerate() {
            let u: f64 = rng.random();
            p[j] = lo[j] + (hi[j] - lo[j]) * (perm[i] as f64 + u) / n as f64;
        }
    }
    pts
}

/// Non-finite values lose every comparison (a NaN objective must never become the sup).
#[inline]
fn score(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        f64::NEG_INFINITY
    }
}

/// Projected coordinate search from `x0`: try `x +- h_i e_i` clamped to the box, keep any
/// improvement, halve the steps when a sweep improves nothing.
fn local_search<F: Fn(&[f64]) -> f64>(
    f: &F,
    lo: &[f64],
    hi: &[f64],
    x0: Vec<f64>,
    budget: usize,
    tol: f64,
) -> (f64, Vec<f64>, usize, usize) {
    let d = lo.len();
    let mut x = x0;
    let mut fx = f(&x);
    let mut evals = 1;
    let mut bad = usize::from(!fx.is_finite());
    fx = score(fx);
    let mut h: Vec<f64> = (0..d).map(|i| 0.25 * (hi[i] - lo[i])).collect();
    let floor: Vec<f64> = (0..d).map(|i| tol * (hi[i] - lo[i])).collect();
    while evals < budget {
        let mut improved = false;
        for i in 0..d {
            if h[i] <= floor[i] {
                continue;
            }
            for dir in [1.0, -1.0] {
                let old = x[i];
                let cand = (old + dir * h[i]).clamp(lo[i], hi[i]);
                if cand == old {
                    continue;
                }
                x[i] = cand;
                let v = f(&x);
                evals += 1;
                bad += usize::from(!v.is_finite());
                let v = score(v);
                if v > fx {
                    fx = v;
                    improved = true;
                    break;
                }
                x[i] = old;
            }
            if evals >= budget {
                break;
            }
        }
        if !improved {
            let mut any = false;
            for (hi_, fl) in h.iter_mut().zip(&floor) {
                *hi_ *= 0.5;
                any |= *hi_ > *fl;
            }
            if !any {
                break;
            }
        }
    }
    (fx, x, evals, bad)
}

/// The vertex with index bits `bits` (bit i set: coordinate i at its upper bound).
fn vertex(lo: &[f64], hi: &[f64], bits: u64) -> Vec<f64> {
    (0..lo.len())
        .map(|i| if bits >> i & 1 == 1 { hi[i] } else { lo[i] })
        .collect()
}

/// Maximize `f` over the box `[lo, hi]`. Deterministic for a given seed whatever the thread
/// count: every start and sample chunk has its own seed and results are reduced in index order.
pub fn maximize<F: Fn(&[f64]) -> f64 + Sync>(
    f: &F,
    lo: &[f64],
    hi: &[f64],
    opts: &SearchOptions,
) -> Result<SearchResult, RobustError> {
    check_box(lo, hi)?;
    let d = lo.len();
    let mut rng = Pcg64Mcg::seed_from_u64(opts.seed);
    let mut starts = latin_hypercube(lo, hi, opts.starts, &mut rng);
    // the centre is the nominal point for a box built about it: always searched from
    starts.push((0..d).map(|i| 0.5 * (lo[i] + hi[i])).collect());

    let mut evals = 0usize;
    let mut bad = 0usize;
    // vertices first: the best one becomes one more start of the local search
    let mut vertex_best: Option<(f64, Vec<f64>)> = None;
    if d <= opts.max_vertex_dim && d < 63 {
        let vals: Vec<(f64, u64)> = (0..1u64 << d)
            .into_par_iter()
            .map(|b| (f(&vertex(lo, hi, b)), b))
            .collect();
        evals += vals.len();
        let mut best = (f64::NEG_INFINITY, 0u64);
        for &(v, b) in &vals {
            bad += usize::from(!v.is_finite());
            if score(v) > best.0 {
                best = (score(v), b);
            }
        }
        let v = vertex(lo, hi, best.1);
        starts.push(v.clone());
        vertex_best = Some((best.0, v));
    }

    // the local searches and the random samples side by side, the samples evaluated in
    // parallel too: each chunk's points are drawn from its own generator in order first, then
    // evaluated, then reduced in order (the same points, values and winner as one serial loop
    // per chunk, whatever the thread count)
    const CHUNK: usize = 256;
    let n_chunks = opts.samples.div_ceil(CHUNK);
    let (locals, chunks) = rayon::join(
        || -> Vec<(f64, Vec<f64>, usize, usize)> {
            starts
                .into_par_iter()
                .with_max_len(1)
                .map(|x0| local_search(f, lo, hi, x0, opts.evals_per_start.max(1), opts.step_tol))
                .collect()
        },
        || -> Vec<(f64, Vec<f64>, usize)> {
            let points: Vec<Vec<Vec<f64>>> = (0..n_chunks)
                .map(|c| {
                    let mut r =
                        Pcg64Mcg::seed_from_u64(opts.seed ^ (0x9e37_79b9_7f4a_7c15 ^ c as u64));
                    let n = CHUNK.min(opts.samples - c * CHUNK);
                    (0..n)
                        .map(|_| {
                            (0..d)
                                .map(|i| lo[i] + (hi[i] - lo[i]) * r.random::<f64>())
                                .collect()
                        })
                        .collect()
                })
                .collect();
            let values: Vec<Vec<f64>> = points
                .iter()
                .map(|pts| pts.par_iter().map(|x| f(x)).collect())
                .collect();
            points
                .into_iter()
                .zip(values)
                .map(|(pts, vals)| {
                    let mut best = (f64::NEG_INFINITY, Vec::new(), 0usize);
                    for (x, v) in pts.into_iter().zip(vals) {
                        best.2 += usize::from(!v.is_finite());
                        if score(v) > best.0 || best.1.is_empty() {
                            best = (score(v), x, best.2);
                        }
                    }
                    best
                })
                .collect()
        },
    );
    let mut search_best = (f64::NEG_INFINITY, Vec::new());
    for (v, x, e, b) in locals {
        evals += e;
        bad += b;
        if v > search_best.0 || search_best.1.is_empty() {
            search_best = (v, x);
        }
    }

    evals += opts.samples;
    let mut sample_best = (f64::NEG_INFINITY, Vec::new());
    for (v, x, b) in chunks {
        bad += b;
        if v > sample_best.0 || sample_best.1.is_empty() {
            sample_best = (v, x);
        }
    }

    let mut best = search_best.clone();
    if let Some(vb) = &vertex_best {
        if vb.0 > best.0 {
            best = vb.clone();
        }
    }
    if sample_best.0 > best.0 {
        best = sample_best.clone();
    }
    if !best.0.is_finite() {
        return Err(RobustError::NoFiniteValue { evaluations: evals });
    }
    Ok(SearchResult {
        value: best.0,
        argmax: best.1,
        search_value: search_best.0,
        vertex_value: vertex_best.map(|v| v.0),
        sampling_value: sample_best.0,
        evaluations: evals,
        non_finite: bad,
    })
}

/// Minimize `f` over the box (the maximization of `-f`, values returned with their own sign).
pub fn minimize<F: Fn(&[f64]) -> f64 + Sync>(
    f: &F,
    lo: &[f64],
    hi: &[f64],
    opts: &SearchOptions,
) -> Result<SearchResult, RobustError> {
    Ok(negated(maximize(&|x: &[f64]| -f(x), lo, hi, opts)?))
}

/// A maximization of `-f` read as the minimization of `f`.
fn negated(r: SearchResult) -> SearchResult {
    SearchResult {
        value: -r.value,
        search_value: -r.search_value,
        vertex_value: r.vertex_value.map(|v| -v),
        sampling_value: -r.sampling_value,
        ..r
    }
}

/// [`maximize`] for a verdict that asks only whether the sup stays below `level`: `None` as
/// soon as one evaluation reaches `level` (a non-finite value never does; [`maximize`]'s value
/// would then be at least `level`), otherwise `Some` of exactly [`maximize`]'s result, bit for
/// bit (no evaluation reached the level, so every one was [`maximize`]'s own). Once a point
/// reaches the level every later evaluation, on every thread, returns at once without calling
/// `f`, which rayon's loops cannot break out of: the answer (`None`) does not depend on which
/// point was first.
pub fn maximize_below<F: Fn(&[f64]) -> f64 + Sync>(
    f: &F,
    lo: &[f64],
    hi: &[f64],
    opts: &SearchOptions,
    level: f64,
) -> Result<Option<SearchResult>, RobustError> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let reached = AtomicBool::new(false);
    let g = |x: &[f64]| -> f64 {
        if reached.load(Ordering::Relaxed) {
            return f64::NEG_INFINITY;
        }
        let v = f(x);
        if score(v) >= level {
            reached.store(true, Ordering::Relaxed);
        }
        v
    };
    let r = maximize(&g, lo, hi, opts);
    if reached.load(Ordering::Relaxed) {
        return Ok(None);
    }
    r.map(Some)
}

/// [`minimize`] for a verdict that asks only whether the inf stays above `level`: `None` as soon
/// as one evaluation is at or below `level`, otherwise `Some` of exactly [`minimize`]'s result
/// (see [`maximize_below`]).
pub fn minimize_above<F: Fn(&[f64]) -> f64 + Sync>(
    f: &F,
    lo: &[f64],
    hi: &[f64],
    opts: &SearchOptions,
    level: f64,
) -> Result<Option<SearchResult>, RobustError> {
    Ok(maximize_below(&|x: &[f64]| -f(x), lo, hi, opts, -level)?.map(negated))
}

/// Theorem 2's verdict for a box, `-1 < inf f_inf`, `sup f_sup < 1` (and `inf <= sup`), with
/// each search stopped as soon as it decides a failure, and the second search skipped when the
/// first one fails: the same verdict as [`minimize`] and [`maximize`] over the box followed by
/// [`crate::stability::robust::verdict`]. `sup_first` says which side to search first and is
/// set to the side that failed (a bisection's failures tend to come from one side, so its next
/// step searches that side first); deterministic, as it depends only on earlier verdicts.
pub fn box_verdict<F, G>(
    f_inf: &F,
    f_sup: &G,
    lo: &[f64],
    hi: &[f64],
    opts: &SearchOptions,
    sup_first: &std::cell::Cell<bool>,
) -> Result<bool, RobustError>
where
    F: Fn(&[f64]) -> f64 + Sync,
    G: Fn(&[f64]) -> f64 + Sync,
{
    // one side's search, stopped where it fails the verdict: the sup's when `sup` is true
    let side = |sup: bool| {
        if sup {
            maximize_below(f_sup, lo, hi, opts, 1.0)
        } else {
            minimize_above(f_inf, lo, hi, opts, -1.0)
        }
    };
    let first = sup_first.get();
    let Some(a) = side(first)? else {
        return Ok(false);
    };
    let Some(b) = side(!first)? else {
        sup_first.set(!first);
        return Ok(false);
    };
    let (inf, sup) = if first { (b, a) } else { (a, b) };
    Ok(super::robust::verdict(inf.value, sup.value))
}

/// The robustness margin: the largest box scaling for which a verdict holds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Margin {
    /// Largest scaling factor found to pass (1 = the box as given).
    pub factor: f64,
    /// The verdict still held at the largest scaling tried (`factor` is a lower bound only).
    pub capped: bool,
    /// Verdict evaluations used.
    pub evaluations: usize,
}

/// [`bisect_margin`] after the verdict at the nominal point (the box scaled by 0):
/// `nominal_holds` false means the condition already fails at the nominal point, which every
/// box about it holds, so no box can pass and the margin is 0 without a search (`evaluations`
/// 0: it counts box verdicts, each a full search). Otherwise exactly [`bisect_margin`]. (Without
/// the check, a loop failing at its nominal plant cost ~50 full searches: the bisection halves
/// towards 0 until its relative tolerance is met at `1e-12`.)
pub fn bisect_margin_from_nominal<V: FnMut(f64) -> Result<bool, RobustError>>(
    nominal_holds: bool,
    verdict: V,
    max_factor: f64,
    rel_tol: f64,
) -> Result<Margin, RobustError> {
    if !(max_factor.is_finite() && max_factor > 0.0) {
        return Err(RobustError::BadFactor { factor: max_factor });
    }
    if !nominal_holds {
        return Ok(Margin {
            factor: 0.0,
            capped: false,
            evaluations: 0,
        });
    }
    bisect_margin(verdict, max_factor, rel_tol)
}

/// Bisection on the box scaling `factor in [0, max_factor]` of a verdict assumed monotone in
/// the scaling (a bigger box holds every smaller one). `verdict(factor)` says whether the
/// condition holds for the box scaled by `factor`.
pub fn bisect_margin<V: FnMut(f64) -> Result<bool, RobustError>>(
    mut verdict: V,
    max_factor: f64,
    rel_tol: f64,
) -> Result<Margin, RobustError> {
    if !(max_factor.is_finite() && max_factor > 0.0) {
        return Err(RobustError::BadFactor { factor: max_factor });
    }
    let mut evaluations = 1;
    if verdict(max_factor)? {
        return Ok(Margin {
            factor: max_factor,
            capped: true,
            evaluations,
        });
    }
    let (mut ok, mut bad) = (0.0, max_factor);
    while bad - ok > rel_tol * bad.max(1e-12) && evaluations < 200 {
        let mid = 0.5 * (ok + bad);
        evaluations += 1;
        if verdict(mid)? {
            ok = mid;
        } else {
            bad = mid;
        }
    }
    Ok(Margin {
        factor: ok,
        capped: false,
        evaluations,
    })
}
