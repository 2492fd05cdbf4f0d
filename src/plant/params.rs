//! Physical parameters of the cart-beam-actuator system (the paper's Table 1) and the quantities
//! derived from them. One struct serves the plant simulated (the "actual" values of a draw) and
//! the controller's model (the nominal values): they are separate instances.
use crate::controller::lanes::Lane;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The physical parameters of the system. Units SI.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicalParams {
    /// Cart (moving support) mass, kg.
    pub cart_mass: f64,
    /// Beam mass, kg.
    pub beam_mass: f64,
    /// Tip load (point mass), kg.
    pub tip_mass: f64,
    /// Beam length, m.
    pub length: f64,
    /// Diameter of the solid circular section, m.
    pub diameter: f64,
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Rayleigh effective-mass coefficient `c_m` in `m_e = M_tip + c_m M_beam`.
    pub effective_mass_coeff: f64,
    /// Modal damping ratio of the beam (every mode), and of the rigid equivalent spring.
    pub beam_damping: f64,
    /// Cubic stiffening of the equivalent beam spring `k_e3`, N/m^3.
    pub k_e3: f64,
    /// Foundation linear stiffness `k1`, N/m.
    pub k1: f64,
    /// Foundation cubic stiffness `k3`, N/m^3.
    pub k3: f64,
    /// Foundation linear damping `c1`, N s/m.
    pub c1: f64,
    /// Foundation quadratic damping `c2` (term `c2 x'|x'|`), N s^2/m^2.
    pub c2: f64,
    /// Van der Pol damping coefficient `c3` (term `c3 (x^2 - x_v^2) x'`), N s/m^3.
    pub c3: f64,
    /// Van der Pol amplitude `x_v`, m.
    pub x_v: f64,
    /// Disturbance constant force `D0`, N (unknown to the controller).
    pub d0: f64,
    /// Disturbance cubic coefficient `D3` (term `-D3 x'^3`), N s^3/m^3.
    pub d3: f64,
    /// Actuator damping ratio.
    pub act_zeta: f64,
    /// Actuator natural frequency, rad/s.
    pub act_omega: f64,
    /// Command saturation `u_max`, N.
    pub u_max: f64,
    /// Actuator output force bound `F_max`, N.
    pub f_max: f64,
}

impl PhysicalParams {
    /// Cross-section area, m^2.
    pub fn area(&self) -> f64 {
        PI * self.diameter * self.diameter / 4.0
    }
    /// Second moment of area of the solid circular section, m^4.
    pub fn second_moment(&self) -> f64 {
        PI * self.diameter.powi(4) / 64.0
    }
    /// Bending stiffness `E I`, N m^2.
    pub fn ei(&self) -> f64 {
        self.youngs_modulus * self.second_moment()
    }
    /// Mass per unit length `rho A`, kg/m.
    pub fn mass_per_length(&self) -> f64 {
        self.beam_mass / self.length
    }
    /// Equivalent beam stiffness `k_e = 3 E I / L^3`, N/m.
    pub fn k_e(&self) -> f64 {
        3.0 * self.ei() / self.length.powi(3)
    }
    /// Equivalent (Rayleigh) tip mass `m_e = M_tip + c_m M_beam`, kg.
    pub fn m_e(&self) -> f64 {
        self.tip_mass + self.effective_mass_coeff * self.beam_mass
    }
    /// Equivalent beam damping `c_e = 2 z_b sqrt(k_e m_e)`, N s/m.
    pub fn c_e(&self) -> f64 {
        2.0 * self.beam_damping * (self.k_e() * self.m_e()).sqrt()
    }
    /// Base mass of the rigid model: cart plus the beam mass not in `m_e`, kg.
    pub fn m_b(&self) -> f64 {
        self.cart_mass + (1.0 - self.effective_mass_coeff) * self.beam_mass
    }
    /// Total moving mass (cart, beam, tip), kg.
    pub fn m_total(&self) -> f64 {
        self.cart_mass + self.beam_mass + self.tip_mass
    }
    /// Natural frequency of the rigid equivalent, `sqrt(k_e / m_e)`, rad/s.
    pub fn rigid_omega(&self) -> f64 {
        (self.k_e() / self.m_e()).sqrt()
    }
    /// Foundation force on the base, `k_b(x) + c_b(x, x')`, N (acts against the motion).
    pub fn foundation_force<V: Lane>(&self, x: V, xd: V) -> V {
        let s = V::splat;
        s(self.k1) * x
            + s(self.k3) * x * x * x
            + s(self.c1) * xd
            + s(self.c2) * xd * xd.map(f64::abs)
            + s(self.c3) * (x * x - s(self.x_v * self.x_v)) * xd
    }
    /// Disturbance force `D(x') = D0 - D3 x'^3`, N (unknown to the controller).
    pub fn disturbance<V: Lane>(&self, xd: V) -> V {
        V::splat(self.d0) - V::splat(self.d3) * xd * xd * xd
    }
    /// The names of every parameter, as written in experiment files.
    pub const NAMES: [&'static str; 21] = [
        "cart_mass",
        "beam_mass",
        "tip_mass",
        "length",
        "diameter",
        "youngs_modulus",
        "effective_mass_coeff",
        "beam_damping",
        "k_e3",
        "k1",
        "k3",
        "c1",
        "c2",
        "c3",
        "x_v",
        "d0",
        "d3",
        "act_zeta",
        "act_omega",
        "u_max",
        "f_max",
    ];

    /// Mutable access to a parameter by its name (uncertainty draws and sweeps).
    pub fn get_mut(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "cart_mass" => &mut self.cart_mass,
            "beam_mass" => &mut self.beam_mass,
            "tip_mass" => &mut self.tip_mass,
            "length" => &mut self.length,
            "diameter" => &mut self.diameter,
            "youngs_modulus" => &mut self.youngs_modulus,
            "effective_mass_coeff" => &mut self.effective_mass_coeff,
            "beam_damping" => &mut self.beam_damping,
            "k_e3" => &mut self.k_e3,
            "k1" => &mut self.k1,
            "k3" => &mut self.k3,
            "c1" => &mut self.c1,
            "c2" => &mut self.c2,
            "c3" => &mut self.c3,
            "x_v" => &mut self.x_v,
            "d0" => &mut self.d0,
            "d3" => &mut self.d3,
            "act_zeta" => &mut self.act_zeta,
            "act_omega" => &mut self.act_omega,
            "u_max" => &mut self.u_max,
            "f_max" => &mut self.f_max,
            _ => return None,
        })
    }

    /// Every parameter's bits, in the order of [`Self::NAMES`]: a key for plants whose
    /// parameters are the same to the bit (Theorem 2's level-B memo of box points).
    pub fn bits(&self) -> [u64; 21] {
        let Self {
            cart_mass,
            beam_mass,
            tip_mass,
            length,
            diameter,
            youngs_modulus,
            effective_mass_coeff,
            beam_damping,
            k_e3,
            k1,
            k3,
            c1,
            c2,
            c3,
            x_v,
            d0,
            d3,
            act_zeta,
            act_omega,
            u_max,
            f_max,
        } = *self;
        [
            cart_mass,
            beam_mass,
            tip_mass,
            length,
            diameter,
            youngs_modulus,
            effective_mass_coeff,
            beam_damping,
            k_e3,
            k1,
            k3,
            c1,
            c2,
            c3,
            x_v,
            d0,
            d3,
            act_zeta,
            act_omega,
            u_max,
            f_max,
        ]
        .map(f64::to_bits)
    }

    /// A parameter's value by its name.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.clone().get_mut(name).map(|v| *v)
    }
}
