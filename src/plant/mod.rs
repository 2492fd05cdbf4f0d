//! Plants behind one trait: the rigid three-module equivalent (`rigid`), on which the controller
//! is designed, and the finite-element beam on its moving support (`fe`), the virtual experiment
//! that has the higher modes the design ignores.
//!
//! A plant owns its state and advances one controller sample period `T` at a time with the
//! command held (zero-order hold), substepping internally at `T / n_sub`.
pub mod fe;
pub mod integrators;
pub mod params;
pub mod rigid;

pub use params::PhysicalParams;

/// Which compiled copy of a plant's step runs (the FE composed sample step, the rigid plant's
/// RK4 substeps): the same source compiled for wider vector registers and, with AVX-512F, 32 of
/// them. Every lane does the same IEEE operations in the same order (Rust never
/// contracts `a * b + c` into a fused multiply-add), so the copies are bit-identical; only the
/// number of lanes per instruction differs. Chosen once per plant by run-time detection.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Simd {
    /// The baseline target (SSE2 on x86-64, or another architecture).
    Base,
    /// AVX2 (x86-64).
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// AVX-512F (x86-64).
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Simd {
    /// The widest of these the CPU running this has.
    pub(crate) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Simd::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Simd::Avx2;
            }
        }
        Simd::Base
    }

    /// The compiled copies this CPU can run besides the baseline.
    #[cfg(test)]
    pub(crate) fn wider() -> Vec<Simd> {
        #[allow(unused_mut)]
        let mut v = Vec::new();
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                v.push(Simd::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                v.push(Simd::Avx512);
            }
        }
        v
    }
}

/// The truth signals of a plant at the current instant (sensors are applied on top of these by
/// the simulation loop).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantOutputs {
    /// Base (cart) position `x`, m.
    pub x: f64,
    /// Base velocity `x'`, m/s.
    pub xd: f64,
    /// Base acceleration `x''`, m/s^2 (at the end of the last substep).
    pub xdd: f64,
    /// Absolute tip position `y`, m.
    pub y: f64,
    /// Tip velocity `y'`, m/s.
    pub yd: f64,
    /// Actuator output force `F`, N.
    pub f: f64,
    /// Actuator force rate `F'`, N/s.
    pub fd: f64,
    /// The command actually applied (after saturation), N.
    pub u_applied: f64,
    /// Strain at the two gauges (zero for the rigid plant).
    pub gauges: [f64; 2],
}

impl PlantOutputs {
    /// Tip deflection relative to the cart, `y - x`, m.
    #[inline]
    pub fn tip_deflection(&self) -> f64 {
        self.y - self.x
    }
    /// Rate of the tip deflection, m/s.
    #[inline]
    pub fn tip_deflection_rate(&self) -> f64 {
        self.yd - self.xd
    }
    /// Are all outputs finite?
    #[inline]
    pub fn is_finite(&self) -> bool {
        [self.x, self.xd, self.y, self.yd, self.f, self.fd]
            .iter()
            .all(|v| v.is_finite())
    }
}

/// Initial conditions of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InitialConditions {
    /// Initial cart position, m.
    pub x0: f64,
    /// Initial cart velocity, m/s.
    pub v0: f64,
    /// Initial tip deflection relative to the cart, m (static shape of a tip load for the FE beam).
    pub w0: f64,
}

/// A simulated plant.
pub trait Plant: Send {
    /// Short name (`rigid`, `fe`).
    fn name(&self) -> &'static str;
    /// Put the plant at rest in the given initial conditions, time 0.
    fn reset(&mut self, ic: &InitialConditions);
    /// Advance one controller sample period with the command `u` held (saturated inside the
    /// plant at `u_max`) and an external force `f_ext` on the cart (the pulse test), held too.
    fn advance(&mut self, u: f64, f_ext: f64);
    /// The truth signals now.
    fn outputs(&self) -> PlantOutputs;
    /// Relative beam deflection `w(s) = (transverse displacement at s) - x` at the stations
    /// `s` (m from the clamp), written into `out`. The rigid plant interpolates linearly between
    /// the clamp and the tip (it has no shape); the FE plant uses its Hermite shape functions.
    fn deflection_at(&self, s: &[f64], out: &mut [f64]);
    /// Total mechanical energy of the beam part (kinetic + strain, relative motion included),
    /// J. Used by conservation tests; plants without a meaningful value return NaN.
    fn beam_energy(&self) -> f64 {
        f64::NAN
    }
    /// A copy of the plant in its current state (parameters, state, held inputs), for runs
    /// that share a common prefix (the Monte Carlo pulsed run continues from the plain run's
    /// state at the first pulse). `None` (the default) when the plant cannot be copied; the
    /// callers then simulate from the start.
    fn box_clone(&self) -> Option<Box<dyn Plant>> {
        None
    }
    /// The plant as [`std::any::Any`], for the closed loop's statically dispatched path of a
    /// plant and controller pair it knows (see [`crate::sim::simulate`]). `None` (the
    /// default): the loop calls the plant through the trait.
    fn as_any_mut(&mut self) -> Option<&mut dyn std::any::Any> {
        None
    }
}

/// Compile-time check that what rayon shares is `Send + Sync`.
#[allow(dead_code)]
fn assert_send_sync() {
    fn is<T: Send + Sync>() {}
    is::<PhysicalParams>();
    is::<rigid::RigidPlant>();
    is::<fe::FeModel>();
    fn send<T: Send>() {}
    send::<fe::FePlant>();
}
