//! The finite-element beam itself: assembly of the Hermite-cubic Euler-Bernoulli elements with
//! consistent mass and the tip point mass, the clamped generalized eigenproblem, and the
//! quantities the modal plant needs (participation factors, tip and gauge rows, static shape).
//! Also the exact frequency equation of the clamped beam with a tip mass, the reference the
//! FE frequencies are checked against.
use super::{FeError, FeOptions};
use crate::plant::PhysicalParams;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// The assembled and eigen-decomposed beam, clamped on the cart. Expensive to build (a dense
/// symmetric eigenproblem of size `2 x elements`), cheap to share: Monte Carlo builds one per
/// parameter draw and as many plants from it as it likes.
#[derive(Clone, Debug)]
pub struct FeModel {
    pub(crate) p: PhysicalParams,
    pub(crate) elements: usize,
    pub(crate) gauge_elements: [usize; 2],
    pub(crate) le: f64,
    /// Mass matrix of the free degrees of freedom `[w2, th2, w3, th3, ..]` (node 1 clamped).
    m_ff: DMatrix<f64>,
    k_ff: DMatrix<f64>,
    /// `(M_full r)` restricted to the free dofs, `r` the rigid translation (clamp node included).
    b: DVector<f64>,
    /// `r^T M_full r`: beam plus tip mass as the consistent mass matrix sees it.
    pub(crate) m_beam_tip: f64,
    /// Natural circular frequencies, ascending, rad/s.
    pub(crate) omega: Vec<f64>,
    /// Mass-normalized mode shapes, one column per mode held, rows the free dofs.
    pub(crate) shapes: DMatrix<f64>,
    /// Modal participation factors `phi_i^T M r`.
    pub(crate) participation: Vec<f64>,
    /// Modal coordinates of the static shape of a unit tip load (not yet scaled to the tip).
    pub(crate) static_modal: Vec<f64>,
}

impl FeModel {
    /// Assemble and solve the clamped beam of `p` with the options `fe`: every mode (a dense
    /// symmetric eigenproblem of size `2 x elements`, about 20 ms at 100 elements).
    pub fn build(p: &PhysicalParams, fe: &FeOptions) -> Result<Self, FeError> {
        let asm = Assembly::new(p, fe)?;
        let (lam, mut shapes) =
            generalized_symmetric(&asm.k_ff, &asm.m_ff).ok_or(FeError::NotPositiveDefinite {
                what: "mass matrix",
            })?;
        if lam[0].is_nan() || lam[0] <= 0.0 {
            return Err(FeError::NotPositiveDefinite {
                what: "stiffness matrix",
            });
        }
        let omega = lam.iter().map(|l| l.sqrt()).collect();
        for mut c in shapes.column_iter_mut() {
            // a deterministic sign: tip translation positive (or, at a tip node, its slope)
            let mut phi = c.clone_owned();
            orient(&mut phi);
            c.copy_from(&phi);
        }
        Self::finish(p, fe, asm, omega, shapes)
    }

    /// The lowest `modes` modes only, by subspace iteration on the banded matrices (Bathe's
    /// method: `p = max(2 modes, modes + 8)` vectors, Rayleigh-Ritz each iteration, until the
    /// wanted eigenvalues change by < 1e-10 relative; their round-off floor is ~1e-12), for Monte Carlo, where a model is built
    /// per parameter draw and a few modes are kept. [`FeModel::dofs`] is then `modes`.
    pub fn build_lowest(p: &PhysicalParams, fe: &FeOptions, modes: usize) -> Result<Self, FeError> {
        Self::build_lowest_from(p, fe, modes, None)
    }

    /// [`Self::build_lowest`] started from the modes of a nearby model (a Monte Carlo draw
    /// starts from the nominal beam): the subspace iteration then converges in a few steps.
    /// The result is the same to the iteration's tolerance.
    pub fn build_lowest_near(
        p: &PhysicalParams,
        fe: &FeOptions,
        modes: usize,
        near: &FeModel,
    ) -> Result<Self, FeError> {
        Self::build_lowest_from(p, fe, modes, Some(near.shapes()))
    }

    fn build_lowest_from(
        p: &PhysicalParams,
        fe: &FeOptions,
        modes: usize,
        start: Option<&DMatrix<f64>>,
    ) -> Result<Self, FeError> {
        let asm = Assembly::new(p, fe)?;
        let nf = asm.m_ff.nrows();
        if modes < 1 || modes > nf {
            return Err(FeError::ModeCount {
                requested: modes,
                available: nf,
            });
        }
        let nv = (2 * modes).max(modes + 8).min(nf);
        if nv == nf {
            // the subspace would be the whole space: the dense solver is the same work
            let mut full = Self::build(p, fe)?;
            full.truncate(modes);
            return Ok(full);
        }
        let kb = BandedCholesky::new(&asm.k_ff, 3).ok_or(FeError::NotPositiveDefinite {
            what: "stiffness matrix",
        })?;
        let m = &asm.m_ff;
        // start: the mass diagonal, then unit vectors spread along the beam (deterministic)
        let mut x = DMatrix::<f64>::zeros(nf, nv);
        match start {
            Some(s0) if s0.nrows() == nf && s0.ncols() >= nv => {
                x.copy_from(&s0.columns(0, nv));
            }
            _ => {
                for i in 0..nf {
                    x[(i, 0)] = m[(i, i)];
                }
                for c in 1..nv {
                    let i = (c * nf / nv).min(nf - 1) & !1;
                    x[(i, c)] = 1.0;
                    x[(nf - 2, c)] += 0.5;
                }
            }
        }
        let mut prev = vec![0.0; modes];
        let mut omega = vec![0.0; modes];
        let mut shapes = DMatrix::<f64>::zeros(nf, modes);
        for iter in 0..200 {
            let y = band_mul(m, 3, &x);
            // orthonormalized before the projection: the iterates all turn towards mode 1, and
            // their Gram matrices would lose rank in round-off
            let xb = kb.solve_columns(&y).qr().q();
            let kr = xb.transpose() * band_mul(&asm.k_ff, 3, &xb);
            let mr = xb.transpose() * band_mul(m, 3, &xb);
            let (lam, q) = generalized_symmetric(&kr, &mr).ok_or(FeError::NotPositiveDefinite {
                what: "reduced mass matrix",
            })?;
            x = &xb * &q;
            // the Ritz values carry round-off of order eps times the largest one in the
            // subspace: below that floor a change is noise, not progress
            let floor = 1e-13 * lam.iter().fold(0.0f64, |a, l| a.max(l.abs()));
            let done = lam[..modes]
                .iter()
                .zip(&prev)
                .all(|(l, p)| (l - p).abs() <= 1e-10 * l.abs() + floor);
            prev.copy_from_slice(&lam[..modes]);
            if done && iter > 0 {
                for c in 0..modes {
                    if lam[c].is_nan() || lam[c] <= 0.0 {
                        return Err(FeError::NotPositiveDefinite {
                            what: "stiffness matrix",
                        });
                    }
                    omega[c] = lam[c].sqrt();
                    let mut phi = x.column(c).into_owned();
                    // exact mass normalization (Ritz vectors are, up to round-off)
                    let nrm = phi.dot(&band_matvec(m, 3, phi.as_slice())).sqrt();
                    phi /= nrm;
                    orient(&mut phi);
                    shapes.set_column(c, &phi);
                }
                return Self::finish(p, fe, asm, omega, shapes);
            }
        }
        Err(FeError::NotPositiveDefinite {
            what: "subspace iteration (no convergence in 200 iterations)",
        })
    }

    fn finish(
        p: &PhysicalParams,
        fe: &FeOptions,
        asm: Assembly,
        omega: Vec<f64>,
        shapes: DMatrix<f64>,
    ) -> Result<Self, FeError> {
        let Assembly {
            le,
            m_ff,
            k_ff,
            b,
            m_beam_tip,
        } = asm;
        let nf = m_ff.nrows();
        let nm = shapes.ncols();
        let participation: Vec<f64> = (0..nm).map(|i| shapes.column(i).dot(&b)).collect();
        let mut load = DVector::<f64>::zeros(nf);
        load[nf - 2] = 1.0;
        let u_static = BandedCholesky::new(&k_ff, 3)
            .ok_or(FeError::NotPositiveDefinite {
                what: "stiffness matrix",
            })?
            .solve(load.as_slice());
        let mu = band_matvec(&m_ff, 3, &u_static);
        let static_modal = (0..nm).map(|i| shapes.column(i).dot(&mu)).collect();
        Ok(Self {
            p: p.clone(),
            elements: fe.elements,
            gauge_elements: fe.gauge_elements,
            le,
            m_ff,
            k_ff,
            b,
            m_beam_tip,
            omega,
            shapes,
            participation,
            static_modal,
        })
    }

    /// Keep only the lowest `modes` modes.
    fn truncate(&mut self, modes: usize) {
        self.omega.truncate(modes);
        self.participation.truncate(modes);
        self.static_modal.truncate(modes);
        self.shapes = self.shapes.columns(0, modes).into_owned();
    }

    /// Number of beam degrees of freedom, `2 x elements` (the number of modes of the full
    /// model).
    pub fn dofs(&self) -> usize {
        2 * self.elements
    }
    /// Number of modes the model holds: every dof for [`FeModel::build`], the requested count
    /// for [`FeModel::build_lowest`].
    pub fn modes_available(&self) -> usize {
        self.omega.len()
    }
    /// Number of elements.
    pub fn elements(&self) -> usize {
        self.elements
    }
    /// Element length, m.
    pub fn element_length(&self) -> f64 {
        self.le
    }
    /// The physical parameters the model was built with.
    pub fn params(&self) -> &PhysicalParams {
        &self.p
    }
    /// Natural frequencies of the clamped beam with its tip mass, ascending, Hz.
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.omega.iter().map(|w| w / (2.0 * PI)).collect()
    }
    /// Natural circular frequencies, ascending, rad/s.
    pub fn omegas(&self) -> &[f64] {
        &self.omega
    }
    /// Modal participation factors `G_i = phi_i^T M r` (mass-normalized modes).
    pub fn participation(&self) -> &[f64] {
        &self.participation
    }
    /// Mass-normalized mode shapes (one column per mode; rows `[w2, th2, .., w_{N+1}, th_{N+1}]`,
    /// node 1 being the clamp).
    pub fn shapes(&self) -> &DMatrix<f64> {
        &self.shapes
    }
    /// Mass matrix of the free dofs (tip mass included).
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.m_ff
    }
    /// Stiffness matrix of the free dofs.
    pub fn stiffness_matrix(&self) -> &DMatrix<f64> {
        &self.k_ff
    }
    /// Coupling of the base acceleration into the free dofs, `(M r)` on the free rows, so that
    /// `M w'' + K w = -b x''` for the relative deflections `w`.
    pub fn coupling(&self) -> &DVector<f64> {
        &self.b
    }
    /// Beam plus tip mass, `r^T M r` over all dofs (equals `rho A L + M_tip`).
    pub fn beam_and_tip_mass(&self) -> f64 {
        self.m_beam_tip
    }
    /// Row index of node `k`'s slope among the free dofs (`None` at the clamp, node 1).
    pub(crate) fn slope_dof(&self, node: usize) -> Option<usize> {
        (node >= 2).then(|| 2 * (node - 2) + 1)
    }
}

/// The assembled matrices of the free dofs.
struct Assembly {
    le: f64,
    m_ff: DMatrix<f64>,
    k_ff: DMatrix<f64>,
    b: DVector<f64>,
    m_beam_tip: f64,
}

impl Assembly {
    /// Assemble the beam of `p`. The full matrices are only ever touched on their band
    /// (half-bandwidth 3): they are allocated zeroed (no per-element fill), `M r` is the band's
    /// sum in the column order of the dense product it replaced, and the free blocks are
    /// copied column by column, so the bits are those of [`Self::new_dense`]
    /// (`the_banded_assembly_gives_the_dense_assemblys_bits`).
    fn new(p: &PhysicalParams, fe: &FeOptions) -> Result<Self, FeError> {
        check_params(p, fe)?;
        let ne = fe.elements;
        let le = p.length / ne as f64;
        let nfull = 2 * (ne + 1);
        let mut m = DMatrix::from_vec(nfull, nfull, vec![0.0; nfull * nfull]);
        let mut k = DMatrix::from_vec(nfull, nfull, vec![0.0; nfull * nfull]);
        assemble(p, le, ne, &mut m, &mut k);
        let r = DVector::from_fn(nfull, |i, _| if i % 2 == 0 { 1.0 } else { 0.0 });
        let mr = band_matvec(&m, 3, r.as_slice());
        let m_beam_tip = r.dot(&mr);
        let nf = nfull - 2;
        let free = |a: &DMatrix<f64>| {
            let mut out = vec![0.0; nf * nf];
            for (c, col) in out.chunks_exact_mut(nf).enumerate() {
                col.copy_from_slice(&a.as_slice()[(c + 2) * nfull + 2..(c + 3) * nfull]);
            }
            DMatrix::from_vec(nf, nf, out)
        };
        let (m_ff, k_ff) = (free(&m), free(&k));
        let b = mr.rows(2, nf).into_owned();
        Ok(Self {
            le,
            m_ff,
            k_ff,
            b,
            m_beam_tip,
        })
    }

    /// The dense assembly [`Self::new`] replaced (dense zero matrices, dense `M r`, the free
    /// blocks as views copied out): the reference of its bits.
    #[cfg(test)]
    fn new_dense(p: &PhysicalParams, fe: &FeOptions) -> Result<Self, FeError> {
        check_params(p, fe)?;
        let ne = fe.elements;
        let le = p.length / ne as f64;
        let nfull = 2 * (ne + 1);
        let mut m = DMatrix::<f64>::zeros(nfull, nfull);
        let mut k = DMatrix::<f64>::zeros(nfull, nfull);
        assemble(p, le, ne, &mut m, &mut k);
        let r = DVector::from_fn(nfull, |i, _| if i % 2 == 0 { 1.0 } else { 0.0 });
        let mr = &m * &r;
        let m_beam_tip = r.dot(&mr);
        let nf = nfull - 2;
        let m_ff = m.view((2, 2), (nf, nf)).into_owned();
        let k_ff = k.view((2, 2), (nf, nf)).into_owned();
        let b = mr.rows(2, nf).into_owned();
        Ok(Self {
            le,
            m_ff,
            k_ff,
            b,
            m_beam_tip,
        })
    }
}

/// Add the Hermite-cubic elements' consistent mass and stiffness, and the tip mass, into the
/// zeroed full matrices `m`, `k` (`2 (ne + 1)` square).
fn assemble(p: &PhysicalParams, le: f64, ne: usize, m: &mut DMatrix<f64>, k: &mut DMatrix<f64>) {
    let nfull = 2 * (ne + 1);
    let ei = p.ei();
    let rho_a = p.mass_per_length();
    let (l, l2, l3) = (le, le * le, le * le * le);
    let ke = [
        [12.0, 6.0 * l, -12.0, 6.0 * l],
        [6.0 * l, 4.0 * l2, -6.0 * l, 2.0 * l2],
        [-12.0, -6.0 * l, 12.0, -6.0 * l],
        [6.0 * l, 2.0 * l2, -6.0 * l, 4.0 * l2],
    ];
    let me = [
        [156.0, 22.0 * l, 54.0, -13.0 * l],
        [22.0 * l, 4.0 * l2, 13.0 * l, -3.0 * l2],
        [54.0, 13.0 * l, 156.0, -22.0 * l],
        [-13.0 * l, -3.0 * l2, -22.0 * l, 4.0 * l2],
    ];
    let (kf, mf) = (ei / l3, rho_a * l / 420.0);
    for e in 0..ne {
        let o = 2 * e;
        for i in 0..4 {
            for j in 0..4 {
                k[(o + i, o + j)] += kf * ke[i][j];
                m[(o + i, o + j)] += mf * me[i][j];
            }
        }
    }
    // tip load as a point mass on the last translation dof; rotary inertia neglected
    m[(nfull - 2, nfull - 2)] += p.tip_mass;
}

/// `a x` for a band matrix `a` (half-bandwidth `bw`) stored dense, each row's sum over its
/// band in ascending column order from `0.0`: the terms and the order of the dense product
/// `a * x` (a column-by-column update), less its exact zeros, so the same bits wherever a
/// row's band holds a nonzero term.
fn band_matvec(a: &DMatrix<f64>, bw: usize, x: &[f64]) -> DVector<f64> {
    let n = a.nrows();
    let data = a.as_slice();
    DVector::from_fn(n, |i, _| {
        let (j0, j1) = (i.saturating_sub(bw), (i + bw + 1).min(n));
        let mut y = 0.0;
        for (j, xj) in x.iter().enumerate().take(j1).skip(j0) {
            y += data[j * n + i] * xj;
        }
        y
    })
}

/// Flip a mode so that its tip translation is positive (or, where that vanishes, the tip slope).
fn orient(phi: &mut DVector<f64>) {
    let nf = phi.len();
    let s = if phi[nf - 2].abs() > 1e-12 * phi.amax() {
        phi[nf - 2]
    } else {
        phi[nf - 1]
    };
    if s < 0.0 {
        phi.neg_mut();
    }
}

/// Eigenpairs of `K q = lam M q` (small, dense, `M` positive definite), ascending, `M`-normalized.
fn generalized_symmetric(k: &DMatrix<f64>, m: &DMatrix<f64>) -> Option<(Vec<f64>, DMatrix<f64>)> {
    let lo = m.clone().cholesky()?.l();
    let a1 = lo.solve_lower_triangular(k)?;
    let a2 = lo.solve_lower_triangular(&a1.transpose())?;
    let a = (&a2 + a2.transpose()) * 0.5;
    let eig = a.symmetric_eigen();
    let n = k.nrows();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let lt = lo.transpose();
    let mut q = DMatrix::<f64>::zeros(n, n);
    let mut lam = Vec::with_capacity(n);
    for (c, &i) in order.iter().enumerate() {
        lam.push(eig.eigenvalues[i]);
        q.set_column(
            c,
            &lt.solve_upper_triangular(&eig.eigenvectors.column(i).into_owned())?,
        );
    }
    Some((lam, q))
}

/// `a x` for a band matrix `a` (half-bandwidth `bw`) stored dense.
fn band_mul(a: &DMatrix<f64>, bw: usize, x: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    DMatrix::from_fn(n, x.ncols(), |i, c| {
        let (j0, j1) = (i.saturating_sub(bw), (i + bw + 1).min(n));
        (j0..j1).map(|j| a[(i, j)] * x[(j, c)]).sum()
    })
}

/// Cholesky factor of a symmetric positive definite band matrix (half-bandwidth `bw`), stored
/// by rows: `l[i][k]` is `L[i, i - bw + k]`. The beam's matrices have half-bandwidth 3.
struct BandedCholesky {
    n: usize,
    bw: usize,
    l: Vec<f64>,
}

impl BandedCholesky {
    fn new(a: &DMatrix<f64>, bw: usize) -> Option<Self> {
        let n = a.nrows();
        let w = bw + 1;
        let mut l = vec![0.0; n * w];
        let at = |l: &Vec<f64>, i: usize, j: usize| l[i * w + (j + bw - i)];
        for i in 0..n {
            let j0 = i.saturating_sub(bw);
            for j in j0..=i {
                let mut sum = a[(i, j)];
                for k in i.saturating_sub(bw).max(j.saturating_sub(bw))..j {
                    sum -= at(&l, i, k) * at(&l, j, k);
                }
                let v = if i == j {
                    if sum.is_nan() || sum <= 0.0 {
                        return None;
                    }
                    sum.sqrt()
                } else {
                    sum / at(&l, j, j)
                };
                l[i * w + (j + bw - i)] = v;
            }
        }
        Some(Self { n, bw, l })
    }

    fn solve(&self, rhs: &[f64]) -> Vec<f64> {
        let (n, bw, w) = (self.n, self.bw, self.bw + 1);
        let at = |i: usize, j: usize| self.l[i * w + (j + bw - i)];
        let mut y = rhs.to_vec();
        for i in 0..n {
            let k0 = i.saturating_sub(bw);
            let s: f64 = (k0..i).map(|k| at(i, k) * y[k]).sum();
            y[i] = (y[i] - s) / at(i, i);
        }
        for i in (0..n).rev() {
            let k1 = (i + bw + 1).min(n);
            let s: f64 = (i + 1..k1).map(|k| at(k, i) * y[k]).sum();
            y[i] = (y[i] - s) / at(i, i);
        }
        y
    }

    /// [`Self::solve`] for every column of `rhs`, the columns side by side: row by row, each
    /// column's substitution does the same operations in the same order as alone (its sums
    /// from `-0.0` as `Iterator::sum`), so the bits are those of solving column after column,
    /// but the columns' chains of dependent divisions overlap instead of following each other.
    fn solve_columns(&self, rhs: &DMatrix<f64>) -> DMatrix<f64> {
        let (n, bw, w) = (self.n, self.bw, self.bw + 1);
        let nc = rhs.ncols();
        if rhs.nrows() != n || nc == 0 {
            return DMatrix::from_fn(rhs.nrows(), nc, |_, _| f64::NAN);
        }
        let at = |i: usize, j: usize| self.l[i * w + (j + bw - i)];
        // row-major: row i's columns are contiguous
        let mut y = vec![0.0; n * nc];
        for c in 0..nc {
            for (i, v) in rhs.column(c).iter().enumerate() {
                y[i * nc + c] = *v;
            }
        }
        for i in 0..n {
            let k0 = i.saturating_sub(bw);
            let d = at(i, i);
            let (done, rest) = y.split_at_mut(i * nc);
            for (c, yi) in rest[..nc].iter_mut().enumerate() {
                let mut s = -0.0;
                for k in k0..i {
                    s += at(i, k) * done[k * nc + c];
                }
                *yi = (*yi - s) / d;
            }
        }
        for i in (0..n).rev() {
            let k1 = (i + bw + 1).min(n);
            let d = at(i, i);
            let (head, done) = y.split_at_mut((i + 1) * nc);
            for (c, yi) in head[i * nc..].iter_mut().enumerate() {
                let mut s = -0.0;
                for k in i + 1..k1 {
                    s += at(k, i) * done[(k - i - 1) * nc + c];
                }
                *yi = (*yi - s) / d;
            }
        }
        DMatrix::from_fn(n, nc, |i, c| y[i * nc + c])
    }
}

fn check_params(p: &PhysicalParams, fe: &FeOptions) -> Result<(), FeError> {
    let positive = [
        ("length", p.length),
        ("diameter", p.diameter),
        ("youngs_modulus", p.youngs_modulus),
        ("beam_mass", p.beam_mass),
        ("cart_mass", p.cart_mass),
    ];
    for (name, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(FeError::Invalid {
                field: name.into(),
                value: v,
                reason: "must be finite and positive",
            });
        }
    }
    if !(p.tip_mass.is_finite() && p.tip_mass >= 0.0) {
        return Err(FeError::Invalid {
            field: "tip_mass".into(),
            value: p.tip_mass,
            reason: "must be finite and non-negative",
        });
    }
    if !(p.beam_damping.is_finite() && (0.0..1.0).contains(&p.beam_damping)) {
        return Err(FeError::Invalid {
            field: "beam_damping".into(),
            value: p.beam_damping,
            reason: "must lie in [0, 1)",
        });
    }
    if !(1..=2000).contains(&fe.elements) {
        return Err(FeError::Invalid {
            field: "fe.elements".into(),
            value: fe.elements as f64,
            reason: "must lie in [1, 2000]",
        });
    }
    for (i, &g) in fe.gauge_elements.iter().enumerate() {
        if g < 1 || g > fe.elements {
            return Err(FeError::Invalid {
                field: format!("fe.gauge_elements[{i}]"),
                value: g as f64,
                reason: "must be an element number in [1, elements]",
            });
        }
    }
    Ok(())
}

/// The frequency function of the clamped beam with tip mass ratio `mu = M_tip / (rho A L)`,
/// divided by `cosh B` so that it stays bounded for large `B`.
fn frequency_function(b: f64, mu: f64) -> f64 {
    let (s, c) = b.sin_cos();
    1.0 / b.cosh() + c + mu * b * (c * b.tanh() - s)
}

/// The first `count` natural frequencies, Hz, of the clamped Euler-Bernoulli beam with a tip
/// point mass, from the exact frequency equation
/// `1 + cos B cosh B + (M_tip / (rho A L)) B (cos B sinh B - sin B cosh B) = 0`,
/// `omega = B^2 sqrt(E I / (rho A L^4))`, roots bracketed on a fine grid and bisected.
pub fn exact_frequencies_hz(p: &PhysicalParams, count: usize) -> Vec<f64> {
    let mu = p.tip_mass / p.beam_mass;
    let scale = (p.ei() / (p.mass_per_length() * p.length.powi(4))).sqrt();
    let mut out = Vec::with_capacity(count);
    let h = 1e-3;
    let mut b0 = 1e-6;
    let mut f0 = frequency_function(b0, mu);
    while out.len() < count && b0 < 1e4 {
        let b1 = b0 + h;
        let f1 = frequency_function(b1, mu);
        if f0 == 0.0 || f0.signum() != f1.signum() {
            let (mut lo, mut hi, mut flo) = (b0, b1, f0);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                let fm = frequency_function(mid, mu);
                if fm.signum() == flo.signum() && fm != 0.0 {
                    lo = mid;
                    flo = fm;
                } else {
                    hi = mid;
                }
                if hi - lo < 1e-15 * hi {
                    break;
                }
            }
            let b = 0.5 * (lo + hi);
            out.push(b * b * scale / (2.0 * PI));
        }
        b0 = b1;
        f0 = f1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The columns solved side by side have the bits of solving them one after another
    /// (random band matrices made positive definite, one to seventeen columns).
    #[test]
    fn the_side_by_side_solve_gives_the_column_by_column_bits() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(23);
        for (n, nc) in [(1usize, 1usize), (4, 3), (9, 1), (40, 17), (64, 12)] {
            let bw = 3;
            let mut a = DMatrix::<f64>::zeros(n, n);
            for i in 0..n {
                for j in i.saturating_sub(bw)..i {
                    let v = rng.random_range(-1.0..1.0);
                    a[(i, j)] = v;
                    a[(j, i)] = v;
                }
                a[(i, i)] = 8.0 + rng.random::<f64>();
            }
            let ch = BandedCholesky::new(&a, bw).expect("positive definite");
            let rhs = DMatrix::<f64>::from_fn(n, nc, |_, _| rng.random_range(-1e3..1e3));
            let side = ch.solve_columns(&rhs);
            for c in 0..nc {
                let alone = ch.solve(rhs.column(c).as_slice());
                let bits =
                    |v: &mut dyn Iterator<Item = f64>| v.map(f64::to_bits).collect::<Vec<_>>();
                assert_eq!(
                    bits(&mut side.column(c).iter().copied()),
                    bits(&mut alone.into_iter()),
                    "n {n}, column {c}"
                );
            }
            // and it solves: A x = rhs to round-off
            let r = &a * &side - &rhs;
            assert!(r.amax() < 1e-9 * rhs.amax(), "{}", r.amax());
        }
    }

    fn bits(a: &[f64]) -> Vec<u64> {
        a.iter().map(|v| v.to_bits()).collect()
    }

    /// The banded assembly and products give the dense code's bits: the matrices, `M r`, the
    /// beam mass, and `M x` of mode-like vectors, for the paper's beam and a perturbed one.
    #[test]
    fn the_banded_assembly_gives_the_dense_assemblys_bits() {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let mut p2 = exp.plant.clone();
        p2.tip_mass *= 1.37;
        p2.length *= 0.93;
        for (p, elements) in [(&exp.plant, exp.fe.elements), (&p2, 83)] {
            let mut fe = exp.fe.clone();
            fe.elements = elements;
            let (a, d) = (
                Assembly::new(p, &fe).unwrap(),
                Assembly::new_dense(p, &fe).unwrap(),
            );
            assert_eq!(bits(a.m_ff.as_slice()), bits(d.m_ff.as_slice()));
            assert_eq!(bits(a.k_ff.as_slice()), bits(d.k_ff.as_slice()));
            assert_eq!(bits(a.b.as_slice()), bits(d.b.as_slice()));
            assert_eq!(a.m_beam_tip.to_bits(), d.m_beam_tip.to_bits());
            assert_eq!(a.le.to_bits(), d.le.to_bits());
            let model = FeModel::build_lowest(p, &fe, 5).unwrap();
            let static_u = BandedCholesky::new(&d.k_ff, 3).unwrap().solve(&{
                let mut v = vec![0.0; d.k_ff.nrows()];
                let n = v.len();
                v[n - 2] = 1.0;
                v
            });
            let mut vectors: Vec<DVector<f64>> =
                model.shapes.column_iter().map(|c| c.into_owned()).collect();
            vectors.push(DVector::from_vec(static_u));
            for x in &vectors {
                let dense = &d.m_ff * x;
                assert_eq!(
                    bits(band_matvec(&d.m_ff, 3, x.as_slice()).as_slice()),
                    bits(dense.as_slice())
                );
            }
        }
    }
}
