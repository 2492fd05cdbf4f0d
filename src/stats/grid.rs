//! Grids: `n` equally spaced nodes from `lo` to `hi` inclusive, in 1-D and as a product in 2-D.
//! Accumulators bin onto the nodes; densities are returned at the nodes.
use super::StatsError;
use serde::{Deserialize, Serialize};

/// `nodes` equally spaced points `lo + i (hi - lo) / (nodes - 1)`, `i = 0..nodes`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid1 {
    lo: f64,
    hi: f64,
    nodes: usize,
}

impl Grid1 {
    /// Where `out` sits on this grid when its nodes are nodes of this one (a sub-range,
    /// possibly coarser by an integer stride): `(offset, stride)` in this grid's nodes, or
    /// `None` when they are not.
    pub fn subgrid(&self, out: &Grid1) -> Option<(usize, usize)> {
        let d = self.step();
        let off = ((out.lo() - self.lo()) / d).round();
        let stride = (out.step() / d).round();
        let ok = off >= 0.0
            && stride >= 1.0
            && (self.lo() + off * d - out.lo()).abs() <= 1e-9 * d
            && (stride * d - out.step()).abs() <= 1e-9 * d
            && (off as usize + (out.nodes() - 1) * stride as usize) < self.nodes();
        ok.then_some((off as usize, stride as usize))
    }

    /// A grid; rejects non-finite or empty ranges and fewer than two nodes.
    pub fn new(lo: f64, hi: f64, nodes: usize) -> Result<Self, StatsError> {
        if !(lo.is_finite() && hi.is_finite() && lo < hi && nodes >= 2) {
            return Err(StatsError::InvalidGrid { lo, hi, nodes });
        }
        Ok(Grid1 { lo, hi, nodes })
    }

    /// Lower limit (the first node).
    pub fn lo(&self) -> f64 {
        self.lo
    }

    /// Upper limit (the last node).
    pub fn hi(&self) -> f64 {
        self.hi
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// Node spacing.
    pub fn step(&self) -> f64 {
        (self.hi - self.lo) / (self.nodes - 1) as f64
    }

    /// Position of node `i`.
    pub fn x(&self, i: usize) -> f64 {
        // Interpolating from both ends keeps the last node exactly at `hi`.
        let t = i as f64 / (self.nodes - 1) as f64;
        self.lo * (1.0 - t) + self.hi * t
    }

    /// All node positions.
    pub fn points(&self) -> Vec<f64> {
        (0..self.nodes).map(|i| self.x(i)).collect()
    }

    /// The grid refined `k` times: same limits, `(nodes - 1) k + 1` nodes, so that every node
    /// of `self` is node `i k` of the result.
    pub fn refine(&self, k: usize) -> Self {
        let k = k.max(1);
        Grid1 {
            lo: self.lo,
            hi: self.hi,
            nodes: (self.nodes - 1) * k + 1,
        }
    }

    /// If every node of `coarse` is a node of `self`, the stride between them.
    pub fn stride_to(&self, coarse: &Grid1) -> Option<usize> {
        let k = (self.nodes - 1) / (coarse.nodes - 1);
        (k >= 1
            && (coarse.nodes - 1) * k == self.nodes - 1
            && self.lo == coarse.lo
            && self.hi == coarse.hi)
            .then_some(k)
    }

    /// A grid fixed from a deterministic pilot (for instance the first runs by index, which
    /// every shard computes alike): the pilot's range widened by `pad` times itself on each
    /// side, clipped to known limits. Rejects an empty or constant pilot.
    pub fn covering(
        pilot: &[f64],
        nodes: usize,
        pad: f64,
        limits: (Option<f64>, Option<f64>),
    ) -> Result<Self, StatsError> {
        let (a, b) = pilot
            .iter()
            .filter(|x| x.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let r = b - a;
        let mut lo = a - pad * r;
        let mut hi = b + pad * r;
        if let Some(l) = limits.0 {
            lo = lo.max(l);
        }
        if let Some(u) = limits.1 {
            hi = hi.min(u);
        }
        Grid1::new(lo, hi, nodes)
    }

    /// Nodes needed on `[lo, hi]` for spacing at most `h / per_h` (8 for full 1-D accuracy).
    pub fn nodes_for(lo: f64, hi: f64, h: f64, per_h: f64) -> usize {
        (((hi - lo) * per_h / h).ceil() as usize)
            .saturating_add(1)
            .max(2)
    }

    pub(crate) fn describe(&self) -> String {
        format!("[{}, {}] x {}", self.lo, self.hi, self.nodes)
    }
}

/// The product of an x grid and a y grid; values are stored row-major with x the slow index
/// (`v[i * ny + j]` at `(x_i, y_j)`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid2 {
    /// The x axis.
    pub x: Grid1,
    /// The y axis.
    pub y: Grid1,
}

impl Grid2 {
    /// A product grid.
    pub fn new(x: Grid1, y: Grid1) -> Self {
        Grid2 { x, y }
    }

    /// Number of nodes, `nx * ny`.
    pub fn len(&self) -> usize {
        self.x.nodes() * self.y.nodes()
    }

    /// Always false: a grid has at least 2 x 2 nodes.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Area of one cell.
    pub fn cell_area(&self) -> f64 {
        self.x.step() * self.y.step()
    }

    pub(crate) fn describe(&self) -> String {
        format!("x {} / y {}", self.x.describe(), self.y.describe())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_grids() {
        assert!(Grid1::new(1.0, 1.0, 10).is_err());
        assert!(Grid1::new(0.0, 1.0, 1).is_err());
        assert!(Grid1::new(f64::NAN, 1.0, 10).is_err());
        assert!(Grid1::new(0.0, f64::INFINITY, 10).is_err());
    }

    #[test]
    fn covering_pads_and_clips() {
        let g = Grid1::covering(&[1.0, 3.0, 2.0], 11, 0.5, (Some(0.5), None)).unwrap();
        assert_eq!((g.lo(), g.hi()), (0.5, 4.0));
        assert!(Grid1::covering(&[2.0, 2.0], 11, 0.5, (None, None)).is_err());
        assert_eq!(Grid1::nodes_for(0.0, 1.0, 0.1, 8.0), 81);
    }

    #[test]
    fn refine_keeps_coarse_nodes() {
        let g = Grid1::new(-1.3, 2.7, 11).unwrap();
        let f = g.refine(3);
        assert_eq!(f.stride_to(&g), Some(3));
        for i in 0..g.nodes() {
            assert!((f.x(3 * i) - g.x(i)).abs() < 1e-15);
        }
        assert_eq!(f.x(f.nodes() - 1), 2.7);
    }
}
