//! The rigid three-module equivalent (P1): actuator (second order, command and force
//! saturated), base on the nonlinear foundation with the disturbance the controller does not
//! know, and the beam's first mode as an equivalent spring and Rayleigh mass at the tip.
use super::{InitialConditions, PhysicalParams, Plant, PlantOutputs};
use crate::plant::integrators::rk4_step;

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
}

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
        }
    }

    /// The state `[x, x', y, y', F, F']` (closed-loop finite differences, Theorem 2 level B).
    pub fn state(&self) -> [f64; 6] {
        self.s
    }

    /// Put the plant in the state `[x, x', y, y', F, F']` (closed-loop finite differences).
    pub fn set_state(&mut self, s: [f64; 6]) {
        self.s = s;
    }

    /// The state derivative with the command `u_sat` (already saturated) and cart force `f_ext`.
    #[inline]
    fn rhs(&self, s: &[f64; 6], u_sat: f64, f_ext: f64) -> [f64; 6] {
        let [x, xd, y, yd, f, fd] = *s;
        let d = y - x;
        let dd = yd - xd;
        let beam = self.k_e * d + self.c_e * dd + self.p.k_e3 * d * d * d;
        let xdd =
            (f + f_ext - self.p.foundation_force(x, xd) + self.p.disturbance(xd) + beam) / self.m_b;
        let ydd = -beam / self.m_e;
        let wa = self.p.act_omega;
        let fdd = wa * wa * (u_sat - f) - 2.0 * self.p.act_zeta * wa * fd;
        [xd, xdd, yd, ydd, fd, fdd]
    }
}

impl Plant for RigidPlant {
    fn name(&self) -> &'static str {
        "rigid"
    }
    fn box_clone(&self) -> Option<Box<dyn Plant>> {
        Some(Box::new(self.clone()))
    }

    fn reset(&mut self, ic: &InitialConditions) {
        self.s = [ic.x0, ic.v0, ic.x0 + ic.w0, ic.v0, 0.0, 0.0];
        self.xdd = 0.0;
        self.u_applied = 0.0;
    }

    fn advance(&mut self, u: f64, f_ext: f64) {
        let u_sat = u.clamp(-self.p.u_max, self.p.u_max);
        self.u_applied = u_sat;
        let dt = self.sample_period / self.substeps as f64;
        let fmax = self.p.f_max;
        for _ in 0..self.substeps {
            let mut s = self.s;
            rk4_step(&mut |_t, st| self.rhs(st, u_sat, f_ext), 0.0, &mut s, dt);
            // hard stop of the actuator output: F held at the bound, F' := 0
            if s[4].abs() > fmax {
                s[4] = s[4].clamp(-fmax, fmax);
                s[5] = 0.0;
            }
            self.s = s;
        }
        self.xdd = self.rhs(&self.s, u_sat, f_ext)[1];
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
