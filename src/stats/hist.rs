//! Histograms with fixed bins: exact integer counts and fixed-point weights (mergeable like
//! the accumulators), under- and overflow kept, densities on request.
use super::fixed::{quantize_weight, validate_samples, validate_weights, WEIGHT_ONE};
use super::StatsError;
use serde::{Deserialize, Serialize};

/// A 1-D histogram of `bins` equal bins on `[lo, hi)` (the last bin closed).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Histogram1 {
    lo: u64,
    hi: u64,
    counts: Vec<u64>,
    weights: Vec<u128>,
    under: u64,
    over: u64,
    weight_out: u128,
}

impl Histogram1 {
    /// An empty histogram; rejects non-finite or empty ranges and zero bins.
    pub fn new(lo: f64, hi: f64, bins: usize) -> Result<Self, StatsError> {
        if !(lo.is_finite() && hi.is_finite() && lo < hi && bins >= 1) {
            return Err(StatsError::InvalidGrid {
                lo,
                hi,
                nodes: bins,
            });
        }
        Ok(Histogram1 {
            lo: lo.to_bits(),
            hi: hi.to_bits(),
            counts: vec![0; bins],
            weights: vec![0; bins],
            under: 0,
            over: 0,
            weight_out: 0,
        })
    }

    /// Lower edge.
    pub fn lo(&self) -> f64 {
        f64::from_bits(self.lo)
    }

    /// Upper edge.
    pub fn hi(&self) -> f64 {
        f64::from_bits(self.hi)
    }

    /// Bin width.
    pub fn width(&self) -> f64 {
        (self.hi() - self.lo()) / self.counts.len() as f64
    }

    /// Bin edges (`bins + 1` values).
    pub fn edges(&self) -> Vec<f64> {
        let n = self.counts.len();
        (0..=n)
            .map(|i| self.lo() + (self.hi() - self.lo()) * i as f64 / n as f64)
            .collect()
    }

    fn bin(&self, x: f64) -> Option<usize> {
        let n = self.counts.len();
        let t = (x - self.lo()) / (self.hi() - self.lo()) * n as f64;
        if t >= 0.0 && x <= self.hi() {
            Some((t as usize).min(n - 1))
        } else {
            None
        }
    }

    fn add_q(&mut self, x: f64, q: u64) {
        match self.bin(x) {
            Some(i) => {
                self.counts[i] += 1;
                self.weights[i] = self.weights[i].wrapping_add(q as u128);
            }
            None => {
                if x < self.lo() {
                    self.under += 1;
                } else {
                    self.over += 1;
                }
                self.weight_out = self.weight_out.wrapping_add(q as u128);
            }
        }
    }

    /// Add samples, optionally weighted. Nothing is added on a bad sample or weight.
    pub fn extend(&mut self, xs: &[f64], ws: Option<&[f64]>) -> Result<(), StatsError> {
        validate_samples(xs)?;
        match ws {
            Some(ws) => {
                if ws.len() != xs.len() {
                    return Err(StatsError::LengthMismatch {
                        left: xs.len(),
                        right: ws.len(),
                    });
                }
                validate_weights(ws)?;
                for (&x, &w) in xs.iter().zip(ws) {
                    self.add_q(x, quantize_weight(w));
                }
            }
            None => xs.iter().for_each(|&x| self.add_q(x, quantize_weight(1.0))),
        }
        Ok(())
    }

    /// Merge another histogram with the same bins (exact).
    pub fn merge(&mut self, o: &Histogram1) -> Result<(), StatsError> {
        if self.lo != o.lo || self.hi != o.hi || self.counts.len() != o.counts.len() {
            return Err(StatsError::GridMismatch {
                left: format!("[{}, {}] / {}", self.lo(), self.hi(), self.counts.len()),
                right: format!("[{}, {}] / {}", o.lo(), o.hi(), o.counts.len()),
            });
        }
        for i in 0..self.counts.len() {
            self.counts[i] += o.counts[i];
            self.weights[i] = self.weights[i].wrapping_add(o.weights[i]);
        }
        self.under += o.under;
        self.over += o.over;
        self.weight_out = self.weight_out.wrapping_add(o.weight_out);
        Ok(())
    }

    /// Sample counts per bin.
    pub fn counts(&self) -> &[u64] {
        &self.counts
    }

    /// Samples below `lo` and above `hi`.
    pub fn outside(&self) -> (u64, u64) {
        (self.under, self.over)
    }

    /// All samples added (in bins and outside).
    pub fn n(&self) -> u64 {
        self.counts.iter().sum::<u64>() + self.under + self.over
    }

    /// Weight per bin.
    pub fn weights(&self) -> Vec<f64> {
        self.weights
            .iter()
            .map(|&w| w as f64 / WEIGHT_ONE)
            .collect()
    }

    /// Density per bin: weight / (total weight x width), so that it integrates to the fraction
    /// of the weight inside `[lo, hi]`.
    pub fn densities(&self) -> Vec<f64> {
        let total = self
            .weights
            .iter()
            .fold(self.weight_out, |a, &b| a.wrapping_add(b)) as f64;
        let w = self.width();
        self.weights
            .iter()
            .map(|&c| {
                if total > 0.0 {
                    c as f64 / (total * w)
                } else {
                    0.0
                }
            })
            .collect()
    }
}

/// A 2-D histogram: `bx x by` equal bins on `[x0, x1] x [y0, y1]`, counts row-major (x slow).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Histogram2 {
    x: Histogram1,
    y: Histogram1,
    counts: Vec<u64>,
    outside: u64,
}

impl Histogram2 {
    /// An empty 2-D histogram.
    pub fn new(x: (f64, f64, usize), y: (f64, f64, usize)) -> Result<Self, StatsError> {
        let hx = Histogram1::new(x.0, x.1, x.2)?;
        let hy = Histogram1::new(y.0, y.1, y.2)?;
        Ok(Histogram2 {
            counts: vec![0; x.2 * y.2],
            x: hx,
            y: hy,
            outside: 0,
        })
    }

    /// Add pairs `(xs[i], ys[i])`.
    pub fn extend(&mut self, xs: &[f64], ys: &[f64]) -> Result<(), StatsError> {
        if xs.len() != ys.len() {
            return Err(StatsError::LengthMismatch {
                left: xs.len(),
                right: ys.len(),
            });
        }
        validate_samples(xs)?;
        validate_samples(ys)?;
        let ny = self.y.counts.len();
        for (&a, &b) in xs.iter().zip(ys) {
            match (self.x.bin(a), self.y.bin(b)) {
                (Some(i), Some(j)) => self.counts[i * ny + j] += 1,
                _ => self.outside += 1,
            }
        }
        Ok(())
    }

    /// Merge another histogram with the same bins.
    pub fn merge(&mut self, o: &Histogram2) -> Result<(), StatsError> {
        if self.x.lo != o.x.lo
            || self.x.hi != o.x.hi
            || self.y.lo != o.y.lo
            || self.y.hi != o.y.hi
            || self.counts.len() != o.counts.len()
            || self.y.counts.len() != o.y.counts.len()
        {
            return Err(StatsError::GridMismatch {
                left: "2-D histogram".into(),
                right: "other bins".into(),
            });
        }
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += b;
        }
        self.outside += o.outside;
        Ok(())
    }

    /// Counts, row-major (x slow).
    pub fn counts(&self) -> &[u64] {
        &self.counts
    }

    /// Samples outside the bins.
    pub fn outside(&self) -> u64 {
        self.outside
    }

    /// All samples added.
    pub fn n(&self) -> u64 {
        self.counts.iter().sum::<u64>() + self.outside
    }

    /// Density per bin: count / (n x bin area).
    pub fn densities(&self) -> Vec<f64> {
        let n = self.n() as f64;
        let a = self.x.width() * self.y.width();
        self.counts
            .iter()
            .map(|&c| if n > 0.0 { c as f64 / (n * a) } else { 0.0 })
            .collect()
    }
}
