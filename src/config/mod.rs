//! Experiment files: TOML read with serde into raw types ([`RawExperiment`], unknown fields
//! rejected), then validated once into an [`Experiment`], the only type the rest of the
//! workbench runs. A rejection names the file, the field, the value and the reason.
mod kinds;
pub mod sensitivity;
pub mod sweep_spec;
pub mod uncertainty;
pub use kinds::{ControllerKind, PlantKind, ReferenceKind};
mod validate;

use crate::controller::mmi::MmiParams;
use crate::controller::pd::PdParams;
use crate::controller::Reference;
use crate::plant::fe::FeOptions;
use crate::plant::{InitialConditions, PhysicalParams};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use uncertainty::{RawUncertainty, Uncertainty};

/// Errors reading or validating an experiment file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {cause}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The cause (in the message, so not also a `source`: the printed chain would repeat it).
        cause: std::io::Error,
    },
    /// The file is not valid TOML or does not have the expected shape.
    #[error("{file}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// What went wrong.
        message: String,
    },
    /// A field has a value outside its valid range.
    #[error("{file}: field `{field}` = {value}: {reason}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted path of the field.
        field: String,
        /// The offending value, as written.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// A specification given on the command line or written in a section (`--param`
    /// `PATH=START:STOP:N`, a dotted path into the experiment) that does not parse or does not
    /// name a field; the message names the flag or path and why.
    #[error("{0}")]
    Spec(String),
}

impl crate::error::ExitStatus for ConfigError {
    /// Always: the experiment file or a specification given on the command line is at fault.
    fn is_user_input(&self) -> bool {
        true
    }
}

/// Simulation settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimOptions {
    /// Controller sample period `T`, s.
    pub sample_period: f64,
    /// Plant substeps per sample (`dt = T / substeps`).
    pub substeps: usize,
    /// Substeps of the rigid plant's RK4, when different (its stiffest dynamics, the actuator
    /// at 157 rad/s, are slow next to the FE beam's: 2 substeps are converged to 1e-8).
    #[serde(default)]
    pub rigid_substeps: Option<usize>,
    /// Run length, s.
    pub duration: f64,
    /// Initial conditions.
    #[serde(default)]
    pub initial: InitialConditions,
    /// A state beyond these bounds counts as divergence: |x|, |w| in m.
    #[serde(default = "default_divergence_bound")]
    pub divergence_bound_m: f64,
}

fn default_divergence_bound() -> f64 {
    50.0
}

/// Reference trajectory settings (SPEC section 6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    /// Amplitude `W0`, m.
    pub amplitude: f64,
    /// Angular frequency `omega`, rad/s.
    pub omega: f64,
    /// Optional CSV file (columns `t,y`, header row) for `--reference file`; relative paths are
    /// taken from the experiment file's folder.
    #[serde(default)]
    pub file: Option<String>,
}

/// Which tip deflection the controller is fed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TipSource {
    /// The true tip deflection (a displacement sensor).
    #[default]
    True,
    /// The strain-gauge estimate (P21).
    Gauges,
}

/// Per-signal sensor imperfection (standard deviation of white noise, quantization step).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SignalSensor {
    /// Cart position / velocity, tip deflection / rate, force / rate.
    #[serde(default)]
    pub x: f64,
    /// Cart velocity.
    #[serde(default)]
    pub xd: f64,
    /// Tip deflection.
    #[serde(default)]
    pub w: f64,
    /// Tip deflection rate.
    #[serde(default)]
    pub wd: f64,
    /// Force.
    #[serde(default)]
    pub f: f64,
    /// Force rate.
    #[serde(default)]
    pub fd: f64,
}

/// Sensor options.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SensorOptions {
    /// Tip deflection source.
    #[serde(default)]
    pub tip: TipSource,
    /// Noise standard deviations (SI units of each signal).
    #[serde(default)]
    pub noise: SignalSensor,
    /// Quantization steps (0 = none).
    #[serde(default)]
    pub quantization: SignalSensor,
}

/// Controller parameter sets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// The MMI controller (P18).
    pub mmi: MmiParams,
    /// The PD baseline.
    pub pd: PdParams,
    /// The input shapers' mode (ZV and ZVD, followed by the PD loop).
    #[serde(default)]
    pub shaper: crate::controller::shaper::ShaperParams,
    /// ZV's own PD gains and shaped mode (as `mmi tune --controller zv` writes them), in place
    /// of `pd` and `shaper` for ZV.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zv: Option<crate::controller::shaper::ShapedParams>,
    /// ZVD's own PD gains and shaped mode, in place of `pd` and `shaper` for ZVD.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zvd: Option<crate::controller::shaper::ShapedParams>,
    /// The LQR baseline.
    #[serde(default)]
    pub lqr: crate::controller::lqr::LqrParams,
    /// The MPC baseline.
    #[serde(default)]
    pub mpc: crate::controller::mpc::MpcParams,
}

/// How tracking metrics are computed (SPEC section 6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricOptions {
    /// Metrics of the harmonic reference start at this time, s.
    #[serde(default = "default_t_start")]
    pub t_start: f64,
    /// Settling band, fraction of the jump.
    #[serde(default = "default_settle_band")]
    pub settle_band: f64,
}

fn default_t_start() -> f64 {
    2.0
}
fn default_settle_band() -> f64 {
    0.02
}

impl Default for MetricOptions {
    fn default() -> Self {
        Self {
            t_start: default_t_start(),
            settle_band: default_settle_band(),
        }
    }
}

/// Which samples the paper's criteria (SPEC 3a) are computed on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Window {
    /// Every sample after the start-up.
    All,
    /// The steady state: after `metrics.t_start` (harmonic), outside the settling windows of the
    /// jumps (rectangle).
    #[default]
    Steady,
    /// The complement: the start and the settling windows after each jump.
    Transients,
}

/// The ground truth a run must meet (SPEC 3d): tracks within the closed-loop bounds, no
/// sustained saturation, no divergence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundTruth {
    /// Harmonic tip RMS error bound, m.
    #[serde(default = "gt_rms")]
    pub harmonic_rms_max_m: f64,
    /// Rectangle settling time bound, s.
    #[serde(default = "gt_settle")]
    pub settle_max_s: f64,
    /// Rectangle overshoot bound, fraction of the jump.
    #[serde(default = "gt_over")]
    pub overshoot_max: f64,
    /// Residual tip vibration bound, m.
    #[serde(default = "gt_resid")]
    pub residual_max_m: f64,
}

fn gt_rms() -> f64 {
    1e-3
}
fn gt_settle() -> f64 {
    0.6
}
fn gt_over() -> f64 {
    0.02
}
fn gt_resid() -> f64 {
    2e-4
}

impl Default for GroundTruth {
    fn default() -> Self {
        Self {
            harmonic_rms_max_m: gt_rms(),
            settle_max_s: gt_settle(),
            overshoot_max: gt_over(),
            residual_max_m: gt_resid(),
        }
    }
}

/// Settings of the comparison of controllers that `mmi run` includes (`[compare]`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompareOptions {
    /// Monte Carlo runs per controller and reference (default: `check.runs`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runs: Option<usize>,
    /// The controllers (default: all six, MMI first).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub controllers: Vec<crate::config::ControllerKind>,
}

impl CompareOptions {
    /// Nothing set (the section is left out of the echo and the hash).
    pub fn is_default(&self) -> bool {
        self == &Self::default()
    }

    /// The controllers compared: the listed ones, or all six.
    pub fn controllers(&self) -> Vec<crate::config::ControllerKind> {
        if self.controllers.is_empty() {
            crate::config::ControllerKind::ALL.to_vec()
        } else {
            self.controllers.clone()
        }
    }
}

/// The worst-plant search that `mmi run` includes (`[worst]`, issue 15; `mmi worst`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorstOptions {
    /// Simulations of the search (and of its Monte Carlo yardstick).
    pub budget: usize,
    /// The plant.
    #[serde(default = "default_plant")]
    pub plant: crate::config::PlantKind,
    /// The reference (`harmonic` or `rectangular`).
    #[serde(default = "default_reference")]
    pub reference: ReferenceKind,
    /// The uncertainty level searched (1: the configured spread).
    #[serde(default = "one")]
    pub level: f64,
}

/// The fragility curve that `mmi run` includes (`[fragility]`, issue 15; `mmi fragility`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FragilityOptions {
    /// Uncertainty levels, increasing and positive.
    pub levels: Vec<f64>,
    /// Simulations per level (plain Monte Carlo) or per subset level.
    pub runs: usize,
    /// `mc`, `subset` or `auto`.
    #[serde(default = "default_method")]
    pub method: String,
    /// The plant.
    #[serde(default = "default_plant")]
    pub plant: crate::config::PlantKind,
    /// The reference (`harmonic` or `rectangular`).
    #[serde(default = "default_reference")]
    pub reference: ReferenceKind,
    /// Budget of each `mmi worst` run of the margin's bisection (0: no margin).
    #[serde(default)]
    pub margin_budget: usize,
}

fn default_plant() -> crate::config::PlantKind {
    crate::config::PlantKind::Fe
}
fn default_reference() -> ReferenceKind {
    ReferenceKind::Harmonic
}
fn one() -> f64 {
    1.0
}
fn default_method() -> String {
    "auto".into()
}

/// Settings of the Theorem 1 / Theorem 2 check (`mmi check`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckOptions {
    /// Default number of Monte Carlo runs.
    #[serde(default = "ck_runs")]
    pub runs: usize,
    /// Force pulses per run for the incremental test (SPEC 3b).
    #[serde(default = "ck_pulses")]
    pub pulse_count: usize,
    /// Duration of each pulse, s.
    #[serde(default = "ck_pulse_duration")]
    pub pulse_duration: f64,
    /// Impulse of each pulse, N s.
    #[serde(default = "ck_pulse_impulse")]
    pub pulse_impulse: f64,
    /// The pulses start after this time, s.
    #[serde(default = "ck_pulse_start")]
    pub pulse_start: f64,
    /// A transient decays when its tail/peak ratio is below this.
    #[serde(default = "ck_decay")]
    pub decay_threshold: f64,
    /// The parameter set passes when this share of runs passes.
    #[serde(default = "ck_pass")]
    pub pass_level: f64,
    /// Confidence of every interval and of the three-way verdicts (Clopper-Pearson on the
    /// pass fractions, order statistics on the medians and 95th percentiles), in (0, 1).
    #[serde(default = "ck_confidence")]
    pub confidence: f64,
    /// Sustained saturation: saturated fraction of samples after the start-up above this.
    #[serde(default = "ck_sat")]
    pub saturation_max: f64,
    /// Start-up excluded from the saturation count, s.
    #[serde(default = "ck_startup")]
    pub startup: f64,
    /// Samples used by the paper's criteria.
    #[serde(default)]
    pub window: Window,
    /// The ground truth.
    #[serde(default)]
    pub ground_truth: GroundTruth,
    /// Compute Theorem 2 (robust bounds) in `mmi check`.
    #[serde(default = "ck_theorem2")]
    pub theorem2: bool,
    /// Draws (the first by index) whose own states level B and the empirical residual use.
    #[serde(default = "ck_robust_draws")]
    pub robust_draws: usize,
    /// Also bisect Theorem 2's level-B robustness margins (each bisection step is a full
    /// level-B search over the box; docs/theorem2.md gives the cost).
    #[serde(default = "ck_level_b_margin")]
    pub level_b_margin: bool,
}

fn ck_level_b_margin() -> bool {
    true
}

fn ck_theorem2() -> bool {
    true
}
fn ck_robust_draws() -> usize {
    20
}

fn ck_runs() -> usize {
    200
}
fn ck_pulses() -> usize {
    3
}
fn ck_pulse_duration() -> f64 {
    0.005
}
fn ck_pulse_impulse() -> f64 {
    4.5e-3
}
fn ck_pulse_start() -> f64 {
    1.0
}
fn ck_decay() -> f64 {
    0.1
}
fn ck_pass() -> f64 {
    0.95
}
fn ck_confidence() -> f64 {
    0.95
}
fn ck_sat() -> f64 {
    0.01
}
fn ck_startup() -> f64 {
    0.5
}

impl Default for CheckOptions {
    fn default() -> Self {
        Self {
            runs: ck_runs(),
            pulse_count: ck_pulses(),
            pulse_duration: ck_pulse_duration(),
            pulse_impulse: ck_pulse_impulse(),
            pulse_start: ck_pulse_start(),
            decay_threshold: ck_decay(),
            pass_level: ck_pass(),
            confidence: ck_confidence(),
            saturation_max: ck_sat(),
            startup: ck_startup(),
            window: Window::default(),
            ground_truth: GroundTruth::default(),
            theorem2: ck_theorem2(),
            robust_draws: ck_robust_draws(),
            level_b_margin: ck_level_b_margin(),
        }
    }
}

/// An experiment file as written (before validation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawExperiment {
    /// Name (the default report folder is `reports/<name>/`).
    pub name: String,
    /// Master seed.
    pub seed: u64,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Physical parameters (Table 1 and the project's readings).
    pub plant: PhysicalParams,
    /// Finite-element beam.
    pub fe: FeOptions,
    /// Simulation.
    pub sim: SimOptions,
    /// Reference trajectories.
    pub reference: ReferenceConfig,
    /// Sensors.
    #[serde(default)]
    pub sensors: SensorOptions,
    /// Controllers.
    pub controller: ControllerConfig,
    /// Metrics.
    #[serde(default)]
    pub metrics: MetricOptions,
    /// Uncertainty of the Monte Carlo runs.
    #[serde(default)]
    pub uncertainty: RawUncertainty,
    /// The Theorem 1 / 2 check.
    #[serde(default)]
    pub check: CheckOptions,
    /// The comparison of controllers in `mmi run`.
    #[serde(default, skip_serializing_if = "CompareOptions::is_default")]
    pub compare: CompareOptions,
    /// The worst-plant search in `mmi run` (`[worst]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worst: Option<WorstOptions>,
    /// The fragility curve in `mmi run` (`[fragility]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fragility: Option<FragilityOptions>,
    /// The sweeps `mmi run` runs (`[[sweep]]` tables; none by default).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sweep: Vec<RawSweep>,
    /// The global sensitivity `mmi run` includes, and the defaults of `mmi sensitivity`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensitivity: Option<SensitivityOptions>,
}

/// The `[sensitivity]` section: the defaults of `mmi sensitivity`, and (present at all) the
/// global sensitivity analysis `mmi run` includes. Every field is optional.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensitivityOptions {
    /// Base samples `N` (a power of two from 16; `N (d + 2)` simulations), default 64.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
    /// Plant: `"rigid"` or `"fe"` (default `"fe"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<crate::config::PlantKind>,
    /// Reference: `"harmonic"` or `"rectangular"` (default `"harmonic"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceKind>,
    /// The outputs: `runs.csv` column names (default
    /// [`crate::montecarlo::sensitivity::default_outputs`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<String>,
    /// Seed of the Sobol scrambling and the bootstrap (default: the experiment's seed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

/// One `[[sweep]]` table as written: a Monte Carlo check batch at every point of a parameter
/// grid (or of Sobol points), the same as `mmi sweep` with these flags.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSweep {
    /// Name (the sweep's folder in the report is `sweep-<name>/`).
    pub name: String,
    /// Ranges as `mmi sweep --param`: `PATH=START:STOP:N` (grid) or `PATH=START:STOP` (Sobol).
    pub params: Vec<String>,
    /// Sobol points instead of the grid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sobol: Option<usize>,
    /// Monte Carlo runs per point (default: `check.runs`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runs: Option<usize>,
    /// Plant: `"rigid"` or `"fe"` (default `"fe"`).
    #[serde(default = "sweep_plant")]
    pub plant: String,
    /// Reference: `"harmonic"` or `"rectangular"` (default `"harmonic"`).
    #[serde(default = "sweep_reference")]
    pub reference: String,
}

fn sweep_plant() -> String {
    "fe".into()
}
fn sweep_reference() -> String {
    "harmonic".into()
}

/// A validated `[[sweep]]`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepConfig {
    /// Name.
    pub name: String,
    /// What runs at every point.
    pub spec: sweep_spec::SweepSpec,
    /// The points (grid in order, last parameter fastest, or the Sobol points).
    pub points: Vec<Vec<f64>>,
}

/// A validated experiment: the only configuration type the workbench runs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Experiment {
    /// The file it came from.
    pub path: PathBuf,
    /// SHA-256 of the canonical (parsed, re-serialized) content: shards must agree on it.
    pub hash: String,
    /// Name.
    pub name: String,
    /// Master seed.
    pub seed: u64,
    /// Description.
    pub description: String,
    /// Physical parameters: nominal values (the controller's model and the nominal plant).
    pub plant: PhysicalParams,
    /// Finite-element beam.
    pub fe: FeOptions,
    /// Simulation.
    pub sim: SimOptions,
    /// Reference trajectories.
    pub reference: ReferenceConfig,
    /// Reference table loaded from `reference.file`, if any.
    pub reference_table: Option<Reference>,
    /// Sensors.
    pub sensors: SensorOptions,
    /// Controllers.
    pub controller: ControllerConfig,
    /// Metrics.
    pub metrics: MetricOptions,
    /// Uncertainty as written (echoed).
    pub uncertainty_raw: RawUncertainty,
    /// Validated uncertainty.
    pub uncertainty: Uncertainty,
    /// The Theorem 1 / 2 check.
    pub check: CheckOptions,
    /// The comparison of controllers in `mmi run`.
    pub compare: CompareOptions,
    /// The worst-plant search in `mmi run`, when configured.
    pub worst: Option<WorstOptions>,
    /// The fragility curve in `mmi run`, when configured.
    pub fragility: Option<FragilityOptions>,
    /// The `[[sweep]]` tables as written (echoed).
    pub sweep_raw: Vec<RawSweep>,
    /// The validated sweeps, in file order.
    pub sweeps: Vec<SweepConfig>,
    /// The `[sensitivity]` section, if any (validated).
    pub sensitivity: Option<SensitivityOptions>,
}

impl Experiment {
    /// Read and validate an experiment file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Io {
            file: path.to_path_buf(),
            cause,
        })?;
        Self::from_str(&text, path)
    }

    /// Parse and validate experiment text; `path` names it in errors and anchors relative paths.
    pub fn from_str(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let raw: RawExperiment = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((1, 1));
            ConfigError::Parse {
                file: path.to_path_buf(),
                line,
                column,
                message: e.message().to_string(),
            }
        })?;
        validate::validate(raw, path)
    }

    /// The reference of the given kind.
    pub fn reference(&self, kind: ReferenceKind) -> Result<Reference, ConfigError> {
        Ok(match kind {
            ReferenceKind::Harmonic => Reference::Harmonic {
                amplitude: self.reference.amplitude,
                omega: self.reference.omega,
            },
            ReferenceKind::Rectangular => Reference::Rectangular {
                amplitude: self.reference.amplitude,
                omega: self.reference.omega,
            },
            ReferenceKind::File => {
                self.reference_table
                    .clone()
                    .ok_or_else(|| ConfigError::Invalid {
                        file: self.path.clone(),
                        field: "reference.file".into(),
                        value: "(none)".into(),
                        reason: "`--reference file` needs `reference.file` in the experiment"
                            .into(),
                    })?
            }
        })
    }

    /// Number of controller samples in a run.
    pub fn n_samples(&self) -> usize {
        (self.sim.duration / self.sim.sample_period).round() as usize
    }

    /// The experiment echoed as TOML (for reports).
    pub fn echo_toml(&self) -> String {
        toml::to_string(&self.to_raw()).unwrap_or_default()
    }

    /// Back to the raw form (the content the hash is computed on).
    pub fn to_raw(&self) -> RawExperiment {
        RawExperiment {
            name: self.name.clone(),
            seed: self.seed,
            description: self.description.clone(),
            plant: self.plant.clone(),
            fe: self.fe.clone(),
            sim: self.sim.clone(),
            reference: self.reference.clone(),
            sensors: self.sensors,
            controller: self.controller.clone(),
            metrics: self.metrics.clone(),
            uncertainty: self.uncertainty_raw.clone(),
            check: self.check.clone(),
            compare: self.compare.clone(),
            worst: self.worst.clone(),
            fragility: self.fragility.clone(),
            sweep: self.sweep_raw.clone(),
            sensitivity: self.sensitivity.clone(),
        }
    }
}

/// SHA-256 (hex) of the canonical JSON of a raw experiment.
pub(crate) fn hash_raw(raw: &RawExperiment) -> String {
    let json = serde_json::to_vec(raw).expect("serializable");
    let d = Sha256::digest(&json);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}
