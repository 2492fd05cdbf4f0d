//! Subset simulation (Au and Beck 2001) of a small failure probability `P(g(Z) <= 0)`, `Z`
//! standard normal in `d` dimensions, for a limit-state function `g` given as a closure (it
//! knows nothing of the plant; the workbench maps each coordinate to the unit cube through the
//! normal CDF).
//!
//! Level 0 draws `n` independent samples. At each level the threshold `c_j` is the
//! `p0`-quantile of the scores (the midpoint of the `n p0`-th and `(n p0 + 1)`-th smallest);
//! when it reaches 0 the estimate is `p0^j * (failures among the level's samples) / n`. Else
//! the `n p0` samples below it seed Markov chains of length `1 / p0` (modified Metropolis: per
//! component a unit-variance normal proposal accepted with the ratio of the standard normal
//! densities, then the whole candidate accepted when its score is below `c_j`, else the chain
//! stays). After `max_levels` thresholds above 0 it stops ([`SubsetStatus`]): with failures
//! among the last level's samples it estimates `p0^max * (failures) / n`; without, it reports
//! the upper bound `P < p0^max` only when the chains were still making progress, and
//! *undecided* when they stalled (a threshold that did not fall, a level whose seeds were all
//! one point or whose chains accepted no move, or thresholds that levelled off: at the last
//! level's pace more than `max_levels` further levels to reach 0). Undecided gives no estimate;
//! its interval is level 0's Clopper-Pearson interval (level 0 is plain sampling).
//!
//! Interval: the coefficient of variation `delta` of Au and Beck, `delta^2 = sum_j delta_j^2`
//! with `delta_0^2 = (1 - P_0) / (n P_0)` and, for a conditional level of chains,
//! `delta_j^2 = (1 - P_j) / (n P_j) (1 + gamma_j)`, `gamma_j = 2 sum_{k=1}^{N_s - 1}
//! (1 - k / N_s) R_j(k) / R_j(0)`, `R_j(k)` the lag-`k` autocovariance of the chains'
//! indicators of the next threshold; then the lognormal interval
//! `P exp(-+ z sqrt(ln(1 + delta^2)))`, `z` the normal quantile of the confidence.
//!
//! Chains run in parallel, each from its own seed (master, level, chain), and are collected in
//! order: the result is the same at any thread count.
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use statrs::distribution::{ContinuousCDF, Normal};

/// Options of [`subset_simulation`].
#[derive(Clone, Debug, PartialEq)]
pub struct SubsetOptions {
    /// Samples per level.
    pub n: usize,
    /// Conditional probability of each level.
    pub p0: f64,
    /// Most conditional levels (thresholds above 0) before reporting an upper bound.
    pub max_levels: usize,
    /// Seed.
    pub seed: u64,
    /// Confidence of the interval.
    pub confidence: f64,
}

impl Default for SubsetOptions {
    fn default() -> Self {
        Self {
            n: 1000,
            p0: 0.1,
            max_levels: 8,
            seed: 0x005a_b5e7,
            confidence: 0.95,
        }
    }
}

/// One level of a subset simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct SubsetLevel {
    /// The threshold of the level (the last: 0).
    pub threshold: f64,
    /// Its conditional probability estimate.
    pub p: f64,
    /// Its squared coefficient of variation.
    pub delta2: f64,
    /// The chain-correlation factor (0 for level 0).
    pub gamma: f64,
    /// Distinct points among the seeds of the chains from this threshold (0 for the last
    /// level, which seeds none).
    pub distinct_seeds: usize,
    /// Moves the chains from this threshold accepted.
    pub moves: usize,
}

/// How a subset simulation ended.
#[derive(Clone, Debug, PartialEq)]
pub enum SubsetStatus {
    /// A threshold reached 0, or the last level's samples hold failures: `p` estimates P.
    Estimate,
    /// `max_levels` thresholds above 0, no failure seen, the chains still making progress:
    /// `P < p` (`p = p0^max_levels`), the interval `[0, p exp(z s)]`.
    Bound,
    /// As [`SubsetStatus::Bound`] but the chains stalled (the reason): no estimate and no bound
    /// from the chains; the interval is level 0's Clopper-Pearson interval.
    Undecided(String),
}

/// The outcome of [`subset_simulation`].
#[derive(Clone, Debug, PartialEq)]
pub struct SubsetResult {
    /// The estimate (the bound when `upper_bound`).
    pub p: f64,
    /// The interval.
    pub ci: (f64, f64),
    /// The coefficient of variation.
    pub cov: f64,
    /// Evaluations of `g`.
    pub evaluations: usize,
    /// Failures (`g <= 0`) among the last level's samples.
    pub failures: usize,
    /// The levels.
    pub levels: Vec<SubsetLevel>,
    /// No threshold reached 0 within `max_levels` and no failure seen, the chains making
    /// progress: `p` is an upper bound, `P < p` ([`SubsetStatus::Bound`]).
    pub upper_bound: bool,
    /// How it ended (`p` is NaN when undecided).
    pub status: SubsetStatus,
    /// Failures among level 0's `n` independent samples.
    pub level0_failures: usize,
}

fn rng(seed: u64, level: u64, k: u64) -> Pcg64Mcg {
    let h = crate::stats::seeds::run_seed(seed, 0x5b5e_0000 + level, k);
    Pcg64Mcg::seed_from_u64(h)
}

/// A point of the standard normal space and its score.
type Sample = (Vec<f64>, f64);

fn key(v: f64) -> f64 {
    if v.is_nan() {
        f64::INFINITY
    } else {
        v
    }
}

/// Au and Beck's gamma of one level: `chains[c][l]` the indicator of sample `l` of chain `c`.
fn gamma(chains: &[Vec<bool>], p: f64) -> f64 {
    let ns = chains.iter().map(Vec::len).min().unwrap_or(0);
    let nc = chains.len();
    if ns < 2 || nc == 0 {
        return 0.0;
    }
    let n = (nc * ns) as f64;
    let r0 = p - p * p;
    if r0 <= 0.0 {
        return 0.0;
    }
    let mut g = 0.0;
    for k in 1..ns {
        let mut s = 0.0;
        for c in chains {
            for l in 0..ns - k {
                s += f64::from(u8::from(c[l] && c[l + k]));
            }
        }
        let rk = s / (n - (k * nc) as f64) - p * p;
        g += 2.0 * (1.0 - k as f64 / ns as f64) * rk / r0;
    }
    g.max(0.0)
}

/// Estimate `P(g(Z) <= 0)`.
pub fn subset_simulation<G: Fn(&[f64]) -> f64 + Sync>(
    g: &G,
    dim: usize,
    opts: &SubsetOptions,
) -> SubsetResult {
    let n = opts.n.max(1);
    let nc = ((n as f64 * opts.p0).round() as usize).clamp(1, n);
    let ns = n.div_ceil(nc);
    let z_conf = Normal::new(0.0, 1.0)
        .map(|d| d.inverse_cdf(0.5 + opts.confidence / 2.0))
        .unwrap_or(1.96);
    // level 0
    let mut samples: Vec<(Vec<f64>, f64)> = (0..n as u64)
        .into_par_iter()
        .map(|i| {
            let mut r = rng(opts.seed, 0, i);
            let z: Vec<f64> = (0..dim).map(|_| r.sample(StandardNormal)).collect();
            let v = g(&z);
            (z, v)
        })
        .collect();
    let mut evaluations = n;
    let level0_failures = samples.iter().filter(|s| s.1 <= 0.0).count();
    let mut chains_of_level: Option<Vec<Vec<usize>>> = None; // sample indices per chain
    let mut levels = Vec::new();
    let mut p_acc = 1.0;
    let mut delta2 = 0.0;
    let finish = |samples: &[(Vec<f64>, f64)],
                  chains: &Option<Vec<Vec<usize>>>,
                  threshold: f64,
                  p_acc: f64,
                  delta2: f64,
                  levels: &mut Vec<SubsetLevel>|
     -> (f64, f64, usize) {
        let ind: Vec<bool> = samples.iter().map(|s| s.1 <= threshold).collect();
        let k = ind.iter().filter(|&&b| b).count();
        let p = k as f64 / samples.len() as f64;
        let gm = chains.as_ref().map_or(0.0, |ch| {
            let c: Vec<Vec<bool>> = ch
                .iter()
                .map(|c| c.iter().map(|&i| ind[i]).collect())
                .collect();
            gamma(&c, p)
        });
        let d2 = if p > 0.0 {
            (1.0 - p) / (p * samples.len() as f64) * (1.0 + gm)
        } else {
            f64::INFINITY
        };
        levels.push(SubsetLevel {
            threshold,
            p,
            delta2: d2,
            gamma: gm,
            distinct_seeds: 0,
            moves: 0,
        });
        (p_acc * p, delta2 + d2, k)
    };
    for level in 1..=opts.max_levels + 1 {
        let mut order: Vec<usize> = (0..samples.len()).collect();
        order.sort_by(|&a, &b| key(samples[a].1).total_cmp(&key(samples[b].1)));
        let c = if nc < samples.len() {
            0.5 * (key(samples[order[nc - 1]].1) + key(samples[order[nc]].1))
        } else {
            key(samples[order[nc - 1]].1)
        };
        if c <= 0.0 {
            let (p, d2, k) = finish(&samples, &chains_of_level, 0.0, p_acc, delta2, &mut levels);
            return result(p, d2, z_conf, evaluations, k, levels, level0_failures);
        }
        if level > opts.max_levels {
            break;
        }
        // the conditional level: p0 by construction, its cov from the chains' indicators
        let (_, d2, _) = finish(&samples, &chains_of_level, c, 1.0, 0.0, &mut levels);
        if let Some(last) = levels.last_mut() {
            last.threshold = c;
        }
        p_acc *= nc as f64 / samples.len() as f64;
        delta2 += d2;
        // chains from the nc seeds below c
        let seeds: Vec<(Vec<f64>, f64)> = order[..nc].iter().map(|&i| samples[i].clone()).collect();
        let mut distinct: Vec<&Vec<f64>> = seeds.iter().map(|s| &s.0).collect();
        distinct.sort_by(|a, b| {
            a.iter()
                .zip(b.iter())
                .map(|(x, y)| x.total_cmp(y))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        distinct.dedup();
        let distinct_seeds = distinct.len();
        let chains: Vec<(Vec<Sample>, usize)> = seeds
            .into_par_iter()
            .with_max_len(1)
            .enumerate()
            .map(|(ci, (z0, v0))| {
                let mut r = rng(opts.seed, level as u64, ci as u64);
                let mut chain = Vec::with_capacity(ns);
                let mut moves = 0;
                let (mut z, mut v) = (z0, v0);
                chain.push((z.clone(), v));
                for _ in 1..ns {
                    let mut cand = z.clone();
                    for x in cand.iter_mut() {
                        let xi: f64 = *x + r.sample::<f64, _>(StandardNormal);
                        let ratio = (-0.5 * (xi * xi - *x * *x)).exp();
                        if r.random::<f64>() < ratio.min(1.0) {
                            *x = xi;
                        }
                    }
                    if cand != z {
                        let vc = g(&cand);
                        if vc <= c {
                            z = cand;
                            v = vc;
                            moves += 1;
                        }
                        chain.push((z.clone(), v));
                        // counted below by the evaluations of the candidates
                    } else {
                        chain.push((z.clone(), v));
                    }
                }
                (chain, moves)
            })
            .collect();
        if let Some(last) = levels.last_mut() {
            last.distinct_seeds = distinct_seeds;
            last.moves = chains.iter().map(|c| c.1).sum();
        }
        let mut next = Vec::with_capacity(n);
        let mut idx = Vec::with_capacity(chains.len());
        for (ch, _) in chains {
            let mut ids = Vec::with_capacity(ch.len());
            for s in ch {
                if next.len() < n {
                    ids.push(next.len());
                    next.push(s);
                }
            }
            idx.push(ids);
        }
        // every chain step after the seed evaluates one candidate (or none when the proposal
        // moved no component; count it anyway as an upper bound of the cost)
        evaluations += next.len() - nc;
        samples = next;
        chains_of_level = Some(idx);
    }
    // no threshold reached 0 within max_levels
    let k = samples.iter().filter(|s| s.1 <= 0.0).count();
    if k > 0 {
        // failures among the last level's samples: the conditional estimate k / n
        let (p, d2, k) = finish(&samples, &chains_of_level, 0.0, p_acc, delta2, &mut levels);
        return result(p, d2, z_conf, evaluations, k, levels, level0_failures);
    }
    let ci0 =
        crate::stats::binomial::clopper_pearson(level0_failures as u64, n as u64, opts.confidence);
    match stalled(&levels, opts.max_levels) {
        Some(why) => SubsetResult {
            p: f64::NAN,
            ci: ci0,
            cov: f64::NAN,
            evaluations,
            failures: 0,
            levels,
            upper_bound: false,
            status: SubsetStatus::Undecided(why),
            level0_failures,
        },
        None => {
            let s = (1.0 + delta2).ln().sqrt();
            SubsetResult {
                p: p_acc,
                ci: (0.0, (p_acc * (z_conf * s).exp()).min(1.0)),
                cov: delta2.sqrt(),
                evaluations,
                failures: 0,
                levels,
                upper_bound: true,
                status: SubsetStatus::Bound,
                level0_failures,
            }
        }
    }
}

/// Why the chains of a run that reached `max_levels` thresholds above 0 stalled, if they did:
/// a threshold not below the one before, a level whose seeds were all one point or whose chains
/// accepted no move, or thresholds that levelled off (at the last level's pace,
/// `c_m / (c_{m-1} - c_m)`, more than `max_levels` further levels to reach 0).
pub fn stalled(levels: &[SubsetLevel], max_levels: usize) -> Option<String> {
    for (j, l) in levels.iter().enumerate() {
        if j > 0 && l.threshold >= levels[j - 1].threshold {
            return Some(format!(
                "the threshold did not fall at level {} ({} after {})",
                j + 1,
                l.threshold,
                levels[j - 1].threshold
            ));
        }
        if l.distinct_seeds == 1 {
            return Some(format!("the seeds of level {} were all one point", j + 1));
        }
        if l.moves == 0 {
            return Some(format!("the chains of level {} accepted no move", j + 1));
        }
    }
    if let [.., a, b] = levels {
        let pace = b.threshold / (a.threshold - b.threshold);
        if pace > max_levels as f64 {
            return Some(format!(
                "the thresholds levelled off: {} to {} at the last level, at that pace {:.0} more \
                 levels to reach 0",
                a.threshold, b.threshold, pace
            ));
        }
    }
    None
}

fn result(
    p: f64,
    delta2: f64,
    z: f64,
    evaluations: usize,
    failures: usize,
    levels: Vec<SubsetLevel>,
    level0_failures: usize,
) -> SubsetResult {
    let ci = if p > 0.0 && delta2.is_finite() {
        let s = (1.0 + delta2).ln().sqrt();
        (p * (-z * s).exp(), (p * (z * s).exp()).min(1.0))
    } else {
        (0.0, f64::NAN)
    };
    SubsetResult {
        p,
        ci,
        cov: delta2.sqrt(),
        evaluations,
        failures,
        levels,
        upper_bound: false,
        status: SubsetStatus::Estimate,
        level0_failures,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_is_zero_for_independent_constant_chains_and_positive_for_sticky_ones() {
        // sticky chains: each chain all true or all false
        let ch: Vec<Vec<bool>> = (0..10).map(|c| vec![c < 3; 10]).collect();
        assert!(gamma(&ch, 0.3) > 5.0);
        let alt: Vec<Vec<bool>> = (0..10)
            .map(|c| (0..10).map(|l| (c + l) % 10 < 3).collect())
            .collect();
        assert!(gamma(&alt, 0.3) < gamma(&ch, 0.3));
    }

    #[test]
    fn a_level_zero_answer_is_plain_monte_carlo() {
        // P = 0.5: the first threshold is at or below 0
        let g = |z: &[f64]| z[0];
        let r = subset_simulation(&g, 2, &SubsetOptions::default());
        assert!((r.p - 0.5).abs() < 0.05, "{}", r.p);
        assert_eq!(r.levels.len(), 1);
        assert_eq!(r.evaluations, 1000);
    }

    #[test]
    fn a_constant_score_is_undecided_not_a_bound() {
        // the threshold cannot fall: the estimator of P(g <= c) is broken by the ties
        let g = |_: &[f64]| 1.0 + 0.0;
        let r = subset_simulation(
            &g,
            2,
            &SubsetOptions {
                n: 100,
                ..Default::default()
            },
        );
        assert!(!r.upper_bound);
        assert!(r.p.is_nan());
        match &r.status {
            SubsetStatus::Undecided(why) => assert!(why.contains("did not fall"), "{why}"),
            s => panic!("{s:?}"),
        }
        // level 0's plain sampling: 0 of 100, Clopper-Pearson [0, 0.036]
        assert_eq!(r.ci.0, 0.0);
        assert!(
            (r.ci.1 - (1.0 - 0.025f64.powf(0.01))).abs() < 1e-12,
            "{:?}",
            r.ci
        );
    }

    #[test]
    fn a_far_linear_failure_is_a_bound() {
        // beta = 8 (P = 6e-16): the thresholds fall steadily and stop short of 0 after 8 levels
        let g = |z: &[f64]| 8.0 - z[0];
        let r = subset_simulation(
            &g,
            2,
            &SubsetOptions {
                n: 500,
                ..Default::default()
            },
        );
        assert_eq!(r.status, SubsetStatus::Bound, "{:?}", r.levels);
        assert!(r.upper_bound && (r.p - 1e-8).abs() < 1e-20);
        assert!(r.ci.0 == 0.0 && r.ci.1 > r.p, "{:?}", r.ci);
    }

    #[test]
    fn a_decoy_margin_that_levels_off_is_undecided() {
        // the failure (z0 > 5.5, P = 1.9e-8, above the 1e-8 a bound would claim) is a jump the
        // score does not see coming; the score's smooth part levels off at 0.5
        let g = |z: &[f64]| {
            if z[0] > 5.5 {
                -1.0
            } else {
                0.5 + 0.01 * (-z[1] * z[1]).exp()
            }
        };
        let r = subset_simulation(
            &g,
            2,
            &SubsetOptions {
                n: 200,
                ..Default::default()
            },
        );
        assert!(!r.upper_bound);
        match &r.status {
            SubsetStatus::Undecided(_) => {}
            s => panic!("{s:?} {:?}", r.levels),
        }
    }
}
