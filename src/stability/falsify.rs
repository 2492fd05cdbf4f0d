//! Budgeted falsification (issue 15): minimize a score over the unit cube `[0, 1]^d` with at
//! most `budget` evaluations, a score `<= 0` being a failure. Space-filling starts (scrambled
//! Sobol points), then a projected coordinate pattern search from the best start: all `2 d`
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
    /// Space-filling starts (capped at the budget; default a third of it, at least 1).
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
        let vals: Vec<f64> = pts.par_iter().map(|x| (self.f)(x)).collect();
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
    let n0 = opts.starts.unwrap_or(opts.budget / 3).clamp(1, opts.budget);
    let starts: Vec<Vec<f64>> = (0..n0 as u32)
        .map(|i| {
            (0..dim as u32)
                .map(|j| sobol_burley::sample(i, j, opts.seed) as f64)
                .collect()
        })
        .collect();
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
    fn nan_scores_never_win() {
        let f = |x: &[f64]| if x[0] < 0.5 { f64::NAN } else { x[0] };
        let r = run(&f, 1, 40);
        assert!((r.best - 0.5).abs() < 1e-2, "{}", r.best);
    }
}
