//! Per-run seed streams: a run's random numbers depend only on (master seed, stream, run index),
//! never on which thread or shard computes it. Used by the Monte Carlo batches and by the
//! samplers of stats (subset simulation).
use rand::SeedableRng;

/// SplitMix64 finalizer: a well-mixed 64-bit hash.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of run `i` (and of a purpose `stream`, so that plant draws, sensor noise and pulse
/// times of one run are independent): a hash of (master, stream, i).
pub fn run_seed(master: u64, stream: u64, i: u64) -> u64 {
    mix64(mix64(master ^ mix64(stream)) ^ i)
}

/// A generator seeded for run `i` and a stream.
pub fn run_rng(master: u64, stream: u64, i: u64) -> rand_pcg::Pcg64Mcg {
    rand_pcg::Pcg64Mcg::seed_from_u64(run_seed(master, stream, i))
}
