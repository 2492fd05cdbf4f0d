//! Controllers behind one trait: the multimodule imitative (MMI) controller of the paper
//! (`mmi`) and the baselines it is compared with: `pd`, input-shaped PD (`zv`, `zvd`), `lqr`
//! and constrained linear `mpc`.
//!
//! A controller runs at the sample period `T`: at sample k it reads the measurements and the
//! reference (with one-step preview: the prescribed trajectory is known ahead) and returns the
//! command `u(k)`, held by the plant over `[t_k, t_k + T)`.
/// `return Err(ControllerError::Invalid(format!(...)))`.
macro_rules! bail_invalid {
    ($($t:tt)*) => {
        return Err($crate::controller::ControllerError::Invalid(format!($($t)*)))
    };
}

/// `return Err(ControllerError::Design(format!(...)))`.
macro_rules! bail_design {
    ($($t:tt)*) => {
        return Err($crate::controller::ControllerError::Design(format!($($t)*)))
    };
}

pub mod generalized;
pub mod lanes;
pub mod lqr;
pub mod mmi;
pub mod mpc;
pub mod pd;
pub mod reference;
pub mod shaper;

pub use generalized::GParams;
pub use reference::Reference;

/// Errors designing a controller: a parameter outside its range, or a design (Riccati, QP
/// set-up, shaper) that does not exist for the given weights and model. Not bad input in the
/// sense of the exit code (config checked the file; as today: exit code 1).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// A parameter or the sample period outside its valid range; the message names it.
    #[error("{0}")]
    Invalid(String),
    /// The design failed numerically (a singular matrix, no convergence, an unstable loop).
    #[error("{0}")]
    Design(String),
}

impl crate::error::ExitStatus for ControllerError {
    fn is_user_input(&self) -> bool {
        false
    }
}

/// What the controller's sensors deliver at a sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Measurement {
    /// Time of the sample, s.
    pub t: f64,
    /// Cart position, m.
    pub x: f64,
    /// Cart velocity, m/s.
    pub xd: f64,
    /// Tip deflection relative to the cart (true or estimated from the gauges), m.
    pub w: f64,
    /// Rate of the tip deflection, m/s.
    pub wd: f64,
    /// Actuator force (load cell), N.
    pub f: f64,
    /// Actuator force rate, N/s.
    pub fd: f64,
}

impl Measurement {
    /// The plant's true signals at time `t`, without noise, quantization or the gauge estimate.
    #[inline]
    pub fn exact(t: f64, o: &crate::plant::PlantOutputs) -> Self {
        Self {
            t,
            x: o.x,
            xd: o.xd,
            w: o.tip_deflection(),
            wd: o.tip_deflection_rate(),
            f: o.f,
            fd: o.fd,
        }
    }
}

/// The controller's internal signals at the last sample: its references for each module and
/// the sliding variables, recorded for the figures and the stability analysis.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Signals {
    /// Feasible (filtered) tip reference `y_f`, m.
    pub y_f: f64,
    /// Its rate `y_f'`, m/s.
    pub y_f_rate: f64,
    /// Base reference `x_d`, m.
    pub x_d: f64,
    /// Its rate `x_d'`, m/s.
    pub x_d_rate: f64,
    /// Desired actuator force `F_d` (P13), N.
    pub f_d: f64,
    /// Filtered force reference `F_f`, N.
    pub f_f: f64,
    /// Its rate `F_f'`, N/s.
    pub f_f_rate: f64,
    /// Base sliding variable `s_x`.
    pub s_x: f64,
    /// Actuator sliding variable `s_F`.
    pub s_f: f64,
    /// Command before saturation, N.
    pub u_raw: f64,
}

impl Signals {
    /// The signals of a baseline without MMI's modules: the tip reference it tracks
    /// (`y_f`, `y_f_rate`), its cart reference (`x_d`, `x_d_rate`; the tip reference when it has
    /// none), the command standing in for the force references, no sliding variables.
    pub fn baseline(tip: (f64, f64), cart: (f64, f64), u: f64, u_raw: f64) -> Self {
        Self {
            y_f: tip.0,
            y_f_rate: tip.1,
            x_d: cart.0,
            x_d_rate: cart.1,
            f_d: u,
            f_f: u,
            f_f_rate: 0.0,
            s_x: 0.0,
            s_f: 0.0,
            u_raw,
        }
    }
}

/// A controller.
pub trait Controller: Send {
    /// Short name (`mmi`, `pd`, ...).
    fn name(&self) -> &'static str;
    /// Forget all internal state (start of a run).
    fn reset(&mut self);
    /// One sample: measurements at `t_k = k T`; returns the command `u(k)` (already saturated
    /// at the nominal `u_max`).
    fn step(&mut self, k: usize, meas: &Measurement, reference: &Reference) -> f64;
    /// The internal signals of the last step.
    fn signals(&self) -> Signals;
    /// A copy of the controller in its current state, for runs that share a common prefix
    /// (see [`crate::plant::Plant::box_clone`]). `None` (the default) when the controller
    /// cannot be copied; the callers then simulate from the start.
    fn box_clone(&self) -> Option<Box<dyn Controller>> {
        None
    }
    /// `y_d(t)` of the reference given to the last [`Controller::step`], if that step computed
    /// it at exactly this `t` (the same bits as `reference.value(t)`): the loop records it
    /// instead of evaluating the reference again. `None` (the default) when not known.
    fn reference_value(&self, _t: f64) -> Option<f64> {
        None
    }
    /// The controller as [`std::any::Any`] (see [`crate::plant::Plant::as_any_mut`]). `None`
    /// (the default): the loop calls the controller through the trait.
    fn as_any_mut(&mut self) -> Option<&mut dyn std::any::Any> {
        None
    }
}
