//! Linear MPC on the rigid model with the actuator states, command and force bounds as
//! constraints, one QP per sample (docs/mpc.md).
//!
//! - **Model**: the linear part of the rigid plant (P1), state `s = [x, x', y, y', F, F']`:
//!   `m_b x'' = F - k1 x - c1 x' + k_e (y - x) + c_e (y' - x') + d`,
//!   `m_e y'' = -k_e (y - x) - c_e (y' - x')`, `F'' = w_a^2 (u - F) - 2 z_a w_a F'`,
//!   discretized exactly (zero-order hold on `u` and on `d`, matrix exponential at `T`). The
//!   nonlinear foundation terms and the disturbance `D0 - D3 x'^3` are not modelled: they go
//!   into `d`, a constant force on the cart estimated every sample (offset-free MPC, below).
//! - **Offset-free**: the disturbance estimate `d^` follows the one-step prediction error of
//!   the full measured state projected on the disturbance's own column `E` of the discrete
//!   model: `d^ <- d^ + g E'(s_k - A s_{k-1} - B u_{k-1} - E d^) / E'E`, `g =
//!   disturbance_gain`. The prediction carries `d^` as a constant state, and the input weight
//!   penalizes `u - u_ss` with `u_ss = k1 y_d - d^` (the force that holds the model at rest at
//!   the reference), so neither `D0` nor the unmodelled static forces leave an offset.
//! - **Move blocking**: `horizon` blocks of `step` samples, the command held over each block,
//!   so the QP has `horizon` variables and covers `horizon * step * T`.
//! - **Cost** over the block ends `j = 1..N` (reference known ahead, [`Reference::value`]):
//!   `q_tip (y - y_d)^2 + q_tip_rate (y' - y_d')^2 + q_deflection (y - x)^2` (times
//!   `q_terminal` at `j = N`) `+ r (u_j - u_ss_j)^2 + r_rate (u_j - u_{j-1})^2`, `u_0` the
//!   command of the previous sample.
//! - **Constraints**: `|u_j| <= u_max` and `|F_j| <= f_max` at every block end.
//! - **Condensed** QP in the blocked inputs `U` (`N` variables, `2 N` two-sided constraints):
//!   the Hessian and the constraint matrix are constant (set up once in
//!   [`MpcController::new`]); each sample only updates the linear cost and the force bounds.
//! - **Solver** ([`QpSolver`], `[controller.mpc] solver`): Clarabel by default (the
//!   `clarabel` crate, pure Rust, interior point; no warm start: each QP is solved from
//!   Clarabel's own initial point, the KKT structure and its symbolic factorization kept from
//!   sample to sample, only `q` and `b` updated). OSQP (the `osqp` crate, ADMM, warm-started
//!   from the previous plan and duals) only with the cargo feature `osqp`, whose build script
//!   needs `cmake` and a C compiler.
//! - **Exact shortcut**: the unconstrained minimizer `U* = -P^-1 q` (precomputed `P^-1`) is
//!   computed first; when it satisfies every constraint it *is* the QP's solution (convex QP),
//!   and the solver is not called. The solver runs only while a bound is active (large jumps).
//! - **Failures**: a QP that the solver does not solve (infeasible, max iterations, numerical
//!   error, non-finite data) never panics: the previous plan shifted by the samples since it
//!   was made is applied, or, past its end, the unconstrained first move clipped at `u_max`;
//!   [`MpcStats::qp_failures`] counts them.
use super::ControllerError;
use super::{Controller, Measurement, Reference, Signals};
use crate::plant::PhysicalParams;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// The QP solver of the MPC (`[controller.mpc] solver`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum QpSolver {
    /// Clarabel (pure Rust, interior point, no warm start): the default, always compiled in.
    #[default]
    Clarabel,
    /// OSQP (the OSQP C library, ADMM, warm-started): compiled in only with the cargo feature
    /// `osqp` (its build needs cmake); see [`QpSolver::available`].
    Osqp,
}

impl QpSolver {
    /// The name in the experiment file.
    pub const fn as_str(self) -> &'static str {
        match self {
            QpSolver::Clarabel => "clarabel",
            QpSolver::Osqp => "osqp",
        }
    }

    /// Whether this build has the solver (OSQP: the cargo feature `osqp`).
    pub const fn available(self) -> bool {
        match self {
            QpSolver::Clarabel => true,
            QpSolver::Osqp => cfg!(feature = "osqp"),
        }
    }

    /// Why the solver cannot be used in this build (`None`: it can), for the configuration
    /// error.
    pub fn unavailable_reason(self) -> Option<&'static str> {
        (!self.available()).then_some(
            "this build has no OSQP: rebuild with `cargo build --release --features osqp` \
             (its build needs cmake and a C compiler), or use solver = \"clarabel\"",
        )
    }

    fn is_default(&self) -> bool {
        *self == QpSolver::default()
    }
}

/// The default `disturbance_tau` of the momentum estimator, s (the LQR's).
pub const DEFAULT_DISTURBANCE_TAU: f64 = 0.005;

fn is_default_tau(v: &f64) -> bool {
    *v == DEFAULT_DISTURBANCE_TAU
}

/// The MPC's disturbance estimator (`[controller.mpc] estimator`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MpcEstimator {
    /// The one-step prediction error of the measured state projected on the disturbance's
    /// column `E`, gain `disturbance_gain` per sample.
    #[default]
    Prediction,
    /// The LQR's momentum-based estimator: `d = d/dt (m_b x' + m_e y') - (F - k1 x - c1 x')`
    /// (trapezoidal over one sample; the beam force cancels out of the total momentum),
    /// low-passed with `disturbance_tau`.
    Momentum,
}

impl MpcEstimator {
    fn is_default(&self) -> bool {
        *self == MpcEstimator::Prediction
    }
}

/// MPC settings (`[controller.mpc]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcParams {
    /// Number of blocks (QP variables) in the prediction horizon.
    pub horizon: usize,
    /// Samples per block (move blocking): the horizon covers `horizon * step * T`.
    pub step: usize,
    /// Weight of the tip tracking error, 1/m^2.
    pub q_tip: f64,
    /// Weight of the tip rate error, s^2/m^2.
    pub q_tip_rate: f64,
    /// Weight of the beam deflection `y - x`, 1/m^2.
    pub q_deflection: f64,
    /// Factor on the output weights at the last block (terminal weight).
    pub q_terminal: f64,
    /// Weight of the command's distance to the static holding force, 1/N^2.
    pub r: f64,
    /// Weight of the command's change from block to block, 1/N^2.
    pub r_rate: f64,
    /// Gain of the prediction-error disturbance estimator in (0, 1] (per sample).
    pub disturbance_gain: f64,
    /// The disturbance estimator: `prediction` (the one-step prediction error projected on
    /// the disturbance column, gain `disturbance_gain`; the default) or `momentum` (the LQR's:
    /// the force the momentum balance of cart and tip does not explain, low-passed with
    /// `disturbance_tau`). Left out of the serialization when it is the default.
    #[serde(skip_serializing_if = "MpcEstimator::is_default")]
    pub estimator: MpcEstimator,
    /// Time constant of the momentum estimator's low-pass, s (> 0; unused by `prediction`).
    /// Left out of the serialization when it is the default (5 ms, the LQR's).
    #[serde(skip_serializing_if = "is_default_tau")]
    pub disturbance_tau: f64,
    /// Preview the reference's jumps over the horizon. `false` (default): the continuous part
    /// of the reference is previewed over the whole horizon, its jumps only one sample ahead,
    /// as the other controllers see them (a previewed jump makes the tip leave before it,
    /// which the jump metrics count as not settled / overshoot of the previous hold).
    pub preview_jumps: bool,
    /// Iteration limit of the QP solver per sample.
    pub max_iter: u32,
    /// Tolerance of the QP solver: OSQP's absolute and relative tolerances; Clarabel's
    /// absolute and relative duality gap and feasibility tolerances.
    pub eps: f64,
    /// The QP solver (default Clarabel; OSQP needs the cargo feature `osqp`). Left out of the
    /// experiment's serialization (and so of its hash) when it is the default.
    #[serde(skip_serializing_if = "QpSolver::is_default")]
    pub solver: QpSolver,
}

impl Default for MpcParams {
    fn default() -> Self {
        Self {
            horizon: 25,
            step: 10,
            q_tip: 1.0e6,
            q_tip_rate: 5.0e3,
            q_deflection: 0.0,
            q_terminal: 5.0,
            r: 0.0,
            r_rate: 4.0e-3,
            disturbance_gain: 0.5,
            estimator: MpcEstimator::Prediction,
            disturbance_tau: DEFAULT_DISTURBANCE_TAU,
            preview_jumps: false,
            max_iter: 400,
            eps: 1e-4,
            solver: QpSolver::Clarabel,
        }
    }
}

/// Counters of one run (since the last reset).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MpcStats {
    /// Samples.
    pub steps: usize,
    /// Samples whose unconstrained optimum was feasible (QP solver not called).
    pub unconstrained: usize,
    /// Samples solved by the QP solver.
    pub qp_solves: usize,
    /// Samples whose QP was not solved (fallback applied).
    pub qp_failures: usize,
    /// QP solver iterations, summed (interior-point or ADMM iterations).
    pub qp_iterations: u64,
    /// Largest `|F|` predicted at a block end by an applied plan, N.
    pub max_predicted_force: f64,
    /// Largest `|u|` of an applied plan (before the final clamp), N.
    pub max_planned_command: f64,
}

/// The condensed prediction of the blocked model: the augmented state `z = [s; d]` (7) at the
/// end of block `j` (0-based) is `phi[j] z0 + sum_i gamma[j][i] U_i`.
#[derive(Clone, Debug)]
pub struct Prediction {
    /// `7 N x 7`: block rows `A_z^{j+1}`.
    pub phi: DMatrix<f64>,
    /// `7 N x N`: block `(j, i)` is `A_z^{j-i} B_z` for `i <= j`, else 0.
    pub gamma: DMatrix<f64>,
}

/// The MPC controller.
pub struct MpcController {
    p: MpcParams,
    t: f64,
    u_max: f64,
    f_max: f64,
    k1: f64,
    c1: f64,
    m_b: f64,
    m_e: f64,
    /// low-pass factor `T / (tau + T)` of the momentum estimator
    alpha: f64,
    n: usize,
    // one-sample discrete model (observer)
    a1: [[f64; 6]; 6],
    b1: [f64; 6],
    e1: [f64; 6],
    e1_norm2: f64,
    // condensed data (row-major dense)
    pred: Prediction,
    p_mat: DMatrix<f64>,
    p_inv: Vec<f64>,
    /// q = qz z + qy Yref + qss Uss + qprev u_prev: `N x 7`, `N x 3N`
    qz: Vec<f64>,
    qy: Vec<f64>,
    r_w: f64,
    r_rate: f64,
    /// force predictions `F = fz z + fu U`: `N x 7`, `N x N`
    fz: Vec<f64>,
    fu: Vec<f64>,
    // run state
    solver: Option<Workspace>,
    prev_s: Option<[f64; 6]>,
    u_prev: f64,
    d_hat: f64,
    plan: Vec<f64>,
    plan_age: usize,
    have_plan: bool,
    cand: Vec<f64>,
    stats: MpcStats,
    sig: Signals,
    // scratch
    yref: Vec<f64>,
    uss: Vec<f64>,
    q: Vec<f64>,
    q_scaled: Vec<f64>,
    cost_scale: f64,
    lo: Vec<f64>,
    hi: Vec<f64>,
    fpred: Vec<f64>,
}

/// The QP solver's workspace, built on the first constrained sample of a run.
enum Workspace {
    /// Clarabel, with `b = [u_max; u_max; hi_F; -lo_F]` rebuilt every sample.
    Clarabel {
        solver: Box<clarabel::solver::DefaultSolver<f64>>,
        b: Vec<f64>,
    },
    /// OSQP, with the last duals for its warm start (`duals_valid`: they belong to the previous
    /// sample's QP).
    #[cfg(feature = "osqp")]
    Osqp {
        problem: Box<osqp::Problem>,
        duals: Vec<f64>,
        duals_valid: bool,
    },
}

impl Workspace {
    /// The next warm start has no duals (after a sample solved without the QP).
    fn forget_duals(&mut self) {
        match self {
            Workspace::Clarabel { .. } => {}
            #[cfg(feature = "osqp")]
            Workspace::Osqp { duals_valid, .. } => *duals_valid = false,
        }
    }
}

impl Clone for MpcController {
    /// Clones the design; the solver's workspace is not cloneable and is re-created on the
    /// first constrained sample of the clone.
    fn clone(&self) -> Self {
        Self {
            p: self.p,
            t: self.t,
            u_max: self.u_max,
            f_max: self.f_max,
            k1: self.k1,
            c1: self.c1,
            m_b: self.m_b,
            m_e: self.m_e,
            alpha: self.alpha,
            n: self.n,
            a1: self.a1,
            b1: self.b1,
            e1: self.e1,
            e1_norm2: self.e1_norm2,
            pred: self.pred.clone(),
            p_mat: self.p_mat.clone(),
            p_inv: self.p_inv.clone(),
            qz: self.qz.clone(),
            qy: self.qy.clone(),
            r_w: self.r_w,
            r_rate: self.r_rate,
            fz: self.fz.clone(),
            fu: self.fu.clone(),
            solver: None,
            prev_s: self.prev_s,
            u_prev: self.u_prev,
            d_hat: self.d_hat,
            plan: self.plan.clone(),
            plan_age: self.plan_age,
            have_plan: self.have_plan,
            cand: self.cand.clone(),
            stats: self.stats,
            sig: self.sig,
            yref: self.yref.clone(),
            uss: self.uss.clone(),
            q: self.q.clone(),
            q_scaled: self.q_scaled.clone(),
            cost_scale: self.cost_scale,
            lo: self.lo.clone(),
            hi: self.hi.clone(),
            fpred: self.fpred.clone(),
        }
    }
}

impl std::fmt::Debug for MpcController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpcController")
            .field("params", &self.p)
            .field("t", &self.t)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// The continuous linear model `s' = A s + B u + E d` of the rigid plant with the actuator
/// (the nonlinear foundation terms, the beam's cubic stiffening and `D(x')` left out): the
/// LQR's design model ([`super::lqr::rigid_linear_model`]) with a cart force input `d`.
pub fn continuous_model(p: &PhysicalParams) -> (DMatrix<f64>, DVector<f64>, DVector<f64>) {
    let (a, b) = super::lqr::rigid_linear_model(p);
    let e = DVector::from_row_slice(&[0.0, 1.0 / p.m_b(), 0.0, 0.0, 0.0, 0.0]);
    (a, b.column(0).into_owned(), e)
}

/// Exact zero-order-hold discretization at `h` of `s' = A s + B u + E d`: `(A_d, B_d, E_d)`
/// ([`super::lqr::discretize`] with the two inputs side by side).
pub fn discretize(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    e: &DVector<f64>,
    h: f64,
) -> (DMatrix<f64>, DVector<f64>, DVector<f64>) {
    let inputs = DMatrix::from_columns(&[b.clone(), e.clone()]);
    let (ad, bd) = super::lqr::discretize(a, &inputs, h);
    (ad, bd.column(0).into_owned(), bd.column(1).into_owned())
}

// outputs per block end: tip y, tip rate y', deflection y - x
const NY: usize = 3;
const NZ: usize = 7;

impl MpcController {
    /// Set up on the nominal model at sample period `t`: discretization, condensed prediction,
    /// Hessian and its inverse, constraint matrix.
    pub fn new(p: &MpcParams, nominal: &PhysicalParams, t: f64) -> Result<Self, ControllerError> {
        if p.horizon == 0 || p.step == 0 {
            bail_invalid!("controller.mpc: horizon and step must be >= 1");
        }
        if let Some(reason) = p.solver.unavailable_reason() {
            bail_invalid!(
                "controller.mpc.solver = \"{}\": {reason}",
                p.solver.as_str()
            );
        }
        if !(t.is_finite() && t > 0.0) {
            bail_invalid!("controller.mpc: the sample period must be > 0, got {t}");
        }
        let n = p.horizon;
        let (ac, bc, ec) = continuous_model(nominal);
        let (a1, b1, e1) = discretize(&ac, &bc, &ec, t);
        let (ab, bb, eb) = discretize(&ac, &bc, &ec, t * p.step as f64);
        // augmented block model: z = [s; d], d constant
        let mut az = DMatrix::zeros(NZ, NZ);
        az.view_mut((0, 0), (6, 6)).copy_from(&ab);
        az.view_mut((0, 6), (6, 1)).copy_from(&eb);
        az[(6, 6)] = 1.0;
        let mut bz = DVector::zeros(NZ);
        bz.rows_mut(0, 6).copy_from(&bb);
        let pred = Self::condense(&az, &bz, n);

        // outputs: C (3 x 7) per block
        let mut c = DMatrix::zeros(NY, NZ);
        c[(0, 2)] = 1.0;
        c[(1, 3)] = 1.0;
        c[(2, 2)] = 1.0;
        c[(2, 0)] = -1.0;
        let mut cbar = DMatrix::zeros(NY * n, NZ * n);
        let mut qdiag = DVector::zeros(NY * n);
        for j in 0..n {
            cbar.view_mut((NY * j, NZ * j), (NY, NZ)).copy_from(&c);
            let f = if j + 1 == n { p.q_terminal } else { 1.0 };
            qdiag[NY * j] = p.q_tip * f;
            qdiag[NY * j + 1] = p.q_tip_rate * f;
            qdiag[NY * j + 2] = p.q_deflection * f;
        }
        let g = &cbar * &pred.gamma; // 3N x N
        let gtq = g.transpose() * DMatrix::from_diagonal(&qdiag); // N x 3N
                                                                  // rate operator D: (D U)_j = U_j - U_{j-1}, U_{-1} outside
        let mut d = DMatrix::<f64>::identity(n, n);
        for j in 1..n {
            d[(j, j - 1)] = -1.0;
        }
        let p_mat =
            &gtq * &g + DMatrix::<f64>::identity(n, n) * p.r + d.transpose() * &d * p.r_rate;
        let p_inv = p_mat
            .clone()
            .cholesky()
            .ok_or_else(|| {
                ControllerError::Design(
                    "controller.mpc: the QP Hessian is not positive definite (weights too small)"
                        .into(),
                )
            })?
            .inverse();
        if !p_inv.iter().all(|v| v.is_finite()) {
            return Err(ControllerError::Design(
                "controller.mpc: the QP Hessian is singular".into(),
            ));
        }
        let qz = &gtq * &cbar * &pred.phi; // N x 7
        let qy = -gtq; // N x 3N
        let mut cf = DMatrix::zeros(n, NZ * n);
        for j in 0..n {
            cf[(j, NZ * j + 4)] = 1.0;
        }
        let fz = &cf * &pred.phi;
        let fu = &cf * &pred.gamma;
        let cost_scale = n as f64 / p_mat.trace();
        let row_major = |m: &DMatrix<f64>| m.transpose().as_slice().to_vec();
        let arr6 = |m: &DMatrix<f64>| {
            let mut o = [[0.0; 6]; 6];
            for (i, row) in o.iter_mut().enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v = m[(i, j)];
                }
            }
            o
        };
        let vec6 = |v: &DVector<f64>| [v[0], v[1], v[2], v[3], v[4], v[5]];
        let e1a = vec6(&e1);
        Ok(Self {
            p: *p,
            t,
            u_max: nominal.u_max,
            f_max: nominal.f_max,
            k1: nominal.k1,
            c1: nominal.c1,
            m_b: nominal.m_b(),
            m_e: nominal.m_e(),
            alpha: t / (p.disturbance_tau + t),
            n,
            a1: arr6(&a1),
            b1: vec6(&b1),
            e1: e1a,
            e1_norm2: e1a.iter().map(|v| v * v).sum(),
            pred,
            p_inv: row_major(&p_inv),
            qz: row_major(&qz),
            qy: row_major(&qy),
            r_w: p.r,
            r_rate: p.r_rate,
            fz: row_major(&fz),
            fu: row_major(&fu),
            p_mat,
            solver: None,
            prev_s: None,
            u_prev: 0.0,
            d_hat: 0.0,
            plan: vec![0.0; n],
            plan_age: 0,
            have_plan: false,
            cand: vec![0.0; n],
            stats: MpcStats::default(),
            sig: Signals::default(),
            yref: vec![0.0; NY * n],
            uss: vec![0.0; n],
            q: vec![0.0; n],
            q_scaled: vec![0.0; n],
            cost_scale,
            lo: vec![0.0; 2 * n],
            hi: vec![0.0; 2 * n],
            fpred: vec![0.0; n],
        })
    }

    fn condense(az: &DMatrix<f64>, bz: &DVector<f64>, n: usize) -> Prediction {
        let mut phi = DMatrix::zeros(NZ * n, NZ);
        let mut gamma = DMatrix::zeros(NZ * n, n);
        // powers A_z^k B_z, k = 0..n-1
        let mut pows_b = Vec::with_capacity(n);
        let mut v = bz.clone();
        for _ in 0..n {
            pows_b.push(v.clone());
            v = az * v;
        }
        let mut apow = az.clone();
        for j in 0..n {
            phi.view_mut((NZ * j, 0), (NZ, NZ)).copy_from(&apow);
            apow = az * apow;
            for i in 0..=j {
                gamma
                    .view_mut((NZ * j, i), (NZ, 1))
                    .copy_from(&pows_b[j - i]);
            }
        }
        Prediction { phi, gamma }
    }

    /// The settings.
    pub fn params(&self) -> &MpcParams {
        &self.p
    }

    /// The condensed prediction matrices.
    pub fn prediction(&self) -> &Prediction {
        &self.pred
    }

    /// The QP Hessian `P` (cost `U' P U / 2 + q' U`, up to the factor 2 on both).
    pub fn hessian(&self) -> &DMatrix<f64> {
        &self.p_mat
    }

    /// The one-sample discrete model `(A, B, E)` of the observer, row-major.
    pub fn discrete_model(&self) -> ([[f64; 6]; 6], [f64; 6], [f64; 6]) {
        (self.a1, self.b1, self.e1)
    }

    /// The counters of the run so far.
    pub fn stats(&self) -> MpcStats {
        self.stats
    }

    /// The disturbance estimate `d^`, N.
    pub fn disturbance_estimate(&self) -> f64 {
        self.d_hat
    }

    /// The plan of the last sample (the blocked commands `U`), N.
    pub fn plan(&self) -> &[f64] {
        &self.plan
    }

    /// The sample times of the block ends, relative to the current sample, s.
    pub fn block_end_offsets(&self) -> Vec<f64> {
        (1..=self.n)
            .map(|j| (j * self.p.step) as f64 * self.t)
            .collect()
    }

    /// Fill the stacked reference `[y_d, y_d', 0]` at the block ends of sample time `tk`, and
    /// the static holding forces `u_ss = k1 y_d - d`.
    fn fill_reference(&mut self, tk: f64, r: &Reference, d: f64) {
        let h = self.p.step as f64 * self.t;
        let need_rate = self.p.q_tip_rate != 0.0;
        let jumps_now = if self.p.preview_jumps {
            0.0
        } else {
            r.jumps_up_to(tk + self.t)
        };
        for j in 0..self.n {
            let tj = tk + (j + 1) as f64 * h;
            let y = if self.p.preview_jumps {
                r.value(tj)
            } else {
                r.smooth_value(tj) + jumps_now
            };
            self.yref[NY * j] = y;
            self.yref[NY * j + 1] = if need_rate {
                r.smooth_derivatives(tj, self.t).0
            } else {
                0.0
            };
            self.yref[NY * j + 2] = 0.0;
            self.uss[j] = self.k1 * y - d;
        }
    }

    /// The linear cost `q` for the augmented state `z`, the stacked reference and `u_prev`.
    fn fill_linear_cost(&mut self, z: &[f64; NZ]) {
        let n = self.n;
        for i in 0..n {
            let rz = &self.qz[i * NZ..(i + 1) * NZ];
            let mut s: f64 = rz.iter().zip(z).map(|(a, b)| a * b).sum();
            let ry = &self.qy[i * NY * n..(i + 1) * NY * n];
            s += ry.iter().zip(&self.yref).map(|(a, b)| a * b).sum::<f64>();
            s -= self.r_w * self.uss[i];
            if i == 0 {
                s -= self.r_rate * self.u_prev;
            }
            self.q[i] = s;
        }
    }

    /// The unconstrained minimizer `-P^-1 q` into `out`.
    fn unconstrained_into(&self, out: &mut [f64]) {
        let n = self.n;
        for (i, o) in out.iter_mut().enumerate() {
            let row = &self.p_inv[i * n..(i + 1) * n];
            *o = -row.iter().zip(&self.q).map(|(a, b)| a * b).sum::<f64>();
        }
    }

    /// Force predictions at the block ends of the plan `u` from `z` into `self.fpred`.
    fn predict_force(&mut self, z: &[f64; NZ], u: &[f64]) {
        let n = self.n;
        for j in 0..n {
            let rz = &self.fz[j * NZ..(j + 1) * NZ];
            let mut s: f64 = rz.iter().zip(z).map(|(a, b)| a * b).sum();
            // fu is lower triangular
            let ru = &self.fu[j * n..j * n + j + 1];
            s += ru.iter().zip(u).map(|(a, b)| a * b).sum::<f64>();
            self.fpred[j] = s;
        }
    }

    fn feasible(&self, u: &[f64]) -> bool {
        u.iter().all(|v| v.abs() <= self.u_max) && self.fpred.iter().all(|f| f.abs() <= self.f_max)
    }

    /// The workspace of the configured solver, set up on the scaled cost (`P cs`, unit mean
    /// diagonal: the same minimizer, and OSQP's regularizations are absolute) and the constant
    /// constraint matrix; `None` when the solver refuses the data (the sample then counts as a
    /// failed QP) or is not compiled in.
    fn build_solver(&self) -> Option<Workspace> {
        let n = self.n;
        let cs = self.cost_scale;
        match self.p.solver {
            QpSolver::Clarabel => {
                use clarabel::algebra::CscMatrix;
                use clarabel::solver::{DefaultSettings, DefaultSolver, SupportedConeT};
                // P: its upper triangle, column by column
                let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
                for j in 0..n {
                    for i in 0..=j {
                        rowval.push(i);
                        nzval.push(self.p_mat[(i, j)] * cs);
                    }
                    colptr.push(rowval.len());
                }
                let pm = CscMatrix::new(n, n, colptr, rowval, nzval);
                // A U <= b with A = [I; -I; F_U; -F_U] (F_U lower triangular: column j has
                // rows i >= j), b = [hi_u; -lo_u; hi_F; -lo_F]
                let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
                for j in 0..n {
                    rowval.extend([j, n + j]);
                    nzval.extend([1.0, -1.0]);
                    for (sign, first_row) in [(1.0, 2 * n), (-1.0, 3 * n)] {
                        for i in j..n {
                            let v = self.fu[i * n + j];
                            if v != 0.0 {
                                rowval.push(first_row + i);
                                nzval.push(sign * v);
                            }
                        }
                    }
                    colptr.push(rowval.len());
                }
                let am = CscMatrix::new(4 * n, n, colptr, rowval, nzval);
                let mut b = vec![self.u_max; 4 * n];
                b[2 * n..].fill(self.f_max);
                let settings = DefaultSettings {
                    verbose: false,
                    max_iter: self.p.max_iter,
                    tol_gap_abs: self.p.eps,
                    tol_gap_rel: self.p.eps,
                    tol_feas: self.p.eps,
                    // the data are updated every sample: the problem's structure must stay
                    presolve_enable: false,
                    input_sparse_dropzeros: false,
                    ..DefaultSettings::default()
                };
                let cones = [SupportedConeT::NonnegativeConeT(4 * n)];
                let solver = DefaultSolver::new(&pm, &vec![0.0; n], &am, &b, &cones, settings);
                Some(Workspace::Clarabel {
                    solver: Box::new(solver.ok()?),
                    b,
                })
            }
            #[cfg(feature = "osqp")]
            QpSolver::Osqp => {
                let pu = osqp::CscMatrix::from_column_iter_dense(
                    n,
                    n,
                    self.p_mat.iter().map(|v| v * cs),
                )
                .into_upper_tri();
                // A = [I; F_U] (F_U lower triangular: its zeros dropped)
                let mut a = DMatrix::zeros(2 * n, n);
                for i in 0..n {
                    a[(i, i)] = 1.0;
                    for j in 0..=i {
                        a[(n + i, j)] = self.fu[i * n + j];
                    }
                }
                let settings = osqp::Settings::default()
                    .verbose(false)
                    .warm_start(true)
                    .polish(true)
                    .max_iter(self.p.max_iter)
                    .eps_abs(self.p.eps)
                    .eps_rel(self.p.eps);
                let q = vec![0.0; n];
                let mut lo = vec![-self.u_max; 2 * n];
                let mut hi = vec![self.u_max; 2 * n];
                for i in n..2 * n {
                    lo[i] = -self.f_max;
                    hi[i] = self.f_max;
                }
                let problem =
                    osqp::Problem::new(pu, &q, sparse_of(&a), &lo, &hi, &settings).ok()?;
                Some(Workspace::Osqp {
                    problem: Box::new(problem),
                    duals: vec![0.0; 2 * n],
                    duals_valid: false,
                })
            }
            #[cfg(not(feature = "osqp"))]
            QpSolver::Osqp => None,
        }
    }

    /// Plan for the augmented state `z = [s; d]` (`d` the disturbance force on the cart) at
    /// sample time `tk`, with `u_prev` the command of the previous sample: the unconstrained
    /// optimum when it meets every bound (unless `force_qp`), else the QP solver's (OSQP
    /// warm-started from the last plan and duals). The result is
    /// [`MpcController::candidate`]; returns `false` when the QP was not solved (the candidate
    /// then holds the unconstrained optimum).
    pub fn solve(
        &mut self,
        z: &[f64; NZ],
        u_prev: f64,
        tk: f64,
        r: &Reference,
        force_qp: bool,
    ) -> bool {
        self.u_prev = u_prev;
        self.fill_reference(tk, r, z[6]);
        self.fill_linear_cost(z);
        let mut u = std::mem::take(&mut self.cand);
        self.unconstrained_into(&mut u);
        self.predict_force(z, &u);
        let finite = u.iter().all(|v| v.is_finite()) && z.iter().all(|v| v.is_finite());
        if !finite {
            u.fill(0.0);
            self.cand = u;
            return false;
        }
        if !force_qp && self.feasible(&u) {
            self.cand = u;
            if let Some(ws) = self.solver.as_mut() {
                ws.forget_duals();
            }
            self.stats.unconstrained += 1;
            return true;
        }
        // constrained: the force bounds shifted by the free response
        let n = self.n;
        for j in 0..n {
            self.lo[j] = -self.u_max;
            self.hi[j] = self.u_max;
            let rz = &self.fz[j * NZ..(j + 1) * NZ];
            let free: f64 = rz.iter().zip(z).map(|(a, b)| a * b).sum();
            self.lo[n + j] = -self.f_max - free;
            self.hi[n + j] = self.f_max - free;
        }
        if self.solver.is_none() {
            self.solver = self.build_solver();
        }
        for (qs, q) in self.q_scaled.iter_mut().zip(&self.q) {
            *qs = q * self.cost_scale;
        }
        let Some(ws) = self.solver.as_mut() else {
            self.cand = u;
            return false;
        };
        let u_max = self.u_max;
        let (solved, iterations) = match ws {
            Workspace::Clarabel { solver, b } => {
                use clarabel::solver::{IPSolver as _, SolverStatus};
                for j in 0..n {
                    b[j] = self.hi[j];
                    b[n + j] = -self.lo[j];
                    b[2 * n + j] = self.hi[n + j];
                    b[3 * n + j] = -self.lo[n + j];
                }
                let updated =
                    solver.update_q(&self.q_scaled).is_ok() && solver.update_b(&*b).is_ok();
                if updated {
                    solver.solve();
                }
                let sol = &solver.solution;
                let solved = updated
                    && matches!(
                        sol.status,
                        SolverStatus::Solved | SolverStatus::AlmostSolved
                    )
                    && sol.x.iter().all(|v| v.is_finite());
                if solved {
                    // an interior point stays inside the bounds by about the tolerance
                    // (0.007 N at 3000 N): a command bound whose slack is below its dual is
                    // active (strict complementarity), its command set on the bound exactly
                    // (as OSQP's polishing does; the saturation metrics count |u| >= u_max);
                    // the rest projected on the command box
                    for (j, (ui, xi)) in u.iter_mut().zip(&sol.x).enumerate() {
                        *ui = if sol.s[j] < sol.z[j] {
                            u_max
                        } else if sol.s[n + j] < sol.z[n + j] {
                            -u_max
                        } else {
                            xi.clamp(-u_max, u_max)
                        };
                    }
                }
                (solved, if updated { sol.iterations } else { 0 })
            }
            #[cfg(feature = "osqp")]
            Workspace::Osqp {
                problem,
                duals,
                duals_valid,
            } => {
                // warm start: the last plan (the unconstrained optimum, clipped, when there is
                // none) and the last duals (zero after an unconstrained sample)
                let start: Vec<f64> = if self.have_plan {
                    self.plan.clone()
                } else {
                    u.iter().map(|v| v.clamp(-u_max, u_max)).collect()
                };
                if !*duals_valid {
                    duals.fill(0.0);
                }
                problem.update_lin_cost(&self.q_scaled);
                problem.update_bounds(&self.lo, &self.hi);
                problem.warm_start(&start, duals);
                let status = problem.solve();
                let solved = match &status {
                    osqp::Status::Solved(s) | osqp::Status::SolvedInaccurate(s)
                        if s.x().iter().all(|v| v.is_finite()) =>
                    {
                        // OSQP meets the bounds to its tolerance (eps_rel |u|): project the
                        // plan on the command box so that the bound holds exactly
                        for (ui, xi) in u.iter_mut().zip(s.x()) {
                            *ui = xi.clamp(-u_max, u_max);
                        }
                        duals.copy_from_slice(s.y());
                        true
                    }
                    _ => false,
                };
                *duals_valid = solved;
                (solved, status.iter())
            }
        };
        self.stats.qp_iterations += u64::from(iterations);
        if solved {
            self.stats.qp_solves += 1;
            self.predict_force(z, &u);
        }
        self.cand = u;
        solved
    }

    /// The plan computed by the last [`MpcController::solve`] (blocked commands), N.
    pub fn candidate(&self) -> &[f64] {
        &self.cand
    }

    /// The force predicted at the block ends for the candidate, N.
    pub fn predicted_force(&self) -> &[f64] {
        &self.fpred
    }

    /// The augmented state `[x, x', y, y', F, F', d^]` from a measurement, after the
    /// disturbance estimator's update.
    fn observe(&mut self, m: &Measurement) -> [f64; NZ] {
        let s = [m.x, m.xd, m.x + m.w, m.xd + m.wd, m.f, m.fd];
        if let (Some(ps), MpcEstimator::Momentum) = (self.prev_s, self.p.estimator) {
            // the LQR's estimator (LqrController::unexplained_force) on the linear model
            let known = |s: &[f64; 6]| s[4] - self.k1 * s[0] - self.c1 * s[1];
            let momentum = |s: &[f64; 6]| self.m_b * s[1] + self.m_e * s[3];
            let raw = (momentum(&s) - momentum(&ps)) / self.t - 0.5 * (known(&s) + known(&ps));
            if raw.is_finite() {
                self.d_hat += self.alpha * (raw - self.d_hat);
            }
        } else if let Some(ps) = self.prev_s {
            let mut num = 0.0;
            for (i, (row, si)) in self.a1.iter().zip(&s).enumerate() {
                let pred: f64 = row.iter().zip(&ps).map(|(a, b)| a * b).sum::<f64>()
                    + self.b1[i] * self.u_prev
                    + self.e1[i] * self.d_hat;
                num += self.e1[i] * (si - pred);
            }
            let upd = self.p.disturbance_gain * num / self.e1_norm2;
            if upd.is_finite() {
                self.d_hat += upd;
            }
        }
        self.prev_s = Some(s);
        [s[0], s[1], s[2], s[3], s[4], s[5], self.d_hat]
    }
}

impl Controller for MpcController {
    fn name(&self) -> &'static str {
        "mpc"
    }
    fn box_clone(&self) -> Option<Box<dyn Controller>> {
        Some(Box::new(self.clone()))
    }
    fn reset(&mut self) {
        self.prev_s = None;
        self.u_prev = 0.0;
        self.d_hat = 0.0;
        self.plan.fill(0.0);
        self.cand.fill(0.0);
        if let Some(ws) = self.solver.as_mut() {
            ws.forget_duals();
        }
        self.plan_age = 0;
        self.have_plan = false;
        self.stats = MpcStats::default();
        self.sig = Signals::default();
    }
    fn step(&mut self, k: usize, m: &Measurement, r: &Reference) -> f64 {
        let tk = k as f64 * self.t;
        let z = self.observe(m);
        let u_prev = self.u_prev;
        self.stats.steps += 1;
        let u_raw = if self.solve(&z, u_prev, tk, r, false) {
            std::mem::swap(&mut self.plan, &mut self.cand);
            self.plan_age = 0;
            self.have_plan = true;
            let fmax = self.fpred.iter().fold(0.0_f64, |a, f| a.max(f.abs()));
            self.stats.max_predicted_force = self.stats.max_predicted_force.max(fmax);
            let umax = self.plan.iter().fold(0.0_f64, |a, u| a.max(u.abs()));
            self.stats.max_planned_command = self.stats.max_planned_command.max(umax);
            self.plan[0]
        } else {
            self.stats.qp_failures += 1;
            self.plan_age += 1;
            let block = self.plan_age / self.p.step;
            if self.have_plan && block < self.n {
                // the last plan, shifted by the samples since it was made
                self.plan[block]
            } else {
                // the unconstrained first move (LQR-like), clipped below
                self.have_plan = false;
                self.cand[0]
            }
        };
        let u = if u_raw.is_finite() {
            u_raw.clamp(-self.u_max, self.u_max)
        } else {
            0.0
        };
        self.u_prev = u;
        let (rate, _) = r.smooth_derivatives(tk, self.t);
        let y_d = r.value(tk);
        self.sig = Signals::baseline((y_d, rate), (y_d, rate), u, u_raw);
        u
    }
    fn signals(&self) -> Signals {
        self.sig
    }
}

/// The dense matrix `a` as a CSC matrix without its zeros.
#[cfg(feature = "osqp")]
fn sparse_of(a: &DMatrix<f64>) -> osqp::CscMatrix<'static> {
    let (nrows, ncols) = a.shape();
    let mut indptr = Vec::with_capacity(ncols + 1);
    let mut indices = Vec::new();
    let mut data = Vec::new();
    indptr.push(0);
    for j in 0..ncols {
        for i in 0..nrows {
            let v = a[(i, j)];
            if v != 0.0 {
                indices.push(i);
                data.push(v);
            }
        }
        indptr.push(indices.len());
    }
    osqp::CscMatrix {
        nrows,
        ncols,
        indptr: indptr.into(),
        indices: indices.into(),
        data: data.into(),
    }
}
