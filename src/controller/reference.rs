//! Prescribed tip trajectories `y_d(t)`: harmonic, piecewise rectangular (SPEC section 6) and
//! tabulated from a CSV file. A reference is known ahead (one-step preview) and may jump a
//! countable number of times; it splits into a continuous part plus its jumps, so that its
//! derivatives are taken almost everywhere (the jumps excluded).
use serde::Serialize;

/// A prescribed tip trajectory.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Reference {
    /// `y_d = W0 sin(omega t)`.
    Harmonic {
        /// Amplitude `W0`, m.
        amplitude: f64,
        /// Angular frequency, rad/s.
        omega: f64,
    },
    /// `y_d = W0 sgn(sin(omega t))`: a first step of `W0` at `t = 0+`, then jumps of `2 W0`
    /// every `pi / omega`.
    Rectangular {
        /// Amplitude `W0`, m.
        amplitude: f64,
        /// Angular frequency, rad/s.
        omega: f64,
    },
    /// Linear interpolation of a table; a repeated time is a jump. Held constant outside.
    Table {
        /// Times, s (non-decreasing).
        t: Vec<f64>,
        /// Values, m.
        y: Vec<f64>,
    },
}

impl Reference {
    /// The same reference to the bit: the same kind and every number with the same bits
    /// (`==` would take `-0.0` for `0.0`). What a recorded trajectory of it may stand for.
    pub fn same_bits(&self, other: &Reference) -> bool {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        match (self, other) {
            (
                Reference::Harmonic { amplitude, omega },
                Reference::Harmonic {
                    amplitude: a2,
                    omega: o2,
                },
            )
            | (
                Reference::Rectangular { amplitude, omega },
                Reference::Rectangular {
                    amplitude: a2,
                    omega: o2,
                },
            ) => amplitude.to_bits() == a2.to_bits() && omega.to_bits() == o2.to_bits(),
            (Reference::Table { t, y }, Reference::Table { t: t2, y: y2 }) => {
                bits(t) == bits(t2) && bits(y) == bits(y2)
            }
            _ => false,
        }
    }

    /// Short name (`harmonic`, `rectangular`, `table`).
    pub fn name(&self) -> &'static str {
        match self {
            Reference::Harmonic { .. } => "harmonic",
            Reference::Rectangular { .. } => "rectangular",
            Reference::Table { .. } => "table",
        }
    }

    /// `y_d(t)`. At a jump time the value after the jump (`t = 0` of the rectangle is 0).
    pub fn value(&self, t: f64) -> f64 {
        match self {
            Reference::Harmonic { amplitude, omega } => amplitude * (omega * t).sin(),
            Reference::Rectangular { amplitude, omega } => {
                if t <= 0.0 {
                    return 0.0;
                }
                let half = (omega * t / std::f64::consts::PI).floor() as i64;
                if half % 2 == 0 {
                    *amplitude
                } else {
                    -amplitude
                }
            }
            Reference::Table { t: ts, y } => table_value(ts, y, t),
        }
    }

    /// The sum of the jumps in `(0, t]`.
    pub fn jumps_up_to(&self, t: f64) -> f64 {
        match self {
            Reference::Harmonic { .. } => 0.0,
            Reference::Rectangular { .. } => self.value(t),
            Reference::Table { t: ts, y } => {
                let mut s = 0.0;
                for i in 1..ts.len() {
                    if ts[i] == ts[i - 1] && ts[i] <= t && ts[i] > 0.0 {
                        s += y[i] - y[i - 1];
                    }
                }
                s
            }
        }
    }

    /// The continuous part `y_d(t) - (sum of jumps up to t)`.
    pub fn smooth_value(&self, t: f64) -> f64 {
        self.value(t) - self.jumps_up_to(t)
    }

    /// The jumps in `(0, horizon]` as `(time, size)`, in time order.
    pub fn jumps(&self, horizon: f64) -> Vec<(f64, f64)> {
        match self {
            Reference::Harmonic { .. } => Vec::new(),
            Reference::Rectangular { amplitude, omega } => {
                let period = std::f64::consts::PI / omega;
                let mut out = vec![(0.0, *amplitude)];
                let mut n = 1;
                loop {
                    let tj = n as f64 * period;
                    if tj > horizon {
                        break;
                    }
                    let sign = if n % 2 == 1 { -1.0 } else { 1.0 };
                    out.push((tj, 2.0 * amplitude * sign));
                    n += 1;
                }
                out
            }
            Reference::Table { t: ts, y } => (1..ts.len())
                .filter(|&i| ts[i] == ts[i - 1] && ts[i] <= horizon)
                .map(|i| (ts[i], y[i] - y[i - 1]))
                .collect(),
        }
    }

    /// Rate and acceleration of the continuous part at `t` by central differences with step
    /// `dt` (the prescribed trajectory is known one step ahead).
    pub fn smooth_derivatives(&self, t: f64, dt: f64) -> (f64, f64) {
        let (_, rate, acc) = self.value_and_smooth_derivatives(t, dt);
        (rate, acc)
    }

    /// `y_d(t)` and [`Self::smooth_derivatives`] together, `y_d(t)` evaluated once (the
    /// controller needs all three every sample).
    pub fn value_and_smooth_derivatives(&self, t: f64, dt: f64) -> (f64, f64, f64) {
        let v = self.value(t);
        let yp = self.smooth_value(t + dt);
        let y0 = v - self.jumps_up_to(t);
        let ym = if t - dt < 0.0 {
            // before the start the trajectory is at rest at its initial value
            self.smooth_value(0.0)
        } else {
            self.smooth_value(t - dt)
        };
        (v, (yp - ym) / (2.0 * dt), (yp - 2.0 * y0 + ym) / (dt * dt))
    }
}

/// The last values of a harmonic reference by the exact bits of their time, so that a
/// controller stepping through `t - dt, t, t + dt` every sample computes one sine instead of
/// three (`sin` is a pure function of its argument: a value found here is the one a fresh
/// call would give, bit for bit). Other references pass through uncached.
#[derive(Clone, Copy, Debug, Default)]
pub struct ReferenceMemo {
    /// `[amplitude, omega]` bits of the harmonic the values belong to.
    key: [u64; 2],
    /// Time bits of the values.
    t: [u64; 3],
    /// `y_d` at those times.
    v: [f64; 3],
    /// Whether the slots hold values.
    valid: bool,
}

impl ReferenceMemo {
    /// The value at `t` if remembered.
    #[cfg(test)]
    fn get(&self, key: [u64; 2], t: f64) -> Option<f64> {
        if !self.valid || self.key != key {
            return None;
        }
        self.slot(t.to_bits())
    }

    /// The value at time bits `b`, the key already checked.
    #[inline(always)]
    fn slot(&self, b: u64) -> Option<f64> {
        // the next sample asks for the previous `t + dt` first, then the previous `t`
        if self.t[2] == b {
            Some(self.v[2])
        } else if self.t[1] == b {
            Some(self.v[1])
        } else if self.t[0] == b {
            Some(self.v[0])
        } else {
            None
        }
    }
}

impl Reference {
    /// [`Self::value_and_smooth_derivatives`] through `memo`: the same three numbers, bit for
    /// bit, with the harmonic's sines at `t - dt` and `t` usually taken from the previous
    /// sample's call.
    pub fn value_and_smooth_derivatives_memo(
        &self,
        t: f64,
        dt: f64,
        memo: &mut ReferenceMemo,
    ) -> (f64, f64, f64) {
        let Reference::Harmonic { amplitude, omega } = self else {
            return self.value_and_smooth_derivatives(t, dt);
        };
        let key = [amplitude.to_bits(), omega.to_bits()];
        // `value` of the harmonic; its jumps are none, so `smooth_value(t) = value(t) - 0.0`,
        // which is `value(t)` exactly
        let hit = memo.valid && memo.key == key;
        let g = |tt: f64| {
            let found = if hit { memo.slot(tt.to_bits()) } else { None };
            found.unwrap_or_else(|| amplitude * (omega * tt).sin())
        };
        let v = g(t);
        let tp = t + dt;
        // `t + dt` is new at every sample of a loop (the memo holds the previous sample's
        // times): computed without a look-up, the same value as a hit would give
        let yp = amplitude * (omega * tp).sin();
        let y0 = v;
        // before the start the trajectory is at rest at its initial value
        let tm = if t - dt < 0.0 { 0.0 } else { t - dt };
        let ym = g(tm);
        *memo = ReferenceMemo {
            key,
            t: [tm.to_bits(), t.to_bits(), tp.to_bits()],
            v: [ym, v, yp],
            valid: true,
        };
        (v, (yp - ym) / (2.0 * dt), (yp - 2.0 * y0 + ym) / (dt * dt))
    }
}

fn table_value(ts: &[f64], y: &[f64], t: f64) -> f64 {
    if ts.is_empty() {
        return 0.0;
    }
    if t <= ts[0] {
        return y[0];
    }
    if t >= ts[ts.len() - 1] {
        return y[y.len() - 1];
    }
    // last index with ts[i] <= t (so a jump takes its after-value at the jump time)
    let i = ts.partition_point(|&v| v <= t) - 1;
    let (t0, t1) = (ts[i], ts[i + 1]);
    if t1 == t0 {
        return y[i + 1];
    }
    y[i] + (y[i + 1] - y[i]) * (t - t0) / (t1 - t0)
}

#[cfg(test)]
mod tests {

    #[test]
    fn the_memo_changes_no_bit() {
        // one memo carried across samples, across references (the key changes) and across a
        // restart at t = 0, as controllers use it
        let refs = [
            Reference::Harmonic {
                amplitude: 0.7,
                omega: 4.398,
            },
            Reference::Harmonic {
                amplitude: -0.35,
                omega: 9.1,
            },
            Reference::Rectangular {
                amplitude: 0.7,
                omega: 4.398,
            },
        ];
        let mut memo = super::ReferenceMemo::default();
        let mut hits = 0;
        for r in refs.iter().chain(&refs) {
            for k in 0..4000 {
                let (t, dt) = (k as f64 * 1e-3, 1e-3);
                let before = memo;
                let a = r.value_and_smooth_derivatives_memo(t, dt, &mut memo);
                let b = r.value_and_smooth_derivatives(t, dt);
                assert_eq!(
                    (a.0.to_bits(), a.1.to_bits(), a.2.to_bits()),
                    (b.0.to_bits(), b.1.to_bits(), b.2.to_bits()),
                    "{} at {t}",
                    r.name()
                );
                if let Reference::Harmonic { amplitude, omega } = r {
                    let key = [amplitude.to_bits(), omega.to_bits()];
                    hits += usize::from(before.get(key, t).is_some());
                }
            }
        }
        // the memo is used: most samples find y_d(t) from the previous one
        assert!(hits > 4 * 4000 / 2, "{hits} hits");
    }

    #[test]
    fn value_and_derivatives_together_equal_them_apart() {
        let refs = [
            Reference::Harmonic {
                amplitude: 0.7,
                omega: 4.398,
            },
            Reference::Rectangular {
                amplitude: 0.7,
                omega: 4.398,
            },
            Reference::Table {
                t: vec![0.0, 1.0, 1.0, 2.0],
                y: vec![0.0, 0.5, -0.2, 0.3],
            },
        ];
        for r in &refs {
            for k in 0..3000 {
                let t = k as f64 * 1e-3;
                let dt = 1e-3;
                let (v, d1, d2) = r.value_and_smooth_derivatives(t, dt);
                // the central differences of smooth_value, each value evaluated apart
                let yp = r.smooth_value(t + dt);
                let y0 = r.smooth_value(t);
                let ym = r.smooth_value(if t - dt < 0.0 { 0.0 } else { t - dt });
                let e1 = (yp - ym) / (2.0 * dt);
                let e2 = (yp - 2.0 * y0 + ym) / (dt * dt);
                assert_eq!(v.to_bits(), r.value(t).to_bits(), "{} at {t}", r.name());
                assert_eq!((d1.to_bits(), d2.to_bits()), (e1.to_bits(), e2.to_bits()));
                let (s1, s2) = r.smooth_derivatives(t, dt);
                assert_eq!((s1.to_bits(), s2.to_bits()), (e1.to_bits(), e2.to_bits()));
            }
        }
    }
    use super::*;

    #[test]
    fn rectangle_jumps_and_values() {
        let r = Reference::Rectangular {
            amplitude: 0.7,
            omega: 4.398,
        };
        assert_eq!(r.value(0.0), 0.0);
        assert_eq!(r.value(0.1), 0.7);
        assert_eq!(r.value(1.0), -0.7);
        let j = r.jumps(10.0);
        assert_eq!(j[0], (0.0, 0.7));
        assert!((j[1].0 - std::f64::consts::PI / 4.398).abs() < 1e-12);
        assert_eq!(j[1].1, -1.4);
        assert_eq!(j.len(), 1 + (10.0 * 4.398 / std::f64::consts::PI) as usize);
        // the continuous part of a rectangle is constant: derivatives zero everywhere
        for k in 0..10000 {
            let (d1, d2) = r.smooth_derivatives(k as f64 * 1e-3, 1e-3);
            assert_eq!((d1, d2), (0.0, 0.0), "k = {k}");
        }
    }

    #[test]
    fn harmonic_central_differences_match_analytic() {
        let (a, w) = (0.7, 4.398);
        let r = Reference::Harmonic {
            amplitude: a,
            omega: w,
        };
        let t = 1.234;
        let (d1, d2) = r.smooth_derivatives(t, 1e-3);
        assert!((d1 - a * w * (w * t).cos()).abs() < 1e-5);
        assert!((d2 + a * w * w * (w * t).sin()).abs() < 1e-4);
    }

    #[test]
    fn table_interpolates_and_jumps() {
        let r = Reference::Table {
            t: vec![0.0, 1.0, 1.0, 2.0],
            y: vec![0.0, 1.0, 3.0, 3.0],
        };
        assert_eq!(r.value(0.5), 0.5);
        assert_eq!(r.value(1.0), 3.0);
        assert_eq!(r.jumps(5.0), vec![(1.0, 2.0)]);
        assert!((r.smooth_value(1.5) - 1.0).abs() < 1e-12);
    }
}
