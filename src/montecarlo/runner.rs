//! The parallel runner: run i draws its plant from (master seed, i), simulates the loop plainly
//! and with the incremental test's pulses, and reduces both to a [`RunRecord`]. rayon maps over
//! run indices and collects in index order, so results never depend on the thread count; a
//! shard runs a deterministic subset of indices.
use super::incremental::{decay, pulse_schedule, ModuleDecay};
use super::sampling::{run_rng, run_seed, stream, Sampler};
use crate::cli::{ControllerKind, PlantKind};
use crate::config::{Experiment, GroundTruth};
use crate::controller::Reference;
use crate::plant::{InitialConditions, PhysicalParams};
use crate::sim::metrics::Metrics;
use crate::sim::run::RunContext;
use crate::sim::Trace;
use serde::{Deserialize, Serialize};

/// One draw of the uncertain quantities.
#[derive(Clone, Debug, PartialEq)]
pub struct Draw {
    /// Run index.
    pub index: usize,
    /// The run's seed (sensor noise and pulses derive from it).
    pub seed: u64,
    /// The drawn values, in the order of the experiment's uncertainty items.
    pub values: Vec<f64>,
    /// The plant's actual parameters.
    pub params: PhysicalParams,
    /// Initial conditions.
    pub initial: InitialConditions,
    /// The reference of this run.
    pub reference: Reference,
}

/// Draw run `i`.
pub fn draw(exp: &Experiment, sampler: &Sampler, base: &Reference, i: usize) -> Draw {
    draw_at(exp, &sampler.point(i), base, i)
}

/// The draw at unit-cube point `u` (experiment uncertainty order), with the seeds of run `i`.
pub fn draw_at(exp: &Experiment, u: &[f64], base: &Reference, i: usize) -> Draw {
    let mut params = exp.plant.clone();
    let mut initial = exp.sim.initial;
    let mut reference = base.clone();
    let mut values = Vec::with_capacity(u.len());
    for (item, &ui) in exp.uncertainty.items.iter().zip(u) {
        let v = item.dist.at(ui, item.nominal);
        values.push(v);
        let (group, name) = item.name.split_once('.').unwrap_or(("", ""));
        match group {
            "plant" => {
                if let Some(p) = params.get_mut(name) {
                    *p = v;
                }
            }
            "initial" => match name {
                "x0" => initial.x0 = v,
                "v0" => initial.v0 = v,
                _ => initial.w0 = v,
            },
            _ => match &mut reference {
                Reference::Harmonic { amplitude, omega }
                | Reference::Rectangular { amplitude, omega } => {
                    if name == "amplitude" {
                        *amplitude = v
                    } else {
                        *omega = v
                    }
                }
                Reference::Table { .. } => {}
            },
        }
    }
    Draw {
        index: i,
        seed: run_seed(exp.seed, stream::NOISE, i as u64),
        values,
        params,
        initial,
        reference,
    }
}

/// What one Monte Carlo run reduces to (a row of `runs.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Run index.
    pub index: usize,
    /// Run seed.
    pub seed: u64,
    /// Drawn values (experiment uncertainty order).
    pub values: Vec<f64>,
    /// Stop reason label of the plain run.
    pub stop: String,
    /// Time of divergence, s.
    pub diverged_at_s: Option<f64>,
    /// Harmonic: RMS tip error after `t_start`, m.
    pub tip_rms_error_m: Option<f64>,
    /// Max tip error, m.
    pub tip_max_error_m: Option<f64>,
    /// Residual vibration, m.
    pub residual_vibration_m: Option<f64>,
    /// Worst settling time, s.
    pub settling_time_s: Option<f64>,
    /// Worst overshoot, fraction.
    pub overshoot_fraction: Option<f64>,
    /// Peak |u|, N.
    pub peak_command_n: Option<f64>,
    /// Saturated fraction after the start-up.
    pub saturated_fraction: f64,
    /// Dominant frequency of the command's fast part, Hz.
    pub chatter_hz: Option<f64>,
    /// Its amplitude, N.
    pub chatter_amplitude_n: Option<f64>,
    /// Largest decay ratio per module (output, base, actuator).
    pub decay_ratio_max: [f64; 3],
    /// Decay test per module.
    pub decay_pass: [bool; 3],
    /// No sustained saturation (SPEC 3c).
    pub saturation_pass: bool,
    /// The paper's criteria on this run's own samples, per module (see
    /// [`crate::stability::theorem1::run_criteria`]).
    pub paper_module_pass: [bool; 3],
    /// All three modules pass the paper's criteria on this run.
    pub paper_pass: bool,
    /// The decisive Theorem 1 verdict of this run: every module's transients decay and no
    /// sustained saturation (and no divergence).
    pub theorem1: bool,
    /// The ground truth: tracks within the closed-loop bounds, no sustained saturation, no
    /// divergence.
    pub ground_truth: bool,
    /// The robustness score rho (see [`super::robustness`]): > 0 exactly when the run passes
    /// both `theorem1` and `ground_truth`.
    #[serde(default)]
    pub robustness: f64,
}

/// Which modules (output, base, actuator) the decisive verdict judges for a controller: all
/// three for MMI; the tip error (output) and the cart error (base) for the baselines, whose
/// "modules" are the tip reference itself and whose actuator has no reference of its own.
pub fn judged_modules(controller: ControllerKind) -> [bool; 3] {
    if controller.has_modules() {
        [true; 3]
    } else {
        [true, true, false]
    }
}

/// The fraction of samples at or beyond the command bound after `startup`.
pub fn saturated_fraction(trace: &Trace, u_max: f64, startup: f64) -> f64 {
    let v: Vec<_> = trace.samples.iter().filter(|s| s.t >= startup).collect();
    if v.is_empty() {
        return 0.0;
    }
    v.iter().filter(|s| s.u_raw.abs() >= u_max).count() as f64 / v.len() as f64
}

/// Does a run meet the ground truth?
pub fn meets_ground_truth(
    m: &Metrics,
    sat: f64,
    gt: &GroundTruth,
    sat_max: f64,
    has_jumps: bool,
) -> bool {
    if m.stop != "horizon" || sat > sat_max {
        return false;
    }
    let le = |v: Option<f64>, b: f64| v.is_some_and(|x| x <= b);
    let resid = le(m.residual_vibration_m, gt.residual_max_m);
    if has_jumps {
        resid
            && le(m.settling_time_s, gt.settle_max_s)
            && le(m.overshoot_fraction, gt.overshoot_max)
    } else {
        resid && le(m.tip_rms_error_m, gt.harmonic_rms_max_m)
    }
}

/// A batch: the plant, controller and reference every run of it uses.
#[derive(Clone, Debug)]
pub struct Batch<'a> {
    /// The shared context.
    pub ctx: &'a RunContext,
    /// Plant kind.
    pub plant: PlantKind,
    /// Controller kind.
    pub controller: ControllerKind,
    /// The nominal reference.
    pub reference: Reference,
    /// Total runs of the batch (all shards).
    pub runs: usize,
    /// The sampler.
    pub sampler: Sampler,
}

/// The two traces and the reductions of one run, for callers that need the samples (the
/// statistics of the paper's criteria).
pub struct RunOutput {
    /// The row.
    pub record: RunRecord,
    /// The plain run.
    pub plain: Trace,
    /// Per-module decay results.
    pub decay: [ModuleDecay; 3],
    /// The reference of this run (randomized references differ per run).
    pub reference: Reference,
}

impl<'a> Batch<'a> {
    /// A batch of `runs` runs.
    pub fn new(
        ctx: &'a RunContext,
        plant: PlantKind,
        controller: ControllerKind,
        reference: Reference,
        runs: usize,
    ) -> Self {
        let e = &ctx.exp;
        Self {
            sampler: Sampler::new(e.uncertainty.sampler, e.seed, runs, e.uncertainty.dim()),
            ctx,
            plant,
            controller,
            reference,
            runs,
        }
    }

    /// Simulate run `i` (plain and pulsed) and reduce it.
    pub fn run(&self, i: usize) -> anyhow::Result<RunOutput> {
        self.run_at(&self.sampler.point(i), i)
    }

    /// Simulate the plant at unit-cube point `u` with the sensor noise and pulse times of run
    /// `i` (plain and pulsed) and reduce it: [`Batch::run`] at the sampler's point of run `i`.
    pub fn run_at(&self, u: &[f64], i: usize) -> anyhow::Result<RunOutput> {
        let e = &self.ctx.exp;
        let d = draw_at(e, u, &self.reference, i);
        let ck = &e.check;
        let mut rng = run_rng(e.seed, stream::PULSES, i as u64);
        let pulses = pulse_schedule(ck, e.sim.duration, &mut rng);
        let mut plain_setup = self.ctx.setup(d.reference.clone(), Vec::new(), d.seed);
        plain_setup.stations.clear();
        // one plant build serves both runs: the pulsed run continues from a copy of the plain
        // run's state at the first pulse (bit-identical to simulating it from the start)
        let mut p = self.ctx.plant(self.plant, &d.params)?;
        p.reset(&d.initial);
        let mut c = self.ctx.controller(self.controller);
        let initial = d.initial;
        let (plain, pulsed) =
            crate::sim::simulate_pair(p.as_mut(), c.as_mut(), &plain_setup, &pulses, &|p| {
                p.reset(&initial)
            });
        let m = crate::sim::metrics::compute(
            &plain,
            &plain_setup.reference,
            &e.metrics,
            self.ctx.first_mode_hz,
            e.plant.u_max,
        );
        let dec = decay(&plain, &pulsed, &pulses, ck.decay_threshold);
        let sat = saturated_fraction(&plain, e.plant.u_max, ck.startup);
        let saturation_pass = sat <= ck.saturation_max;
        let diverged = plain.stop.diverged() || pulsed.stop.diverged();
        let has_jumps = !d.reference.jumps(e.sim.duration).is_empty();
        let ground_truth = !diverged
            && meets_ground_truth(&m, sat, &ck.ground_truth, ck.saturation_max, has_jumps);
        let decay_pass = [dec[0].pass, dec[1].pass, dec[2].pass];
        let paper_module_pass = crate::stability::theorem1::run_criteria(
            &plain,
            ck.window,
            &d.reference,
            ck.ground_truth.settle_max_s,
            e.metrics.t_start,
        );
        let mut record = RunRecord {
            index: i,
            seed: d.seed,
            values: d.values,
            stop: plain.stop.label().to_string(),
            diverged_at_s: m.diverged_at_s,
            tip_rms_error_m: m.tip_rms_error_m,
            tip_max_error_m: m.tip_max_error_m,
            residual_vibration_m: m.residual_vibration_m,
            settling_time_s: m.settling_time_s,
            overshoot_fraction: m.overshoot_fraction,
            peak_command_n: m.peak_command_n,
            saturated_fraction: sat,
            chatter_hz: m.chatter_hz,
            chatter_amplitude_n: m.chatter_amplitude_n,
            decay_ratio_max: [dec[0].max_ratio, dec[1].max_ratio, dec[2].max_ratio],
            decay_pass,
            saturation_pass,
            paper_module_pass,
            paper_pass: paper_module_pass.iter().all(|&p| p),
            // controllers without MMI's modules are judged on the tip and cart errors only
            theorem1: !diverged
                && saturation_pass
                && decay_pass
                    .iter()
                    .zip(judged_modules(self.controller))
                    .all(|(&p, judged)| p || !judged),
            ground_truth,
            robustness: 0.0,
        };
        record.robustness = super::robustness::robustness(
            &record,
            diverged,
            ck,
            e.sim.duration,
            has_jumps,
            judged_modules(self.controller),
        );
        Ok(RunOutput {
            record,
            plain,
            decay: dec,
            reference: d.reference,
        })
    }
}
