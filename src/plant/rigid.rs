//! The rigid three-module equivalent (P1): actuator (second order, command and force
//! saturated), base on the nonlinear foundation with the disturbance the controller does not
//! know, and the beam's first mode as an equivalent spring and Rayleigh mass at the tip.
use super::{InitialConditions, PhysicalParams, Plant, PlantOutputs, Simd};
use crate::controller::lanes::{Lane, L2};
use crate::plant::integrators::rk4_step_with_k1;

/// The rigid plant. State `[x, x', y, y', F, F']`.
#[derive(Clone, Debug)]
pub struct RigidPlant {
    p: PhysicalParams,
    // derived constants, cached
    k_e: f64,
    m_e: f64,
    /// The right-hand side's constants, divided by the masses once.
    q: Coeffs,
    sample_period: f64,
    substeps: usize,
    s: [f64; 6],
    xdd: f64,
    u_applied: f64,
    /// `(x'', y'')` at the state `s` under the cart force whose bits are kept with them, as
    /// the last [`Plant::advance`] left it: the next advance's first RK4 stage when its cart
    /// force has the same bits (`None` after `reset` and `set_state`).
    mech_at_s: Option<(u64, f64, f64)>,
    /// Which construction this plant's parameters (never changed after it) come from: kept
    /// by its clones, so two plants with one id step with the same constants
    /// ([`RigidPlant::advance_two`]).
    model_id: u64,
    /// Which compiled copy of the substeps runs ([`RigidPlant::sample_on`]).
    simd: Simd,
}

/// The constants of the rigid plant's accelerations, each divided by its mass once (see
/// [`RigidPlant::mech`]).
#[derive(Clone, Copy, Debug)]
struct Coeffs {
    /// `1 / m_b`.
    inv_m_b: f64,
    /// `c_e / m_b`, of `y'` in `x''`.
    c_y: f64,
    /// `(c_1 + c_e) / m_b`, `c_3 / m_b`, `x_v^2`: the coefficient of `x'` is
    /// `g_0 + g_3 (x^2 - x_v^2)`.
    g_0: f64,
    g_3: f64,
    x_v2: f64,
    /// `c_2 / m_b` and `D_3 / m_b`, of `x' |x'|` and `x'^3`.
    g_2: f64,
    g_d: f64,
    /// `1 / m_e` and `-c_e / m_e`, of the spring force and of `y' - x'` in `y''`.
    inv_m_e: f64,
    c_ye: f64,
}

impl Coeffs {
    fn new(p: &PhysicalParams) -> Self {
        let (m_b, m_e, c_e) = (p.m_b(), p.m_e(), p.c_e());
        Self {
            inv_m_b: 1.0 / m_b,
            c_y: c_e / m_b,
            g_0: (p.c1 + c_e) / m_b,
            g_3: p.c3 / m_b,
            x_v2: p.x_v * p.x_v,
            g_2: p.c2 / m_b,
            g_d: p.d3 / m_b,
            inv_m_e: 1.0 / m_e,
            c_ye: -c_e / m_e,
        }
    }
}

/// `$name`: [`RigidPlant::sample`] compiled for the target feature `$feature` (the wider
/// copies of [`RigidPlant::sample_on`]).
macro_rules! sample_copy {
    ($name:ident, $feature:literal, $what:literal) => {
        #[doc = concat!("[`Self::sample`] compiled for ", $what, ".")]
        ///
        /// # Safety
        #[doc = concat!("The CPU must support ", $what, ".")]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        unsafe fn $name<V: Lane>(
            &self,
            s: &mut [V; 6],
            u_sat: V,
            f_ext: V,
            cached: Option<(V, V)>,
        ) -> (V, V) {
            self.sample(s, u_sat, f_ext, cached)
        }
    };
}

/// The next [`RigidPlant::model_id`].
static NEXT_MODEL_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

impl RigidPlant {
    /// A rigid plant with the actual parameters `p`, stepped at `sample_period / substeps`.
    pub fn new(p: PhysicalParams, sample_period: f64, substeps: usize) -> Self {
        Self {
            k_e: p.k_e(),
            m_e: p.m_e(),
            q: Coeffs::new(&p),
            p,
            sample_period,
            substeps: substeps.max(1),
            s: [0.0; 6],
            xdd: 0.0,
            u_applied: 0.0,
            mech_at_s: None,
            model_id: NEXT_MODEL_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            simd: Simd::detect(),
        }
    }

    /// The state `[x, x', y, y', F, F']` (closed-loop finite differences, Theorem 2 level B).
    pub fn state(&self) -> [f64; 6] {
        self.s
    }

    /// Put the plant in the state `[x, x', y, y', F, F']` (closed-loop finite differences).
    pub fn set_state(&mut self, s: [f64; 6]) {
        self.s = s;
        self.mech_at_s = None;
    }

    /// The state derivative with the command `u_sat` (already saturated) and cart force `f_ext`
    /// (in lanes: `V = L2` for two plants of one model side by side).
    #[inline(always)]
    fn rhs<V: Lane>(&self, s: &[V; 6], u_sat: V, f_ext: V) -> [V; 6] {
        let (xdd, ydd) = self.mech(s, f_ext);
        [s[1], xdd, s[3], ydd, s[5], self.actuator(s, u_sat)]
    }

    /// The mechanical part of [`Self::rhs`], `(x'', y'')`: it does not depend on the command.
    ///
    /// `m_b x'' = F + f_ext - k_b(x) - c_b(x, x') + D(x') + k_e d + k_e3 d^3 + c_e (y' - x')`
    /// and `m_e y'' = -(k_e d + k_e3 d^3 + c_e (y' - x'))`, `d = y - x` (P1), written so that
    /// the chain from `x'` to `x''` is short: each RK4 stage waits on the stage before through
    /// it, so at many substeps its length sets the rigid run's time. The terms without `x'` are summed beside
    /// it, then `x'` times its linear coefficient, its quadratic and its cubic terms are taken
    /// from them; every coefficient is divided by its mass once ([`Coeffs`]), so no division
    /// is left in the chain. The numbers differ from the equation as written by rounding only
    /// (docs/montecarlo.md, "the rigid plant's accelerations factored").
    #[inline(always)]
    fn mech<V: Lane>(&self, s: &[V; 6], f_ext: V) -> (V, V) {
        let c = V::splat;
        let (p, q) = (&self.p, &self.q);
        let [x, xd, y, yd, f, _] = *s;
        let d = y - x;
        let spring = c(self.k_e) * d + c(p.k_e3) * d * d * d;
        // the terms without x' (x, y and F come from the stage before)
        let rest = (f + f_ext + c(p.d0) + spring - (c(p.k1) * x + c(p.k3) * x * x * x))
            * c(q.inv_m_b)
            + c(q.c_y) * yd;
        let g = c(q.g_0) + c(q.g_3) * (x * x - c(q.x_v2));
        let linear = rest - g * xd;
        let nonlinear = c(q.g_2) * xd * xd.map(f64::abs) + c(q.g_d) * xd * (xd * xd);
        let xdd = linear - nonlinear;
        let ydd = c(q.c_ye) * (yd - xd) - spring * c(q.inv_m_e);
        (xdd, ydd)
    }

    /// The actuator part of [`Self::rhs`], `F''`.
    #[inline(always)]
    fn actuator<V: Lane>(&self, s: &[V; 6], u_sat: V) -> V {
        let wa = self.p.act_omega;
        V::splat(wa * wa) * (u_sat - s[4]) - V::splat(2.0 * self.p.act_zeta * wa) * s[5]
    }

    /// The substeps of one sample from the state `s` (in lanes), with the saturated command
    /// `u_sat` and the cart force `f_ext` held; `cached` is the first stage's mechanical part
    /// when it is known.
    #[inline(always)]
    fn substeps<V: Lane>(&self, s: &mut [V; 6], u_sat: V, f_ext: V, mut cached: Option<(V, V)>) {
        let dt = self.sample_period / self.substeps as f64;
        let fmax = self.p.f_max;
        for _ in 0..self.substeps {
            let mut st = *s;
            let k1 = match cached.take() {
                Some((xdd, ydd)) => [st[1], xdd, st[3], ydd, st[5], self.actuator(&st, u_sat)],
                None => self.rhs(&st, u_sat, f_ext),
            };
            rk4_step_with_k1(&mut |_t, x| self.rhs(x, u_sat, f_ext), 0.0, &mut st, dt, k1);
            // hard stop of the actuator output: F held at the bound, F' := 0
            (st[4], st[5]) = V::map2(st[4], st[5], |f, fd| {
                if f.abs() > fmax {
                    (f.clamp(-fmax, fmax), 0.0)
                } else {
                    (f, fd)
                }
            });
            *s = st;
        }
    }

    /// One sample from the state `s` (in lanes): [`Self::substeps`], then the mechanical part
    /// `(x'', y'')` at the end state, which the next sample's first stage reuses.
    #[inline(always)]
    fn sample<V: Lane>(
        &self,
        s: &mut [V; 6],
        u_sat: V,
        f_ext: V,
        cached: Option<(V, V)>,
    ) -> (V, V) {
        self.substeps(s, u_sat, f_ext, cached);
        self.mech(s, f_ext)
    }

    /// [`Self::sample`] in the compiled copy `self.simd` names: the same source for wider
    /// registers (with AVX-512F, 32 of them, so the six states, the stages and the constants
    /// stay in registers; with the baseline's 16 they spill). The same IEEE operations in the
    /// same order, so the same bits (`every_compiled_copy_of_the_sample_gives_the_same_bits`).
    #[inline]
    fn sample_on<V: Lane>(
        &self,
        s: &mut [V; 6],
        u_sat: V,
        f_ext: V,
        cached: Option<(V, V)>,
    ) -> (V, V) {
        match self.simd {
            Simd::Base => self.sample(s, u_sat, f_ext, cached),
            // SAFETY: the variant is only chosen when the CPU reports the feature.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { self.sample_avx2(s, u_sat, f_ext, cached) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { self.sample_avx512(s, u_sat, f_ext, cached) },
        }
    }

    sample_copy!(sample_avx2, "avx2", "AVX2");
    sample_copy!(sample_avx512, "avx512f", "AVX-512F");

    /// The first stage's mechanical part the last advance left, when the cart force `f_ext`
    /// has the bits it was computed with.
    #[inline]
    fn cached_first(&self, f_ext: f64) -> Option<(f64, f64)> {
        self.mech_at_s
            .filter(|&(bits, _, _)| bits == f_ext.to_bits())
            .map(|(_, xdd, ydd)| (xdd, ydd))
    }

    /// Two plants of one model (a plant and its copies) advanced by one sample each, `a`
    /// under `(ua, fa)` and `b` under `(ub, fb)`: the bits of `a.advance(ua, fa)` and
    /// `b.advance(ub, fb)`, the substeps in the two lanes of an [`L2`] (the same generic code
    /// as one plant's), so the two chains of RK4 stages overlap. Plants of two constructions,
    /// or whose cached first stages differ in presence, advance one after the other.
    pub fn advance_two(a: &mut RigidPlant, b: &mut RigidPlant, ua: f64, fa: f64, ub: f64, fb: f64) {
        let cached = match (a.cached_first(fa), b.cached_first(fb)) {
            (Some((xa, ya)), Some((xb, yb))) => Some(Some((L2::new(xa, xb), L2::new(ya, yb)))),
            (None, None) => Some(None),
            _ => None,
        };
        let (Some(cached), true) = (cached, a.model_id == b.model_id) else {
            a.advance(ua, fa);
            b.advance(ub, fb);
            return;
        };
        let ua = ua.clamp(-a.p.u_max, a.p.u_max);
        let ub = ub.clamp(-b.p.u_max, b.p.u_max);
        a.u_applied = ua;
        b.u_applied = ub;
        let mut s: [L2; 6] = std::array::from_fn(|i| L2::new(a.s[i], b.s[i]));
        let (u, f) = (L2::new(ua, ub), L2::new(fa, fb));
        let (xdd, ydd) = a.sample_on(&mut s, u, f, cached);
        for (l, (pl, f_ext)) in [(&mut *a, fa), (&mut *b, fb)].into_iter().enumerate() {
            pl.s = s.map(|v| v.0[l]);
            pl.xdd = xdd.0[l];
            pl.mech_at_s = Some((f_ext.to_bits(), xdd.0[l], ydd.0[l]));
        }
    }
}

impl Plant for RigidPlant {
    fn name(&self) -> &'static str {
        "rigid"
    }
    fn box_clone(&self) -> Option<Box<dyn Plant>> {
        Some(Box::new(self.clone()))
    }
    fn as_any_mut(&mut self) -> Option<&mut dyn std::any::Any> {
        Some(self)
    }

    fn reset(&mut self, ic: &InitialConditions) {
        self.s = [ic.x0, ic.v0, ic.x0 + ic.w0, ic.v0, 0.0, 0.0];
        self.xdd = 0.0;
        self.u_applied = 0.0;
        self.mech_at_s = None;
    }

    fn advance(&mut self, u: f64, f_ext: f64) {
        let u_sat = u.clamp(-self.p.u_max, self.p.u_max);
        self.u_applied = u_sat;
        // the first stage's mechanical part is the last advance's x'' (and y'') when the cart
        // force is the same: the same expressions at the same state, so the same bits
        let cached = self.cached_first(f_ext);
        let mut s = self.s;
        let (xdd, ydd) = self.sample_on(&mut s, u_sat, f_ext, cached);
        self.s = s;
        self.xdd = xdd;
        self.mech_at_s = Some((f_ext.to_bits(), xdd, ydd));
    }

    fn outputs(&self) -> PlantOutputs {
        let [x, xd, y, yd, f, fd] = self.s;
        PlantOutputs {
            x,
            xd,
            xdd: self.xdd,
            y,
            yd,
            f,
            fd,
            u_applied: self.u_applied,
            gauges: [0.0, 0.0],
        }
    }

    fn deflection_at(&self, s: &[f64], out: &mut [f64]) {
        // no shape in the rigid model: the static cantilever shape scaled to the tip deflection
        let l = self.p.length;
        let w = self.s[2] - self.s[0];
        for (o, &si) in out.iter_mut().zip(s) {
            let xi = (si / l).clamp(0.0, 1.0);
            *o = w * xi * xi * (3.0 - xi) / 2.0;
        }
    }

    fn beam_energy(&self) -> f64 {
        let d = self.s[2] - self.s[0];
        0.5 * self.m_e * self.s[3] * self.s[3] + 0.5 * self.k_e * d * d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::mmi::MmiController;
    use crate::controller::{Controller, Measurement};
    use crate::plant::integrators::rk4_step;

    /// paper.toml and its harmonic reference.
    fn paper() -> (
        crate::config::Experiment,
        crate::controller::reference::Reference,
    ) {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let r = exp
            .reference(crate::config::ReferenceKind::Harmonic)
            .unwrap();
        (exp, r)
    }

    /// The right-hand side written in one piece, the accelerations in [`RigidPlant::mech`]'s
    /// factored form (the reference for [`the_first_stage_reuse_gives_the_plain_rk4s_bits`]).
    fn rhs_reference(p: &RigidPlant, s: &[f64; 6], u_sat: f64, f_ext: f64) -> [f64; 6] {
        let [x, xd, y, yd, f, fd] = *s;
        let (m_b, m_e, c_e) = (p.p.m_b(), p.p.m_e(), p.p.c_e());
        let d = y - x;
        let spring = p.k_e * d + p.p.k_e3 * d * d * d;
        let rest = (f + f_ext + p.p.d0 + spring - (p.p.k1 * x + p.p.k3 * x * x * x)) * (1.0 / m_b)
            + (c_e / m_b) * yd;
        let g = (p.p.c1 + c_e) / m_b + (p.p.c3 / m_b) * (x * x - p.p.x_v * p.p.x_v);
        let nonlinear = (p.p.c2 / m_b) * xd * xd.abs() + (p.p.d3 / m_b) * xd * (xd * xd);
        let xdd = (rest - g * xd) - nonlinear;
        let ydd = (-c_e / m_e) * (yd - xd) - spring * (1.0 / m_e);
        let wa = p.p.act_omega;
        let fdd = wa * wa * (u_sat - f) - 2.0 * p.p.act_zeta * wa * fd;
        [xd, xdd, yd, ydd, fd, fdd]
    }

    /// The accelerations as P1 writes them: the force balance on the base and on the tip,
    /// divided by the masses at the end.
    fn accelerations_as_written(p: &PhysicalParams, s: &[f64; 6], f_ext: f64) -> (f64, f64) {
        let [x, xd, y, yd, f, _] = *s;
        let d = y - x;
        let dd = yd - xd;
        let beam = p.k_e() * d + p.c_e() * dd + p.k_e3 * d * d * d;
        let xdd = (f + f_ext - p.foundation_force(x, xd) + p.disturbance(xd) + beam) / p.m_b();
        (xdd, -beam / p.m_e())
    }

    /// The factored accelerations of [`RigidPlant::mech`] are the equation as written, to
    /// round-off: over states that span the closed loop's (and beyond: negative velocities,
    /// x beyond x_v, a stiffening beam, a cart force), relative to the largest force term, so
    /// a term lost or a coefficient wrongly divided shows as an error of order one.
    #[test]
    fn the_factored_accelerations_are_the_equation_as_written() {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let mut par = exp.plant.clone();
        let mut worst: f64 = 0.0;
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut uniform = |lo: f64, hi: f64| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            lo + (hi - lo) * (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        for k_e3 in [0.0, 5.0e4] {
            par.k_e3 = k_e3;
            let plant = RigidPlant::new(par.clone(), exp.sim.sample_period, 2);
            for _ in 0..20_000 {
                let x = uniform(-3.0, 3.0);
                let xd = uniform(-6.0, 6.0);
                let s = [
                    x,
                    xd,
                    x + uniform(-0.02, 0.02),
                    xd + uniform(-0.5, 0.5),
                    uniform(-3000.0, 3000.0),
                    uniform(-1e5, 1e5),
                ];
                let f_ext = uniform(-50.0, 50.0);
                let (xdd, ydd) = plant.mech(&s, f_ext);
                let (xdd0, ydd0) = accelerations_as_written(&par, &s, f_ext);
                // the scale of the sums: the largest single term of each force balance
                let d = s[2] - s[0];
                let beam_scale = (plant.k_e * d).abs()
                    + (par.c_e() * (s[3] - s[1])).abs()
                    + (k_e3 * d * d * d).abs();
                let base_scale = s[4].abs()
                    + f_ext.abs()
                    + par.foundation_force(x.abs(), xd.abs()).abs()
                    + par.disturbance(xd).abs()
                    + beam_scale;
                worst = worst.max((xdd - xdd0).abs() * par.m_b() / base_scale);
                worst = worst.max((ydd - ydd0).abs() * par.m_e() / beam_scale.max(1e-300));
            }
        }
        assert!(
            worst < 1e-14,
            "largest difference {worst:e} of the force scale"
        );
        assert!(
            worst > 0.0,
            "bit-identical everywhere: the factoring is not exercised"
        );
    }

    /// `advance` as it was before the first stage was reused: plain RK4 substeps, then
    /// `x''` evaluated afresh.
    fn advance_reference(p: &mut RigidPlant, u: f64, f_ext: f64) {
        let u_sat = u.clamp(-p.p.u_max, p.p.u_max);
        p.u_applied = u_sat;
        let dt = p.sample_period / p.substeps as f64;
        let fmax = p.p.f_max;
        let q = p.clone();
        for _ in 0..p.substeps {
            let mut s = p.s;
            rk4_step(
                &mut |_t, st| rhs_reference(&q, st, u_sat, f_ext),
                0.0,
                &mut s,
                dt,
            );
            if s[4].abs() > fmax {
                s[4] = s[4].clamp(-fmax, fmax);
                s[5] = 0.0;
            }
            p.s = s;
        }
        p.xdd = rhs_reference(&q, &p.s, u_sat, f_ext)[1];
    }

    /// `advance_two` of a plant and its copy gives each plant's own `advance`, bit for bit:
    /// under different commands and cart forces (the copy's cached first stage then has other
    /// bits, or none), with a saturating actuator and shifted states; and a plant of another
    /// construction is advanced alone.
    #[test]
    fn advance_two_gives_each_advances_bits() {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let t = exp.sim.sample_period;
        let mut par = exp.plant.clone();
        par.f_max = 40.0;
        let mut a = RigidPlant::new(par.clone(), t, 2);
        a.reset(&exp.sim.initial);
        let mut b = a.clone();
        let other = RigidPlant::new(par, t, 2);
        assert_ne!(a.model_id, other.model_id);
        let (mut a1, mut b1) = (a.clone(), b.clone());
        let bits = |p: &RigidPlant| {
            let o = p.outputs();
            [o.x, o.xd, o.xdd, o.y, o.yd, o.f, o.fd, o.u_applied].map(f64::to_bits)
        };
        let mut clamped = 0;
        for k in 0..3000 {
            if k == 1200 {
                let mut s = b.state();
                s[1] += 0.01;
                b.set_state(s);
                b1.set_state(s);
            }
            let kt = k as f64 * t;
            let ua = 60.0 * (7.0 * kt).sin();
            let ub = 55.0 * (9.0 * kt).cos();
            let fa = if (k / 150) % 3 == 1 { 25.0 } else { 0.0 };
            let fb = if (k / 110) % 4 == 2 { -5.0 } else { 0.0 };
            RigidPlant::advance_two(&mut a, &mut b, ua, fa, ub, fb);
            a1.advance(ua, fa);
            b1.advance(ub, fb);
            assert_eq!(bits(&a), bits(&a1), "sample {k}");
            assert_eq!(bits(&b), bits(&b1), "sample {k}");
            clamped += usize::from(a.outputs().f.abs() == 40.0);
        }
        assert!(clamped > 10, "{clamped}");
        let (mut o, mut o1, mut a2) = (other.clone(), other, a.clone());
        RigidPlant::advance_two(&mut a, &mut o, 1.0, 0.0, 2.0, 0.0);
        a2.advance(1.0, 0.0);
        o1.advance(2.0, 0.0);
        assert_eq!((bits(&a), bits(&o)), (bits(&a2), bits(&o1)));
    }

    /// Every compiled copy of the sample ([`RigidPlant::sample_on`]) gives the baseline's
    /// bits, one plant and two side by side, at every sample of a closed loop with 2 and 10
    /// substeps, a cart force switched on and off and the actuator's hard stop acting.
    #[test]
    fn every_compiled_copy_of_the_sample_gives_the_same_bits() {
        let (exp, r) = paper();
        let t = exp.sim.sample_period;
        let bits = |p: &RigidPlant| {
            let o = p.outputs();
            [o.x, o.xd, o.xdd, o.y, o.yd, o.f, o.fd, o.u_applied].map(f64::to_bits)
        };
        let wider = Simd::wider();
        let mut compared = 0;
        for simd in &wider {
            for (substeps, f_max) in [(2, exp.plant.f_max), (10, 40.0)] {
                let mut par = exp.plant.clone();
                par.f_max = f_max;
                let mut base = RigidPlant::new(par, t, substeps);
                base.simd = Simd::Base;
                base.reset(&exp.sim.initial);
                let mut wide = base.clone();
                wide.simd = *simd;
                let (mut base2, mut wide2) = (base.clone(), wide.clone());
                let (mut base2b, mut wide2b) = (base.clone(), wide.clone());
                let mut c = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t);
                let mut clamped = 0;
                for k in 0..3000 {
                    let m = Measurement::exact(k as f64 * t, &base.outputs());
                    let u = c.step(k, &m, &r);
                    let f_ext = if (k / 150) % 3 == 1 { 25.0 } else { 0.0 };
                    base.advance(u, f_ext);
                    wide.advance(u, f_ext);
                    assert_eq!(
                        bits(&base),
                        bits(&wide),
                        "{simd:?}, {substeps} substeps, {k}"
                    );
                    let [(ua, fa), (ub, fb)] = [(u, f_ext), (-0.5 * u, 0.0)];
                    RigidPlant::advance_two(&mut base2, &mut base2b, ua, fa, ub, fb);
                    RigidPlant::advance_two(&mut wide2, &mut wide2b, ua, fa, ub, fb);
                    assert_eq!(bits(&base2), bits(&wide2), "{simd:?} pair, {substeps}, {k}");
                    assert_eq!(
                        bits(&base2b),
                        bits(&wide2b),
                        "{simd:?} pair, {substeps}, {k}"
                    );
                    clamped += usize::from(base.outputs().f.abs() == f_max);
                    compared += 1;
                }
                assert!(
                    f_max > 100.0 || clamped > 10,
                    "the hard stop acted {clamped} times"
                );
            }
        }
        // a CPU without the wider copies has nothing to compare
        assert_eq!(compared, wider.len() * 6000);
    }

    /// The plant reusing the last advance's `x''`, `y''` as the next first RK4 stage gives the
    /// plain RK4's bits (state, `x''`, applied command) at every sample of a closed loop: with
    /// 1, 2 and 3 substeps, a cart force switched on and off (no reuse across a change),
    /// `set_state` jumps, and a force bound low enough that the hard stop acts.
    #[test]
    fn the_first_stage_reuse_gives_the_plain_rk4s_bits() {
        let (exp, r) = paper();
        let t = exp.sim.sample_period;
        let (mut clamped, mut compared) = (0, 0);
        for (substeps, f_max) in [(1, exp.plant.f_max), (2, exp.plant.f_max), (3, 40.0)] {
            let mut par = exp.plant.clone();
            par.f_max = f_max;
            let mut a = RigidPlant::new(par.clone(), t, substeps);
            a.reset(&exp.sim.initial);
            let mut b = a.clone();
            let mut c = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t);
            for k in 0..3000 {
                if k % 700 == 699 {
                    let mut s = a.state();
                    s[1] += 0.01;
                    s[4] *= 0.5;
                    a.set_state(s);
                    b.set_state(s);
                }
                let m = Measurement::exact(k as f64 * t, &a.outputs());
                let u = c.step(k, &m, &r);
                let f_ext = if (k / 150) % 3 == 1 { 25.0 } else { 0.0 };
                a.advance(u, f_ext);
                advance_reference(&mut b, u, f_ext);
                let (oa, ob) = (a.outputs(), b.outputs());
                let values =
                    |o: &PlantOutputs| [o.x, o.xd, o.xdd, o.y, o.yd, o.f, o.fd, o.u_applied];
                if !oa.is_finite() || !ob.is_finite() {
                    // diverged (a loop stops here): NaN payloads carry no meaning, so only
                    // where the values are NaN is compared
                    assert_eq!(values(&oa).map(f64::is_nan), values(&ob).map(f64::is_nan));
                    break;
                }
                let bits = |o: &PlantOutputs| values(o).map(f64::to_bits);
                assert_eq!(bits(&oa), bits(&ob), "{substeps} substeps, sample {k}");
                compared += 1;
                clamped += usize::from(oa.f.abs() == f_max);
            }
        }
        assert!(clamped > 10, "the hard stop acted {clamped} times");
        assert!(compared > 8000, "{compared} samples compared");
    }
}
