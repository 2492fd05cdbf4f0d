//! One closed-loop run: the controller at sample period `T` with zero-order hold, the plant
//! substepping inside, sensors in between, everything recorded into a [`Trace`]. How the run
//! ended is a [`StopReason`].
pub use crate::plant::integrators;
pub mod metrics;
pub mod run;
pub mod signal;

/// Errors building what a run needs from an experiment: the FE beam, its mode count, the gauge
/// calibration, the baselines' designs. Each names the step (`building the FE beam`,
/// `designing the LQR`, ...) and chains the cause.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A step on the finite-element beam failed.
    #[error("{step}")]
    Fe {
        /// The step (`building the FE beam`, `choosing the FE mode count`, ...).
        step: &'static str,
        /// The cause.
        #[source]
        source: crate::plant::fe::FeError,
    },
    /// A baseline controller could not be designed.
    #[error("{step}")]
    Controller {
        /// The step (`designing the LQR`, `setting up the MPC`, ...).
        step: &'static str,
        /// The cause.
        #[source]
        source: crate::controller::ControllerError,
    },
    /// The FE plant of a run could not be set up.
    #[error(transparent)]
    Plant(#[from] crate::plant::fe::FeError),
}

impl crate::error::ExitStatus for SimError {
    fn is_user_input(&self) -> bool {
        match self {
            SimError::Fe { source, .. } | SimError::Plant(source) => source.is_user_input(),
            SimError::Controller { source, .. } => source.is_user_input(),
        }
    }
}

use crate::config::{SensorOptions, TipSource};
use crate::controller::{Controller, Measurement, Reference};
use crate::plant::{Plant, PlantOutputs};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum StopReason {
    /// Reached the end of the horizon.
    Horizon,
    /// A state became non-finite or left the physical bound.
    Diverged {
        /// Time of detection, s.
        t: f64,
        /// `[x, x', y, y', F, F']` at that time.
        state: [f64; 6],
    },
}

impl StopReason {
    /// Did the run diverge?
    pub fn diverged(&self) -> bool {
        matches!(self, StopReason::Diverged { .. })
    }
    /// Short label (`horizon`, `diverged`).
    pub fn label(&self) -> &'static str {
        match self {
            StopReason::Horizon => "horizon",
            StopReason::Diverged { .. } => "diverged",
        }
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::Horizon => write!(f, "reached the horizon"),
            StopReason::Diverged { t, state } => write!(
                f,
                "diverged at t = {t:.4} s (x = {:.4e} m, x' = {:.4e} m/s, y = {:.4e} m, y' = {:.4e} m/s, F = {:.4e} N, F' = {:.4e} N/s)",
                state[0], state[1], state[2], state[3], state[4], state[5]
            ),
        }
    }
}

/// An external force pulse on the cart (the incremental-stability test, SPEC 3b).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pulse {
    /// Start time, s.
    pub t: f64,
    /// Duration, s.
    pub duration: f64,
    /// Force, N.
    pub force: f64,
}

/// Everything a run needs besides the plant and the controller.
#[derive(Clone, Debug)]
pub struct SimSetup {
    /// Controller sample period `T`, s.
    pub sample_period: f64,
    /// Number of samples.
    pub n_samples: usize,
    /// Prescribed tip trajectory.
    pub reference: Reference,
    /// Sensor options.
    pub sensors: SensorOptions,
    /// Gauge estimate coefficients `[a0, a1, a2]` of (P21), when calibrated.
    pub gauge_coeffs: Option<[f64; 3]>,
    /// Stations along the beam (m from the clamp) whose deflection is recorded.
    pub stations: Vec<f64>,
    /// Cart force pulses.
    pub pulses: Vec<Pulse>,
    /// |x| or |y - x| beyond this is divergence, m.
    pub divergence_bound: f64,
    /// Seed of the sensor-noise generator.
    pub noise_seed: u64,
}

/// One recorded sample (at `t_k`, before the command of sample k acts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Prescribed tip reference `y_d`, m.
    pub y_d: f64,
    /// Filtered tip reference `y_f`, m.
    pub y_f: f64,
    /// `y_f'`, m/s.
    pub y_f_rate: f64,
    /// Base reference `x_d`, m.
    pub x_d: f64,
    /// `x_d'`, m/s.
    pub x_d_rate: f64,
    /// Desired force `F_d`, N.
    pub f_d: f64,
    /// Filtered force reference `F_f`, N.
    pub f_f: f64,
    /// `F_f'`, N/s.
    pub f_f_rate: f64,
    /// Tip position `y`, m.
    pub y: f64,
    /// Tip velocity, m/s.
    pub yd: f64,
    /// Cart position `x`, m.
    pub x: f64,
    /// Cart velocity, m/s.
    pub xd: f64,
    /// Actuator force `F`, N.
    pub f: f64,
    /// Force rate, N/s.
    pub fd: f64,
    /// Command issued at this sample (after the controller's saturation), N.
    pub u: f64,
    /// Command before saturation, N.
    pub u_raw: f64,
    /// True tip deflection `y - x`, m.
    pub w: f64,
    /// Tip deflection the controller was fed (true or gauge estimate, with sensor effects), m.
    pub w_meas: f64,
    /// Gauge estimate of the tip deflection (NaN without calibration), m.
    pub w_gauge: f64,
    /// Gauge strains.
    pub strain: [f64; 2],
    /// Base sliding variable.
    pub s_x: f64,
    /// Actuator sliding variable.
    pub s_f: f64,
    /// External cart force applied over this sample, N.
    pub f_ext: f64,
}

impl Sample {
    /// Module errors and rates `[(e_y, e_y'), (e_x, e_x'), (e_F, e_F')]` (SPEC section 3).
    pub fn module_errors(&self) -> [(f64, f64); 3] {
        [
            (self.y - self.y_f, self.yd - self.y_f_rate),
            (self.x - self.x_d, self.xd - self.x_d_rate),
            (self.f - self.f_f, self.fd - self.f_f_rate),
        ]
    }
}

/// The names of the three modules, in the order of [`Sample::module_errors`].
pub const MODULES: [&str; 3] = ["output", "base", "actuator"];

/// A recorded run.
#[derive(Clone, Debug, Serialize)]
pub struct Trace {
    /// Controller sample period, s.
    pub sample_period: f64,
    /// Samples, one per controller period.
    pub samples: Vec<Sample>,
    /// Stations (m from the clamp) of [`Self::stations_w`].
    pub stations: Vec<f64>,
    /// Relative deflection at each station, row-major `[sample][station]`, m.
    pub stations_w: Vec<f64>,
    /// How the run ended.
    pub stop: StopReason,
}

impl Trace {
    /// The deflections at the stations for sample `k`.
    pub fn stations_at(&self, k: usize) -> &[f64] {
        let n = self.stations.len();
        &self.stations_w[k * n..(k + 1) * n]
    }
}

fn quantize(v: f64, q: f64) -> f64 {
    if q > 0.0 {
        (v / q).round() * q
    } else {
        v
    }
}

/// The loop's own state between samples (sensor-noise generator, gauge-rate estimator), so a
/// run can be copied at a sample and continued (see [`simulate_pair`]).
/// A loop state belongs to the setup it was made from (its sensor options are read once).
#[derive(Clone)]
struct LoopState {
    rng: rand_pcg::Pcg64Mcg,
    w_rate_est: crate::controller::generalized::LowPassDerivative,
    st_buf: Vec<f64>,
    /// The setup's sensors are exact: the true tip, no noise, no quantization, so the
    /// measurement is the plant's outputs as they are (see [`exact_sensors`]).
    exact: bool,
}

/// Whether `sensors` pass the plant's outputs through unchanged: the true tip, no standard
/// deviation and no quantization step above zero (what [`LoopState::measure_general`] tests
/// signal by signal before it adds noise or rounds).
fn exact_sensors(sensors: &SensorOptions) -> bool {
    let (n, q) = (&sensors.noise, &sensors.quantization);
    sensors.tip == TipSource::True
        && ![
            n.x, n.xd, n.w, n.wd, n.f, n.fd, q.x, q.xd, q.w, q.wd, q.f, q.fd,
        ]
        .iter()
        .any(|&s| s > 0.0)
}

/// The strain-gauge estimate of the tip from `o`'s gauges (NaN without a calibration).
#[inline]
fn gauge_estimate(setup: &SimSetup, o: &PlantOutputs) -> f64 {
    setup
        .gauge_coeffs
        .map_or(f64::NAN, |a| a[0] + a[1] * o.gauges[0] + a[2] * o.gauges[1])
}

/// What the first part of a sample gives ([`LoopState::sense_into`]): its time, the plant's
/// outputs and true tip, the measurement and the gauge estimate.
#[derive(Clone, Copy, Default)]
struct Sensed {
    t: f64,
    o: PlantOutputs,
    w_true: f64,
    meas: Measurement,
    w_gauge: f64,
}

impl LoopState {
    fn new(setup: &SimSetup) -> Self {
        let t_s = setup.sample_period;
        Self {
            rng: rand_pcg::Pcg64Mcg::seed_from_u64(setup.noise_seed),
            w_rate_est: crate::controller::generalized::LowPassDerivative::new(t_s, t_s),
            st_buf: vec![0.0; setup.stations.len()],
            exact: exact_sensors(&setup.sensors),
        }
    }

    /// Sample `k`: measure, command, record into `out`, advance the plant. `Err` is the
    /// divergence detected at this sample (nothing recorded).
    #[inline(always)]
    fn step<P, C>(
        &mut self,
        k: usize,
        plant: &mut P,
        controller: &mut C,
        setup: &SimSetup,
        out: &mut Recording,
    ) -> Result<(), StopReason>
    where
        P: Plant + ?Sized,
        C: Controller + ?Sized,
    {
        let mut sensed = Sensed::default();
        self.sense_into(k, plant, setup, &mut sensed)?;
        self.complete(k, &sensed, plant, controller, setup, out);
        Ok(())
    }

    /// Sample `k` from its sensed part on: command, record, advance.
    #[inline(always)]
    fn complete<P, C>(
        &mut self,
        k: usize,
        sensed: &Sensed,
        plant: &mut P,
        controller: &mut C,
        setup: &SimSetup,
        out: &mut Recording,
    ) where
        P: Plant + ?Sized,
        C: Controller + ?Sized,
    {
        let u = controller.step(k, &sensed.meas, &setup.reference);
        let f_ext = self.record(sensed, u, plant, controller, setup, out);
        plant.advance(u, f_ext);
    }

    /// The first part of sample `k` into `into`: the divergence test on the plant's outputs
    /// (`Err` when they left the bound, `into` then unspecified) and the measurement.
    ///
    /// Written field by field into the caller's slot rather than returned: a returned
    /// `Sensed` was built in a temporary with stores of mixed widths and copied out with
    /// 16-byte loads straddling them, which the processor cannot forward from its store
    /// buffer (those loads were ~20 % of the paired loop's own time by `perf annotate`).
    #[inline(always)]
    fn sense_into<P>(
        &mut self,
        k: usize,
        plant: &P,
        setup: &SimSetup,
        into: &mut Sensed,
    ) -> Result<(), StopReason>
    where
        P: Plant + ?Sized,
    {
        let t = k as f64 * setup.sample_period;
        let o = plant.outputs();
        let w_true = o.tip_deflection();
        if !o.is_finite()
            || o.x.abs() > setup.divergence_bound
            || w_true.abs() > setup.divergence_bound
        {
            return Err(StopReason::Diverged {
                t,
                state: [o.x, o.xd, o.y, o.yd, o.f, o.fd],
            });
        }
        self.measure_into(t, &o, setup, into);
        into.t = t;
        into.o = o;
        into.w_true = w_true;
        Ok(())
    }

    /// The last part of sample `k` before the plant's advance: the sample with the command `u`
    /// and the controller's signals recorded into `out`; returns the external force of the
    /// advance.
    #[inline(always)]
    fn record<P, C>(
        &mut self,
        sensed: &Sensed,
        u: f64,
        plant: &P,
        controller: &C,
        setup: &SimSetup,
        out: &mut Recording,
    ) -> f64
    where
        P: Plant + ?Sized,
        C: Controller + ?Sized,
    {
        let Sensed {
            t,
            o,
            w_true,
            meas,
            w_gauge,
        } = *sensed;
        let sig = controller.signals();
        let f_ext = pulse_force(setup, t);
        if !self.st_buf.is_empty() {
            plant.deflection_at(&setup.stations, &mut self.st_buf);
            out.stations_w.extend_from_slice(&self.st_buf);
        }
        out.samples.push(Sample {
            t,
            // the controller's own y_d(t) when it computed it (same bits), else computed here
            y_d: controller
                .reference_value(t)
                .unwrap_or_else(|| setup.reference.value(t)),
            y_f: sig.y_f,
            y_f_rate: sig.y_f_rate,
            x_d: sig.x_d,
            x_d_rate: sig.x_d_rate,
            f_d: sig.f_d,
            f_f: sig.f_f,
            f_f_rate: sig.f_f_rate,
            y: o.y,
            yd: o.yd,
            x: o.x,
            xd: o.xd,
            f: o.f,
            fd: o.fd,
            u,
            u_raw: sig.u_raw,
            w: w_true,
            w_meas: meas.w,
            w_gauge,
            strain: o.gauges,
            s_x: sig.s_x,
            s_f: sig.s_f,
            f_ext,
        });
        f_ext
    }

    /// What the controller is given at time `t` with the plant's outputs `o`, into
    /// `into.meas`: the tip from its source, sensor noise and quantization; and the
    /// strain-gauge estimate of the tip into `into.w_gauge` (NaN without gauges). With exact
    /// sensors the outputs as they are (`Measurement::exact`, field by field into the slot: a
    /// struct built first was copied in with the straddling loads of
    /// [`Self::sense_into`]), which is what [`Self::measure_general`] gives then, bit for bit
    /// (no noise drawn, `quantize` with a step not above zero returns its value).
    #[inline(always)]
    fn measure_into(&mut self, t: f64, o: &PlantOutputs, setup: &SimSetup, into: &mut Sensed) {
        if !self.exact {
            (into.meas, into.w_gauge) = self.measure_general(t, o, setup);
            return;
        }
        let m = &mut into.meas;
        m.t = t;
        m.x = o.x;
        m.xd = o.xd;
        m.w = o.tip_deflection();
        m.wd = o.tip_deflection_rate();
        m.f = o.f;
        m.fd = o.fd;
        into.w_gauge = gauge_estimate(setup, o);
    }

    /// [`Self::measure_into`] for any sensors: the tip from its source, then noise and
    /// quantization signal by signal. (Not inlined: the loop with exact sensors stays short.)
    #[inline(never)]
    fn measure_general(
        &mut self,
        t: f64,
        o: &PlantOutputs,
        setup: &SimSetup,
    ) -> (Measurement, f64) {
        let noise = setup.sensors.noise;
        let quant = setup.sensors.quantization;
        let w_true = o.tip_deflection();
        let w_gauge = gauge_estimate(setup, o);
        let (w_src, wd_src) = match setup.sensors.tip {
            TipSource::True => (w_true, o.tip_deflection_rate()),
            TipSource::Gauges => {
                let w = if w_gauge.is_finite() { w_gauge } else { w_true };
                (w, self.w_rate_est.update(w))
            }
        };
        let mut meas = Measurement {
            t,
            x: o.x,
            xd: o.xd,
            w: w_src,
            wd: wd_src,
            f: o.f,
            fd: o.fd,
        };
        let any_noise = [noise.x, noise.xd, noise.w, noise.wd, noise.f, noise.fd]
            .iter()
            .any(|&s| s > 0.0);
        if any_noise {
            let rng = &mut self.rng;
            let mut g = |s: f64| -> f64 {
                if s > 0.0 {
                    let z: f64 = StandardNormal.sample(&mut *rng);
                    s * z
                } else {
                    0.0
                }
            };
            meas.x += g(noise.x);
            meas.xd += g(noise.xd);
            meas.w += g(noise.w);
            meas.wd += g(noise.wd);
            meas.f += g(noise.f);
            meas.fd += g(noise.fd);
        }
        meas.x = quantize(meas.x, quant.x);
        meas.xd = quantize(meas.xd, quant.xd);
        meas.w = quantize(meas.w, quant.w);
        meas.wd = quantize(meas.wd, quant.wd);
        meas.f = quantize(meas.f, quant.f);
        meas.fd = quantize(meas.fd, quant.fd);
        (meas, w_gauge)
    }

    /// Sample `k` without recording and without the divergence test: measure as [`simulate`]
    /// does, command, advance the plant under the command and the pulses; returns the
    /// command.
    fn step_unrecorded<P, C>(
        &mut self,
        k: usize,
        plant: &mut P,
        controller: &mut C,
        setup: &SimSetup,
    ) -> f64
    where
        P: Plant + ?Sized,
        C: Controller + ?Sized,
    {
        let t = k as f64 * setup.sample_period;
        let mut sensed = Sensed::default();
        self.measure_into(t, &plant.outputs(), setup, &mut sensed);
        let u = controller.step(k, &sensed.meas, &setup.reference);
        plant.advance(u, pulse_force(setup, t));
        u
    }
}

/// The external force of `setup`'s pulses at time `t`, N.
pub fn pulse_force(setup: &SimSetup, t: f64) -> f64 {
    setup
        .pulses
        .iter()
        .filter(|p| t >= p.t - 1e-12 && t < p.t + p.duration - 1e-12)
        .map(|p| p.force)
        .sum()
}

/// The closed loop of a setup stepped sample by sample without a record: the loop of
/// [`simulate`] (its measurement, command and advance), for a replay that inspects the plant
/// and the controller between samples (Theorem 2's level B). The caller decides when to stop.
#[derive(Clone)]
pub struct Stepper {
    ls: LoopState,
}

impl Stepper {
    /// The loop of `setup` at its start (sensor noise seeded from `setup.noise_seed`).
    pub fn new(setup: &SimSetup) -> Self {
        Self {
            ls: LoopState::new(setup),
        }
    }

    /// Sample `k` of `setup`'s loop: measure, command, advance; returns the command.
    pub fn step<P, C>(
        &mut self,
        k: usize,
        plant: &mut P,
        controller: &mut C,
        setup: &SimSetup,
    ) -> f64
    where
        P: Plant + ?Sized,
        C: Controller + ?Sized,
    {
        self.ls.step_unrecorded(k, plant, controller, setup)
    }
}

/// What a run records, before it becomes a [`Trace`].
#[derive(Clone)]
struct Recording {
    samples: Vec<Sample>,
    stations_w: Vec<f64>,
}

impl Recording {
    fn new(setup: &SimSetup) -> Self {
        Self {
            samples: Vec::with_capacity(setup.n_samples),
            stations_w: Vec::with_capacity(setup.n_samples * setup.stations.len()),
        }
    }

    fn into_trace(self, setup: &SimSetup, stop: StopReason) -> Trace {
        Trace {
            sample_period: setup.sample_period,
            samples: self.samples,
            stations: setup.stations.clone(),
            stations_w: self.stations_w,
            stop,
        }
    }
}

/// Samples `from..setup.n_samples`, stopping at divergence.
fn run_samples<P, C>(
    from: usize,
    ls: &mut LoopState,
    plant: &mut P,
    controller: &mut C,
    setup: &SimSetup,
    out: &mut Recording,
) -> StopReason
where
    P: Plant + ?Sized,
    C: Controller + ?Sized,
{
    for k in from..setup.n_samples {
        if let Err(stop) = ls.step(k, plant, controller, setup, out) {
            return stop;
        }
    }
    StopReason::Horizon
}

/// [`run_samples`] with the rigid plant and the MMI controller called directly when the plant
/// and the controller are those two, or the FE plant with MMI (behind `dyn` or not, found by
/// [`Plant::as_any_mut`], [`Controller::as_any_mut`]): the same loop, monomorphized, so the
/// same operations and bits, with the calls of the sample inlined (the rigid Monte Carlo runs
/// and the `closed_loop_rigid_10s` bench run this pair; Theorem 2's `Stepper` does not come
/// here). Any other pair goes through the traits.
fn run_samples_dispatch<P, C>(
    from: usize,
    ls: &mut LoopState,
    plant: &mut P,
    controller: &mut C,
    setup: &SimSetup,
    out: &mut Recording,
) -> StopReason
where
    P: Plant + ?Sized,
    C: Controller + ?Sized,
{
    use crate::controller::mmi::MmiController;
    use crate::plant::fe::FePlant;
    use crate::plant::rigid::RigidPlant;
    if let (Some(p), Some(c)) = (plant.as_any_mut(), controller.as_any_mut()) {
        if let Some(c) = c.downcast_mut::<MmiController>() {
            if let Some(p) = p.downcast_mut::<RigidPlant>() {
                return run_samples(from, ls, p, c, setup, out);
            }
            if let Some(p) = p.downcast_mut::<FePlant>() {
                return run_samples(from, ls, p, c, setup, out);
            }
        }
    }
    run_samples(from, ls, plant, controller, setup, out)
}

/// Run one closed loop.
pub fn simulate<P, C>(plant: &mut P, controller: &mut C, setup: &SimSetup) -> Trace
where
    P: Plant + ?Sized,
    C: Controller + ?Sized,
{
    let mut ls = LoopState::new(setup);
    let mut out = Recording::new(setup);
    controller.reset();
    let stop = run_samples_dispatch(0, &mut ls, plant, controller, setup, &mut out);
    out.into_trace(setup, stop)
}

/// The first sample at which any of `pulses` acts (`n_samples` when none does): before it the
/// loop with the pulses is the loop without them.
pub fn first_pulse_sample(setup: &SimSetup, pulses: &[Pulse]) -> usize {
    let t0 = pulses.iter().map(|p| p.t).fold(f64::INFINITY, f64::min);
    let mut k = 0;
    // the same test as the loop's: sample k is pulse-free while k T < t_p - 1e-12
    while k < setup.n_samples && (k as f64 * setup.sample_period) < t0 - 1e-12 {
        k += 1;
    }
    k
}

/// Run the loop of `setup` twice, without pulses and with `pulses` (any in `setup` are
/// ignored), from the same plant and controller states: the two runs are identical up to the
/// first pulse, so the pulsed run is continued from a copy of the plain run's plant,
/// controller and loop state there ([`Plant::box_clone`], [`Controller::box_clone`]); its
/// samples before the copy are the plain run's. The result is bit-identical to two
/// [`simulate`] calls; a plant or controller that cannot be copied is reset to `reset_plant`'s
/// state and simulated again from the start. Returns `(plain, pulsed)`.
pub fn simulate_pair<P, C>(
    plant: &mut P,
    controller: &mut C,
    setup: &SimSetup,
    pulses: &[Pulse],
    reset_plant: &dyn Fn(&mut P),
) -> (Trace, Trace)
where
    P: Plant + ?Sized,
    C: Controller + ?Sized,
{
    let mut plain_setup = setup.clone();
    plain_setup.pulses.clear();
    let mut pulsed_setup = plain_setup.clone();
    pulsed_setup.pulses = pulses.to_vec();
    let kc = first_pulse_sample(&plain_setup, pulses);
    let mut ls = LoopState::new(&plain_setup);
    let mut out = Recording::new(&plain_setup);
    controller.reset();
    let mut stop = StopReason::Horizon;
    for k in 0..kc {
        if let Err(s) = ls.step(k, plant, controller, &plain_setup, &mut out) {
            stop = s;
            break;
        }
    }
    if stop.diverged() {
        // diverged before any pulse: the pulsed run is the same run
        let plain = out.into_trace(&plain_setup, stop);
        let mut pulsed = plain.clone();
        pulsed.stations = pulsed_setup.stations.clone();
        return (plain, pulsed);
    }
    let copies = plant.box_clone().zip(controller.box_clone());
    let Some((mut p2, mut c2)) = copies else {
        let stop = run_samples_dispatch(kc, &mut ls, plant, controller, &plain_setup, &mut out);
        let plain = out.into_trace(&plain_setup, stop);
        reset_plant(plant);
        let pulsed = simulate(plant, controller, &pulsed_setup);
        return (plain, pulsed);
    };
    let mut ls2 = ls.clone();
    let mut out2 = Recording::new(&pulsed_setup);
    out2.samples.extend_from_slice(&out.samples);
    out2.stations_w.extend_from_slice(&out.stations_w);
    let [stop, stop2] = run_two_dispatch(
        kc,
        [&mut ls, &mut ls2],
        plant,
        p2.as_mut(),
        controller,
        c2.as_mut(),
        [&plain_setup, &pulsed_setup],
        [&mut out, &mut out2],
    );
    let plain = out.into_trace(&plain_setup, stop);
    (plain, out2.into_trace(&pulsed_setup, stop2))
}

/// Two independent loops `a` and `b` stepped in lockstep, samples `from..n_samples`, each
/// stopping at its own divergence. Sample `k` is sensed in both, then both commands come from
/// `control` (with the two measurements), both are recorded, and both plants are advanced by
/// `advance`: `control` and `advance` must give what the two controllers' and plants' own
/// steps give (as [`crate::controller::mmi::MmiController::step_two`] and
/// [`FePlant::advance_two`](crate::plant::fe::FePlant::advance_two) do, bit for bit), so each
/// loop gets [`run_samples`]' bits; nothing is read across them. Side by side, the two loops'
/// serial chains (the controller's divisions, the plant's node forces) overlap, where one loop
/// alone waits on their latencies.
#[allow(clippy::too_many_arguments)]
fn run_two<PA, PB, CA, CB>(
    from: usize,
    ls: [&mut LoopState; 2],
    pa: &mut PA,
    pb: &mut PB,
    ca: &mut CA,
    cb: &mut CB,
    setups: [&SimSetup; 2],
    outs: [&mut Recording; 2],
    control: impl Fn(&mut CA, &mut CB, usize, [&Measurement; 2]) -> [f64; 2],
    advance: impl Fn(&mut PA, &mut PB, [f64; 2], [f64; 2]),
) -> [StopReason; 2]
where
    PA: Plant + ?Sized,
    PB: Plant + ?Sized,
    CA: Controller + ?Sized,
    CB: Controller + ?Sized,
{
    let [la, lb] = ls;
    let [sa, sb] = setups;
    let [oa, ob] = outs;
    let n = sa.n_samples.min(sb.n_samples);
    let (mut na, mut nb) = (Sensed::default(), Sensed::default());
    for k in from..n {
        match (
            la.sense_into(k, pa, sa, &mut na),
            lb.sense_into(k, pb, sb, &mut nb),
        ) {
            (Ok(()), Ok(())) => {}
            // a loop that stopped at `k` leaves the other to go on alone from its sensed
            // sample `k`
            (Err(stop_a), Ok(())) => return [stop_a, finish_from(k, nb, lb, pb, cb, sb, ob)],
            (Ok(()), Err(stop_b)) => return [finish_from(k, na, la, pa, ca, sa, oa), stop_b],
            (Err(stop_a), Err(stop_b)) => return [stop_a, stop_b],
        };
        let [ua, ub] = control(ca, cb, k, [&na.meas, &nb.meas]);
        let fa = la.record(&na, ua, pa, ca, sa, oa);
        let fb = lb.record(&nb, ub, pb, cb, sb, ob);
        advance(pa, pb, [ua, ub], [fa, fb]);
    }
    [
        run_samples(n, la, pa, ca, sa, oa),
        run_samples(n, lb, pb, cb, sb, ob),
    ]
}

/// Sample `k` of a loop from its sensed part on (command, record, advance), then samples
/// `k + 1..` by [`run_samples`].
fn finish_from<P, C>(
    k: usize,
    sensed: Sensed,
    ls: &mut LoopState,
    plant: &mut P,
    controller: &mut C,
    setup: &SimSetup,
    out: &mut Recording,
) -> StopReason
where
    P: Plant + ?Sized,
    C: Controller + ?Sized,
{
    ls.complete(k, &sensed, plant, controller, setup, out);
    run_samples(k + 1, ls, plant, controller, setup, out)
}

/// [`run_two`] monomorphized for the pairs [`run_samples_dispatch`] knows (both plants of one
/// kind, both controllers MMI); any other pair runs one loop after the other.
#[allow(clippy::too_many_arguments)]
fn run_two_dispatch<P, C>(
    from: usize,
    ls: [&mut LoopState; 2],
    pa: &mut P,
    pb: &mut dyn Plant,
    ca: &mut C,
    cb: &mut dyn Controller,
    setups: [&SimSetup; 2],
    outs: [&mut Recording; 2],
) -> [StopReason; 2]
where
    P: Plant + ?Sized,
    C: Controller + ?Sized,
{
    use crate::controller::mmi::MmiController;
    use crate::plant::fe::FePlant;
    use crate::plant::rigid::RigidPlant;
    if let (Some(pa), Some(pb), Some(ca), Some(cb)) = (
        pa.as_any_mut(),
        pb.as_any_mut(),
        ca.as_any_mut(),
        cb.as_any_mut(),
    ) {
        if let (Some(ca), Some(cb)) = (
            ca.downcast_mut::<MmiController>(),
            cb.downcast_mut::<MmiController>(),
        ) {
            // one reference for both (a run and its pulsed copy): the steps side by side
            let shared =
                (setups[0].reference == setups[1].reference).then_some(&setups[0].reference);
            let control = |a: &mut MmiController,
                           b: &mut MmiController,
                           k,
                           m: [&Measurement; 2]| {
                match shared {
                    Some(r) => MmiController::step_two(a, b, k, m[0], m[1], r),
                    None => [
                        a.step(k, m[0], &setups[0].reference),
                        b.step(k, m[1], &setups[1].reference),
                    ],
                }
            };
            // both plants of one kind with a side-by-side advance: the loops in lockstep
            macro_rules! lockstep_if {
                ($plant:ty) => {
                    if let (Some(pa), Some(pb)) =
                        (pa.downcast_mut::<$plant>(), pb.downcast_mut::<$plant>())
                    {
                        let advance = |a: &mut $plant, b: &mut $plant, u: [f64; 2], f: [f64; 2]| {
                            <$plant>::advance_two(a, b, u[0], f[0], u[1], f[1])
                        };
                        return run_two(from, ls, pa, pb, ca, cb, setups, outs, control, advance);
                    }
                };
            }
            lockstep_if!(FePlant);
            lockstep_if!(RigidPlant);
        }
    }
    let [la, lb] = ls;
    let [sa, sb] = setups;
    let [oa, ob] = outs;
    [
        run_samples_dispatch(from, la, pa, ca, sa, oa),
        run_samples_dispatch(from, lb, pb, cb, sb, ob),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SignalSensor;

    /// The statically dispatched loops of the MMI controller with the rigid and with the FE
    /// plant record the bits of the loop through the traits, at every sample and field, with a
    /// cart pulse.
    #[test]
    fn the_static_mmi_loops_give_the_dyn_loops_bits() {
        use crate::cli::PlantKind;
        use crate::controller::mmi::MmiController;
        /// A controller that hides the MMI controller's type from the dispatch.
        struct Hidden(MmiController);
        impl Controller for Hidden {
            fn name(&self) -> &'static str {
                "hidden"
            }
            fn reset(&mut self) {
                self.0.reset()
            }
            fn step(&mut self, k: usize, m: &Measurement, r: &Reference) -> f64 {
                self.0.step(k, m, r)
            }
            fn signals(&self) -> crate::controller::Signals {
                self.0.signals()
            }
            fn reference_value(&self, t: f64) -> Option<f64> {
                self.0.reference_value(t)
            }
        }
        let exp = crate::config::Experiment::load(std::path::Path::new("experiments/paper.toml"))
            .unwrap();
        let ctx = crate::sim::run::RunContext::new(&exp, false).unwrap();
        let t = exp.sim.sample_period;
        let mut setup = setup_with(SensorOptions::default(), None);
        setup.n_samples = 3000;
        setup.stations = vec![0.5, 1.0];
        setup.pulses = vec![Pulse {
            t: 1.0,
            duration: 0.05,
            force: 30.0,
        }];
        for kind in [PlantKind::Rigid, PlantKind::Fe] {
            let mut p = ctx.plant(kind, &exp.plant).unwrap();
            p.reset(&exp.sim.initial);
            let mut q = p.box_clone().unwrap();
            assert!(p.as_any_mut().is_some(), "{kind:?} takes the static loop");
            let mmi = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t);
            let mut hidden = Hidden(mmi.clone());
            let mut c: Box<dyn Controller> = Box::new(mmi);
            let fast = simulate(p.as_mut(), c.as_mut(), &setup);
            let slow = simulate(q.as_mut(), &mut hidden as &mut dyn Controller, &setup);
            assert_eq!(fast.samples.len(), 3000, "{kind:?}");
            assert_eq!(fast.samples.len(), slow.samples.len());
            for (k, (a, b)) in fast.samples.iter().zip(&slow.samples).enumerate() {
                let bits = |s: &Sample| serde_json::to_value(s).unwrap().to_string();
                assert_eq!(
                    (a.u.to_bits(), a.s_x.to_bits(), a.f_ext.to_bits()),
                    (b.u.to_bits(), b.s_x.to_bits(), b.f_ext.to_bits()),
                    "{kind:?} sample {k}"
                );
                assert_eq!(bits(a), bits(b), "{kind:?} sample {k}");
            }
            let w = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(w(&fast.stations_w), w(&slow.stations_w));
            assert!(fast.samples.iter().any(|s| s.f_ext != 0.0));
        }
    }

    fn setup_with(sensors: SensorOptions, gauge_coeffs: Option<[f64; 3]>) -> SimSetup {
        SimSetup {
            sample_period: 1e-3,
            n_samples: 10,
            reference: Reference::Harmonic {
                amplitude: 0.7,
                omega: 4.398,
            },
            sensors,
            gauge_coeffs,
            stations: vec![],
            pulses: vec![],
            divergence_bound: 1e3,
            noise_seed: 7,
        }
    }

    /// The fast path of `measure` for exact sensors gives the general path's bits (and draws
    /// no noise), for standard deviations and steps that are zero, negative or NaN, with and
    /// without a gauge calibration; a positive one, or the gauge tip, takes the general path.
    #[test]
    fn exact_sensors_measure_the_general_paths_bits() {
        let s = |v: f64| SignalSensor {
            x: v,
            xd: 0.0,
            w: v,
            wd: 0.5 * v,
            f: 0.0,
            fd: v,
        };
        let mut exact = 0;
        for (noise, quant) in [
            (0.0, 0.0),
            (-1.0, 0.0),
            (0.0, f64::NAN),
            (f64::NAN, -2.0),
            (1e-3, 0.0),
            (0.0, 1e-4),
        ] {
            for tip in [TipSource::True, TipSource::Gauges] {
                for coeffs in [None, Some([0.1, 2.0, -3.0])] {
                    let sensors = SensorOptions {
                        tip,
                        noise: s(noise),
                        quantization: s(quant),
                    };
                    let setup = setup_with(sensors, coeffs);
                    let mut fast = LoopState::new(&setup);
                    let mut general = fast.clone();
                    let positive = |v: f64| v > 0.0;
                    let expect = tip == TipSource::True && !positive(noise) && !positive(quant);
                    assert_eq!(fast.exact, expect, "{noise} {quant} {tip:?}");
                    exact += usize::from(fast.exact);
                    for k in 0..50 {
                        let v = (k as f64 * 0.37).sin();
                        let o = PlantOutputs {
                            x: v,
                            xd: -2.0 * v,
                            xdd: 3.0,
                            y: v + 1e-3 * v * v,
                            yd: 0.5 - v,
                            f: 100.0 * v,
                            fd: -7.0 * v,
                            u_applied: 1.0,
                            gauges: [1e-4 * v, -2e-4 * v],
                        };
                        let t = k as f64 * 1e-3;
                        let mut a = Sensed::default();
                        fast.measure_into(t, &o, &setup, &mut a);
                        let (b, gb) = general.measure_general(t, &o, &setup);
                        let bits = |m: &Measurement, g: f64| {
                            [m.t, m.x, m.xd, m.w, m.wd, m.f, m.fd, g].map(f64::to_bits)
                        };
                        assert_eq!(
                            bits(&a.meas, a.w_gauge),
                            bits(&b, gb),
                            "{noise} {quant} {tip:?} {k}"
                        );
                    }
                    // the same noise stream afterwards: neither path drew more than the other
                    assert_eq!(
                        rand::RngCore::next_u64(&mut fast.rng),
                        rand::RngCore::next_u64(&mut general.rng)
                    );
                }
            }
        }
        assert_eq!(exact, 8);
    }
}
