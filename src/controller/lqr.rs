//! LQR on the linearized rigid model with the actuator states, discrete Riccati equation,
//! reference feed-forward and a disturbance estimate (see `docs/baselines.md`).
//!
//! The design model is the linear part of the rigid plant, state `z = [x, x', y, y', F, F']`:
//!
//! ```text
//! m_b x'' = F - k1 x - c1 x' + k_e (y - x) + c_e (y' - x')
//! m_e y'' = -k_e (y - x) - c_e (y' - x')
//! F''     = w_a^2 (u - F) - 2 z_a w_a F'
//! ```
//!
//! discretized exactly at the sample period (zero-order hold, matrix exponential of the
//! augmented matrix). The gain `K` minimizes `sum dz' Q dz + r du^2` (discrete algebraic Riccati
//! equation, solved by the structure-preserving doubling algorithm). The command is
//!
//! ```text
//! u = u_r - K (z - z_r) - d_hat
//! ```
//!
//! with `z_r`, `u_r` the trajectory feed-forward of the tip reference (the flat inverse of the
//! nominal model, the nominal nonlinear foundation force included) and `d_hat` a low-passed
//! estimate of the force on the cart the model does not explain (the unknown disturbance
//! `D0 - D3 x'^3` and the model errors), so that the constant `D0` leaves no offset.
use super::{Controller, ControllerError, Measurement, Reference, Signals};
use crate::plant::PhysicalParams;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// LQR weights (`[controller.lqr]`), on the deviations from the feed-forward trajectory. The
/// defaults are the tuning on `experiments/paper.toml` (docs/baselines.md).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqrParams {
    /// Weight of the tip error `y - y_r`, 1/m^2.
    pub q_tip: f64,
    /// Weight of the beam deflection error `w - w_r` (`w = y - x`), 1/m^2.
    pub q_deflection: f64,
    /// Weight of the tip rate error, s^2/m^2.
    pub q_tip_rate: f64,
    /// Weight of the deflection rate error, s^2/m^2.
    pub q_deflection_rate: f64,
    /// Weight of the actuator force error, 1/N^2.
    pub q_force: f64,
    /// Weight of the actuator force rate error, s^2/N^2.
    pub q_force_rate: f64,
    /// Weight of the command deviation, 1/N^2 (> 0).
    pub r: f64,
    /// Time constant of the low-pass disturbance estimate, s (0: no disturbance estimate).
    pub disturbance_tau: f64,
}

impl Default for LqrParams {
    fn default() -> Self {
        Self {
            q_tip: 10.0,
            q_deflection: 0.0,
            q_tip_rate: 0.1,
            q_deflection_rate: 0.0,
            q_force: 0.0,
            q_force_rate: 0.0,
            r: 1.0e-6,
            disturbance_tau: 0.005,
        }
    }
}

/// The zero-order-hold discretization `(A_d, B_d)` of `x' = A x + B u` at period `t`.
pub fn discretize(a: &DMatrix<f64>, b: &DMatrix<f64>, t: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut big = DMatrix::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * t));
    big.view_mut((0, n), (n, m)).copy_from(&(b * t));
    let e = big.exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

/// The relative residual `||A'PA - P - A'PB (R + B'PB)^-1 B'PA + Q|| / max(||P||, ||Q||)` of
/// the discrete algebraic Riccati equation (Frobenius norms).
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let btpa = b.transpose() * p * a;
    let s = r + b.transpose() * p * b;
    let Some(si) = s.try_inverse() else {
        return f64::INFINITY;
    };
    let res = a.transpose() * p * a - p - btpa.transpose() * si * &btpa + q;
    res.norm() / p.norm().max(q.norm()).max(f64::MIN_POSITIVE)
}

/// The stabilizing solution `P` of the discrete algebraic Riccati equation
/// `P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q` by the structure-preserving doubling algorithm,
/// with its residual checked. An error if it does not converge (not stabilizable/detectable,
/// or badly conditioned).
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, ControllerError> {
    let n = a.nrows();
    if a.ncols() != n
        || b.nrows() != n
        || q.shape() != (n, n)
        || r.shape() != (b.ncols(), b.ncols())
    {
        bail_design!("Riccati equation: inconsistent matrix sizes");
    }
    let ri = r
        .clone()
        .try_inverse()
        .ok_or_else(|| ControllerError::Design("Riccati equation: R is singular".into()))?;
    let mut ak = a.clone();
    let mut gk = b * ri * b.transpose();
    let mut hk = q.clone();
    let id = DMatrix::<f64>::identity(n, n);
    let mut converged = false;
    for _ in 0..200 {
        let w = &id + &gk * &hk;
        let lu = w.lu();
        let wi_a = lu.solve(&ak).ok_or_else(|| {
            ControllerError::Design("Riccati doubling: I + G H is singular".into())
        })?;
        let wi_g = lu.solve(&gk).ok_or_else(|| {
            ControllerError::Design("Riccati doubling: I + G H is singular".into())
        })?;
        let h_next = &hk + ak.transpose() * &hk * &wi_a;
        let g_next = &gk + &ak * wi_g * ak.transpose();
        let a_next = &ak * wi_a;
        let change = (&h_next - &hk).norm();
        let scale = h_next.norm();
        hk = (&h_next + h_next.transpose()) * 0.5;
        gk = (&g_next + g_next.transpose()) * 0.5;
        ak = a_next;
        if !scale.is_finite() {
            break;
        }
        if change <= 1e-13 * scale {
            converged = true;
            break;
        }
    }
    if !converged {
        bail_design!(
            "the discrete Riccati equation did not converge (is the model stabilizable and \
             the weighted state detectable? try other [controller.lqr] weights)"
        );
    }
    let res = dare_residual(a, b, q, r, &hk);
    if res.is_nan() || res >= 1e-8 {
        bail_design!("the discrete Riccati solution has a relative residual {res:e} (> 1e-8)");
    }
    Ok(hk)
}

/// The LQR gain `K = (R + B'PB)^-1 B'PA`.
pub fn lqr_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Result<DMatrix<f64>, ControllerError> {
    let s = r + b.transpose() * p * b;
    let si = s
        .try_inverse()
        .ok_or_else(|| ControllerError::Design("LQR gain: R + B'PB is singular".into()))?;
    Ok(si * b.transpose() * p * a)
}

/// The continuous linear design model `(A, B)` of the rigid plant, state `[x, x', y, y', F, F']`.
pub fn rigid_linear_model(p: &PhysicalParams) -> (DMatrix<f64>, DMatrix<f64>) {
    let (k_e, c_e, m_e, m_b) = (p.k_e(), p.c_e(), p.m_e(), p.m_b());
    let (wa, za) = (p.act_omega, p.act_zeta);
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(6, 6, &[
        0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
        -(p.k1 + k_e) / m_b, -(p.c1 + c_e) / m_b, k_e / m_b, c_e / m_b, 1.0 / m_b, 0.0,
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        k_e / m_e, c_e / m_e, -k_e / m_e, -c_e / m_e, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        0.0, 0.0, 0.0, 0.0, -wa * wa, -2.0 * za * wa,
    ]);
    let b = DMatrix::from_row_slice(6, 1, &[0.0, 0.0, 0.0, 0.0, 0.0, wa * wa]);
    (a, b)
}

/// The LQR controller.
#[derive(Clone, Debug)]
pub struct LqrController {
    gain: [f64; 6],
    p: PhysicalParams,
    k_e: f64,
    m_e: f64,
    m_b: f64,
    t: f64,
    /// Feed-forward differentiation step, s.
    h: f64,
    alpha: f64,
    d_hat: f64,
    prev: Option<Measurement>,
    sig: Signals,
}

impl LqrController {
    /// Design on the nominal model at sample period `t`.
    pub fn new(w: &LqrParams, nominal: &PhysicalParams, t: f64) -> Result<Self, ControllerError> {
        if !(t.is_finite() && t > 0.0) {
            bail_invalid!("the sample period must be > 0 (got {t} s)");
        }
        for (name, v) in [
            ("q_tip", w.q_tip),
            ("q_deflection", w.q_deflection),
            ("q_tip_rate", w.q_tip_rate),
            ("q_deflection_rate", w.q_deflection_rate),
            ("q_force", w.q_force),
            ("q_force_rate", w.q_force_rate),
            ("disturbance_tau", w.disturbance_tau),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                bail_invalid!("controller.lqr.{name} must be finite and >= 0 (got {v})");
            }
        }
        if !(w.r.is_finite() && w.r > 0.0) {
            bail_invalid!("controller.lqr.r must be finite and > 0 (got {})", w.r);
        }
        let (a, b) = rigid_linear_model(nominal);
        let (ad, bd) = discretize(&a, &b, t);
        // Q = C' W C on (tip, deflection w = y - x, their rates, F, F')
        #[rustfmt::skip]
        let c = DMatrix::from_row_slice(6, 6, &[
            0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
            -1.0, 0.0, 1.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
            0.0, -1.0, 0.0, 1.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ]);
        let wd = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[
            w.q_tip,
            w.q_deflection,
            w.q_tip_rate,
            w.q_deflection_rate,
            w.q_force,
            w.q_force_rate,
        ]));
        let q = c.transpose() * wd * &c;
        let r = DMatrix::from_element(1, 1, w.r);
        let p = solve_dare(&ad, &bd, &q, &r)?;
        let k = lqr_gain(&ad, &bd, &r, &p)?;
        let closed = &ad - &bd * &k;
        let rho = closed
            .complex_eigenvalues()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        if rho.is_nan() || rho >= 1.0 {
            bail_design!("the LQR closed loop is not stable (spectral radius {rho})");
        }
        let mut gain = [0.0; 6];
        for (i, g) in gain.iter_mut().enumerate() {
            *g = k[(0, i)];
        }
        let alpha = if w.disturbance_tau > 0.0 {
            t / (w.disturbance_tau + t)
        } else {
            0.0
        };
        Ok(Self {
            gain,
            k_e: nominal.k_e(),
            m_e: nominal.m_e(),
            m_b: nominal.m_b(),
            p: nominal.clone(),
            t,
            h: 5.0 * t.min(1e-3),
            alpha,
            d_hat: 0.0,
            prev: None,
            sig: Signals::default(),
        })
    }

    /// The state feedback gain `K` on `[x, x', y, y', F, F']`.
    pub fn gain(&self) -> [f64; 6] {
        self.gain
    }

    /// The feed-forward state `z_r = [x, x', y, y', F, F']` and command `u_r` of the tip
    /// reference at `t`: the nominal model inverted along the reference (derivatives of its
    /// continuous part by central differences, held at rest before `t = 0`).
    pub fn feedforward(&self, r: &Reference, t: f64) -> ([f64; 6], f64) {
        let h = self.h;
        // the continuous part at t + j h, j = -3..=3
        let mut s = [0.0; 7];
        for (j, v) in s.iter_mut().enumerate() {
            *v = r.smooth_value((t + (j as f64 - 3.0) * h).max(0.0));
        }
        let jumps = r.value(t) - r.smooth_value(t);
        let me_ke = self.m_e / self.k_e;
        // (y, y', y'', y''', y'''') of the continuous part centred at index c
        let derivs = |c: usize| {
            let (m2, m1, z, p1, p2) = (s[c - 2], s[c - 1], s[c], s[c + 1], s[c + 2]);
            (
                z,
                (p1 - m1) / (2.0 * h),
                (p1 - 2.0 * z + m1) / (h * h),
                (p2 - 2.0 * p1 + 2.0 * m1 - m2) / (2.0 * h * h * h),
                (p2 - 4.0 * p1 + 6.0 * z - 4.0 * m1 + m2) / (h * h * h * h),
            )
        };
        // the cart and force along the reference: w = -(m_e/k_e) y'' (the c_e term is 1e-6 m)
        let force = |c: usize, jump: f64| {
            let (y, y1, y2, y3, y4) = derivs(c);
            let x = y + jump + me_ke * y2;
            let x1 = y1 + me_ke * y3;
            let x2 = y2 + me_ke * y4;
            let f = self.m_b * x2 + self.m_e * y2 + self.p.foundation_force(x, x1);
            (x, x1, y + jump, y1, f)
        };
        let (x, x1, y, y1, f0) = force(3, jumps);
        let (.., fm) = force(2, jumps);
        let (.., fp) = force(4, jumps);
        let f1 = (fp - fm) / (2.0 * h);
        let f2 = (fp - 2.0 * f0 + fm) / (h * h);
        let wa = self.p.act_omega;
        let u = f0 + 2.0 * self.p.act_zeta * f1 / wa + f2 / (wa * wa);
        ([x, x1, y, y1, f0, f1], u)
    }

    /// The force on the system the nominal model does not explain, from two consecutive
    /// measurements: the momentum balance of cart and tip `m_b x'' + m_e y'' = F - f(x, x') + d`
    /// (trapezoidal), N. The beam force cancels out of the total momentum, so the estimate does
    /// not depend on the beam's stiffness model (the finite-element beam's quasi-static tip
    /// deflection is 15 % above the rigid equivalent's).
    fn unexplained_force(&self, a: &Measurement, b: &Measurement) -> f64 {
        let known = |m: &Measurement| m.f - self.p.foundation_force(m.x, m.xd);
        let momentum = |m: &Measurement| self.m_b * m.xd + self.m_e * (m.xd + m.wd);
        (momentum(b) - momentum(a)) / self.t - 0.5 * (known(a) + known(b))
    }
}

impl Controller for LqrController {
    fn name(&self) -> &'static str {
        "lqr"
    }
    fn box_clone(&self) -> Option<Box<dyn Controller>> {
        Some(Box::new(self.clone()))
    }
    fn reset(&mut self) {
        self.d_hat = 0.0;
        self.prev = None;
        self.sig = Signals::default();
    }
    fn step(&mut self, k: usize, m: &Measurement, r: &Reference) -> f64 {
        let tk = k as f64 * self.t;
        if let Some(prev) = self.prev {
            let raw = self.unexplained_force(&prev, m);
            if raw.is_finite() {
                self.d_hat += self.alpha * (raw - self.d_hat);
            }
        }
        self.prev = Some(*m);
        let (mut zr, ur) = self.feedforward(r, tk);
        // the disturbance compensation is part of the force reference, else the force
        // feedback would undo it
        zr[4] -= self.d_hat;
        let z = [m.x, m.xd, m.x + m.w, m.xd + m.wd, m.f, m.fd];
        let fb: f64 = (0..6).map(|i| self.gain[i] * (z[i] - zr[i])).sum();
        let u_raw = ur - fb - self.d_hat;
        let u = u_raw.clamp(-self.p.u_max, self.p.u_max);
        self.sig = Signals::baseline((zr[2], zr[3]), (zr[0], zr[1]), u, u_raw);
        u
    }
    fn signals(&self) -> Signals {
        self.sig
    }
}
