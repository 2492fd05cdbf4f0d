//! The incremental-stability test (SPEC 3b): each run is repeated on the same plant draw with
//! small force pulses on the cart; per module, the difference `delta_e = e_pulsed - e_plain` is
//! the free response of the loop linearized along its own trajectory. A transient decays when
//! `max |delta_e|` over the last quarter of its window, divided by its peak, is below the
//! threshold.
use crate::config::CheckOptions;
use crate::sim::{Pulse, Trace};
use rand::Rng;
use serde::Serialize;

/// The pulse times of run `i`: one pulse at a random time early in each of `pulse_count`
/// equal slots after `pulse_start`, so that every transient has most of a slot to decay.
pub fn pulse_schedule(ck: &CheckOptions, duration: f64, rng: &mut impl Rng) -> Vec<Pulse> {
    let slot = (duration - ck.pulse_start) / ck.pulse_count as f64;
    let force = ck.pulse_impulse / ck.pulse_duration;
    (0..ck.pulse_count)
        .map(|j| {
            let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
            Pulse {
                t: ck.pulse_start + j as f64 * slot + rng.random::<f64>() * 0.2 * slot,
                duration: ck.pulse_duration,
                force: sign * force,
            }
        })
        .collect()
}

/// Decay ratios of one module's transients.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModuleDecay {
    /// Tail/peak ratio of each transient (NaN when a run ended inside the window).
    pub ratios: Vec<f64>,
    /// The largest ratio.
    pub max_ratio: f64,
    /// Every transient decayed below the threshold.
    pub pass: bool,
}

/// The decay ratio of every transient, per module (order of [`MODULES`]).
pub fn decay(plain: &Trace, pulsed: &Trace, pulses: &[Pulse], threshold: f64) -> [ModuleDecay; 3] {
    let n = plain.samples.len().min(pulsed.samples.len());
    let t_s = plain.sample_period;
    let end_t = n as f64 * t_s;
    let horizon = plain.samples.len() as f64 * t_s;
    // every module's ratios in one pass over each window (the tail is inside the window)
    let mut ratios: [Vec<f64>; 3] = std::array::from_fn(|_| Vec::with_capacity(pulses.len()));
    for (j, p) in pulses.iter().enumerate() {
        let t1 = pulses.get(j + 1).map_or(horizon, |q| q.t);
        if t1 > end_t + 1e-9 {
            for r in &mut ratios {
                r.push(f64::NAN);
            }
            continue;
        }
        let k0 = (p.t / t_s).round() as usize;
        let k1 = ((t1 / t_s).round() as usize).min(n);
        let kq = k0 + (3 * (k1 - k0)) / 4;
        let (mut peak, mut tail) = ([0.0f64; 3], [0.0f64; 3]);
        for k in k0..k1 {
            let a = pulsed.samples[k].module_errors();
            let b = plain.samples[k].module_errors();
            for (m, (pk, tl)) in peak.iter_mut().zip(tail.iter_mut()).enumerate() {
                let d = (a[m].0 - b[m].0).abs();
                *pk = pk.max(d);
                if k >= kq {
                    *tl = tl.max(d);
                }
            }
        }
        for ((r, pk), tl) in ratios.iter_mut().zip(peak).zip(tail) {
            r.push(if pk > 0.0 { tl / pk } else { 0.0 });
        }
    }
    let mut ratios = ratios.into_iter();
    std::array::from_fn(|_| {
        let ratios = ratios.next().unwrap_or_default();
        // a window cut by divergence counts as not decayed
        let max_ratio = ratios
            .iter()
            .map(|r| if r.is_nan() { f64::INFINITY } else { *r })
            .fold(0.0, f64::max);
        ModuleDecay {
            pass: max_ratio < threshold,
            max_ratio,
            ratios,
        }
    })
}
