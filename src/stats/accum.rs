//! Mergeable accumulators: the linearly binned grid of a sample plus its exact moments, in
//! integers, so that the sum over runs, threads and shards is bit-identical whatever the order
//! or split. Memory depends on the grid only, never on the number of samples. The grid is fixed
//! before any data arrives; samples outside it are counted (weight below and above) but not
//! binned. Serialisable, so shards can write partial results and merge them later.
use super::fixed::{
    quantize_weight, validate_samples, validate_weights, Moments1, Moments2, WEIGHT_ONE,
};
use super::grid::{Grid1, Grid2};
use super::StatsError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Linear binning of 1-D samples onto the nodes of a fixed grid, with moments.
///
/// A cell holds up to 2^32 units of weight (4.3e9 unit-weight samples); weights are quantised
/// to multiples of 2^-32, so they should be of order one (normalise importance weights).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Accumulator1 {
    grid: Grid1,
    counts: Vec<u64>,
    below: u128,
    above: u128,
    outside_n: u64,
    moments: Moments1,
}

impl Accumulator1 {
    /// An empty accumulator on `grid`; its moments are taken about the grid's centre.
    pub fn new(grid: Grid1) -> Self {
        Accumulator1 {
            counts: vec![0; grid.nodes()],
            below: 0,
            above: 0,
            outside_n: 0,
            moments: Moments1::new(0.5 * (grid.lo() + grid.hi()), 0.5 * (grid.hi() - grid.lo())),
            grid,
        }
    }

    /// Bin a slice (samples and weights already validated); moments too unless the caller
    /// supplies them.
    fn bin_slice(&mut self, xs: &[f64], ws: Option<&[f64]>, moments: bool) {
        if moments {
            self.moments.add_slice(xs, ws);
        }
        let b = Bin1::new(&self.grid);
        let mut out = Outside::default();
        let c = &mut self.counts[..];
        match ws {
            None if b.bounded => {
                let q = quantize_weight(1.0);
                for &x in xs {
                    // SAFETY: the grid is bounded and `q` is the unit weight
                    unsafe { b.put_impl::<true>(c, &mut out, x, q) };
                }
            }
            None => {
                let q = quantize_weight(1.0);
                for &x in xs {
                    b.put(c, &mut out, x, q);
                }
            }
            Some(ws) => {
                for (&x, &w) in xs.iter().zip(ws) {
                    b.put(c, &mut out, x, quantize_weight(w));
                }
            }
        }
        self.below = self.below.wrapping_add(out.below);
        self.above = self.above.wrapping_add(out.above);
        self.outside_n += out.n;
    }

    /// Add one unit-weight sample; non-finite samples are rejected.
    pub fn add(&mut self, x: f64) -> Result<(), StatsError> {
        self.add_weighted(x, 1.0)
    }

    /// Add one weighted sample.
    pub fn add_weighted(&mut self, x: f64, w: f64) -> Result<(), StatsError> {
        validate_samples(&[x])?;
        validate_weights(&[w])?;
        self.bin_slice(&[x], Some(&[w]), true);
        Ok(())
    }

    /// Add unit-weight samples (sequentially). Nothing is added if any sample is not finite.
    pub fn extend(&mut self, xs: &[f64]) -> Result<(), StatsError> {
        validate_samples(xs)?;
        self.bin_slice(xs, None, true);
        Ok(())
    }

    /// Add weighted samples (sequentially). Nothing is added on a bad sample or weight.
    pub fn extend_weighted(&mut self, xs: &[f64], ws: &[f64]) -> Result<(), StatsError> {
        check_len(xs.len(), ws.len())?;
        validate_samples(xs)?;
        validate_weights(ws)?;
        self.bin_slice(xs, Some(ws), true);
        Ok(())
    }

    /// Add samples (optionally weighted) on all rayon threads; the result is bit-identical to
    /// [`Accumulator1::extend`] because the merge is exact.
    pub fn par_extend(&mut self, xs: &[f64], ws: Option<&[f64]>) -> Result<(), StatsError> {
        if let Some(ws) = ws {
            check_len(xs.len(), ws.len())?;
            validate_weights(ws)?;
        }
        validate_samples(xs)?;
        self.par_bin(xs, ws, true)
    }

    fn par_bin(&mut self, xs: &[f64], ws: Option<&[f64]>, moments: bool) -> Result<(), StatsError> {
        let grid = self.grid;
        // Small chunks folded into one accumulator per rayon job: when a core is taken by
        // another process the other thread steals work, and few partial grids are allocated.
        let total = xs
            .par_chunks(BIN_CHUNK)
            .enumerate()
            .fold(
                || Accumulator1::new(grid),
                |mut a, (k, c)| {
                    let w = ws.map(|w| &w[k * BIN_CHUNK..k * BIN_CHUNK + c.len()]);
                    a.bin_slice(c, w, moments);
                    a
                },
            )
            .map(Ok::<_, StatsError>)
            .try_reduce(
                || Accumulator1::new(grid),
                |mut a, b| {
                    a.merge(&b)?;
                    Ok(a)
                },
            )?;
        self.merge(&total)
    }

    /// Bin validated samples in parallel and take `moments` as theirs (computed by the
    /// caller's earlier pass, which fixed the grid): the data path of [`crate::stats::kde1()`].
    pub(crate) fn par_bin_with_moments(
        &mut self,
        xs: &[f64],
        ws: Option<&[f64]>,
        moments: Moments1,
    ) -> Result<(), StatsError> {
        self.par_bin(xs, ws, false)?;
        self.moments = moments;
        Ok(())
    }

    /// Merge `other` into `self`: exact integer sums, so any order of merges gives the same
    /// bits. The grids must be identical.
    pub fn merge(&mut self, other: &Accumulator1) -> Result<(), StatsError> {
        if self.grid != other.grid {
            return Err(StatsError::GridMismatch {
                left: self.grid.describe(),
                right: other.grid.describe(),
            });
        }
        self.moments.merge(&other.moments)?;
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a = a.wrapping_add(*b);
        }
        self.below = self.below.wrapping_add(other.below);
        self.above = self.above.wrapping_add(other.above);
        self.outside_n += other.outside_n;
        Ok(())
    }

    /// The grid.
    pub fn grid(&self) -> &Grid1 {
        &self.grid
    }

    /// The moments of every sample added (inside and outside the grid).
    pub fn moments(&self) -> &Moments1 {
        &self.moments
    }

    /// Number of samples added.
    pub fn n(&self) -> u64 {
        self.moments.n()
    }

    /// Number of samples that fell outside the grid.
    pub fn outside_n(&self) -> u64 {
        self.outside_n
    }

    /// Raw node weights in fixed-point units (`2^32` per unit weight).
    pub fn raw_counts(&self) -> &[u64] {
        &self.counts
    }

    /// Total weight (inside and outside the grid).
    pub fn total_weight(&self) -> f64 {
        self.moments.sum_weights()
    }

    /// Weight below and above the grid.
    pub fn outside_weight(&self) -> (f64, f64) {
        (
            self.below as f64 / WEIGHT_ONE,
            self.above as f64 / WEIGHT_ONE,
        )
    }

    /// Node weights as fractions of the total weight.
    pub fn masses(&self) -> Vec<f64> {
        let t = self.moments.sum_weights() * WEIGHT_ONE;
        self.counts.iter().map(|&c| c as f64 / t).collect()
    }

    /// Probability mass in `[a, b]`, each node's weight spread evenly over its cell
    /// (`x_i -+ step / 2`, clipped to the grid); mass outside the grid is not included.
    pub fn mass_between(&self, a: f64, b: f64) -> f64 {
        let m = self.masses();
        let (lo, hi, d) = (self.grid.lo(), self.grid.hi(), self.grid.step());
        let mut s = 0.0;
        for (i, mi) in m.iter().enumerate() {
            let c = self.grid.x(i);
            let l = (c - 0.5 * d).max(lo);
            let r = (c + 0.5 * d).min(hi);
            let ov = (r.min(b) - l.max(a)).max(0.0);
            if ov > 0.0 {
                s += mi * ov / (r - l);
            }
        }
        s
    }

    /// The `p`-quantile of the binned distribution (mass below the grid counts as at `lo`,
    /// above as at `hi`).
    pub fn quantile(&self, p: f64) -> Result<f64, StatsError> {
        if !(0.0..=1.0).contains(&p) {
            return Err(StatsError::InvalidProbability(p));
        }
        let total = self.moments.sum_weights();
        if total <= 0.0 {
            return Err(StatsError::Empty);
        }
        let (below, _) = self.outside_weight();
        let mut acc = below / total;
        if p <= acc {
            return Ok(self.grid.lo());
        }
        let m = self.masses();
        let (lo, hi, d) = (self.grid.lo(), self.grid.hi(), self.grid.step());
        for (i, mi) in m.iter().enumerate() {
            if acc + mi >= p && *mi > 0.0 {
                let c = self.grid.x(i);
                let l = (c - 0.5 * d).max(lo);
                let r = (c + 0.5 * d).min(hi);
                return Ok(l + (r - l) * ((p - acc) / mi).clamp(0.0, 1.0));
            }
            acc += mi;
        }
        Ok(hi)
    }

    /// The `p`-quantile of `|x - center|` (for instance q90 of `|e|`), from the binned grid by
    /// bisection on the mass of `[center - r, center + r]`. Mass outside the grid counts as
    /// farther than any `r` on it.
    pub fn abs_quantile(&self, p: f64, center: f64) -> Result<f64, StatsError> {
        if !(0.0..=1.0).contains(&p) {
            return Err(StatsError::InvalidProbability(p));
        }
        if self.moments.sum_weights() <= 0.0 {
            return Err(StatsError::Empty);
        }
        let rmax = (self.grid.lo() - center)
            .abs()
            .max((self.grid.hi() - center).abs());
        if self.mass_between(center - rmax, center + rmax) < p {
            return Ok(rmax);
        }
        let (mut a, mut b) = (0.0, rmax);
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            if self.mass_between(center - m, center + m) >= p {
                b = m;
            } else {
                a = m;
            }
        }
        Ok(b)
    }
}

/// Linear (bilinear) binning of 2-D samples onto the nodes of a fixed grid, with moments.
/// Same capacity and weight rules as [`Accumulator1`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Accumulator2 {
    grid: Grid2,
    counts: Vec<u64>,
    outside: u128,
    outside_n: u64,
    moments: Moments2,
}

impl Accumulator2 {
    /// An empty accumulator on `grid`.
    pub fn new(grid: Grid2) -> Self {
        let c = |g: &Grid1| 0.5 * (g.lo() + g.hi());
        let s = |g: &Grid1| 0.5 * (g.hi() - g.lo());
        Accumulator2 {
            counts: vec![0; grid.len()],
            outside: 0,
            outside_n: 0,
            moments: Moments2::new([c(&grid.x), c(&grid.y)], [s(&grid.x), s(&grid.y)]),
            grid,
        }
    }

    fn bin_slice(&mut self, xs: &[f64], ys: &[f64], ws: Option<&[f64]>, moments: bool) {
        if moments {
            self.moments.add_slice(xs, ys, ws);
        }
        let bx = Bin1::new(&self.grid.x);
        let by = Bin1::new(&self.grid.y);
        let ny = self.grid.y.nodes();
        let c = &mut self.counts[..];
        let mut out = (0u128, 0u64);
        match ws {
            None if bx.bounded && by.bounded => {
                let q = quantize_weight(1.0);
                for (&x, &y) in xs.iter().zip(ys) {
                    // SAFETY: both axes are bounded and `q` is the unit weight
                    unsafe { put2::<true>(&bx, &by, ny, c, &mut out, x, y, q) };
                }
            }
            None => {
                let q = quantize_weight(1.0);
                for (&x, &y) in xs.iter().zip(ys) {
                    // SAFETY: the checked conversions have no precondition
                    unsafe { put2::<false>(&bx, &by, ny, c, &mut out, x, y, q) };
                }
            }
            Some(ws) => {
                for ((&x, &y), &w) in xs.iter().zip(ys).zip(ws) {
                    // SAFETY: as above
                    unsafe { put2::<false>(&bx, &by, ny, c, &mut out, x, y, quantize_weight(w)) };
                }
            }
        }
        self.outside = self.outside.wrapping_add(out.0);
        self.outside_n += out.1;
    }

    /// Add one unit-weight sample.
    pub fn add(&mut self, x: f64, y: f64) -> Result<(), StatsError> {
        self.add_weighted(x, y, 1.0)
    }

    /// Add one weighted sample.
    pub fn add_weighted(&mut self, x: f64, y: f64, w: f64) -> Result<(), StatsError> {
        validate_samples(&[x, y])?;
        validate_weights(&[w])?;
        self.bin_slice(&[x], &[y], Some(&[w]), true);
        Ok(())
    }

    /// Add samples (`xs[i]`, `ys[i]`), optionally weighted, sequentially.
    pub fn extend(&mut self, xs: &[f64], ys: &[f64], ws: Option<&[f64]>) -> Result<(), StatsError> {
        validate2(xs, ys, ws)?;
        self.bin_slice(xs, ys, ws, true);
        Ok(())
    }

    /// Add samples on all rayon threads; bit-identical to [`Accumulator2::extend`].
    pub fn par_extend(
        &mut self,
        xs: &[f64],
        ys: &[f64],
        ws: Option<&[f64]>,
    ) -> Result<(), StatsError> {
        validate2(xs, ys, ws)?;
        self.par_bin(xs, ys, ws, true)
    }

    fn par_bin(
        &mut self,
        xs: &[f64],
        ys: &[f64],
        ws: Option<&[f64]>,
        moments: bool,
    ) -> Result<(), StatsError> {
        let grid = self.grid;
        let total = xs
            .par_chunks(BIN_CHUNK)
            .zip(ys.par_chunks(BIN_CHUNK))
            .enumerate()
            .fold(
                || Accumulator2::new(grid),
                |mut a, (k, (cx, cy))| {
                    let w = ws.map(|w| &w[k * BIN_CHUNK..k * BIN_CHUNK + cx.len()]);
                    a.bin_slice(cx, cy, w, moments);
                    a
                },
            )
            .map(Ok::<_, StatsError>)
            .try_reduce(
                || Accumulator2::new(grid),
                |mut a, b| {
                    a.merge(&b)?;
                    Ok(a)
                },
            )?;
        self.merge(&total)
    }

    /// As [`Accumulator1`]'s: bin validated samples, take the caller's moments.
    pub(crate) fn par_bin_with_moments(
        &mut self,
        xs: &[f64],
        ys: &[f64],
        ws: Option<&[f64]>,
        moments: Moments2,
    ) -> Result<(), StatsError> {
        self.par_bin(xs, ys, ws, false)?;
        self.moments = moments;
        Ok(())
    }

    /// Merge `other` into `self` (exact; grids must be identical).
    pub fn merge(&mut self, other: &Accumulator2) -> Result<(), StatsError> {
        if self.grid != other.grid {
            return Err(StatsError::GridMismatch {
                left: self.grid.describe(),
                right: other.grid.describe(),
            });
        }
        self.moments.merge(&other.moments)?;
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a = a.wrapping_add(*b);
        }
        self.outside = self.outside.wrapping_add(other.outside);
        self.outside_n += other.outside_n;
        Ok(())
    }

    /// The grid.
    pub fn grid(&self) -> &Grid2 {
        &self.grid
    }

    /// The moments of every sample added.
    pub fn moments(&self) -> &Moments2 {
        &self.moments
    }

    /// Number of samples added.
    pub fn n(&self) -> u64 {
        self.moments.n()
    }

    /// Number of samples outside the grid.
    pub fn outside_n(&self) -> u64 {
        self.outside_n
    }

    /// Weight outside the grid.
    pub fn outside_weight(&self) -> f64 {
        self.outside as f64 / WEIGHT_ONE
    }

    /// Total weight.
    pub fn total_weight(&self) -> f64 {
        self.moments.sum_weights()
    }

    /// Raw node weights in fixed-point units, row-major (x slow).
    pub fn raw_counts(&self) -> &[u64] {
        &self.counts
    }

    /// Node weights as fractions of the total weight, row-major (x slow).
    pub fn masses(&self) -> Vec<f64> {
        let t = self.moments.sum_weights() * WEIGHT_ONE;
        self.counts.iter().map(|&c| c as f64 / t).collect()
    }
}

/// Where a sample falls on one axis: constants hoisted out of the loop (a multiply, not a
/// divide, per sample; every shard computes the same constants from the same grid).
struct Bin1 {
    lo: f64,
    hi: f64,
    inv: f64,
    last: usize,
    /// Whether every in-grid sample's position `(x - lo) inv` is finite and within
    /// `[0, 2^50]` (a finite positive scale, at least two nodes): then its conversions to
    /// integers cannot leave the `i64` range, and the unit-weight path converts unchecked.
    bounded: bool,
}

#[derive(Default)]
struct Outside {
    below: u128,
    above: u128,
    n: u64,
}

impl Bin1 {
    fn new(g: &Grid1) -> Self {
        let last = g.nodes() - 1;
        let inv = last as f64 / (g.hi() - g.lo());
        let span = (g.hi() - g.lo()) * inv;
        Bin1 {
            lo: g.lo(),
            hi: g.hi(),
            inv,
            last,
            bounded: last >= 1 && inv.is_finite() && inv > 0.0 && span <= BOUNDED_SPAN,
        }
    }

    /// Left node and fraction towards the right one, or `None` off the grid. Conversions go
    /// through i64, one instruction each way on x86-64 (u64 needs a multi-step sequence);
    /// unchecked when `BOUNDED`.
    ///
    /// # Safety
    /// With `BOUNDED`, `self.bounded` must hold.
    #[inline(always)]
    unsafe fn locate_impl<const BOUNDED: bool>(&self, x: f64) -> Option<(usize, f64)> {
        if !(x >= self.lo && x <= self.hi) {
            return None;
        }
        let t = (x - self.lo) * self.inv;
        // `x - lo` lies in `[0, hi - lo]` and rounding is monotone, so `t` lies in
        // `[0, span]`, which `bounded` keeps within 2^50
        let i = to_i64::<BOUNDED>(t).min(self.last as i64 - 1);
        Some((i as usize, t - i as f64))
    }

    #[inline(always)]
    fn put(&self, c: &mut [u64], out: &mut Outside, x: f64, q: u64) {
        // SAFETY: the checked conversions have no precondition
        unsafe { self.put_impl::<false>(c, out, x, q) }
    }

    /// [`Self::put`], converting unchecked when `BOUNDED`.
    ///
    /// # Safety
    /// With `BOUNDED`, `self.bounded` must hold and `q` must be the unit weight.
    #[inline(always)]
    unsafe fn put_impl<const BOUNDED: bool>(
        &self,
        c: &mut [u64],
        out: &mut Outside,
        x: f64,
        q: u64,
    ) {
        match self.locate_impl::<BOUNDED>(x) {
            Some((i, f)) => {
                // Splitting the integer weight (not the float) keeps the total mass exact.
                let hi = split::<BOUNDED>(q, f);
                c[i] = c[i].wrapping_add(q - hi);
                c[i + 1] = c[i + 1].wrapping_add(hi);
            }
            None if x < self.lo => {
                out.below = out.below.wrapping_add(q as u128);
                out.n += 1;
            }
            None => {
                out.above = out.above.wrapping_add(q as u128);
                out.n += 1;
            }
        }
    }
}

/// The largest grid span, in cells, of the unchecked conversions (2^50: a position and its
/// fraction times the unit weight stay far inside the `i64` range).
const BOUNDED_SPAN: f64 = 1_125_899_906_842_624.0;

/// `v as i64`; unchecked when `BOUNDED` (`to_int_unchecked` is one instruction, the
/// saturating `as` adds the tests for NaN and range).
///
/// # Safety
/// With `BOUNDED`, `v` must be finite and within the `i64` range.
#[inline(always)]
unsafe fn to_i64<const BOUNDED: bool>(v: f64) -> i64 {
    if BOUNDED {
        v.to_int_unchecked()
    } else {
        v as i64
    }
}

/// The part `f` of the integer weight `q` (`f` a fraction of a cell in `[0, 1]`, up to
/// rounding), at most `q`. Through i64: one instruction each way. A weight above 2^31 (`q`
/// above 2^63) would wrap, but the `min` still keeps the part within the whole, so mass stays
/// exact.
///
/// # Safety
/// With `BOUNDED`, `q` must be at most the unit weight and `f` a fraction of a bounded axis
/// ([`Bin1::locate_impl`]'s, within `[0, 1.25]`), so `q f` is far inside the `i64` range.
#[inline(always)]
unsafe fn split<const BOUNDED: bool>(q: u64, f: f64) -> u64 {
    (to_i64::<BOUNDED>((q as i64 as f64) * f) as u64).min(q)
}

/// One 2-D sample bilinearly binned into `c` (rows of `ny` cells), or counted in `out`
/// (weight, samples) off the grid.
///
/// # Safety
/// With `BOUNDED`, both axes must be bounded and `q` must be the unit weight.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn put2<const BOUNDED: bool>(
    bx: &Bin1,
    by: &Bin1,
    ny: usize,
    c: &mut [u64],
    out: &mut (u128, u64),
    x: f64,
    y: f64,
    q: u64,
) {
    let (Some((i, fx)), Some((j, fy))) =
        (bx.locate_impl::<BOUNDED>(x), by.locate_impl::<BOUNDED>(y))
    else {
        out.0 = out.0.wrapping_add(q as u128);
        out.1 += 1;
        return;
    };
    // Split the integer weight, so the four parts sum exactly to it; each part is within the
    // unit weight when `q` is, so the bounded conversions stay in range.
    let q1 = split::<BOUNDED>(q, fx);
    let q0 = q - q1;
    let q01 = split::<BOUNDED>(q0, fy);
    let q11 = split::<BOUNDED>(q1, fy);
    let k = i * ny + j;
    // One bounds check for the four cells.
    let cell = &mut c[k..k + ny + 2];
    cell[0] = cell[0].wrapping_add(q0 - q01);
    cell[1] = cell[1].wrapping_add(q01);
    cell[ny] = cell[ny].wrapping_add(q1 - q11);
    cell[ny + 1] = cell[ny + 1].wrapping_add(q11);
}

fn check_len(a: usize, b: usize) -> Result<(), StatsError> {
    if a == b {
        Ok(())
    } else {
        Err(StatsError::LengthMismatch { left: a, right: b })
    }
}

fn validate2(xs: &[f64], ys: &[f64], ws: Option<&[f64]>) -> Result<(), StatsError> {
    check_len(xs.len(), ys.len())?;
    validate_samples(xs)?;
    validate_samples(ys)?;
    if let Some(ws) = ws {
        check_len(xs.len(), ws.len())?;
        validate_weights(ws)?;
    }
    Ok(())
}

/// Samples per work item of the parallel binning.
const BIN_CHUNK: usize = 1 << 15;

#[cfg(test)]
mod tests {
    use super::*;

    fn _assert_send_sync() {
        fn f<T: Send + Sync>() {}
        f::<Accumulator1>();
        f::<Accumulator2>();
    }

    /// The unit-weight path of bounded grids converts unchecked: its cells and outside
    /// counts are the checked path's (the same samples with weights of one), bit for bit, on
    /// grids of two to a few thousand nodes, with samples at and next to the edges, off the
    /// grid and in between.
    #[test]
    fn the_bounded_unit_path_gives_the_checked_bits() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(17);
        let grids = [
            (0.0, 1.0, 2),
            (-3.0, 7.0, 11),
            (-1e-9, 2e-9, 257),
            (1e6, 1e6 + 3.0, 4096),
            (-0.1, 0.3, 1023),
        ];
        for &(lo, hi, nodes) in &grids {
            let g = Grid1::new(lo, hi, nodes).unwrap();
            assert!(Bin1::new(&g).bounded);
            let w = hi - lo;
            let mut xs: Vec<f64> = (0..5000)
                .map(|_| lo - 0.1 * w + 1.2 * w * rng.random::<f64>())
                .collect();
            for v in [
                lo,
                hi,
                lo.next_up(),
                hi.next_down(),
                lo.next_down(),
                hi.next_up(),
            ] {
                xs.push(v);
            }
            let ones = vec![1.0; xs.len()];
            let (mut fast, mut checked) = (Accumulator1::new(g), Accumulator1::new(g));
            fast.extend(&xs).unwrap();
            checked.extend_weighted(&xs, &ones).unwrap();
            assert_eq!(fast.counts, checked.counts, "grid {lo} {hi} {nodes}");
            assert_eq!((fast.below, fast.above), (checked.below, checked.above));
            assert_eq!(fast.outside_n, checked.outside_n);
            assert!(fast.counts.iter().filter(|&&c| c > 0).count() > nodes / 2);

            let g2 = Grid2::new(g, Grid1::new(-lo - w, -lo, nodes.min(200) + 1).unwrap());
            let ys: Vec<f64> = xs.iter().rev().map(|&x| -x).collect();
            let (mut fast, mut checked) = (Accumulator2::new(g2), Accumulator2::new(g2));
            fast.extend(&xs, &ys, None).unwrap();
            checked.extend(&xs, &ys, Some(&ones)).unwrap();
            assert_eq!(fast.counts, checked.counts, "grid {lo} {hi} {nodes}");
            assert_eq!(fast.outside, checked.outside);
            assert_eq!(fast.outside_n, checked.outside_n);
        }
    }

    #[test]
    fn linear_binning_preserves_mass_and_mean() {
        let g = Grid1::new(0.0, 10.0, 11).unwrap();
        let mut a = Accumulator1::new(g);
        a.extend(&[2.25, 7.5, 10.0, 0.0, -1.0, 11.0]).unwrap();
        let m = a.masses();
        let inside: f64 = m.iter().sum();
        assert!((inside - 4.0 / 6.0).abs() < 1e-15);
        let mean: f64 = m.iter().enumerate().map(|(i, w)| w * g.x(i)).sum::<f64>() / inside;
        assert!((mean - (2.25 + 7.5 + 10.0) / 4.0).abs() < 1e-12);
        assert_eq!(a.outside_n(), 2);
        assert_eq!(a.outside_weight(), (1.0, 1.0));
    }

    #[test]
    fn rejects_nan_and_negative_weight() {
        let mut a = Accumulator1::new(Grid1::new(0.0, 1.0, 3).unwrap());
        assert!(matches!(
            a.extend(&[0.5, f64::NAN]),
            Err(StatsError::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            a.extend_weighted(&[0.5], &[-1.0]),
            Err(StatsError::InvalidWeight { index: 0, .. })
        ));
        assert_eq!(a.n(), 0);
    }

    #[test]
    fn merge_rejects_other_grid() {
        let mut a = Accumulator1::new(Grid1::new(0.0, 1.0, 3).unwrap());
        let b = Accumulator1::new(Grid1::new(0.0, 1.0, 4).unwrap());
        assert!(matches!(a.merge(&b), Err(StatsError::GridMismatch { .. })));
    }

    #[test]
    fn quantiles_of_uniform() {
        let g = Grid1::new(-1.0, 1.0, 2001).unwrap();
        let mut a = Accumulator1::new(g);
        let xs: Vec<f64> = (0..100_000)
            .map(|i| -1.0 + 2.0 * (i as f64 + 0.5) / 1e5)
            .collect();
        a.extend(&xs).unwrap();
        assert!((a.quantile(0.25).unwrap() + 0.5).abs() < 2e-3);
        assert!((a.abs_quantile(0.9, 0.0).unwrap() - 0.9).abs() < 2e-3);
    }
}
