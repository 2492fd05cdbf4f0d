//! Per-run seeds and unit-cube samplers. Run i's point depends only on (master seed, i, the
//! batch size for Latin hypercubes), never on which thread or shard computes it.
use super::uncertainty::SamplerKind;
use rand::Rng;

pub use crate::stats::seeds::{mix64, run_rng, run_seed};

/// Seed streams.
pub mod stream {
    /// The plant/uncertainty draw.
    pub const DRAW: u64 = 1;
    /// Sensor noise.
    pub const NOISE: u64 = 2;
    /// Pulse times of the incremental test.
    pub const PULSES: u64 = 3;
    /// Latin-hypercube permutations.
    pub const LHS: u64 = 4;
    /// The plant draws of `mmi tune`'s score (disjoint from `DRAW`, which the comparison and
    /// the check are judged on).
    pub const TUNE: u64 = 5;
    /// The sensor noise of `mmi tune`'s draws.
    pub const TUNE_NOISE: u64 = 6;
}

/// Unit-cube points for a batch of `n` runs in `dim` dimensions.
#[derive(Clone, Debug)]
pub struct Sampler {
    kind: SamplerKind,
    master: u64,
    n: usize,
    dim: usize,
    // Latin hypercube: per dimension, the stratum of each run
    strata: Vec<Vec<u32>>,
}

impl Sampler {
    /// A sampler for `n` runs of `dim` dimensions.
    pub fn new(kind: SamplerKind, master: u64, n: usize, dim: usize) -> Self {
        let strata = if kind == SamplerKind::Lhs {
            (0..dim)
                .map(|j| {
                    let mut perm: Vec<u32> = (0..n as u32).collect();
                    let mut rng = run_rng(master, stream::LHS, j as u64);
                    // Fisher-Yates, deterministic from (master, j)
                    for i in (1..perm.len()).rev() {
                        let k = rng.random_range(0..=i);
                        perm.swap(i, k);
                    }
                    perm
                })
                .collect()
        } else {
            Vec::new()
        };
        Self {
            kind,
            master,
            n,
            dim,
            strata,
        }
    }

    /// The point of run `i` in `[0, 1)^dim`.
    pub fn point(&self, i: usize) -> Vec<f64> {
        let mut rng = run_rng(self.master, stream::DRAW, i as u64);
        match self.kind {
            SamplerKind::Random => (0..self.dim).map(|_| rng.random::<f64>()).collect(),
            SamplerKind::Lhs => (0..self.dim)
                .map(|j| (self.strata[j][i] as f64 + rng.random::<f64>()) / self.n as f64)
                .collect(),
            SamplerKind::Sobol => {
                let seed = (self.master ^ (self.master >> 32)) as u32;
                (0..self.dim)
                    .map(|j| sobol_burley::sample(i as u32, j as u32, seed) as f64)
                    .collect()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lhs_has_one_point_per_stratum() {
        let s = Sampler::new(SamplerKind::Lhs, 42, 50, 3);
        for j in 0..3 {
            let mut hit = [false; 50];
            for i in 0..50 {
                let u = s.point(i)[j];
                hit[(u * 50.0) as usize] = true;
            }
            assert!(hit.iter().all(|&h| h), "dimension {j}");
        }
    }

    #[test]
    fn points_depend_only_on_index() {
        for kind in [SamplerKind::Random, SamplerKind::Lhs, SamplerKind::Sobol] {
            let a = Sampler::new(kind, 7, 100, 4);
            let b = Sampler::new(kind, 7, 100, 4);
            assert_eq!(a.point(37), b.point(37));
            assert_ne!(a.point(37), a.point(38));
            assert!(a.point(5).iter().all(|&u| (0.0..1.0).contains(&u)));
        }
    }

    #[test]
    fn sobol_is_more_uniform_than_random() {
        // star-discrepancy proxy: worst error of the empirical CDF in 1-D at n = 256
        let err = |kind| {
            let s = Sampler::new(kind, 3, 256, 1);
            let mut v: Vec<f64> = (0..256).map(|i| s.point(i)[0]).collect();
            v.sort_by(f64::total_cmp);
            v.iter()
                .enumerate()
                .map(|(i, &u)| (u - (i as f64 + 0.5) / 256.0).abs())
                .fold(0.0, f64::max)
        };
        assert!(err(SamplerKind::Sobol) < 0.5 * err(SamplerKind::Random));
    }
}
