//! The incremental-stability test (SPEC 3b): each run is repeated on the same plant draw with
//! small force pulses on the cart; per module, the difference `delta_e = e_pulsed - e_plain` is
//! the free response of the loop linearized along its own trajectory. A transient decays when
//! `max |delta_e|` over the last quarter of its window, divided by its peak, is below the
//! threshold. A transient with no response at all (peak 0: the pulse moved nothing the module
//! sees) has no ratio: it is not evidence of decay, and the module's test is undecided
//! ([`ModuleDecay::no_response`]), which counts as not passing.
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

/// The pulses of [`pulse_schedule`] from `2 * pulse_count` unit-cube coordinates instead of a
/// generator (subset simulation's limit state, docs/worst.md): pulse `j`'s sign `+` when
/// `u[2 j] < 1/2`, its time offset `u[2 j + 1] * 0.2 * slot` into its slot. The same law as
/// [`pulse_schedule`]'s draws (a fair sign, a uniform offset), other realizations.
pub fn pulse_schedule_at(ck: &CheckOptions, duration: f64, u: &[f64]) -> Vec<Pulse> {
    let slot = (duration - ck.pulse_start) / ck.pulse_count as f64;
    let force = ck.pulse_impulse / ck.pulse_duration;
    (0..ck.pulse_count)
        .map(|j| {
            let sign = if u[2 * j] < 0.5 { 1.0 } else { -1.0 };
            Pulse {
                t: ck.pulse_start + j as f64 * slot + u[2 * j + 1] * 0.2 * slot,
                duration: ck.pulse_duration,
                force: sign * force,
            }
        })
        .collect()
}

/// Decay ratios of one module's transients.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModuleDecay {
    /// Tail/peak ratio of each transient (NaN when a run ended inside the window or when the
    /// pulse produced no response).
    pub ratios: Vec<f64>,
    /// The largest ratio (infinite when a window was cut by divergence; transients without
    /// a response are left out).
    pub max_ratio: f64,
    /// Transients whose pulse produced no response (peak `|delta e|` exactly 0).
    pub no_response: usize,
    /// Every transient decayed below the threshold (false when one had no response: the
    /// test is then undecided, see [`ModuleDecay::undecided`]).
    pub pass: bool,
}

impl ModuleDecay {
    /// The test could not judge every transient: a pulse produced no response.
    pub fn undecided(&self) -> bool {
        self.no_response > 0
    }

    /// Why the test is undecided, if it is.
    pub fn reason(&self) -> Option<String> {
        self.undecided().then(|| {
            format!(
                "{} of {} pulses produced no response (peak |delta e| = 0): no evidence of decay",
                self.no_response,
                self.ratios.len()
            )
        })
    }
}

/// The decay ratio of every transient, per module (order of [`MODULES`]).
pub fn decay(plain: &Trace, pulsed: &Trace, pulses: &[Pulse], threshold: f64) -> [ModuleDecay; 3] {
    let n = plain.samples.len().min(pulsed.samples.len());
    let t_s = plain.sample_period;
    let end_t = n as f64 * t_s;
    let horizon = plain.samples.len() as f64 * t_s;
    // every module's ratios in one pass over each window (the tail is inside the window)
    let mut ratios: [Vec<f64>; 3] = std::array::from_fn(|_| Vec::with_capacity(pulses.len()));
    let mut cut = vec![false; pulses.len()];
    let mut silent = [0usize; 3];
    for (j, p) in pulses.iter().enumerate() {
        let t1 = pulses.get(j + 1).map_or(horizon, |q| q.t);
        if t1 > end_t + 1e-9 {
            cut[j] = true;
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
        for (((r, pk), tl), s) in ratios.iter_mut().zip(peak).zip(tail).zip(&mut silent) {
            if pk > 0.0 {
                r.push(tl / pk);
            } else {
                // no response: no ratio, and no evidence of decay
                *s += 1;
                r.push(f64::NAN);
            }
        }
    }
    let mut ratios = ratios.into_iter();
    let mut silent = silent.into_iter();
    std::array::from_fn(|_| {
        let ratios = ratios.next().unwrap_or_default();
        let no_response = silent.next().unwrap_or_default();
        // a window cut by divergence counts as not decayed; one without a response is left
        // out of the largest ratio (it has none) and makes the test undecided
        let max_ratio = ratios
            .iter()
            .zip(&cut)
            .filter_map(|(r, &c)| {
                if c {
                    Some(f64::INFINITY)
                } else if r.is_nan() {
                    None
                } else {
                    Some(*r)
                }
            })
            .fold(0.0, f64::max);
        ModuleDecay {
            pass: max_ratio < threshold && no_response == 0,
            max_ratio,
            no_response,
            ratios,
        }
    })
}

#[cfg(test)]
mod tests {
    //! The 3b test on constructed transients whose tail/peak ratio is known exactly.
    use super::*;
    use crate::sim::{Sample, StopReason};

    const T_S: f64 = 0.01;
    const N: usize = 400;

    fn trace(n: usize, f: impl Fn(usize) -> [f64; 3]) -> Trace {
        Trace {
            sample_period: T_S,
            samples: (0..n)
                .map(|k| {
                    let [y, x, force] = f(k);
                    Sample {
                        t: k as f64 * T_S,
                        y,
                        x,
                        f: force,
                        ..Sample::default()
                    }
                })
                .collect(),
            stations: Vec::new(),
            stations_w: Vec::new(),
            stop: StopReason::Horizon,
        }
    }

    #[test]
    fn pulses_from_coordinates_follow_the_generator_s_law() {
        // the ends of each coordinate give the ends of the generator's ranges: a sign each
        // way, the offset 0 and 0.2 slot into the slot
        let ck = crate::config::CheckOptions::default();
        let dur = 10.0;
        let slot = (dur - ck.pulse_start) / ck.pulse_count as f64;
        let n = ck.pulse_count;
        let lo = pulse_schedule_at(&ck, dur, &vec![0.0; 2 * n]);
        let hi = pulse_schedule_at(&ck, dur, &vec![0.999_999; 2 * n]);
        let mut rng = rand_pcg::Pcg64Mcg::new(7);
        let drawn: Vec<Vec<Pulse>> = (0..200)
            .map(|_| pulse_schedule(&ck, dur, &mut rng))
            .collect();
        for j in 0..n {
            let t0 = ck.pulse_start + j as f64 * slot;
            assert_eq!(lo[j].t, t0);
            assert!((hi[j].t - (t0 + 0.2 * slot)).abs() < 1e-5 * slot);
            assert!(lo[j].force > 0.0 && hi[j].force < 0.0);
            assert_eq!(lo[j].force, -hi[j].force);
            assert_eq!(lo[j].duration, ck.pulse_duration);
            // the generator's draws lie in the same range, with the same two forces
            for d in &drawn {
                assert!(d[j].t >= lo[j].t && d[j].t <= t0 + 0.2 * slot);
                assert!(d[j].force == lo[j].force || d[j].force == hi[j].force);
            }
        }
    }

    fn pulses() -> Vec<Pulse> {
        [1.0, 2.0, 3.0]
            .iter()
            .map(|&t| Pulse {
                t,
                duration: 0.005,
                force: 1.0,
            })
            .collect()
    }

    /// A pulsed run whose difference from the plain one is, in each pulse window of module
    /// `m`, a peak `peak` at the pulse and `tail[j]` over the window's last quarter.
    fn pulsed(m: usize, peak: f64, tail: [f64; 3]) -> Trace {
        let p = pulses();
        trace(N, |k| {
            let mut v = [0.0; 3];
            for (j, q) in p.iter().enumerate() {
                let k0 = (q.t / T_S).round() as usize;
                let k1 = p.get(j + 1).map_or(N, |r| (r.t / T_S).round() as usize);
                let kq = k0 + 3 * (k1 - k0) / 4;
                if k == k0 {
                    v[m] = peak;
                } else if (kq..k1).contains(&k) {
                    v[m] = tail[j];
                }
            }
            v
        })
    }

    #[test]
    fn ratio_just_below_the_threshold_passes_at_it_fails() {
        let plain = trace(N, |_| [0.0; 3]);
        for m in 0..3 {
            for sign in [1.0, -1.0] {
                let ok = decay(
                    &plain,
                    &pulsed(m, sign, [0.01, 0.0999, 0.02]),
                    &pulses(),
                    0.1,
                );
                assert!(ok[m].pass, "module {m}");
                assert!(
                    (ok[m].max_ratio - 0.0999).abs() < 1e-12,
                    "{}",
                    ok[m].max_ratio
                );
                assert_eq!(ok[m].ratios.len(), 3);
                let bad = decay(
                    &plain,
                    &pulsed(m, sign, [0.01, 0.1001, 0.02]),
                    &pulses(),
                    0.1,
                );
                assert!(!bad[m].pass, "module {m}: ratio 0.1001 passes");
                let at = decay(&plain, &pulsed(m, sign, [0.01, 0.02, 0.1]), &pulses(), 0.1);
                assert!(!at[m].pass, "module {m}: ratio at the threshold passes");
                // the other modules saw nothing: no evidence of decay, undecided
                for o in (0..3).filter(|&o| o != m) {
                    assert!(!bad[o].pass && bad[o].undecided() && bad[o].max_ratio == 0.0);
                }
            }
        }
    }

    #[test]
    fn the_threshold_given_is_used() {
        let plain = trace(N, |_| [0.0; 3]);
        let d = decay(&plain, &pulsed(1, 1.0, [0.3, 0.3, 0.3]), &pulses(), 0.5);
        assert!(d[1].pass);
        let d = decay(&plain, &pulsed(1, 1.0, [0.3, 0.3, 0.3]), &pulses(), 0.25);
        assert!(!d[1].pass);
    }

    #[test]
    fn a_growing_transient_fails() {
        let plain = trace(N, |_| [0.0; 3]);
        let d = decay(&plain, &pulsed(0, 0.1, [0.0, 0.5, 0.0]), &pulses(), 0.1);
        assert!(!d[0].pass);
        assert!((d[0].max_ratio - 1.0).abs() < 1e-12, "tail is the peak");
    }

    #[test]
    fn a_window_cut_by_divergence_fails() {
        // the pulsed run ended in the second window: that window and the third are not judged
        let plain = trace(N, |_| [0.0; 3]);
        let mut cut = pulsed(2, 1.0, [0.0; 3]);
        cut.samples.truncate(250);
        let d = decay(&plain, &cut, &pulses(), 0.1);
        for (k, m) in d.iter().enumerate() {
            assert!(!m.pass);
            // module 2 responded in the first window; the others saw nothing there (NaN)
            assert_eq!(m.ratios[0].is_finite(), k == 2);
            assert!(m.ratios[1].is_nan() && m.ratios[2].is_nan());
            assert_eq!(m.max_ratio, f64::INFINITY);
        }
    }

    #[test]
    fn no_transient_is_undecided_not_decayed() {
        let plain = trace(N, |k| [k as f64, 1.0, -2.0]);
        let d = decay(&plain, &plain.clone(), &pulses(), 0.1);
        assert!(d
            .iter()
            .all(|m| !m.pass && m.undecided() && m.no_response == 3 && m.max_ratio == 0.0));
    }

    #[test]
    fn a_pulse_without_response_is_undecided_not_decayed() {
        let plain = trace(N, |_| [0.0; 3]);
        // the output error responds to each pulse and decays; nothing else moves
        let d = decay(&plain, &pulsed(0, 1.0, [0.0; 3]), &pulses(), 0.1);
        assert!(d[0].pass && !d[0].undecided(), "{:?}", d[0]);
        assert!(d[0].max_ratio < 1e-6);
        for m in &d[1..] {
            assert!(!m.pass && m.undecided(), "{m:?}");
            assert_eq!(m.no_response, 3);
            assert!(m.ratios[0].is_nan());
            assert!(m.reason().unwrap().contains("no response"));
        }
    }

    #[test]
    fn pulse_schedule_one_pulse_early_in_each_slot() {
        use rand::SeedableRng;
        let ck = CheckOptions::default();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        let p = pulse_schedule(&ck, 10.0, &mut rng);
        assert_eq!(p.len(), ck.pulse_count);
        let slot = (10.0 - ck.pulse_start) / ck.pulse_count as f64;
        for (j, q) in p.iter().enumerate() {
            let t0 = ck.pulse_start + j as f64 * slot;
            assert!(q.t >= t0 && q.t <= t0 + 0.2 * slot, "{j}: {}", q.t);
            assert_eq!(q.duration, ck.pulse_duration);
            assert!((q.force.abs() - ck.pulse_impulse / ck.pulse_duration).abs() < 1e-9);
        }
    }
}
