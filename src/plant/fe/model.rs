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
    /// Mass-normalized mode shapes, one column per mode, rows the free dofs.
    pub(crate) shapes: DMatrix<f64>,
    /// Modal participation factors `phi_i^T M r`.
    pub(crate) participation: Vec<f64>,
    /// Modal coordinates of the static shape of a unit tip load (not yet scaled to the tip).
    pub(crate) static_modal: Vec<f64>,
}

impl FeModel {
    /// Assemble and solve the clamped beam of `p` with the options `fe`.
    pub fn build(p: &PhysicalParams, fe: &FeOptions) -> Result<Self, FeError> {
        check_params(p, fe)?;
        let ne = fe.elements;
        let le = p.length / ne as f64;
        let ei = p.ei();
        let rho_a = p.mass_per_length();
        let nfull = 2 * (ne + 1);
        let mut m = DMatrix::<f64>::zeros(nfull, nfull);
        let mut k = DMatrix::<f64>::zeros(nfull, nfull);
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

        let r = DVector::from_fn(nfull, |i, _| if i % 2 == 0 { 1.0 } else { 0.0 });
        let mr = &m * &r;
        let m_beam_tip = r.dot(&mr);
        let nf = nfull - 2;
        let m_ff = m.view((2, 2), (nf, nf)).into_owned();
        let k_ff = k.view((2, 2), (nf, nf)).into_owned();
        let b = mr.rows(2, nf).into_owned();

        let chol = m_ff
            .clone()
            .cholesky()
            .ok_or(FeError::NotPositiveDefinite {
                what: "mass matrix",
            })?;
        let lo = chol.l();
        // L^-1 K L^-T, symmetrized against round-off
        let a1 = lo
            .solve_lower_triangular(&k_ff)
            .ok_or(FeError::NotPositiveDefinite {
                what: "mass matrix",
            })?;
        let a2 =
            lo.solve_lower_triangular(&a1.transpose())
                .ok_or(FeError::NotPositiveDefinite {
                    what: "mass matrix",
                })?;
        let a = (&a2 + a2.transpose()) * 0.5;
        let eig = a.symmetric_eigen();
        let mut order: Vec<usize> = (0..nf).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
        let lt = lo.transpose();
        let mut shapes = DMatrix::<f64>::zeros(nf, nf);
        let mut omega = Vec::with_capacity(nf);
        for (c, &i) in order.iter().enumerate() {
            let lam = eig.eigenvalues[i];
            if lam.is_nan() || lam <= 0.0 {
                return Err(FeError::NotPositiveDefinite {
                    what: "stiffness matrix",
                });
            }
            omega.push(lam.sqrt());
            let y = eig.eigenvectors.column(i).into_owned();
            let mut phi = lt
                .solve_upper_triangular(&y)
                .ok_or(FeError::NotPositiveDefinite {
                    what: "mass matrix",
                })?;
            // a deterministic sign: tip translation positive (or, at a tip node, its slope)
            let s = if phi[nf - 2].abs() > 1e-12 * phi.amax() {
                phi[nf - 2]
            } else {
                phi[nf - 1]
            };
            if s < 0.0 {
                phi.neg_mut();
            }
            shapes.set_column(c, &phi);
        }
        let participation: Vec<f64> = (0..nf).map(|i| shapes.column(i).dot(&b)).collect();
        let mut load = DVector::<f64>::zeros(nf);
        load[nf - 2] = 1.0;
        let u_static = k_ff
            .clone()
            .cholesky()
            .ok_or(FeError::NotPositiveDefinite {
                what: "stiffness matrix",
            })?
            .solve(&load);
        let mu = &m_ff * u_static;
        let static_modal = (0..nf).map(|i| shapes.column(i).dot(&mu)).collect();
        Ok(Self {
            p: p.clone(),
            elements: ne,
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

    /// Number of beam degrees of freedom (= number of modes available), `2 x elements`.
    pub fn dofs(&self) -> usize {
        2 * self.elements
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
