//! The parallel runner: run i draws its plant from (master seed, i), simulates the loop plainly
//! and with the incremental test's pulses, and reduces both to a [`RunRecord`]. rayon maps over
//! run indices and collects in index order, so results never depend on the thread count; a
//! shard runs a deterministic subset of indices.
use super::incremental::{decay, pulse_schedule, ModuleDecay};
use super::sampling::{run_rng, run_seed, stream, Sampler};
use crate::config::{ControllerKind, PlantKind};
use crate::config::{Experiment, GroundTruth};
use crate::controller::mmi::{MmiController, TipTracks};
use crate::controller::Reference;
use crate::montecarlo::McResult;
use crate::plant::{InitialConditions, PhysicalParams};
use crate::sim::metrics::Metrics;
use crate::sim::run::RunContext;
use crate::sim::Trace;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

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

/// Run `i` at the unit-cube point `u` (one coordinate per uncertainty item, mapped through
/// each item's inverse CDF); its seed is run `i`'s.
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
    /// Largest decay ratio per module (output, base, actuator); infinite when a window was
    /// cut by divergence (written as `"inf"` in part files: JSON has no infinity).
    #[serde(with = "non_finite")]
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
    /// The tracking-only truth: tracks within the closed-loop bounds (tip RMS error or
    /// settling and overshoot, residual vibration) and no divergence; no saturation term, so
    /// it shares no term with the pulse test or the saturation check.
    #[serde(default)]
    pub tracking_truth: bool,
    /// Per module (output, base, actuator): the pulse test is undecided because a pulse
    /// produced no response (counted as not passing).
    #[serde(default)]
    pub decay_undecided: [bool; 3],
    /// Why a judged module's pulse test is undecided (`None` when every judged one decided).
    #[serde(default)]
    pub undecided_reason: Option<String>,
    /// The robustness score rho (see [`super::robustness`]): > 0 exactly when the run passes
    /// both `theorem1` and `ground_truth`.
    #[serde(default)]
    pub robustness: f64,
}

#[cfg(test)]
impl RunRecord {
    /// A unit-test fixture: run 0 of seed 0, every verdict passing, no metric but the
    /// saturated fraction 0 and decay ratios 0; tests set what they need with `..fixture()`.
    pub(crate) fn fixture() -> Self {
        RunRecord {
            index: 0,
            seed: 0,
            values: vec![],
            stop: "horizon".into(),
            diverged_at_s: None,
            tip_rms_error_m: None,
            tip_max_error_m: None,
            residual_vibration_m: None,
            settling_time_s: None,
            overshoot_fraction: None,
            peak_command_n: None,
            saturated_fraction: 0.0,
            chatter_hz: None,
            chatter_amplitude_n: None,
            decay_ratio_max: [0.0; 3],
            decay_pass: [true; 3],
            saturation_pass: true,
            paper_module_pass: [true; 3],
            paper_pass: true,
            theorem1: true,
            ground_truth: true,
            tracking_truth: true,
            decay_undecided: [false; 3],
            undecided_reason: None,
            robustness: 0.0,
        }
    }
}

/// Serde for `[f64; 3]` that keeps non-finite values: finite ones as numbers, the others as
/// the strings `"inf"`, `"-inf"`, `"nan"` (JSON has no infinity; serde_json would write
/// `null` and refuse to read it back).
mod non_finite {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum Num {
        F(f64),
        S(String),
    }

    pub fn serialize<S: Serializer>(v: &[f64; 3], s: S) -> Result<S::Ok, S::Error> {
        let n: Vec<Num> = v
            .iter()
            .map(|&x| {
                if x.is_finite() {
                    Num::F(x)
                } else if x.is_nan() {
                    Num::S("nan".into())
                } else if x > 0.0 {
                    Num::S("inf".into())
                } else {
                    Num::S("-inf".into())
                }
            })
            .collect();
        n.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
        let v: [Num; 3] = Deserialize::deserialize(d)?;
        let mut out = [0.0; 3];
        for (o, n) in out.iter_mut().zip(v) {
            *o = match n {
                Num::F(x) => x,
                Num::S(s) => match s.as_str() {
                    "inf" => f64::INFINITY,
                    "-inf" => f64::NEG_INFINITY,
                    "nan" => f64::NAN,
                    _ => {
                        return Err(serde::de::Error::custom(format!(
                            "expected a number, \"inf\", \"-inf\" or \"nan\", got {s:?}"
                        )))
                    }
                },
            };
        }
        Ok(out)
    }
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

/// No sustained saturation (SPEC 3c): the saturated fraction after the start-up is at most
/// `saturation_max`.
pub fn saturation_ok(saturated_fraction: f64, saturation_max: f64) -> bool {
    saturated_fraction <= saturation_max
}

/// The decisive Theorem 1 verdict of one run: no divergence (of the plain or the pulsed run),
/// no sustained saturation (3c), and every judged module's transients decayed (3b).
pub fn theorem1_verdict(
    diverged: bool,
    saturation_pass: bool,
    decay_pass: [bool; 3],
    judged: [bool; 3],
) -> bool {
    !diverged
        && saturation_pass
        && decay_pass
            .iter()
            .zip(judged)
            .all(|(&p, judged)| p || !judged)
}

/// Does a run meet the ground truth (the tracking bounds of [`meets_tracking`] and no
/// sustained saturation)?
pub fn meets_ground_truth(
    m: &Metrics,
    sat: f64,
    gt: &GroundTruth,
    sat_max: f64,
    has_jumps: bool,
) -> bool {
    sat <= sat_max && meets_tracking(m, gt, has_jumps)
}

/// Does a run meet the tracking-only truth: reaches the horizon and tracks within the
/// bounds (residual vibration; with jumps settling and overshoot, else the tip RMS error)?
pub fn meets_tracking(m: &Metrics, gt: &GroundTruth, has_jumps: bool) -> bool {
    if m.stop != "horizon" {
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
    /// The MMI tip-reference tracks its runs share (see [`TipTracks`]).
    pub tips: Arc<TipTracks>,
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
            tips: Arc::new(TipTracks::new(e.n_samples())),
        }
    }

    /// The controller of a run: the batch's kind, sharing the batch's tip-reference tracks
    /// if it is MMI (bit-identical to computing them, cheaper from the second run on).
    fn run_controller(&self) -> Box<dyn crate::controller::Controller> {
        let mut c = self.ctx.controller(self.controller);
        if let Some(mmi) = c
            .as_any_mut()
            .and_then(|a| a.downcast_mut::<MmiController>())
        {
            mmi.set_tip_tracks(Arc::clone(&self.tips));
        }
        c
    }

    /// Simulate run `i` (plain and pulsed) and reduce it.
    pub fn run(&self, i: usize) -> McResult<RunOutput> {
        let d = draw(&self.ctx.exp, &self.sampler, &self.reference, i);
        self.run_draw(d, i)
    }

    /// Only the plain run of run `i` (no pulses, no reductions): the trace of [`Batch::run`]'s
    /// `plain`, bit for bit (the pulsed run of [`crate::sim::simulate_pair`] continues from a
    /// copy and never touches the plain one), at about half the cost. The pilot's runs.
    pub fn plain(&self, i: usize) -> McResult<Trace> {
        let d = draw(&self.ctx.exp, &self.sampler, &self.reference, i);
        let mut setup = self.ctx.setup(d.reference.clone(), Vec::new(), d.seed);
        setup.stations.clear();
        let mut p = self.ctx.plant(self.plant, &d.params)?;
        p.reset(&d.initial);
        let mut c = self.run_controller();
        Ok(crate::sim::simulate(p.as_mut(), c.as_mut(), &setup))
    }

    /// Simulate the plant at unit-cube point `u` with the sensor noise and pulse times of run
    /// `i` (plain and pulsed) and reduce it: [`Batch::run`] at the sampler's point of run `i`.
    pub fn run_at(&self, u: &[f64], i: usize) -> McResult<RunOutput> {
        let d = draw_at(&self.ctx.exp, u, &self.reference, i);
        self.run_draw(d, i)
    }

    /// Simulate a given draw (plain and pulsed) and reduce it; the pulse times are those of
    /// run `pulses_of` (the record's index is the draw's).
    pub fn run_draw(&self, d: Draw, pulses_of: usize) -> McResult<RunOutput> {
        let e = &self.ctx.exp;
        let mut rng = run_rng(e.seed, stream::PULSES, pulses_of as u64);
        let pulses = pulse_schedule(&e.check, e.sim.duration, &mut rng);
        self.run_draw_pulses(d, &pulses)
    }

    /// Simulate a given draw (plain and pulsed) with the given pulses and reduce it.
    pub fn run_draw_pulses(&self, d: Draw, pulses: &[crate::sim::Pulse]) -> McResult<RunOutput> {
        let e = &self.ctx.exp;
        let i = d.index;
        let ck = &e.check;
        let mut plain_setup = self.ctx.setup(d.reference.clone(), Vec::new(), d.seed);
        plain_setup.stations.clear();
        // one plant build serves both runs: the pulsed run continues from a copy of the plain
        // run's state at the first pulse (bit-identical to simulating it from the start)
        let mut p = self.ctx.plant(self.plant, &d.params)?;
        p.reset(&d.initial);
        let mut c = self.run_controller();
        let initial = d.initial;
        let (plain, pulsed) =
            crate::sim::simulate_pair(p.as_mut(), c.as_mut(), &plain_setup, pulses, &|p| {
                p.reset(&initial)
            });
        let m = crate::sim::metrics::compute(
            &plain,
            &plain_setup.reference,
            &e.metrics,
            self.ctx.first_mode_hz,
            e.plant.u_max,
        );
        let dec = decay(&plain, &pulsed, pulses, ck.decay_threshold);
        let sat = saturated_fraction(&plain, e.plant.u_max, ck.startup);
        let saturation_pass = saturation_ok(sat, ck.saturation_max);
        let diverged = plain.stop.diverged() || pulsed.stop.diverged();
        let has_jumps = !d.reference.jumps(e.sim.duration).is_empty();
        let ground_truth = !diverged
            && meets_ground_truth(&m, sat, &ck.ground_truth, ck.saturation_max, has_jumps);
        let tracking_truth = !diverged && meets_tracking(&m, &ck.ground_truth, has_jumps);
        let judged = judged_modules(self.controller);
        let decay_undecided = [dec[0].undecided(), dec[1].undecided(), dec[2].undecided()];
        let undecided_reason = crate::sim::MODULES
            .iter()
            .zip(&dec)
            .zip(judged)
            .filter(|(_, j)| *j)
            .filter_map(|((name, d), _)| d.reason().map(|r| format!("{name}: {r}")))
            .reduce(|a, b| format!("{a}; {b}"));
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
            theorem1: theorem1_verdict(diverged, saturation_pass, decay_pass, judged),
            ground_truth,
            tracking_truth,
            decay_undecided,
            undecided_reason,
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

#[cfg(test)]
mod tests {
    //! Each component of the decisive verdict and of the ground truth, just on either side of
    //! its bound: removing or loosening any one of them fails a test here.
    use super::*;
    use crate::sim::{Sample, StopReason};

    /// Metrics that meet every default bound with a margin (harmonic and rectangle alike).
    fn good() -> Metrics {
        Metrics {
            reference: "harmonic".into(),
            t_start_s: 2.0,
            tip_rms_error_m: Some(0.5e-3),
            tip_max_error_m: Some(1e-3),
            tip_rms_error_settled_m: None,
            residual_vibration_m: Some(1e-4),
            residual_band_hz: [7.0, 45.0],
            settling_time_s: Some(0.3),
            overshoot_fraction: Some(0.01),
            jumps_evaluated: 0,
            jumps_unsettled: 0,
            jumps: Vec::new(),
            peak_command_n: Some(100.0),
            saturated_fraction: Some(0.0),
            saturated_fraction_after_start: Some(0.0),
            chatter_hz: None,
            chatter_amplitude_n: None,
            chatter_rms_n: None,
            stop: "horizon".into(),
            diverged_at_s: None,
        }
    }

    const SAT_MAX: f64 = 0.01;
    /// Just beyond a bound (relative).
    const OUT: f64 = 1.0 + 1e-9;
    /// Just inside.
    const IN: f64 = 1.0 - 1e-9;

    fn gt(m: &Metrics, sat: f64, jumps: bool) -> bool {
        meets_ground_truth(m, sat, &GroundTruth::default(), SAT_MAX, jumps)
    }

    #[test]
    fn ground_truth_holds_with_margin_on_both_references() {
        assert!(gt(&good(), 0.0, false));
        assert!(gt(&good(), 0.0, true));
    }

    #[test]
    fn ground_truth_harmonic_tip_rms_bound() {
        let b = GroundTruth::default().harmonic_rms_max_m;
        let mut m = good();
        m.tip_rms_error_m = Some(b * IN);
        assert!(gt(&m, 0.0, false));
        m.tip_rms_error_m = Some(b);
        assert!(gt(&m, 0.0, false), "the bound itself is met");
        m.tip_rms_error_m = Some(b * OUT);
        assert!(!gt(&m, 0.0, false), "tip RMS just above its bound");
        m.tip_rms_error_m = Some(10.0 * b);
        assert!(!gt(&m, 0.0, false));
        m.tip_rms_error_m = None;
        assert!(!gt(&m, 0.0, false), "a missing tip RMS fails");
        // the rectangle is not judged on the tip RMS (it includes every jump)
        m.tip_rms_error_m = Some(10.0 * b);
        assert!(gt(&m, 0.0, true));
    }

    #[test]
    fn ground_truth_residual_bound_on_both_references() {
        let b = GroundTruth::default().residual_max_m;
        for jumps in [false, true] {
            let mut m = good();
            m.residual_vibration_m = Some(b * IN);
            assert!(gt(&m, 0.0, jumps));
            m.residual_vibration_m = Some(b * OUT);
            assert!(!gt(&m, 0.0, jumps), "residual just above, jumps {jumps}");
            m.residual_vibration_m = None;
            assert!(!gt(&m, 0.0, jumps), "missing residual, jumps {jumps}");
        }
    }

    #[test]
    fn ground_truth_settling_bound_with_jumps() {
        let b = GroundTruth::default().settle_max_s;
        let mut m = good();
        m.settling_time_s = Some(b * IN);
        assert!(gt(&m, 0.0, true));
        m.settling_time_s = Some(b * OUT);
        assert!(!gt(&m, 0.0, true), "settling just above its bound");
        m.settling_time_s = None;
        assert!(!gt(&m, 0.0, true), "a jump that never settled fails");
        // the harmonic has no settling
        assert!(gt(&m, 0.0, false));
    }

    #[test]
    fn ground_truth_overshoot_bound_with_jumps() {
        let b = GroundTruth::default().overshoot_max;
        let mut m = good();
        m.overshoot_fraction = Some(b * IN);
        assert!(gt(&m, 0.0, true));
        m.overshoot_fraction = Some(b * OUT);
        assert!(!gt(&m, 0.0, true), "overshoot just above its bound");
        m.overshoot_fraction = None;
        assert!(!gt(&m, 0.0, true));
        assert!(gt(&m, 0.0, false));
    }

    #[test]
    fn ground_truth_saturated_fraction_bound() {
        for jumps in [false, true] {
            assert!(gt(&good(), SAT_MAX, jumps), "at the bound");
            assert!(gt(&good(), SAT_MAX * IN, jumps));
            assert!(
                !gt(&good(), SAT_MAX * OUT, jumps),
                "just above, jumps {jumps}"
            );
            assert!(!gt(&good(), 0.5, jumps));
        }
        // the bound given is the one used (not a constant)
        let m = good();
        assert!(meets_ground_truth(
            &m,
            0.05,
            &GroundTruth::default(),
            0.1,
            false
        ));
        assert!(!meets_ground_truth(
            &m,
            0.05,
            &GroundTruth::default(),
            0.01,
            false
        ));
    }

    #[test]
    fn ground_truth_fails_a_diverged_run() {
        for jumps in [false, true] {
            let mut m = good();
            m.stop = "diverged".into();
            assert!(!gt(&m, 0.0, jumps));
        }
    }

    #[test]
    fn ground_truth_uses_the_bounds_given() {
        let tight = GroundTruth {
            harmonic_rms_max_m: 0.4e-3,
            settle_max_s: 0.2,
            overshoot_max: 0.005,
            residual_max_m: 0.5e-4,
        };
        let m = good();
        assert!(!meets_ground_truth(&m, 0.0, &tight, SAT_MAX, false));
        assert!(!meets_ground_truth(&m, 0.0, &tight, SAT_MAX, true));
        for (k, loose) in [
            GroundTruth {
                harmonic_rms_max_m: 1.0,
                ..tight.clone()
            },
            GroundTruth {
                residual_max_m: 1.0,
                ..tight.clone()
            },
        ]
        .iter()
        .enumerate()
        {
            // loosening one bound alone is not enough
            assert!(!meets_ground_truth(&m, 0.0, loose, SAT_MAX, false), "{k}");
        }
        let harm = GroundTruth {
            harmonic_rms_max_m: 1.0,
            residual_max_m: 1.0,
            ..tight.clone()
        };
        assert!(meets_ground_truth(&m, 0.0, &harm, SAT_MAX, false));
        assert!(!meets_ground_truth(&m, 0.0, &harm, SAT_MAX, true));
        let rect = GroundTruth {
            settle_max_s: 1.0,
            overshoot_max: 1.0,
            residual_max_m: 1.0,
            ..tight
        };
        assert!(meets_ground_truth(&m, 0.0, &rect, SAT_MAX, true));
    }

    #[test]
    fn saturation_check_3c_at_its_threshold() {
        assert!(saturation_ok(0.0, SAT_MAX));
        assert!(saturation_ok(SAT_MAX, SAT_MAX), "at the threshold passes");
        assert!(saturation_ok(SAT_MAX * IN, SAT_MAX));
        assert!(!saturation_ok(SAT_MAX * OUT, SAT_MAX), "just above fails");
        // 10x the threshold would pass these
        assert!(!saturation_ok(2.0 * SAT_MAX, SAT_MAX));
        assert!(!saturation_ok(1.0, SAT_MAX));
        assert!(!saturation_ok(f64::NAN, SAT_MAX), "NaN is not a pass");
    }

    #[test]
    fn decisive_verdict_components() {
        let all = [true; 3];
        assert!(theorem1_verdict(false, true, all, all));
        assert!(!theorem1_verdict(true, true, all, all), "divergence fails");
        assert!(!theorem1_verdict(false, false, all, all), "3c fails");
        for m in 0..3 {
            let mut d = all;
            d[m] = false;
            assert!(
                !theorem1_verdict(false, true, d, all),
                "module {m} not decayed"
            );
            // a module not judged does not count
            let mut j = all;
            j[m] = false;
            assert!(theorem1_verdict(false, true, d, j), "module {m} unjudged");
        }
        let base = judged_modules(ControllerKind::Pd);
        assert!(theorem1_verdict(false, true, [true, true, false], base));
        assert!(!theorem1_verdict(false, true, [true, false, true], base));
        assert!(!theorem1_verdict(false, true, [false, true, true], base));
        assert_eq!(judged_modules(ControllerKind::Mmi), all);
    }

    fn trace(u_raw: &[f64], t_s: f64) -> Trace {
        Trace {
            sample_period: t_s,
            samples: u_raw
                .iter()
                .enumerate()
                .map(|(k, &u)| Sample {
                    t: k as f64 * t_s,
                    u_raw: u,
                    ..Sample::default()
                })
                .collect(),
            stations: Vec::new(),
            stations_w: Vec::new(),
            stop: StopReason::Horizon,
        }
    }

    #[test]
    fn decay_ratios_survive_json_with_infinity() {
        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct R {
            #[serde(with = "non_finite")]
            v: [f64; 3],
        }
        let r = R {
            v: [0.05, f64::INFINITY, f64::NEG_INFINITY],
        };
        let s = serde_json::to_string(&r).unwrap();
        assert_eq!(s, r#"{"v":[0.05,"inf","-inf"]}"#);
        assert_eq!(serde_json::from_str::<R>(&s).unwrap(), r);
        let n: R = serde_json::from_str(r#"{"v":[1,"nan",2]}"#).unwrap();
        assert!(n.v[1].is_nan() && n.v[2] == 2.0);
        assert!(serde_json::from_str::<R>(r#"{"v":[1,"big",2]}"#).is_err());
        assert!(serde_json::from_str::<R>(r#"{"v":[1,null,2]}"#).is_err());
    }

    #[test]
    fn saturated_fraction_counts_after_startup_at_or_beyond_the_bound() {
        // 10 samples at 0.1 s; start-up 0.25 s leaves samples 3..10 (7 of them)
        let u = [5.0, 5.0, 5.0, 1.0, -2.0, 2.0, 2.5, 0.0, -3.0, 1.9];
        let tr = trace(&u, 0.1);
        let f = saturated_fraction(&tr, 2.0, 0.25);
        // at or beyond 2: -2, 2, 2.5, -3 = 4 of 7
        assert!((f - 4.0 / 7.0).abs() < 1e-12, "{f}");
        // the start-up samples saturate but are not counted
        assert_eq!(
            saturated_fraction(&trace(&[9.0, 9.0, 0.0, 0.0], 0.1), 1.0, 0.15),
            0.0
        );
        assert_eq!(saturated_fraction(&trace(&[0.0; 4], 0.1), 1.0, 0.0), 0.0);
        assert_eq!(saturated_fraction(&trace(&[1.0; 4], 0.1), 1.0, 0.0), 1.0);
        // nothing after the start-up
        assert_eq!(saturated_fraction(&trace(&[9.0; 4], 0.1), 1.0, 5.0), 0.0);
    }
}
