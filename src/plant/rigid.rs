//! The rigid three-module equivalent (P1): actuator (second order, command and force
//! saturated), base on the nonlinear foundation with the disturbance the controller does not
//! know, and the beam's first mode as an equivalent spring and Rayleigh mass at the tip.
use super::{InitialConditions, PhysicalParams, Plant, PlantOutputs};
use crate::controller::lanes::{Lane, L2};
use crate::plant::integrators::rk4_step_with_k1;

/// The rigid plant. State `[x, x', y, y', F, F']`.
#[derive(Clone, Debug)]
pub struct RigidPlant {
    p: PhysicalParams,
    // derived constants, cached
    k_e: f64,
    m_e: f64,
    c_e: f64,
    m_b: f64,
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
}

/// The next [`RigidPlant::model_id`].
static NEXT_MODEL_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

impl RigidPlant {
    /// A rigid plant with the actual parameters `p`, stepped at `sample_period / substeps`.
    pub fn new(p: PhysicalParams, sample_period: f64, substeps: usize) -> Self {
        Self {
            k_e: p.k_e(),
            m_e: p.m_e(),
            c_e: p.c_e(),
            m_b: p.m_b(),
            p,
            sample_period,
            substeps: substeps.max(1),
            s: [0.0; 6],
            xdd: 0.0,
            u_applied: 0.0,
            mech_at_s: None,
            model_id: NEXT_MODEL_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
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
    #[inline]
    fn rhs<V: Lane>(&self, s: &[V; 6], u_sat: V, f_ext: V) -> [V; 6] {
        let (xdd, ydd) = self.mech(s, f_ext);
        [s[1], xdd, s[3], ydd, s[5], self.actuator(s, u_sat)]
    }

    /// The mechanical part of [`Self::rhs`], `(x'', y'')`: it does not depend on the command.
    #[inline]
    fn mech<V: Lane>(&self, s: &[V; 6], f_ext: V) -> (V, V) {
        let c = V::splat;
        let [x, xd, y, yd, f, _] = *s;
        let d = y - x;
        let dd = yd - xd;
        let beam = c(self.k_e) * d + c(self.c_e) * dd + c(self.p.k_e3) * d * d * d;
        let xdd = (f + f_ext - self.p.foundation_force(x, xd) + self.p.disturbance(xd) + beam)
            / c(self.m_b);
        let ydd = -beam / c(self.m_e);
        (xdd, ydd)
    }

    /// The actuator part of [`Self::rhs`], `F''`.
    #[inline]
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
        a.substeps(&mut s, u, f, cached);
        let (xdd, ydd) = a.mech(&s, f);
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
        self.substeps(&mut s, u_sat, f_ext, cached);
        self.s = s;
        let (xdd, ydd) = self.mech(&self.s, f_ext);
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

    /// The right-hand side as it was written before the mechanical and actuator parts were
    /// split (the reference for [`the_first_stage_reuse_gives_the_plain_rk4s_bits`]).
    fn rhs_reference(p: &RigidPlant, s: &[f64; 6], u_sat: f64, f_ext: f64) -> [f64; 6] {
        let [x, xd, y, yd, f, fd] = *s;
        let d = y - x;
        let dd = yd - xd;
        let beam = p.k_e * d + p.c_e * dd + p.p.k_e3 * d * d * d;
        let xdd = (f + f_ext - p.p.foundation_force(x, xd) + p.p.disturbance(xd) + beam) / p.m_b;
        let ydd = -beam / p.m_e;
        let wa = p.p.act_omega;
        let fdd = wa * wa * (u_sat - f) - 2.0 * p.p.act_zeta * wa * fd;
        [xd, xdd, yd, ydd, fd, fdd]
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

    /// The plant reusing the last advance's `x''`, `y''` as the next first RK4 stage gives the
    /// plain RK4's bits (state, `x''`, applied command) at every sample of a closed loop: with
    /// 1, 2 and 3 substeps, a cart force switched on and off (no reuse across a change),
    /// `set_state` jumps, and a force bound low enough that the hard stop acts.
    #[test]
    fn the_first_stage_reuse_gives_the_plain_rk4s_bits() {
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let t = exp.sim.sample_period;
        let r = exp
            .reference(crate::config::ReferenceKind::Harmonic)
            .unwrap();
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
