//! Budgeted falsification (issue 15): minimize a score over the unit cube `[0, 1]^d` with at
//! most `budget` evaluations, a score `<= 0` being a failure. Starts first: the box's structured
//! points ([`structured_points`]: the centre, a two-level fractional-factorial design of
//! vertices and its foldover, the face centres), then space-filling scrambled Sobol points;
//! then a projected coordinate pattern search from the best start: all `2 d`
//! neighbours `x +- h_i e_i` (clamped to the cube) are evaluated as one batch, the best
//! improving one is taken, the steps halve when none improves; when every step is below the
//! tolerance the search restarts from the next best unused start with fresh steps.
//!
//! A pure function over a closure (the limit-state function): it knows nothing of the plant.
//! Batches are evaluated in parallel (rayon) and reduced in index order, ties going to the lower
//! index, so the result is the same at any thread count.
use rayon::prelude::*;

/// Options of [`falsify`].
#[derive(Clone, Debug, PartialEq)]
pub struct FalsifyOptions {
    /// Largest number of evaluations.
    pub budget: usize,
    /// Starts (capped at the budget; default a third of it, or the centre and the `2 m` design
    /// vertices of [`structured_points`] when more and they fit in half of it; at least 1): the
    /// structured points first (as many as fit), then scrambled Sobol points.
    pub starts: Option<usize>,
    /// First step of the pattern search, as a fraction of the cube's side.
    pub step: f64,
    /// Smallest step before a restart.
    pub step_tol: f64,
    /// Stop at the first failing evaluation (score `<= 0`).
    pub stop_at_failure: bool,
    /// Seed of the Sobol scrambling.
    pub seed: u32,
}

impl Default for FalsifyOptions {
    fn default() -> Self {
        Self {
            budget: 100,
            starts: None,
            step: 0.25,
            step_tol: 1e-3,
            stop_at_failure: false,
            seed: 0x15,
        }
    }
}

/// The outcome of [`falsify`].
#[derive(Clone, Debug, PartialEq)]
pub struct FalsifyResult {
    /// The lowest score found (`+inf` with no evaluation).
    pub best: f64,
    /// Where (unit cube).
    pub argmin: Vec<f64>,
    /// Evaluations spent.
    pub evaluations: usize,
    /// 1-based index of the first failing evaluation.
    pub first_failure_at: Option<usize>,
    /// Every evaluated point and its score, in evaluation order.
    pub history: Vec<(Vec<f64>, f64)>,
}

/// A NaN score loses every comparison.
fn key(v: f64) -> f64 {
    if v.is_nan() {
        f64::INFINITY
    } else {
        v
    }
}

struct State<'a, F> {
    f: &'a F,
    budget: usize,
    stop_at_failure: bool,
    res: FalsifyResult,
}

impl<F: Fn(&[f64]) -> f64 + Sync> State<'_, F> {
    fn left(&self) -> usize {
        if self.stop_at_failure && self.res.first_failure_at.is_some() {
            0
        } else {
            self.budget - self.res.evaluations
        }
    }

    /// Evaluate a batch (truncated to the budget); the scores in order.
    fn eval(&mut self, mut pts: Vec<Vec<f64>>) -> Vec<f64> {
        pts.truncate(self.left());
        let vals: Vec<f64> = pts
            .par_iter()
            .with_max_len(1)
            .map(|x| (self.f)(x))
            .collect();
        for (x, v) in pts.into_iter().zip(&vals) {
            self.res.evaluations += 1;
            if *v <= 0.0 && self.res.first_failure_at.is_none() {
                self.res.first_failure_at = Some(self.res.evaluations);
            }
            if key(*v) < key(self.res.best) || self.res.argmin.is_empty() {
                self.res.best = *v;
                self.res.argmin = x.clone();
            }
            self.res.history.push((x, *v));
            if self.stop_at_failure && self.res.first_failure_at.is_some() {
                break;
            }
        }
        vals
    }
}

/// The box's structured points, in the order the search evaluates them: the centre; then the
/// vertices of a two-level fractional-factorial design, each followed by its mirror image (the
/// foldover); then the face centres (coordinate `i` at 1, then at 0, the others at 1/2), for
/// `i = 0, 1, ..`. Exact duplicates are dropped.
///
/// The design: the rows `r = 0 .. m-1` of the Sylvester-Hadamard matrix of order `m`, the least
/// power of two above `dim`, `H[r][c] = (-1)^popcount(r & c)`, columns `1 ..= dim` (a vertex
/// coordinate is 1 where `H = +1`, 0 where `H = -1`). Any two distinct nonzero columns are
/// independent over GF(2), so every pair of coordinates takes each of its four corner
/// combinations `m / 4` times among the `m` rows (an orthogonal array of strength 2,
/// resolution III), and with the foldover every triple takes its eight (resolution IV). A
/// failure that needs two parameters at given faces, as on the FE beam (actuator frequency
/// high and its damping low; docs/worst.md), is then met within the first `2 m + 1` points,
/// whatever the other parameters. Row 0 and its mirror are the all-high and all-low vertices.
pub fn structured_points(dim: usize) -> Vec<Vec<f64>> {
    let mut pts: Vec<Vec<f64>> = vec![vec![0.5; dim]];
    if dim == 0 {
        return pts;
    }
    let m = (dim + 1).next_power_of_two();
    for r in 0..m {
        let v: Vec<f64> = (1..=dim)
            .map(|c| {
                if (r & c).count_ones() % 2 == 0 {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let fold: Vec<f64> = v.iter().map(|x| 1.0 - x).collect();
        pts.push(v);
        pts.push(fold);
    }
    for i in 0..dim {
        for end in [1.0, 0.0] {
            let mut x = vec![0.5; dim];
            x[i] = end;
            pts.push(x);
        }
    }
    let mut out: Vec<Vec<f64>> = Vec::with_capacity(pts.len());
    for p in pts {
        if !out.contains(&p) {
            out.push(p);
        }
    }
    out
}

/// Minimize `f` over `[0, 1]^dim` with at most `opts.budget` evaluations.
pub fn falsify<F: Fn(&[f64]) -> f64 + Sync>(
    f: &F,
    dim: usize,
    opts: &FalsifyOptions,
) -> FalsifyResult {
    let mut st = State {
        f,
        budget: opts.budget,
        stop_at_failure: opts.stop_at_failure,
        res: FalsifyResult {
            best: f64::INFINITY,
            argmin: Vec::new(),
            evaluations: 0,
            first_failure_at: None,
            history: Vec::new(),
        },
    };
    if opts.budget == 0 {
        return st.res;
    }
    // default: a third of the budget, but the whole design (centre and 2 m vertices) when it
    // fits in half of it (a small budget, as the margin's searches, would cut the design short)
    let design = 1 + 2 * (dim + 1).next_power_of_two();
    let n0 = opts
        .starts
        .unwrap_or((opts.budget / 3).max(design.min(opts.budget / 2)))
        .clamp(1, opts.budget);
    let mut starts = structured_points(dim);
    starts.truncate(n0);
    let sobol = n0 - starts.len();
    starts.extend((0..sobol as u32).map(|i| {
        (0..dim as u32)
            .map(|j| sobol_burley::sample(i, j, opts.seed) as f64)
            .collect::<Vec<f64>>()
    }));
    let vals = st.eval(starts.clone());
    // starts by score (stable: ties by index)
    let mut order: Vec<usize> = (0..vals.len()).collect();
    order.sort_by(|&a, &b| key(vals[a]).total_cmp(&key(vals[b])));
    let mut next_start = order.into_iter();
    while st.left() > 0 {
        let Some(s) = next_start.next() else { break };
        let (mut x, mut fx) = (starts[s].clone(), key(vals[s]));
        let mut h = vec![opts.step; dim];
        while st.left() > 0 && h.iter().any(|&hi| hi > opts.step_tol) {
            let mut cands = Vec::with_capacity(2 * dim);
            for i in 0..dim {
                if h[i] <= opts.step_tol {
                    continue;
                }
                for dir in [1.0, -1.0] {
                    let c = (x[i] + dir * h[i]).clamp(0.0, 1.0);
                    if c != x[i] {
                        let mut y = x.clone();
                        y[i] = c;
                        cands.push(y);
                    }
                }
            }
            if cands.is_empty() {
                break;
            }
            let vs = st.eval(cands.clone());
            let best = (0..vs.len()).min_by(|&a, &b| key(vs[a]).total_cmp(&key(vs[b])));
            match best {
                Some(b) if key(vs[b]) < fx => {
                    x = cands[b].clone();
                    fx = key(vs[b]);
                }
                _ => h.iter_mut().for_each(|hi| *hi *= 0.5),
            }
        }
    }
    st.res
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(f: &(dyn Fn(&[f64]) -> f64 + Sync), dim: usize, budget: usize) -> FalsifyResult {
        falsify(
            &|x: &[f64]| f(x),
            dim,
            &FalsifyOptions {
                budget,
                ..Default::default()
            },
        )
    }

    #[test]
    fn finds_a_vertex_minimum() {
        // linear: the minimum on the vertex (1, 0, 1, 0, 1), value -3
        let f = |x: &[f64]| -x[0] + x[1] - x[2] + x[3] - x[4];
        let r = run(&f, 5, 200);
        assert!(r.evaluations <= 200);
        assert!((r.best + 3.0).abs() < 1e-12, "{}", r.best);
        assert_eq!(r.argmin, vec![1.0, 0.0, 1.0, 0.0, 1.0]);
    }

    #[test]
    fn finds_a_face_minimum() {
        // the minimum on the face x0 = 0, inside it at (0, 0.3, 0.7)
        let f = |x: &[f64]| x[0] + (x[1] - 0.3).powi(2) + (x[2] - 0.7).powi(2);
        let r = run(&f, 3, 300);
        assert!(r.best < 1e-4, "{} at {:?}", r.best, r.argmin);
        assert_eq!(r.argmin[0], 0.0);
        assert!((r.argmin[1] - 0.3).abs() < 0.01 && (r.argmin[2] - 0.7).abs() < 0.01);
    }

    #[test]
    fn finds_an_interior_minimum() {
        let c = [0.37, 0.61, 0.18, 0.83];
        let f = move |x: &[f64]| -> f64 {
            x.iter().zip(&c).map(|(a, b)| (a - b).powi(2)).sum::<f64>() - 0.01
        };
        let r = run(&f, 4, 400);
        assert!(r.best < -0.01 + 1e-5, "{}", r.best);
        for (a, b) in r.argmin.iter().zip(&c) {
            assert!((a - b).abs() < 0.005, "{:?}", r.argmin);
        }
        // a failure (score <= 0) is found, and its index recorded
        let k = r.first_failure_at.unwrap();
        assert!(r.history[k - 1].1 <= 0.0);
        assert!(r.history[..k - 1].iter().all(|(_, v)| *v > 0.0));
    }

    #[test]
    fn budget_and_stop_at_failure_are_kept() {
        let f = |x: &[f64]| x[0] - 0.5;
        for budget in [1, 2, 7, 50] {
            let r = run(&f, 2, budget);
            assert_eq!(r.evaluations, budget.min(r.history.len()));
            assert!(r.evaluations <= budget);
        }
        let r = falsify(
            &f,
            2,
            &FalsifyOptions {
                budget: 100,
                stop_at_failure: true,
                ..Default::default()
            },
        );
        assert_eq!(Some(r.evaluations), r.first_failure_at);
        assert_eq!(run(&f, 2, 0).evaluations, 0);
    }

    #[test]
    fn structured_points_cover_every_pair_of_faces() {
        for dim in [1, 2, 3, 5, 7, 8, 14, 15, 16] {
            let pts = structured_points(dim);
            assert_eq!(pts[0], vec![0.5; dim]);
            let m = (dim + 1).next_power_of_two();
            let vertices = &pts[1..];
            let nv = vertices
                .iter()
                .take_while(|x| x.iter().all(|&v| v == 0.0 || v == 1.0))
                .count();
            assert!(nv <= 2 * m, "{dim}: {nv} vertices");
            // from 3 parameters on, rows and mirrors are all distinct (at 2 the design is the
            // full factorial, 4 vertices)
            if dim >= 3 {
                assert_eq!(nv, 2 * m, "{dim}: rows and mirrors are distinct");
            }
            // the first m + m (rows and mirrors interleaved) hold every combination of every
            // pair; the first 2 of them the all-high and all-low vertices
            assert_eq!(vertices[0], vec![1.0; dim]);
            assert_eq!(vertices[1], vec![0.0; dim]);
            for a in 0..dim {
                for b in (a + 1)..dim {
                    for (va, vb) in [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)] {
                        let n = vertices[..nv]
                            .iter()
                            .filter(|x| x[a] == va && x[b] == vb)
                            .count();
                        assert_eq!(n, nv / 4, "{dim}: ({a}, {b}) = ({va}, {vb})");
                    }
                }
            }
            // then the 2 d face centres, no duplicate anywhere
            assert_eq!(pts.len(), 1 + nv + if dim == 1 { 0 } else { 2 * dim });
            for (i, p) in pts.iter().enumerate() {
                assert!(!pts[..i].contains(p), "{dim}: duplicate {p:?}");
            }
        }
    }

    #[test]
    fn a_failure_at_two_faces_is_found_among_the_first_vertices() {
        // 14 parameters (as paper.toml); the score fails only near the corner x9 high, x3 low:
        // 1 % of the box, so plain sampling needs ~100 draws; the design meets it by 2 m + 1 = 33
        let f = |x: &[f64]| ((0.9 - x[9]).max(x[3] - 0.1)).max(-1.0);
        let r = falsify(
            &f,
            14,
            &FalsifyOptions {
                budget: 200,
                stop_at_failure: true,
                ..Default::default()
            },
        );
        let k = r.first_failure_at.expect("a failure");
        assert!(k <= 33, "first failure at {k}");
        assert_eq!((r.argmin[9], r.argmin[3]), (1.0, 0.0));
        // Sobol starts alone (the design skipped: starts beyond it) take far longer
        let sobol_first = (0..200u32)
            .position(|i| {
                let x: Vec<f64> = (0..14u32)
                    .map(|j| sobol_burley::sample(i, j, 0x15) as f64)
                    .collect();
                f(&x) <= 0.0
            })
            .map_or(201, |i| i + 1);
        assert!(sobol_first > k, "Sobol {sobol_first} vs design {k}");
    }

    #[test]
    fn nan_scores_never_win() {
        let f = |x: &[f64]| if x[0] < 0.5 { f64::NAN } else { x[0] };
        let r = run(&f, 1, 40);
        assert!((r.best - 0.5).abs() < 1e-2, "{}", r.best);
    }
}
