//! The modal plant: the cart kept physical, the beam in `n` mass-normalized clamped modes,
//! the actuator of the rigid plant:
//!
//! ```text
//! [m_tot G^T; G I] [x''; q''] + [c_b(x, x') + k_b(x) - D(x'); 2 Z W q' + W^2 q] = [F + f_ext; 0]
//! ```
//!
//! The linear part (cart on the linear foundation terms `k1 x + (c1 - c3 x_v^2) x'`, the
//! modes, the actuator) is stepped with its exact discrete transition (matrix exponential of
//! the coupled system, the mass matrix inverted through its Schur complement
//! `m_tot - G^T G`), so the highest kept mode sets no step limit and the coupling is exact.
//! Only the small nonlinear base forces (`k3 x^3`, `c2 x'|x'|`, `c3 x^2 x'`, `D`) are
//! approximated: linear between the substep nodes, each node's value evaluated at the state
//! predicted with the force held over the substep (second order in `dt`). The command and
//! `f_ext` are held over the sample, exactly. Because everything but the node forces is
//! linear, the `n_sub` substeps of a sample compose into one product per sample
//! (`SampleStep`); the substep-by-substep form is kept as the reference and for samples in
//! which the actuator's hard stop engages.
use super::model::FeModel;
use super::FeError;
use crate::plant::{InitialConditions, PhysicalParams, Plant, PlantOutputs, Simd};
use nalgebra::DMatrix;

/// The FE beam on its moving support, reduced to `n` modes.
///
/// State layout `[x, q_1..q_n, x', q_1'..q_n', F, F']`.
#[derive(Clone, Debug)]
pub struct FePlant {
    p: PhysicalParams,
    n: usize,
    d: usize,
    dt: f64,
    substeps: usize,
    /// Exact transition over one substep, column-major `d x d`.
    phi_t: Vec<f64>,
    /// Response to a unit command held over the substep.
    g_u: Vec<f64>,
    /// Response to a unit cart force held over the substep.
    g_f: Vec<f64>,
    /// Response to a cart force rising linearly from 0 to 1 over the substep.
    g_ramp: Vec<f64>,
    /// The same step composed over a whole sample (see `SampleStep`).
    sample: std::sync::Arc<SampleStep>,
    s: Vec<f64>,
    scratch: Vec<f64>,
    held: Vec<f64>,
    /// Composed-step inputs `[s, u, f_ext, n_0..n_m]`.
    sample_in: Vec<f64>,
    sample_rows: Vec<f64>,
    tip: Vec<f64>,
    gauge_rows: [Vec<f64>; 2],
    g: Vec<f64>,
    omega: Vec<f64>,
    two_zeta_omega: Vec<f64>,
    m_eff: f64,
    m_beam_tip: f64,
    /// Reduced mode shapes, row-major `2 N_e x n`, for the deflection along the span.
    shapes: Vec<f64>,
    le: f64,
    elements: usize,
    static_q: Vec<f64>,
    u_applied: f64,
    f_ext: f64,
    xdd: f64,
    /// Per mode `[tip, gauge 0, gauge 1, G, omega^2, 2 zeta omega]`: the coefficients of the
    /// outputs' and `x''`'s sums over the modes, read in one pass ([`Self::refresh`]).
    modal_coeffs: Vec<[f64; 6]>,
    /// The outputs at the current state, computed once after each change of the state.
    out: PlantOutputs,
    /// The widest vector instructions of this CPU, for the composed sample step.
    simd: Simd,
}

impl FePlant {
    /// Build the model of `p` with `fe` and a plant from it. With `fe.modes == 0` the mode count
    /// is chosen by convergence ([`super::choose_modes`]), which runs several simulations: Monte
    /// Carlo should choose once and use [`FePlant::from_model`].
    pub fn new(
        p: PhysicalParams,
        fe: &super::FeOptions,
        sample_period: f64,
        substeps: usize,
    ) -> Result<Self, FeError> {
        let (model, modes) = super::model_and_modes(&p, fe, sample_period, substeps)?;
        Self::from_model(&model, modes, sample_period, substeps)
    }

    /// A plant with the first `modes` modes of `model`, stepped at `sample_period / substeps`.
    pub fn from_model(
        model: &FeModel,
        modes: usize,
        sample_period: f64,
        substeps: usize,
    ) -> Result<Self, FeError> {
        if modes < 1 || modes > model.modes_available() {
            return Err(FeError::ModeCount {
                requested: modes,
                available: model.modes_available(),
            });
        }
        if !(sample_period.is_finite() && sample_period > 0.0) {
            return Err(FeError::Invalid {
                field: "sim.sample_period".into(),
                value: sample_period,
                reason: "must be finite and positive",
            });
        }
        if substeps < 1 {
            return Err(FeError::Invalid {
                field: "sim.substeps".into(),
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        let p = model.p.clone();
        for (name, v) in [
            ("act_omega", p.act_omega),
            ("u_max", p.u_max),
            ("f_max", p.f_max),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(FeError::Invalid {
                    field: name.into(),
                    value: v,
                    reason: "must be finite and positive",
                });
            }
        }
        let n = modes;
        let d = 2 * n + 4;
        let dt = sample_period / substeps as f64;
        let g: Vec<f64> = model.participation[..n].to_vec();
        let omega: Vec<f64> = model.omega[..n].to_vec();
        let zeta = p.beam_damping;
        let two_zeta_omega: Vec<f64> = omega.iter().map(|w| 2.0 * zeta * w).collect();
        let m_tot = p.cart_mass + model.m_beam_tip;
        let m_eff = m_tot - g.iter().map(|v| v * v).sum::<f64>();
        if m_eff.is_nan() || m_eff <= 0.0 {
            return Err(FeError::NotPositiveDefinite {
                what: "coupled cart-beam mass matrix",
            });
        }

        // Continuous system z' = A z + B_u u + B_f f: positions [x, q], velocities, actuator.
        // Accelerations from the coupled mass matrix [m_tot G^T; G I], inverted in closed form
        // (Schur complement m_eff): x'' = (P + G^T h) / m_eff, q'' = -G x'' - h,
        // with h = 2 Z W q' + W^2 q and P the force on the cart.
        let lin_c = p.c1 - p.c3 * p.x_v * p.x_v;
        let (ix, iv, i_f) = (0, n + 1, 2 * n + 2);
        let na = d + 4; // augmented with [u, f, v, w]: u, f held; v' = w, w' = 0 (ramp)
        let mut a = DMatrix::<f64>::zeros(na, na);
        for i in 0..=n {
            a[(i, n + 1 + i)] = 1.0;
        }
        // x'' row: contributions of every state (and input) to (P + G^T h)/m_eff
        let mut xdd_row = vec![0.0; na];
        xdd_row[ix] = -p.k1 / m_eff;
        xdd_row[iv] = -lin_c / m_eff;
        xdd_row[i_f] = 1.0 / m_eff;
        for i in 0..n {
            xdd_row[1 + i] = g[i] * omega[i] * omega[i] / m_eff;
            xdd_row[n + 2 + i] = g[i] * two_zeta_omega[i] / m_eff;
        }
        let (cu, cf, cv) = (d, d + 1, d + 2);
        xdd_row[cf] = 1.0 / m_eff;
        xdd_row[cv] = 1.0 / m_eff;
        for j in 0..na {
            a[(iv, j)] = xdd_row[j];
        }
        for i in 0..n {
            for j in 0..na {
                a[(n + 2 + i, j)] = -g[i] * xdd_row[j];
            }
            a[(n + 2 + i, 1 + i)] -= omega[i] * omega[i];
            a[(n + 2 + i, n + 2 + i)] -= two_zeta_omega[i];
        }
        let wa = p.act_omega;
        a[(i_f, i_f + 1)] = 1.0;
        a[(i_f + 1, i_f)] = -wa * wa;
        a[(i_f + 1, i_f + 1)] = -2.0 * p.act_zeta * wa;
        a[(i_f + 1, cu)] = wa * wa;
        a[(cv, d + 3)] = 1.0;
        let e = (a * dt).exp();
        if !e.iter().all(|v| v.is_finite()) {
            return Err(FeError::Transition { dt });
        }
        let mut phi_t = vec![0.0; d * d];
        for j in 0..d {
            for i in 0..d {
                phi_t[j * d + i] = e[(i, j)];
            }
        }
        let col = |c: usize| (0..d).map(|i| e[(i, c)]).collect::<Vec<f64>>();
        let g_u = col(cu);
        let g_f = col(cf);
        // the ramp column responds to a slope w (force rising as w t): scale to a 0..1 ramp
        let g_ramp: Vec<f64> = col(d + 3).iter().map(|v| v / dt).collect();
        let ph = e.view((0, 0), (d, d)).into_owned();
        let sample = std::sync::Arc::new(SampleStep::new(
            &ph,
            &g_u,
            &g_f,
            &g_ramp,
            substeps,
            [ix, iv],
            i_f,
        ));

        let nf = model.dofs();
        let tip: Vec<f64> = (0..n).map(|i| model.shapes[(nf - 2, i)]).collect();
        let half_d = 0.5 * p.diameter;
        let gauge_row = |j: usize| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    let th =
                        |node: usize| model.slope_dof(node).map_or(0.0, |r| model.shapes[(r, i)]);
                    half_d * (th(j + 1) - th(j)) / model.le
                })
                .collect()
        };
        let gauge_rows = [
            gauge_row(model.gauge_elements[0]),
            gauge_row(model.gauge_elements[1]),
        ];
        let mut shapes = vec![0.0; nf * n];
        for r in 0..nf {
            for i in 0..n {
                shapes[r * n + i] = model.shapes[(r, i)];
            }
        }
        let static_q = model.static_modal[..n].to_vec();
        let modal_coeffs = (0..n)
            .map(|i| {
                [
                    tip[i],
                    gauge_rows[0][i],
                    gauge_rows[1][i],
                    g[i],
                    omega[i] * omega[i],
                    two_zeta_omega[i],
                ]
            })
            .collect();
        let mut plant = Self {
            p,
            n,
            d,
            dt,
            substeps,
            phi_t,
            sample,
            g_u,
            g_f,
            g_ramp,
            s: vec![0.0; d],
            scratch: vec![0.0; d],
            held: vec![0.0; d],
            sample_in: vec![0.0; d + 2 + substeps + 1],
            sample_rows: vec![0.0; padded(2 * substeps)],
            tip,
            gauge_rows,
            g,
            omega,
            two_zeta_omega,
            m_eff,
            m_beam_tip: model.m_beam_tip,
            shapes,
            le: model.le,
            elements: model.elements,
            static_q,
            u_applied: 0.0,
            f_ext: 0.0,
            xdd: 0.0,
            modal_coeffs,
            out: PlantOutputs::default(),
            simd: Simd::detect(),
        };
        plant.reset(&InitialConditions::default());
        Ok(plant)
    }

    /// Number of modes kept.
    pub fn modes(&self) -> usize {
        self.n
    }

    /// Integration step `T / n_sub`, s.
    pub fn step(&self) -> f64 {
        self.dt
    }

    /// Tip deflection relative to the cart, `sum phi_i(L) q_i`, m.
    pub fn tip_deflection(&self) -> f64 {
        dot(&self.tip, &self.s[1..=self.n])
    }

    /// Modal coordinates `q` and their rates `q'`.
    pub fn modal_state(&self) -> (&[f64], &[f64]) {
        let n = self.n;
        (&self.s[1..=n], &self.s[n + 2..2 * n + 2])
    }

    /// Strains at the two gauges, `(d/2)` times the mean curvature over each gauge element.
    pub fn gauge_strains(&self) -> [f64; 2] {
        let q = &self.s[1..=self.n];
        [dot(&self.gauge_rows[0], q), dot(&self.gauge_rows[1], q)]
    }

    /// Mechanical energy of the whole moving system: cart kinetic energy plus
    /// [`Plant::beam_energy`], J. Conserved when damping, foundation and actuator are off.
    pub fn total_energy(&self) -> f64 {
        let xd = self.s[self.n + 1];
        0.5 * self.p.cart_mass * xd * xd + self.beam_energy()
    }

    /// Reference path of [`Plant::advance`]: the same scheme stepped substep by substep (the
    /// per-sample form is identical up to round-off; it falls back to this path whenever the
    /// actuator's hard stop would engage within the sample).
    pub fn advance_substepwise(&mut self, u: f64, f_ext: f64) {
        let u_sat = self.hold(u, f_ext);
        self.advance_substeps(u_sat, f_ext);
        self.refresh();
    }

    /// The command (saturated) and the cart force held over the coming sample, kept for the
    /// outputs; returns the command held.
    #[inline]
    fn hold(&mut self, u: f64, f_ext: f64) -> f64 {
        let u_sat = u.clamp(-self.p.u_max, self.p.u_max);
        self.u_applied = u_sat;
        self.f_ext = f_ext;
        u_sat
    }

    /// One sample under the held command `u_sat` and force `f_ext`: the composed step, or the
    /// substeps where the actuator's hard stop engages (the outputs not yet refreshed).
    #[inline]
    fn advance_held(&mut self, u_sat: f64, f_ext: f64) {
        if !self.advance_sample(u_sat, f_ext) {
            self.advance_substeps(u_sat, f_ext);
        }
    }

    /// The composed step's inputs `[s, u, f_ext]` (the node forces follow them).
    #[inline(always)]
    fn load_inputs(&mut self, u: f64, f_ext: f64) {
        let d = self.d;
        let xin = &mut self.sample_in;
        copy_short(&mut xin[..d], &self.s);
        xin[d] = u;
        xin[d + 1] = f_ext;
    }

    fn advance_substeps(&mut self, u_sat: f64, f_ext: f64) {
        let (n, d) = (self.n, self.d);
        let (iv, i_f) = (n + 1, 2 * n + 2);
        for i in 0..d {
            self.held[i] = self.g_u[i] * u_sat + self.g_f[i] * f_ext;
        }
        let fmax = self.p.f_max;
        // the force at a node is its predicted value, which also starts the next substep:
        // the hold is continuous, and the per-sample form can compose it
        let mut n0 = nonlinear_force(&self.p, self.s[0], self.s[iv]);
        for _ in 0..self.substeps {
            // base = Phi s + held inputs + the nonlinear force held at n0; its cart rows are
            // the predictor for the force at the end of the substep
            for ((b, h), g) in self.scratch.iter_mut().zip(&self.held).zip(&self.g_f) {
                *b = h + g * n0;
            }
            // column-major axpy: independent lanes, so it vectorizes (a row dot product is a
            // serial chain of additions)
            for (col, &sj) in self.phi_t.chunks_exact(d).zip(&self.s) {
                for (b, c) in self.scratch.iter_mut().zip(col) {
                    *b += c * sj;
                }
            }
            let n1 = nonlinear_force(&self.p, self.scratch[0], self.scratch[iv]);
            let dn = n1 - n0;
            for (b, g) in self.scratch.iter_mut().zip(&self.g_ramp) {
                *b += g * dn;
            }
            n0 = n1;
            std::mem::swap(&mut self.s, &mut self.scratch);
            // hard stop of the actuator output: F held at the bound, F' := 0
            if self.s[i_f].abs() > fmax {
                self.s[i_f] = self.s[i_f].clamp(-fmax, fmax);
                self.s[i_f + 1] = 0.0;
            }
        }
    }

    /// One whole sample in composed form; `false` (state untouched) if the actuator force
    /// would cross its bound at a substep node, where the substep path must clamp it.
    fn advance_sample(&mut self, u: f64, f_ext: f64) -> bool {
        match self.simd {
            Simd::Base => self.advance_sample_impl(u, f_ext),
            // SAFETY: the variant is only chosen when the CPU reports the feature.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { self.advance_sample_avx2(u, f_ext) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { self.advance_sample_avx512(u, f_ext) },
        }
    }

    /// [`Self::advance_sample`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn advance_sample_avx2(&mut self, u: f64, f_ext: f64) -> bool {
        self.advance_sample_impl(u, f_ext)
    }

    /// [`Self::advance_sample`] compiled for AVX-512F.
    ///
    /// # Safety
    /// The CPU must support AVX-512F.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn advance_sample_avx512(&mut self, u: f64, f_ext: f64) -> bool {
        self.advance_sample_impl(u, f_ext)
    }

    /// Whether the composed step takes the coming sample with the (saturated) command `u`:
    /// the actuator force stays within its bound at every substep node. Every node is checked,
    /// four at a time ([`SampleStep::force_quads`]) without stopping at the first one past the
    /// bound, so the check vectorizes; each node's force is the same sum as in
    /// [`SampleStep::force_rows`], so the decision is the same
    /// (`the_vector_force_check_decides_as_the_row_by_row_one`).
    #[inline(always)]
    fn force_within_bound(&self, u: f64) -> bool {
        let i_f = 2 * self.n + 2;
        let (f0, fd0) = (self.s[i_f], self.s[i_f + 1]);
        let fmax = self.p.f_max;
        let mut over = [false; 4];
        for q in self.sample.force_quads.chunks_exact(12) {
            for l in 0..4 {
                over[l] |= (q[l] * f0 + q[4 + l] * fd0 + q[8 + l] * u).abs() > fmax;
            }
        }
        !(over[0] | over[1] | over[2] | over[3])
    }

    #[inline(always)]
    fn advance_sample_impl(&mut self, u: f64, f_ext: f64) -> bool {
        self.advance_sample_with(u, f_ext, true)
    }

    /// The composed sample step; `fixed` takes the fixed-width node loop where the node rows
    /// fit one of the padded sizes (`false` keeps the general loop; both give the same bits).
    #[inline(always)]
    fn advance_sample_with(&mut self, u: f64, f_ext: f64, fixed: bool) -> bool {
        if !self.force_within_bound(u) {
            return false;
        }
        let d = self.d;
        // inputs of the composed step: [s, u, f_ext] for the node rows, then the node forces
        self.load_inputs(u, f_ext);
        let xin = &mut self.sample_in;
        let (st, p, s0, v0) = (&self.sample, &self.p, self.s[0], self.s[self.n + 1]);
        let rows = &mut self.sample_rows;
        match st.row_stride {
            8 if fixed => node_forces_fixed::<8, 0>(st, p, xin, d, s0, v0),
            16 if fixed => node_forces_fixed::<16, 0>(st, p, xin, d, s0, v0),
            24 if fixed && st.first_il.len() == 20 => {
                node_forces_fixed::<24, 10>(st, p, xin, d, s0, v0)
            }
            24 if fixed => node_forces_fixed::<24, 0>(st, p, xin, d, s0, v0),
            32 if fixed => node_forces_fixed::<32, 0>(st, p, xin, d, s0, v0),
            _ => node_forces_general(st, p, xin, rows, d, s0, v0),
        }
        // straight into the state: the product reads the copy of it in `xin`
        gemv(&st.final_cols, st.out_stride, xin, &mut self.s);
        true
    }

    /// Two plants of one model (a plant and its copy: [`Plant::box_clone`] shares the composed
    /// step) advanced by one sample each, `a` under `(ua, fa)` and `b` under `(ub, fb)`: the
    /// bits of `a.advance(ua, fa)` and `b.advance(ub, fb)`. Where both take the composed step,
    /// their node-force chains run side by side in one loop ([`node_forces_fixed_two`], for
    /// the padded node-row sizes), so the processor overlaps the two serial chains that one
    /// plant alone waits on; the products read each column once for both. Plants of two
    /// models advance one after the other, and so does a sample in which a hard stop engages.
    pub fn advance_two(a: &mut FePlant, b: &mut FePlant, ua: f64, fa: f64, ub: f64, fb: f64) {
        if !(std::sync::Arc::ptr_eq(&a.sample, &b.sample) && a.simd == b.simd) {
            a.advance(ua, fa);
            b.advance(ub, fb);
            return;
        }
        let (ua, ub) = (a.hold(ua, fa), b.hold(ub, fb));
        if a.force_within_bound(ua) && b.force_within_bound(ub) {
            match a.simd {
                Simd::Base => Self::advance_two_impl(a, b, ua, fa, ub, fb),
                // SAFETY: the variant is only chosen when the CPU reports the feature.
                #[cfg(target_arch = "x86_64")]
                Simd::Avx2 => unsafe { Self::advance_two_avx2(a, b, ua, fa, ub, fb) },
                // SAFETY: as above.
                #[cfg(target_arch = "x86_64")]
                Simd::Avx512 => unsafe { Self::advance_two_avx512(a, b, ua, fa, ub, fb) },
            }
        } else {
            a.advance_held(ua, fa);
            b.advance_held(ub, fb);
        }
        a.refresh();
        b.refresh();
    }

    /// [`Self::advance_two_impl`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn advance_two_avx2(
        a: &mut FePlant,
        b: &mut FePlant,
        ua: f64,
        fa: f64,
        ub: f64,
        fb: f64,
    ) {
        Self::advance_two_impl(a, b, ua, fa, ub, fb)
    }

    /// [`Self::advance_two_impl`] compiled for AVX-512F.
    ///
    /// # Safety
    /// The CPU must support AVX-512F.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn advance_two_avx512(
        a: &mut FePlant,
        b: &mut FePlant,
        ua: f64,
        fa: f64,
        ub: f64,
        fb: f64,
    ) {
        Self::advance_two_impl(a, b, ua, fa, ub, fb)
    }

    /// The composed sample step of [`Self::advance_sample_with`] for two plants sharing the
    /// step's matrices, each lane the same operations in the same order as that step on its
    /// own: the fixed-width node loops side by side, the general one lane after lane.
    #[inline(always)]
    fn advance_two_impl(a: &mut FePlant, b: &mut FePlant, ua: f64, fa: f64, ub: f64, fb: f64) {
        let d = a.d;
        let st = std::sync::Arc::clone(&a.sample);
        a.load_inputs(ua, fa);
        b.load_inputs(ub, fb);
        let (s0, v0) = ([a.s[0], b.s[0]], [a.s[a.n + 1], b.s[b.n + 1]]);
        let (p, xin) = ([&a.p, &b.p], [&mut a.sample_in[..], &mut b.sample_in[..]]);
        match st.row_stride {
            8 => node_forces_fixed_two::<8, 0>(&st, p, xin, d, s0, v0),
            16 => node_forces_fixed_two::<16, 0>(&st, p, xin, d, s0, v0),
            24 if st.first_il.len() == 20 => {
                node_forces_fixed_two::<24, 10>(&st, p, xin, d, s0, v0)
            }
            24 => node_forces_fixed_two::<24, 0>(&st, p, xin, d, s0, v0),
            32 => node_forces_fixed_two::<32, 0>(&st, p, xin, d, s0, v0),
            _ => {
                let [xa, xb] = xin;
                node_forces_general(&st, p[0], xa, &mut a.sample_rows, d, s0[0], v0[0]);
                node_forces_general(&st, p[1], xb, &mut b.sample_rows, d, s0[1], v0[1]);
            }
        }
        gemv_two(
            &st.final_cols,
            st.out_stride,
            [&a.sample_in, &b.sample_in],
            [&mut a.s, &mut b.s],
        );
    }

    /// `x''` and the outputs at the current state in one pass over the modes, kept for
    /// [`Plant::outputs`]: the same sums, each a chain in mode order as in
    /// [`Self::compute_xdd`], [`Self::tip_deflection`] and [`Self::gauge_strains`] (the dot
    /// products start from `-0.0` as `Iterator::sum` does, `x''`'s sum from `0.0`), so the
    /// bits are theirs (`the_fused_outputs_give_the_separate_sums_bits`).
    fn refresh(&mut self) {
        let n = self.n;
        let s = &self.s;
        let (x, xd, f, fd) = (s[0], s[n + 1], s[2 * n + 2], s[2 * n + 3]);
        let (q, qd) = (&s[1..=n], &s[n + 2..2 * n + 2]);
        let (mut w, mut wd, mut g0, mut g1, mut h) = (-0.0, -0.0, -0.0, -0.0, 0.0);
        for ((c, &qi), &qdi) in self.modal_coeffs.iter().zip(q).zip(qd) {
            w += c[0] * qi;
            wd += c[0] * qdi;
            g0 += c[1] * qi;
            g1 += c[2] * qi;
            h += c[3] * (c[4] * qi + c[5] * qdi);
        }
        let force = f + self.f_ext - self.p.foundation_force(x, xd) + self.p.disturbance(xd);
        self.xdd = (force + h) / self.m_eff;
        self.out = PlantOutputs {
            x,
            xd,
            xdd: self.xdd,
            y: x + w,
            yd: xd + wd,
            f,
            fd,
            u_applied: self.u_applied,
            gauges: [g0, g1],
        };
    }

    /// `x''` at the current state: the reference of [`Self::refresh`]'s sum.
    #[cfg_attr(not(test), allow(dead_code))]
    fn compute_xdd(&self) -> f64 {
        let n = self.n;
        let (x, xd, f) = (self.s[0], self.s[n + 1], self.s[2 * n + 2]);
        let mut h = 0.0;
        for i in 0..n {
            let w = self.omega[i];
            h += self.g[i] * (w * w * self.s[1 + i] + self.two_zeta_omega[i] * self.s[n + 2 + i]);
        }
        let force = f + self.f_ext - self.p.foundation_force(x, xd) + self.p.disturbance(xd);
        (force + h) / self.m_eff
    }
}

/// The nonlinear remainder of the cart force (the linear foundation terms are in the
/// transition): `-(k3 x^3 + c2 x'|x'| + c3 x^2 x') + D0 - D3 x'^3`.
#[inline]
fn nonlinear_force(p: &PhysicalParams, x: f64, xd: f64) -> f64 {
    -(p.k3 * x * x * x + p.c2 * xd * xd.abs() + p.c3 * x * x * xd) + p.disturbance(xd)
}

/// The nonlinear cart force at the `m` substep nodes of a sample into `xin[d + 2..]`, from the
/// composed step's inputs `xin[..d + 2]` and the start's cart position `s0` and velocity `v0`:
/// each node's force is predicted with the force held from the previous node, as the substep
/// path does, and pushed into the later nodes' rows as soon as it is known, so the serial chain
/// is one evaluation per node. The general form, for any row count.
#[inline(always)]
fn node_forces_general(
    st: &SampleStep,
    p: &PhysicalParams,
    xin: &mut [f64],
    rows: &mut [f64],
    d: usize,
    s0: f64,
    v0: f64,
) {
    let m = st.first_il.len() / 2;
    // cart position and velocity at the substep nodes, without the nonlinear force
    gemv(&st.node_cols, st.row_stride, &xin[..d + 2], rows);
    let nodes = &mut xin[d + 2..];
    nodes[0] = nonlinear_force(p, s0, v0);
    for (r, c) in rows.iter_mut().zip(&st.first_il) {
        *r += c * nodes[0];
    }
    for j in 1..=m {
        let prev = nodes[j - 1];
        let x = rows[2 * (j - 1)] + st.lag0[0] * prev;
        let v = rows[2 * (j - 1) + 1] + st.lag0[1] * prev;
        let nj = nonlinear_force(p, x, v);
        nodes[j] = nj;
        for (r, c) in rows[2 * j..].iter_mut().zip(&st.lagged_il) {
            *r += c * nj;
        }
    }
}

/// [`node_forces_general`] with the `P` padded node rows as a fixed-size array and each
/// node's push into the later rows as an update of whole groups of four rows by the shifted
/// coefficients of [`SampleStep::lagged_full`] (no loop remainders, no overlap checks), only
/// the groups that hold rows later nodes still read ([`axpy_fixed`]): the rows a node's push
/// reaches get the same IEEE operations in the same order, so the node forces are
/// bit-identical; rows of a pushed group before them (already read) or in the padding get
/// `0 * n`, and are never read. The rows are a local array (the product's accumulator, not
/// copied out to the plant's buffer). `M > 0` fixes the node count when compiling (the paper's 10 substeps get
/// their own copy: the loop's bounds and the slices' checks fold), `M == 0` takes it from
/// `xin`'s length.
#[inline(always)]
fn node_forces_fixed<const P: usize, const M: usize>(
    st: &SampleStep,
    p: &PhysicalParams,
    xin: &mut [f64],
    d: usize,
    s0: f64,
    v0: f64,
) {
    let (inputs, nodes) = xin.split_at_mut(d + 2);
    let mut rows = gemv_acc::<P>(&st.node_cols, inputs);
    let m = if M > 0 { M } else { nodes.len() - 1 };
    let (Some(nodes), Some(lagged), Ok(first)) = (
        nodes.get_mut(..=m),
        st.lagged_full.get(..m.saturating_sub(1) * P),
        <&[f64; P]>::try_from(&st.first_full[..P]),
    ) else {
        return;
    };
    let n0 = nonlinear_force(p, s0, v0);
    nodes[0] = n0;
    // the two rows the next node reads, as the push leaves them, computed in scalars from their
    // values before it (the push's own operations on them), so the chain from one node's force
    // to the next node's skips the vector push and the lane extraction
    let mut next = [rows[0] + first[0] * n0, rows[1] + first[1] * n0];
    axpy_fixed(&mut rows, first, n0, 2, 2 * m);
    let mut prev = n0;
    for j in 1..=m {
        let x = next[0] + st.lag0[0] * prev;
        let v = next[1] + st.lag0[1] * prev;
        let nj = nonlinear_force(p, x, v);
        nodes[j] = nj;
        prev = nj;
        if j < m {
            let Ok(lag) = <&[f64; P]>::try_from(&lagged[(j - 1) * P..j * P]) else {
                return;
            };
            let i = 2 * j;
            next = [rows[i] + lag[i] * nj, rows[i + 1] + lag[i + 1] * nj];
            axpy_fixed(&mut rows, lag, nj, i + 2, 2 * m);
        }
    }
}

/// [`node_forces_fixed`] for two plants of one composed step, the two chains interleaved node
/// by node: lane `l` does exactly the operations of `node_forces_fixed` on `xin[l]` (the two
/// row accumulators are separate arrays, each updated in the same order), so its node forces
/// have the same bits; side by side, each node's evaluation of one lane fills the latency of
/// the other's.
#[inline(always)]
fn node_forces_fixed_two<const P: usize, const M: usize>(
    st: &SampleStep,
    p: [&PhysicalParams; 2],
    xin: [&mut [f64]; 2],
    d: usize,
    s0: [f64; 2],
    v0: [f64; 2],
) {
    let [xa, xb] = xin;
    let (ina, na) = xa.split_at_mut(d + 2);
    let (inb, nb) = xb.split_at_mut(d + 2);
    let [mut ra, mut rb] = gemv_acc_two::<P>(&st.node_cols, [ina, inb]);
    let m = if M > 0 { M } else { na.len() - 1 };
    let (Some(na), Some(nb), Some(lagged), Ok(first)) = (
        na.get_mut(..=m),
        nb.get_mut(..=m),
        st.lagged_full.get(..m.saturating_sub(1) * P),
        <&[f64; P]>::try_from(&st.first_full[..P]),
    ) else {
        return;
    };
    let n0a = nonlinear_force(p[0], s0[0], v0[0]);
    let n0b = nonlinear_force(p[1], s0[1], v0[1]);
    na[0] = n0a;
    nb[0] = n0b;
    // the two rows the next node reads computed in scalars, as in `node_forces_fixed`
    let mut next_a = [ra[0] + first[0] * n0a, ra[1] + first[1] * n0a];
    let mut next_b = [rb[0] + first[0] * n0b, rb[1] + first[1] * n0b];
    axpy_fixed(&mut ra, first, n0a, 2, 2 * m);
    axpy_fixed(&mut rb, first, n0b, 2, 2 * m);
    let (mut pa, mut pb) = (n0a, n0b);
    for j in 1..=m {
        let xa = next_a[0] + st.lag0[0] * pa;
        let xb = next_b[0] + st.lag0[0] * pb;
        let va = next_a[1] + st.lag0[1] * pa;
        let vb = next_b[1] + st.lag0[1] * pb;
        let nja = nonlinear_force(p[0], xa, va);
        let njb = nonlinear_force(p[1], xb, vb);
        na[j] = nja;
        nb[j] = njb;
        pa = nja;
        pb = njb;
        if j < m {
            let Ok(lag) = <&[f64; P]>::try_from(&lagged[(j - 1) * P..j * P]) else {
                return;
            };
            let i = 2 * j;
            next_a = [ra[i] + lag[i] * nja, ra[i + 1] + lag[i + 1] * nja];
            next_b = [rb[i] + lag[i] * njb, rb[i + 1] + lag[i + 1] * njb];
            axpy_fixed(&mut ra, lag, nja, i + 2, 2 * m);
            axpy_fixed(&mut rb, lag, njb, i + 2, 2 * m);
        }
    }
}

/// [`gemv_acc`] of two vectors by the same columns: each column read once, each accumulator
/// the same sums in the same order as `gemv_acc` alone.
#[inline(always)]
fn gemv_acc_two<const P: usize>(cols: &[f64], x: [&[f64]; 2]) -> [[f64; P]; 2] {
    let (mut a, mut b) = ([0.0f64; P], [0.0f64; P]);
    for ((col, &xa), &xb) in cols.chunks_exact(P).zip(x[0]).zip(x[1]) {
        for ((aa, bb), c) in a.iter_mut().zip(b.iter_mut()).zip(col) {
            *aa += c * xa;
            *bb += c * xb;
        }
    }
    [a, b]
}

/// [`gemv`] of two vectors by the same columns (the fixed sizes through [`gemv_acc_two`]).
#[inline(always)]
fn gemv_two(cols: &[f64], stride: usize, x: [&[f64]; 2], out: [&mut [f64]; 2]) {
    fn put<const P: usize>(acc: [[f64; P]; 2], out: [&mut [f64]; 2]) {
        for (o, a) in out.into_iter().zip(acc) {
            let n = o.len().min(P);
            copy_short(&mut o[..n], &a[..n]);
        }
    }
    match stride {
        8 => put(gemv_acc_two::<8>(cols, x), out),
        16 => put(gemv_acc_two::<16>(cols, x), out),
        24 => put(gemv_acc_two::<24>(cols, x), out),
        32 => put(gemv_acc_two::<32>(cols, x), out),
        _ => {
            let [oa, ob] = out;
            gemv(cols, stride, x[0], oa);
            gemv(cols, stride, x[1], ob);
        }
    }
}

/// `rows[from..to] += c[from..to] n`, four rows at a time (the groups of four that hold
/// `from..to`; a group is loaded whole before it is stored, so the update vectorizes even where
/// the compiler cannot tell the two arrays apart). A node's push needs only the rows later nodes
/// read: not those already read (the next node's two are computed in scalars) nor the padding,
/// which is most of the width for the last nodes; each row it reaches gets the same operation
/// as a full-width push, so the node forces keep their bits.
#[inline(always)]
fn axpy_fixed<const P: usize>(rows: &mut [f64; P], c: &[f64; P], n: f64, from: usize, to: usize) {
    let (g0, g1) = (from / 4, to.div_ceil(4).min(P / 4));
    for g in g0..g1 {
        let k = 4 * g;
        let (Some(r4), Some(c4)) = (rows.get_mut(k..k + 4), c.get(k..k + 4)) else {
            return;
        };
        let (r, c) = ([r4[0], r4[1], r4[2], r4[3]], [c4[0], c4[1], c4[2], c4[3]]);
        r4.copy_from_slice(&[
            r[0] + c[0] * n,
            r[1] + c[1] * n,
            r[2] + c[2] * n,
            r[3] + c[3] * n,
        ]);
    }
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Plant for FePlant {
    fn name(&self) -> &'static str {
        "fe"
    }
    fn box_clone(&self) -> Option<Box<dyn Plant>> {
        Some(Box::new(self.clone()))
    }
    fn as_any_mut(&mut self) -> Option<&mut dyn std::any::Any> {
        Some(self)
    }

    fn reset(&mut self, ic: &InitialConditions) {
        let n = self.n;
        self.s.iter_mut().for_each(|v| *v = 0.0);
        self.s[0] = ic.x0;
        self.s[n + 1] = ic.v0;
        let tip_static = dot(&self.tip, &self.static_q);
        if ic.w0 != 0.0 && tip_static != 0.0 {
            for i in 0..n {
                self.s[1 + i] = ic.w0 * self.static_q[i] / tip_static;
            }
        }
        self.u_applied = 0.0;
        self.f_ext = 0.0;
        self.refresh();
    }

    fn advance(&mut self, u: f64, f_ext: f64) {
        let u_sat = self.hold(u, f_ext);
        self.advance_held(u_sat, f_ext);
        self.refresh();
    }

    fn outputs(&self) -> PlantOutputs {
        self.out
    }

    fn deflection_at(&self, s: &[f64], out: &mut [f64]) {
        let n = self.n;
        let q = &self.s[1..=n];
        let nodal =
            |row: Option<usize>| row.map_or(0.0, |r| dot(&self.shapes[r * n..(r + 1) * n], q));
        for (o, &si) in out.iter_mut().zip(s) {
            if !si.is_finite() {
                *o = f64::NAN;
                continue;
            }
            let pos = (si / self.le).clamp(0.0, self.elements as f64);
            let e = (pos.floor() as usize).min(self.elements - 1);
            let xi = pos - e as f64;
            // element e (0-based) spans nodes e+1 and e+2; node 1 is the clamp
            let dof = |node: usize| (node >= 2).then(|| 2 * (node - 2));
            let (wa, ta) = (nodal(dof(e + 1)), nodal(dof(e + 1).map(|r| r + 1)));
            let (wb, tb) = (nodal(dof(e + 2)), nodal(dof(e + 2).map(|r| r + 1)));
            let (x2, x3) = (xi * xi, xi * xi * xi);
            let l = self.le;
            *o = (1.0 - 3.0 * x2 + 2.0 * x3) * wa
                + l * (xi - 2.0 * x2 + x3) * ta
                + (3.0 * x2 - 2.0 * x3) * wb
                + l * (x3 - x2) * tb;
        }
    }

    fn beam_energy(&self) -> f64 {
        let n = self.n;
        let xd = self.s[n + 1];
        let (q, qd) = (&self.s[1..=n], &self.s[n + 2..2 * n + 2]);
        let mut e = 0.5 * self.m_beam_tip * xd * xd + xd * dot(&self.g, qd);
        for i in 0..n {
            let w = self.omega[i];
            e += 0.5 * qd[i] * qd[i] + 0.5 * w * w * q[i] * q[i];
        }
        e
    }
}

/// The substep scheme composed over one sample of `m` substeps (exact in exact arithmetic):
/// with `n_k` the nonlinear cart force at node `k` (time `k h`) and `P = Phi_h`,
/// `s(T) = P^m s0 + Gamma_T (u, f) + sum_k N_k n_k`, where interval `k` contributes
/// `(g_f - g_ramp) n_k + g_ramp n_{k+1}` propagated by `P^{m-1-k}`. The node forces need the
/// cart position and velocity at the nodes, i.e. two rows of `P^j`, and a Toeplitz sum over
/// the earlier nodes. One `d x d` product per sample instead of per substep.
#[derive(Clone, Debug)]
struct SampleStep {
    /// Padded column length of the state-sized products.
    out_stride: usize,
    /// Columns `[P^m (d), Gamma_T u, Gamma_T f, N_0..N_m]`, each `out_stride` long, applied
    /// to `[s, u, f_ext, n_0..n_m]`.
    final_cols: Vec<f64>,
    /// Padded column length of the node rows (`2m` rows: x, v of node j at 2(j-1), 2(j-1)+1).
    row_stride: usize,
    /// Columns `[rows x, v of P^j (d), of Gamma_j u, of Gamma_j f]`, applied to `[s, u, f_ext]`.
    node_cols: Vec<f64>,
    /// Coefficient of `n_0` in node j's row r, `[P^{j-1} (g_f - g_ramp)]_r`, interleaved like
    /// the rows (entry 2(j-1)+r).
    first_il: Vec<f64>,
    /// Coefficient of `n_k`, 1 <= k < j, at lag l = j - k,
    /// `[P^{l-1} (g_f - g_ramp) + P^l g_ramp]_r`, interleaved (entry 2(l-1)+r).
    lagged_il: Vec<f64>,
    /// [`Self::first_il`] padded to [`Self::row_stride`] with zeros.
    first_full: Vec<f64>,
    /// Node `j`'s push into the later rows, `j = 1..m`, as full-width columns of
    /// [`Self::row_stride`]: entry `i >= 2j` of column `j - 1` is `lagged_il[i - 2j]`, the rest
    /// (rows already read, and the padding) zero.
    lagged_full: Vec<f64>,
    /// `[g_ramp]_r`: the predictor holds `n_j = n_{j-1}`.
    lag0: [f64; 2],
    /// Actuator force at node j as `[F0, F0', u]` coefficients (the actuator is autonomous).
    #[cfg_attr(not(test), allow(dead_code))]
    force_rows: Vec<[f64; 3]>,
    /// [`Self::force_rows`] four nodes at a time, each group of four as `[F0 x 4, F0' x 4,
    /// u x 4]`, the last group padded with zero rows (a zero force, never past the bound).
    force_quads: Vec<f64>,
}

impl SampleStep {
    fn new(
        ph: &DMatrix<f64>,
        g_u: &[f64],
        g_f: &[f64],
        g_ramp: &[f64],
        m: usize,
        cart_rows: [usize; 2],
        i_f: usize,
    ) -> Self {
        use nalgebra::DVector;
        let d = ph.nrows();
        let gu = DVector::from_column_slice(g_u);
        let gf = DVector::from_column_slice(g_f);
        let gr = DVector::from_column_slice(g_ramp);
        let ga = &gf - &gr;
        let mut pow = vec![DMatrix::<f64>::identity(d, d)];
        for j in 1..=m {
            pow.push(ph * &pow[j - 1]);
        }
        // Gamma_j = sum_{k<j} P^k g
        let mut gam_u = vec![DVector::<f64>::zeros(d)];
        let mut gam_f = vec![DVector::<f64>::zeros(d)];
        for j in 1..=m {
            gam_u.push(&gam_u[j - 1] + &pow[j - 1] * &gu);
            gam_f.push(&gam_f[j - 1] + &pow[j - 1] * &gf);
        }
        let pa: Vec<DVector<f64>> = pow.iter().map(|p| p * &ga).collect();
        let pr: Vec<DVector<f64>> = pow.iter().map(|p| p * &gr).collect();
        let out_stride = padded(d);
        let mut final_cols = vec![0.0; out_stride * (d + 2 + m + 1)];
        let mut put = |c: usize, v: &DVector<f64>| {
            final_cols[c * out_stride..c * out_stride + d].copy_from_slice(v.as_slice())
        };
        for c in 0..d {
            put(c, &pow[m].column(c).into_owned());
        }
        put(d, &gam_u[m]);
        put(d + 1, &gam_f[m]);
        for k in 0..=m {
            let mut v = DVector::<f64>::zeros(d);
            if k < m {
                v += &pa[m - 1 - k];
            }
            if k >= 1 {
                v += &pr[m - k];
            }
            put(d + 2 + k, &v);
        }
        let row_stride = padded(2 * m);
        let mut node_cols = vec![0.0; row_stride * (d + 2)];
        for j in 1..=m {
            for (r, &row) in cart_rows.iter().enumerate() {
                let i = 2 * (j - 1) + r;
                for c in 0..d {
                    node_cols[c * row_stride + i] = pow[j][(row, c)];
                }
                node_cols[d * row_stride + i] = gam_u[j][row];
                node_cols[(d + 1) * row_stride + i] = gam_f[j][row];
            }
        }
        let (mut first_il, mut lagged_il) = (vec![0.0; 2 * m], vec![0.0; 2 * m]);
        for l in 1..=m {
            for (r, &row) in cart_rows.iter().enumerate() {
                first_il[2 * (l - 1) + r] = pa[l - 1][row];
                lagged_il[2 * (l - 1) + r] = pa[l - 1][row] + pr[l][row];
            }
        }
        let force_rows: Vec<[f64; 3]> = (1..=m)
            .map(|j| [pow[j][(i_f, i_f)], pow[j][(i_f, i_f + 1)], gam_u[j][i_f]])
            .collect();
        let mut force_quads = vec![0.0; 12 * m.div_ceil(4)];
        for (j, r) in force_rows.iter().enumerate() {
            for (c, &v) in r.iter().enumerate() {
                force_quads[12 * (j / 4) + 4 * c + j % 4] = v;
            }
        }
        let mut first_full = vec![0.0; row_stride];
        first_full[..2 * m].copy_from_slice(&first_il);
        let mut lagged_full = vec![0.0; row_stride * m];
        for j in 1..=m {
            for i in 2 * j..2 * m {
                lagged_full[(j - 1) * row_stride + i] = lagged_il[i - 2 * j];
            }
        }
        Self {
            out_stride,
            final_cols,
            row_stride,
            node_cols,
            first_il,
            lagged_il,
            first_full,
            lagged_full,
            lag0: [g_ramp[cart_rows[0]], g_ramp[cart_rows[1]]],
            force_rows,
            force_quads,
        }
    }
}

/// Column length used for a product of `k` rows: small sizes are padded to a multiple of 8 so
/// [`gemv`] can keep the accumulator in registers.
fn padded(k: usize) -> usize {
    if k <= 32 {
        k.div_ceil(8) * 8
    } else {
        k
    }
}

/// `out = sum_j cols[:, j] x[j]` over columns of length `stride` (the first `out.len()` rows
/// kept), in column order. Dispatches to a
/// fixed-size accumulator for the padded small sizes.
#[inline(always)]
fn gemv(cols: &[f64], stride: usize, x: &[f64], out: &mut [f64]) {
    match stride {
        8 => gemv_fixed::<8>(cols, x, out),
        16 => gemv_fixed::<16>(cols, x, out),
        24 => gemv_fixed::<24>(cols, x, out),
        32 => gemv_fixed::<32>(cols, x, out),
        _ => {
            out.iter_mut().for_each(|o| *o = 0.0);
            for (col, &xj) in cols.chunks_exact(stride).zip(x) {
                for (o, c) in out.iter_mut().zip(col) {
                    *o += c * xj;
                }
            }
        }
    }
}

#[inline(always)]
fn gemv_fixed<const P: usize>(cols: &[f64], x: &[f64], out: &mut [f64]) {
    let acc = gemv_acc::<P>(cols, x);
    let n = out.len().min(P);
    copy_short(&mut out[..n], &acc[..n]);
}

/// `dst.copy_from_slice(src)` for the step's short vectors (the state, 10-30 values), in
/// pairs of values (the last pair overlapping the one before it for an odd length): a copy
/// of a run-time length is a call of libc's `memcpy`, and those calls (three to five a
/// composed sample) were ~1.3 % of a Monte Carlo run. The pairs are read as volatile loads,
/// which the compiler may not merge: it turns copies of whole blocks, and loops of them,
/// back into one `memcpy` call.
#[inline(always)]
fn copy_short(dst: &mut [f64], src: &[f64]) {
    let n = dst.len();
    assert_eq!(n, src.len(), "copy_short: lengths differ");
    if !(2..=32).contains(&n) {
        dst.copy_from_slice(src);
        return;
    }
    let mut pair = |i: usize| {
        // SAFETY: `i + 2 <= n = src.len()`; `[f64; 2]` has the alignment of `f64`.
        let v = unsafe { std::ptr::read_volatile(src.as_ptr().add(i).cast::<[f64; 2]>()) };
        dst[i..i + 2].copy_from_slice(&v);
    };
    let mut i = 0;
    while i + 2 <= n {
        pair(i);
        i += 2;
    }
    if i < n {
        pair(n - 2);
    }
}

/// The fixed-size accumulator of [`gemv_fixed`]: `sum_j cols[:, j] x[j]` over columns of
/// length `P`, in column order.
#[inline(always)]
fn gemv_acc<const P: usize>(cols: &[f64], x: &[f64]) -> [f64; P] {
    let mut acc = [0.0f64; P];
    for (col, &xj) in cols.chunks_exact(P).zip(x) {
        for (a, c) in acc.iter_mut().zip(col) {
            *a += c * xj;
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blocked copy writes exactly `src` into `dst` and nothing around it, at every
    /// length the blocks cover and past them.
    #[test]
    fn the_blocked_copy_is_copy_from_slice() {
        for n in 0..=40usize {
            let src: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
            let mut buf = vec![-7.0; n + 6];
            copy_short(&mut buf[3..3 + n], &src);
            let mut want = vec![-7.0; n + 6];
            want[3..3 + n].copy_from_slice(&src);
            assert_eq!(buf, want, "n {n}");
        }
    }

    /// [`Plant::outputs`] from the separate sums, the reference of [`FePlant::refresh`] (the code
    /// it replaced), with `x''` from [`FePlant::compute_xdd`].
    fn outputs_separately(p: &FePlant) -> PlantOutputs {
        let n = p.n;
        let x = p.s[0];
        let xd = p.s[n + 1];
        let w = p.tip_deflection();
        let wd = dot(&p.tip, &p.s[n + 2..2 * n + 2]);
        PlantOutputs {
            x,
            xd,
            xdd: p.compute_xdd(),
            y: x + w,
            yd: xd + wd,
            f: p.s[2 * n + 2],
            fd: p.s[2 * n + 3],
            u_applied: p.u_applied,
            gauges: p.gauge_strains(),
        }
    }

    fn output_bits(o: &PlantOutputs) -> [u64; 10] {
        [
            o.x,
            o.xd,
            o.xdd,
            o.y,
            o.yd,
            o.f,
            o.fd,
            o.u_applied,
            o.gauges[0],
            o.gauges[1],
        ]
        .map(f64::to_bits)
    }

    /// The one-pass outputs and `x''` ([`FePlant::refresh`]) give the bits of the separate dot
    /// products and sum they replaced: at rest (signed zeros), from a deflected start, through
    /// composed and substep samples, and on the substep reference path.
    #[test]
    fn the_fused_outputs_give_the_separate_sums_bits() {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let mut fe = exp.fe.clone();
        fe.modes = 5;
        let mut plant = FePlant::new(exp.plant.clone(), &fe, exp.sim.sample_period, 10).unwrap();
        let fmax = exp.plant.f_max;
        for ic in [
            InitialConditions::default(),
            InitialConditions {
                x0: 1e-3,
                v0: -0.02,
                w0: 2e-3,
            },
        ] {
            plant.reset(&ic);
            assert_eq!(
                output_bits(&plant.outputs()),
                output_bits(&outputs_separately(&plant))
            );
            for k in 0..3000 {
                let u = 1.2 * fmax * (k as f64 * 0.004).sin() * (k as f64 * 0.0007).cos();
                let f_ext = if k % 500 < 5 { 0.9 } else { 0.0 };
                if k % 7 == 3 {
                    plant.advance_substepwise(u, f_ext);
                } else {
                    plant.advance(u, f_ext);
                }
                assert_eq!(
                    output_bits(&plant.outputs()),
                    output_bits(&outputs_separately(&plant)),
                    "sample {k}"
                );
            }
            assert!(
                plant.outputs().tip_deflection().abs() > 1e-9,
                "the beam moved"
            );
        }
    }

    #[test]
    fn every_compiled_copy_of_the_sample_step_gives_the_same_bits() {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let mut fe = exp.fe.clone();
        fe.modes = 5;
        let plant = FePlant::new(exp.plant.clone(), &fe, exp.sim.sample_period, 10).unwrap();
        let fmax = exp.plant.f_max;
        for simd in Simd::wider() {
            let (mut a, mut b) = (plant.clone(), plant.clone());
            a.simd = Simd::Base;
            b.simd = simd;
            let mut composed = 0;
            for k in 0..4000 {
                // mostly inside the force bound (the composed step), the hard stop now and then
                let u = 1.2 * fmax * (k as f64 * 0.004).sin() * (k as f64 * 0.0007).cos();
                let f_ext = if k % 500 < 5 { 0.9 } else { 0.0 };
                composed += usize::from(a.force_within_bound(u.clamp(-a.p.u_max, a.p.u_max)));
                a.advance(u, f_ext);
                b.advance(u, f_ext);
                let bits = |p: &FePlant| p.s.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&a), bits(&b), "{simd:?} differs at sample {k}");
                assert_eq!(a.outputs().xdd.to_bits(), b.outputs().xdd.to_bits());
            }
            assert!(
                composed > 2000 && composed < 4000,
                "{composed} composed samples"
            );
        }
    }

    /// The force check as it was (row by row, stopping at the first node past the bound), the
    /// reference of [`FePlant::force_within_bound`].
    fn force_within_bound_rows(pl: &FePlant, u: f64) -> bool {
        let i_f = 2 * pl.n + 2;
        let (f0, fd0) = (pl.s[i_f], pl.s[i_f + 1]);
        let fmax = pl.p.f_max;
        !pl.sample
            .force_rows
            .iter()
            .any(|r| (r[0] * f0 + r[1] * fd0 + r[2] * u).abs() > fmax)
    }

    /// The vectorized force check decides as the row-by-row one, for node counts that fill the
    /// groups of four and that leave padding, on random actuator states and commands around the
    /// bound (both answers often), on states whose start sits exactly on the bound, and on
    /// infinite and NaN states; in every compiled copy (through the whole sample step, whose
    /// `false` leaves the state untouched).
    #[test]
    fn the_vector_force_check_decides_as_the_row_by_row_one() {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let mut fe = exp.fe.clone();
        fe.modes = 3;
        let fmax = exp.plant.f_max;
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rand = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for substeps in [1, 3, 4, 5, 8, 10, 13] {
            let mut pl =
                FePlant::new(exp.plant.clone(), &fe, exp.sim.sample_period, substeps).unwrap();
            assert_eq!(pl.sample.force_quads.len(), 12 * substeps.div_ceil(4));
            let i_f = 2 * pl.n + 2;
            let (mut inside, mut outside) = (0, 0);
            let specials = [
                (fmax, 0.0, fmax),
                (-fmax, 0.0, -fmax),
                (f64::INFINITY, 0.0, 0.0),
                (0.0, f64::NAN, 0.0),
                (0.0, 0.0, f64::NEG_INFINITY),
            ];
            for k in 0..20_000 {
                let (f0, fd0, u) = match specials.get(k) {
                    Some(&v) => v,
                    None => (
                        1.05 * fmax * rand(),
                        2e3 * fmax * rand(),
                        1.05 * fmax * rand(),
                    ),
                };
                pl.s[i_f] = f0;
                pl.s[i_f + 1] = fd0;
                let want = force_within_bound_rows(&pl, u);
                assert_eq!(pl.force_within_bound(u), want, "{substeps}: {f0} {fd0} {u}");
                if want {
                    inside += 1;
                } else {
                    outside += 1;
                }
                if k % 50 == 0 {
                    for simd in std::iter::once(Simd::Base).chain(Simd::wider()) {
                        let mut q = pl.clone();
                        q.simd = simd;
                        assert_eq!(q.advance_sample(u, 0.0), want, "{simd:?}");
                    }
                }
            }
            assert!(
                inside > 2000 && outside > 2000,
                "{substeps}: {inside} / {outside}"
            );
        }
    }

    /// The composed step as it was before 2026-12-24 (the general loops, the node rows and
    /// the result through the plant's buffers, the force check row by row), the reference of
    /// `the_composed_step_gives_the_replaced_steps_bits`.
    fn advance_sample_replaced(pl: &mut FePlant, u: f64, f_ext: f64) -> bool {
        fn gemv_unfused(cols: &[f64], stride: usize, x: &[f64], out: &mut [f64]) {
            out.iter_mut().for_each(|o| *o = 0.0);
            for (col, &xj) in cols.chunks_exact(stride).zip(x) {
                for (o, c) in out.iter_mut().zip(col) {
                    *o += c * xj;
                }
            }
        }
        if !pl.force_within_bound(u) {
            return false;
        }
        let d = pl.d;
        let st = &pl.sample;
        let xin = &mut pl.sample_in;
        xin[..d].copy_from_slice(&pl.s);
        xin[d] = u;
        xin[d + 1] = f_ext;
        let rows = &mut pl.sample_rows;
        let m = st.first_il.len() / 2;
        gemv_unfused(&st.node_cols, st.row_stride, &xin[..d + 2], rows);
        let nodes = &mut xin[d + 2..];
        nodes[0] = nonlinear_force(&pl.p, pl.s[0], pl.s[pl.n + 1]);
        for (r, c) in rows.iter_mut().zip(&st.first_il) {
            *r += c * nodes[0];
        }
        for j in 1..=m {
            let prev = nodes[j - 1];
            let x = rows[2 * (j - 1)] + st.lag0[0] * prev;
            let v = rows[2 * (j - 1) + 1] + st.lag0[1] * prev;
            let nj = nonlinear_force(&pl.p, x, v);
            nodes[j] = nj;
            for (r, c) in rows[2 * j..].iter_mut().zip(&st.lagged_il) {
                *r += c * nj;
            }
        }
        let mut out = vec![0.0; st.out_stride];
        gemv_unfused(&st.final_cols, st.out_stride, xin, &mut out);
        pl.s.copy_from_slice(&out[..d]);
        true
    }

    /// The composed step (every compiled copy this CPU runs, and the baseline) against the
    /// code it replaced, over a 10 s run of composed samples at 10 and 16 substeps (the padded
    /// node loop) and 20 (the general one), hard stop included: the same state, bit for bit,
    /// at every sample.
    #[test]
    fn the_composed_step_gives_the_replaced_steps_bits() {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let mut fe = exp.fe.clone();
        fe.modes = 5;
        let fmax = exp.plant.f_max;
        for substeps in [10, 16, 20] {
            let plant =
                FePlant::new(exp.plant.clone(), &fe, exp.sim.sample_period, substeps).unwrap();
            let samples = (10.0 / exp.sim.sample_period).round() as usize;
            for simd in std::iter::once(Simd::Base).chain(Simd::wider()) {
                let (mut a, mut b) = (plant.clone(), plant.clone());
                a.simd = simd;
                let ic = InitialConditions {
                    x0: 1e-3,
                    v0: -0.02,
                    w0: 2e-3,
                };
                a.reset(&ic);
                b.reset(&ic);
                let d = a.d;
                let (mut worst, mut scale) = (vec![0.0f64; d], vec![0.0f64; d]);
                let (mut composed, mut differ) = (0, 0);
                for k in 0..samples {
                    let u = 1.1 * fmax * (k as f64 * 0.004).sin() * (k as f64 * 0.0007).cos();
                    let f_ext = if k % 500 < 5 { 0.9 } else { 0.0 };
                    let u = u.clamp(-a.p.u_max, a.p.u_max);
                    let took_a = a.advance_sample(u, f_ext);
                    let took_b = advance_sample_replaced(&mut b, u, f_ext);
                    assert_eq!(took_a, took_b, "sample {k}");
                    if !took_a {
                        a.advance_substeps(u, f_ext);
                        b.advance_substeps(u, f_ext);
                    }
                    composed += usize::from(took_a);
                    for i in 0..d {
                        worst[i] = worst[i].max((a.s[i] - b.s[i]).abs());
                        scale[i] = scale[i].max(b.s[i].abs());
                        differ += usize::from(a.s[i].to_bits() != b.s[i].to_bits());
                    }
                }
                let ratio = (0..d).map(|i| worst[i] / scale[i]).fold(0.0, f64::max);
                assert!(
                    composed > samples / 2 && composed < samples,
                    "{composed} composed samples"
                );
                assert_eq!(
                    differ, 0,
                    "{simd:?}, {substeps} substeps: {ratio:e} of a component's largest value"
                );
            }
        }
    }

    /// The fixed-width node loop gives the general loop's bits, for each padded row count
    /// (substeps 3, 8, 10, 12, 16: 8, 16, 24, 24 and 32 rows; 10 is the copy with the node count
    /// fixed when compiling), composed samples only.
    #[test]
    fn the_fixed_width_node_loop_gives_the_general_loops_bits() {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let mut fe = exp.fe.clone();
        fe.modes = 5;
        let fmax = exp.plant.f_max;
        for substeps in [3, 8, 10, 12, 16] {
            let plant =
                FePlant::new(exp.plant.clone(), &fe, exp.sim.sample_period, substeps).unwrap();
            assert_eq!(plant.sample.row_stride, padded(2 * substeps));
            let (mut a, mut b) = (plant.clone(), plant);
            let mut composed = 0;
            for k in 0..3000 {
                let u = 0.8 * fmax * (k as f64 * 0.004).sin() * (k as f64 * 0.0007).cos();
                let f_ext = if k % 500 < 5 { 0.9 } else { 0.0 };
                let took_a = a.advance_sample_with(u, f_ext, true);
                let took_b = b.advance_sample_with(u, f_ext, false);
                assert_eq!(took_a, took_b);
                if !took_a {
                    a.advance_substeps(u, f_ext);
                    b.advance_substeps(u, f_ext);
                }
                composed += usize::from(took_a);
                let bits = |p: &FePlant| p.s.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&a), bits(&b), "{substeps} substeps, sample {k}");
                assert_eq!(
                    a.sample_in.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    b.sample_in.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
                );
            }
            assert!(composed > 2500, "{composed} composed samples");
            assert!(a.s[0].abs() > 1e-6, "the cart moved");
        }
    }
}
