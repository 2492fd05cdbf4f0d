//! Validation of the Theorem 1 criteria before MMI is judged (SPEC 3d): known-answer systems
//! (damped and unstable linear oscillators, Van der Pol limit cycles) simulated as small ODEs
//! into [`Trace`]s, plain and with small velocity kicks, and judged by the paper's pooled
//! criteria (3a) and the incremental decay test (3b); the MMI loop with exponents 0.6 as the
//! known-failing closed loop; and the confusion of each per-run verdict against the Monte Carlo
//! ground truth on a set of draws mixing passing and failing sources.
use crate::config::{CheckOptions, Experiment};
use crate::config::{ControllerKind, PlantKind};
use crate::controller::Reference;
use crate::io::FsContext as _;
use crate::montecarlo::incremental::{decay, pulse_schedule};
use crate::montecarlo::runner::{Batch, RunRecord};
use crate::montecarlo::{McError, McResult};
use crate::sim::run::RunContext;
use crate::sim::{Pulse, Sample, StopReason, Trace};
use crate::stability::theorem1::{self, ModuleAccum, ModuleCriteria, ModuleLimits, Pooled};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// A second-order system `x'' = a(x, x') + u(t)` with a known stability answer.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum KnownSystem {
    /// `x'' + 2 zeta omega x' + omega^2 x = 0`: asymptotically stable for `zeta > 0`,
    /// unstable for `zeta < 0`.
    Oscillator {
        /// Damping ratio.
        zeta: f64,
        /// Natural frequency, rad/s.
        omega: f64,
    },
    /// `x'' - mu (1 - x^2) x' + x = 0`: an attracting limit cycle (not incrementally stable:
    /// a phase offset persists).
    VanDerPol {
        /// Nonlinearity.
        mu: f64,
    },
}

impl KnownSystem {
    fn accel(&self, x: f64, v: f64) -> f64 {
        match *self {
            KnownSystem::Oscillator { zeta, omega } => -2.0 * zeta * omega * v - omega * omega * x,
            KnownSystem::VanDerPol { mu } => mu * (1.0 - x * x) * v - x,
        }
    }

    /// The known answer: is the system incrementally (and Lyapunov) stable?
    pub fn expected_stable(&self) -> bool {
        matches!(*self, KnownSystem::Oscillator { zeta, .. } if zeta > 0.0)
    }

    /// A short label for tables.
    pub fn label(&self) -> String {
        match *self {
            KnownSystem::Oscillator { zeta, omega } => {
                format!("oscillator zeta={zeta} omega={omega:.3}")
            }
            KnownSystem::VanDerPol { mu } => format!("Van der Pol mu={mu}"),
        }
    }

    /// Characteristic frequency, rad/s (sets the sample period).
    fn omega(&self) -> f64 {
        match *self {
            KnownSystem::Oscillator { omega, .. } => omega,
            KnownSystem::VanDerPol { .. } => 1.0,
        }
    }

    /// Typical amplitude of the state (scales the initial conditions and the kicks).
    fn amplitude(&self) -> f64 {
        match self {
            KnownSystem::Oscillator { .. } => 1.0,
            KnownSystem::VanDerPol { .. } => 2.0,
        }
    }

    /// The time constant of the slowest difference mode, s (the decay window must span several
    /// of them). A limit cycle has no decaying phase mode, so its period stands in.
    pub fn slowest_time_constant(&self) -> f64 {
        match *self {
            KnownSystem::Oscillator { zeta, omega } => {
                let z = zeta.abs();
                if z < 1.0 {
                    1.0 / (z * omega)
                } else {
                    1.0 / (omega * (z - (z * z - 1.0).sqrt()))
                }
            }
            KnownSystem::VanDerPol { mu } => {
                // the limit cycle's period: 2 pi for small mu, (3 - 2 ln 2) mu for large mu
                (2.0 * std::f64::consts::PI).max((3.0 - 2.0 * 2f64.ln()) * mu)
            }
        }
    }
}

/// Simulation settings of a known case.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KnownCase {
    /// The system.
    pub system: KnownSystem,
    /// Runs (random initial conditions).
    pub runs: usize,
    /// Seed of the initial conditions and the pulse schedules.
    pub seed: u64,
    /// Sample period, s.
    pub sample_period: f64,
    /// RK4 steps per sample.
    pub substeps: usize,
    /// The pulses start after this time, s.
    pub pulse_start: f64,
    /// Pulses per run (one per slot).
    pub pulse_count: usize,
    /// Length of each pulse slot, s.
    pub slot: f64,
    /// Velocity change of each kick (the pulse's impulse for a unit mass).
    pub kick: f64,
    /// Decay threshold of 3b.
    pub decay_threshold: f64,
}

impl KnownCase {
    /// The default settings for a system: 100 samples per period, the decay window per pulse
    /// `slots_tau` slowest time constants, kicks of 1e-3 of the typical velocity (the linear
    /// range, as SPEC 3b's pulses are).
    pub fn new(system: KnownSystem, slots_tau: f64, runs: usize, seed: u64) -> Self {
        let period = 2.0 * std::f64::consts::PI / system.omega();
        let tau = system.slowest_time_constant();
        Self {
            system,
            runs,
            seed,
            sample_period: period / 100.0,
            substeps: 10,
            // a limit cycle needs time to be reached before it is kicked
            pulse_start: match system {
                KnownSystem::VanDerPol { .. } => 4.0 * tau,
                KnownSystem::Oscillator { .. } => period,
            },
            pulse_count: 3,
            slot: slots_tau * tau,
            kick: 1e-3 * system.amplitude() * system.omega(),
            decay_threshold: 0.1,
        }
    }

    /// The run's duration, s.
    pub fn duration(&self) -> f64 {
        self.pulse_start + self.pulse_count as f64 * self.slot
    }

    fn check_options(&self) -> CheckOptions {
        CheckOptions {
            pulse_count: self.pulse_count,
            pulse_duration: self.sample_period,
            pulse_impulse: self.kick,
            pulse_start: self.pulse_start,
            decay_threshold: self.decay_threshold,
            ..CheckOptions::default()
        }
    }
}

/// Simulate `system` from `(x0, v0)`: the state fills the error and rate of every module
/// (references left at zero), so each module's `(e, e')` is the system's `(x, x')`.
pub fn simulate_known(
    system: &KnownSystem,
    initial: (f64, f64),
    sample_period: f64,
    substeps: usize,
    n_samples: usize,
    pulses: &[Pulse],
) -> Trace {
    let h = sample_period / substeps as f64;
    let force = |t: f64| -> f64 {
        pulses
            .iter()
            .filter(|p| t >= p.t && t < p.t + p.duration)
            .map(|p| p.force)
            .sum()
    };
    let (mut x, mut v) = initial;
    let mut samples = Vec::with_capacity(n_samples);
    let mut stop = StopReason::Horizon;
    for k in 0..n_samples {
        let t = k as f64 * sample_period;
        if !(x.is_finite() && v.is_finite()) {
            stop = StopReason::Diverged {
                t,
                state: [x, v, x, v, x, v],
            };
            break;
        }
        let a = system.accel(x, v) + force(t);
        samples.push(Sample {
            t,
            y: x,
            yd: v,
            x,
            xd: v,
            f: x,
            fd: v,
            w: 0.0,
            u: a,
            u_raw: a,
            ..Sample::default()
        });
        for j in 0..substeps {
            let t0 = t + j as f64 * h;
            // the kick is held over the substep (evaluated at its midpoint) so that RK4 does not
            // straddle its edges
            let u = force(t0 + 0.5 * h);
            let f = |x: f64, v: f64| (v, system.accel(x, v) + u);
            let (k1x, k1v) = f(x, v);
            let (k2x, k2v) = f(x + 0.5 * h * k1x, v + 0.5 * h * k1v);
            let (k3x, k3v) = f(x + 0.5 * h * k2x, v + 0.5 * h * k2v);
            let (k4x, k4v) = f(x + h * k3x, v + h * k3v);
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
    }
    Trace {
        sample_period,
        samples,
        stations: Vec::new(),
        stations_w: Vec::new(),
        stop,
    }
}

/// The verdicts of one validation case.
#[derive(Clone, Debug, Serialize)]
pub struct CaseVerdict {
    /// What was run.
    pub label: String,
    /// The known answer (true: stable).
    pub expected: bool,
    /// Runs.
    pub runs: usize,
    /// The paper's pooled criteria (3a), per module (output, base, actuator).
    pub paper: Vec<ModuleCriteria>,
    /// All modules pass the pooled 3a criteria.
    pub paper_pass: bool,
    /// Largest decay ratio over runs, transients and modules (3b).
    pub decay_ratio_max: f64,
    /// Share of runs whose every transient decayed below the threshold.
    pub decay_pass_fraction: f64,
    /// Every run passes the decay test.
    pub decay_pass: bool,
    /// Largest saturated fraction over runs (3c; the MMI loop only).
    pub saturated_fraction_max: Option<f64>,
    /// Share of runs passing the decisive verdict (3b with 3c, no divergence).
    pub theorem1_pass_fraction: f64,
    /// Share of runs meeting the Monte Carlo ground truth (the MMI loop only).
    pub ground_truth_fraction: Option<f64>,
}

impl CaseVerdict {
    /// Does every criterion give the known answer? (3a pooled, 3b for every run.)
    pub fn agrees(&self) -> (bool, bool) {
        if self.expected {
            (self.paper_pass, self.decay_pass)
        } else {
            (!self.paper_pass, self.theorem1_pass_fraction == 0.0)
        }
    }
}

fn limits_of(traces: &[&Trace], from: f64) -> [ModuleLimits; 3] {
    std::array::from_fn(|m| {
        let (mut es, mut rs) = (Vec::new(), Vec::new());
        for tr in traces {
            for s in tr.samples.iter().filter(|s| s.t >= from) {
                let (e, r) = s.module_errors()[m];
                if e.is_finite() && r.is_finite() {
                    es.push(e);
                    rs.push(r);
                }
            }
        }
        ModuleLimits::robust(&es, &rs, theorem1::CUT)
    })
}

/// Run a known case: `runs` random initial conditions (uniform in the square of the system's
/// amplitude and velocity scale), each plain and kicked; 3a on the pooled plain samples, 3b per
/// run.
pub fn run_known_case(case: &KnownCase) -> McResult<CaseVerdict> {
    let sys = case.system;
    let n = (case.duration() / case.sample_period).round() as usize;
    let ck = case.check_options();
    let results: Vec<(Trace, [f64; 3], bool)> = (0..case.runs)
        .into_par_iter()
        .with_max_len(1)
        .map(|i| {
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(
                case.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ i as u64,
            );
            let a = sys.amplitude();
            let x0 = a * (2.0 * rng.random::<f64>() - 1.0);
            let v0 = a * sys.omega() * (2.0 * rng.random::<f64>() - 1.0);
            let pulses = pulse_schedule(&ck, case.duration(), &mut rng);
            let plain = simulate_known(&sys, (x0, v0), case.sample_period, case.substeps, n, &[]);
            let kicked = simulate_known(
                &sys,
                (x0, v0),
                case.sample_period,
                case.substeps,
                n,
                &pulses,
            );
            let d = decay(&plain, &kicked, &pulses, case.decay_threshold);
            let pass = d.iter().all(|m| m.pass) && !plain.stop.diverged();
            (
                plain,
                [d[0].max_ratio, d[1].max_ratio, d[2].max_ratio],
                pass,
            )
        })
        .collect();
    let traces: Vec<&Trace> = results.iter().map(|r| &r.0).collect();
    let limits = limits_of(&traces, 0.0);
    let mut paper = Vec::with_capacity(3);
    for (m, &l) in limits.iter().enumerate() {
        let mut acc = ModuleAccum::new(l)?;
        for tr in &traces {
            for s in &tr.samples {
                let (e, r) = s.module_errors()[m];
                acc.add(e, r)?;
            }
        }
        paper.push(theorem1::criteria(&acc, 0.95)?);
    }
    let decay_ratio_max = results
        .iter()
        .flat_map(|r| r.1)
        .fold(0.0, |a: f64, b| a.max(b));
    let pass_fraction = results.iter().filter(|r| r.2).count() as f64 / case.runs.max(1) as f64;
    Ok(CaseVerdict {
        label: sys.label(),
        expected: sys.expected_stable(),
        runs: case.runs,
        paper_pass: paper.iter().all(|c| c.pass),
        paper,
        decay_ratio_max,
        decay_pass_fraction: pass_fraction,
        decay_pass: pass_fraction == 1.0,
        saturated_fraction_max: None,
        theorem1_pass_fraction: pass_fraction,
        ground_truth_fraction: None,
    })
}

/// Edit an experiment's text: every uniform `pct = 10` becomes `pct = {pct}`.
pub fn with_uncertainty_pct(text: &str, pct: f64) -> String {
    text.replace("pct = 10 ", &format!("pct = {pct} "))
        .replace("pct = 10}", &format!("pct = {pct}}}"))
}

/// Edit an experiment's text: the exponents `gam` and `nu` of every G become `exponent`.
pub fn with_exponents(text: &str, exponent: f64) -> String {
    text.replace("gam = 1.0", &format!("gam = {exponent}"))
        .replace("nu = 1.0", &format!("nu = {exponent}"))
}

/// One source of Monte Carlo draws in the mixed validation set.
#[derive(Clone, Debug)]
pub struct Source {
    /// Label for tables.
    pub label: String,
    /// The run context (experiment, FE model).
    pub ctx: RunContext,
}

/// The four sources of SPEC 3d's mixed set, from the experiment files in `dir`: paper.toml as
/// is, paper.toml with +/-30 %, prototype.toml, paper.toml with exponents 0.6.
pub fn mixed_sources(dir: &Path) -> McResult<Vec<Source>> {
    let paper_path = dir.join("paper.toml");
    let proto_path = dir.join("prototype.toml");
    let paper = std::fs::read_to_string(&paper_path)
        .fs_context(|| format!("reading {}", paper_path.display()))?;
    let proto = std::fs::read_to_string(&proto_path)
        .fs_context(|| format!("reading {}", proto_path.display()))?;
    let wide = with_uncertainty_pct(&paper, 30.0);
    if wide == paper {
        return Err(McError::Failed(
            "paper.toml has no `pct = 10` to widen".into(),
        ));
    }
    let exp06 = with_exponents(&paper, 0.6);
    if exp06 == paper {
        return Err(McError::Failed(
            "paper.toml has no `gam = 1.0` to edit".into(),
        ));
    }
    [
        ("paper +/-10 %", paper, &paper_path),
        ("paper +/-30 %", wide, &paper_path),
        ("prototype", proto, &proto_path),
        ("exponents 0.6", exp06, &paper_path),
    ]
    .into_iter()
    .map(|(label, text, path)| source_from(label, &text, path))
    .collect()
}

/// A source from experiment text (`path` names it in errors).
pub fn source_from(label: &str, text: &str, path: &Path) -> McResult<Source> {
    let exp = Experiment::from_str(text, path)?;
    Ok(Source {
        label: label.into(),
        ctx: RunContext::new(&exp, false)?,
    })
}

/// `runs` Monte Carlo runs of a source (harmonic reference), in index order.
pub fn run_source(
    src: &Source,
    plant: PlantKind,
    runs: usize,
) -> McResult<(Vec<RunRecord>, Vec<Trace>)> {
    let reference = src
        .ctx
        .exp
        .reference(crate::config::ReferenceKind::Harmonic)?;
    let batch = Batch::new(&src.ctx, plant, ControllerKind::Mmi, reference, runs);
    let out: Vec<_> = (0..runs)
        .into_par_iter()
        .with_max_len(1)
        .map(|i| batch.run(i).map(|o| (o.record, o.plain)))
        .collect::<McResult<_>>()?;
    Ok(out.into_iter().unzip())
}

/// The MMI loop as a validation case: 3a pooled over the runs' plain traces (the experiment's
/// window), 3b and 3c per run.
pub fn mmi_case(src: &Source, plant: PlantKind, runs: usize) -> McResult<CaseVerdict> {
    let (records, traces) = run_source(src, plant, runs)?;
    case_from_runs(src, plant, &records, &traces)
}

/// [`mmi_case`] on runs already made by [`run_source`].
pub fn case_from_runs(
    src: &Source,
    plant: PlantKind,
    records: &[RunRecord],
    traces: &[Trace],
) -> McResult<CaseVerdict> {
    let e = &src.ctx.exp;
    let ck = &e.check;
    let reference: Reference = e.reference(crate::config::ReferenceKind::Harmonic)?;
    let refs: Vec<&Trace> = traces.iter().collect();
    let limits = theorem1::pilot_limits(
        &refs,
        ck.window,
        &reference,
        ck.ground_truth.settle_max_s,
        e.metrics.t_start,
        theorem1::CUT,
    );
    let mut pooled = Pooled::new(limits)?;
    for tr in traces {
        pooled.add_trace(
            tr,
            ck.window,
            &reference,
            ck.ground_truth.settle_max_s,
            e.metrics.t_start,
        )?;
    }
    let paper = pooled
        .modules
        .iter()
        .map(|a| theorem1::criteria(a, 0.95))
        .collect::<Result<Vec<_>, _>>()?;
    let n = records.len().max(1) as f64;
    let gt = records.iter().filter(|r| r.ground_truth).count() as f64 / n;
    let decay_ratio_max = records
        .iter()
        .flat_map(|r| r.decay_ratio_max)
        .fold(0.0, |a: f64, b| a.max(b));
    let decay_pass_fraction = records
        .iter()
        .filter(|r| r.decay_pass.iter().all(|&p| p))
        .count() as f64
        / n;
    Ok(CaseVerdict {
        label: format!("MMI {} ({plant:?} plant)", src.label),
        // the known answer of a loop is its draws' ground truth
        expected: gt == 1.0,
        runs: records.len(),
        paper_pass: paper.iter().all(|c| c.pass),
        paper,
        decay_ratio_max,
        decay_pass_fraction,
        decay_pass: decay_pass_fraction == 1.0,
        saturated_fraction_max: Some(
            records
                .iter()
                .map(|r| r.saturated_fraction)
                .fold(0.0, f64::max),
        ),
        theorem1_pass_fraction: records.iter().filter(|r| r.theorem1).count() as f64 / n,
        ground_truth_fraction: Some(gt),
    })
}

/// The numbers behind [`theorem1::run_criteria`] for one run, per module: `S_e`, `S_de` and the
/// share of classified samples that are stable (the per-run stand-in for the area test), so a
/// disagreement with the ground truth can be read off.
pub fn run_ratios(src: &Source, tr: &Trace, reference: &Reference) -> [[f64; 3]; 3] {
    let e = &src.ctx.exp;
    let ck = &e.check;
    std::array::from_fn(|m| {
        let (mut es, mut eu, mut rs, mut ru) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for k in 0..tr.samples.len() {
            if !theorem1::in_window(
                tr,
                k,
                ck.window,
                reference,
                ck.ground_truth.settle_max_s,
                e.metrics.t_start,
            ) {
                continue;
            }
            let (x, r) = tr.samples[k].module_errors()[m];
            if x * r < 0.0 {
                es.push(x.abs());
                rs.push(r.abs());
            } else if x * r > 0.0 {
                eu.push(x.abs());
                ru.push(r.abs());
            }
        }
        let q90 = |v: &mut Vec<f64>| -> f64 {
            if v.is_empty() {
                return f64::NAN;
            }
            let k = ((v.len() as f64 * 0.9) as usize).min(v.len() - 1);
            *v.select_nth_unstable_by(k, f64::total_cmp).1
        };
        let stable_share = es.len() as f64 / (es.len() + eu.len()).max(1) as f64;
        [
            q90(&mut es) / q90(&mut eu),
            q90(&mut rs) / q90(&mut ru),
            stable_share,
        ]
    })
}

/// A 2x2 table of a per-run verdict against the ground truth.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Confusion {
    /// Meets the ground truth, verdict passes.
    pub true_pass: usize,
    /// Meets the ground truth, verdict fails.
    pub true_fail: usize,
    /// Misses the ground truth, verdict passes.
    pub false_pass: usize,
    /// Misses the ground truth, verdict fails.
    pub false_fail: usize,
}

impl Confusion {
    /// Tabulate `verdict` against `ground_truth` over `records`.
    pub fn of<'a>(
        records: impl IntoIterator<Item = &'a RunRecord>,
        verdict: impl Fn(&RunRecord) -> bool,
    ) -> Self {
        let mut c = Self::default();
        for r in records {
            match (r.ground_truth, verdict(r)) {
                (true, true) => c.true_pass += 1,
                (true, false) => c.true_fail += 1,
                (false, true) => c.false_pass += 1,
                (false, false) => c.false_fail += 1,
            }
        }
        c
    }

    /// Share of the draws meeting the ground truth that the verdict passes (NaN if none).
    pub fn pass_rate_on_good(&self) -> f64 {
        self.true_pass as f64 / (self.true_pass + self.true_fail) as f64
    }

    /// Share of the draws missing the ground truth that the verdict fails (NaN if none).
    pub fn fail_rate_on_bad(&self) -> f64 {
        self.false_fail as f64 / (self.false_pass + self.false_fail) as f64
    }
}

/// Markdown rows for a case table: case, expected, 3a ratios per module, 3a verdict, 3b max
/// ratio and pass share, 3c saturation.
pub fn case_rows(cases: &[CaseVerdict]) -> String {
    let mut s = String::from(
        "| case | known | module | S_e | S_de | area II+IV / I+III | r_cross | 3a | 3b max decay | 3b pass | sat max | Theorem 1 pass |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for c in cases {
        for (m, p) in c.paper.iter().enumerate() {
            s.push_str(&format!(
                "| {} | {} | {} | {:.3} | {:.3} | {:.3e} / {:.3e} | {:.3e} | {} | {:.3e} | {:.2} | {} | {:.2} |\n",
                c.label,
                match c.ground_truth_fraction {
                    Some(g) => format!("ground truth {g:.2}"),
                    None if c.expected => "stable".into(),
                    None => "unstable".into(),
                },
                theorem1::names()[m],
                p.spread_ratio_e,
                p.spread_ratio_rate,
                p.area_stable,
                p.area_unstable,
                p.r_cross,
                if p.pass { "pass" } else { "fail" },
                c.decay_ratio_max,
                c.decay_pass_fraction,
                c.saturated_fraction_max
                    .map_or("-".to_string(), |v| format!("{v:.3}")),
                c.theorem1_pass_fraction,
            ));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    // The check of a known case runs the case's own pulses: its count (here not the default
    // 3), each one sample period long with the case's kick as impulse, one early in each slot
    // of the case's length, and the case's decay threshold.
    #[test]
    fn check_options_carry_the_case_pulses() {
        let mut case = KnownCase::new(
            KnownSystem::Oscillator {
                zeta: 0.2,
                omega: 2.0,
            },
            4.0,
            1,
            7,
        );
        case.pulse_count = 5;
        case.decay_threshold = 0.07;
        let ck = case.check_options();
        assert_ne!(case.sample_period, CheckOptions::default().pulse_duration);
        assert_eq!(ck.decay_threshold, 0.07);
        let pulses = pulse_schedule(
            &ck,
            case.duration(),
            &mut rand_pcg::Pcg64Mcg::seed_from_u64(1),
        );
        assert_eq!(pulses.len(), 5);
        for (j, p) in pulses.iter().enumerate() {
            assert_eq!(p.duration, case.sample_period);
            assert!((p.force.abs() * p.duration - case.kick).abs() <= 1e-12 * case.kick);
            let start = case.pulse_start + j as f64 * case.slot;
            assert!(
                p.t >= start - 1e-9 && p.t <= start + 0.2 * case.slot + 1e-9,
                "pulse {j} at {} outside the start of slot [{start}, ...)",
                p.t
            );
        }
    }
}
