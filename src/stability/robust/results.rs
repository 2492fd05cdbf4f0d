//! What the Theorem 2 analysis returns and how it is set: the per-module bounds, margins,
//! worst cases and envelopes written into `check.json` (`robust`), and [`RobustOptions`].
use super::*;

/// A sliding module.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Module {
    /// The base sliding mode (P8-P13).
    Base,
    /// The actuator sliding mode (P16-P17).
    Actuator,
}

/// Theorem 2's numbers for one sliding module at one level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuleBound {
    /// `inf alpha` over P x Z.
    pub alpha_inf: f64,
    /// `sup alpha` over P x Z.
    pub alpha_sup: f64,
    /// `sup |beta|` over P x Z (Z: the visited nominal states).
    pub beta_sup: f64,
    /// Ultimate bound `sup |beta| / (1 - sup |alpha|)`; `None` when `sup |alpha| >= 1`.
    pub bound: Option<f64>,
    /// Empirical Monte Carlo maximum of `|s(k+1) - alpha s(k)|` over the draws whose states
    /// stayed in the envelope (level A: the per-coordinate box of Z widened by
    /// [`RobustOptions::envelope_slack`]; level B: every draw), the number `beta_sup` and
    /// `beta_sup_box` must dominate.
    pub empirical_max: Option<f64>,
    /// The same over every draw (chattering and saturated ones included).
    pub empirical_max_all: Option<f64>,
    /// Draws counted in [`Self::empirical_max`].
    pub draws_in_envelope: usize,
    /// `-1 < inf alpha <= sup alpha < 1`.
    pub pass: bool,
    /// `sup |beta|` over P x (the per-coordinate box of Z), when computed.
    pub beta_sup_box: Option<f64>,
    /// Ultimate bound with [`Self::beta_sup_box`].
    pub bound_box: Option<f64>,
    /// `sup |s|` over the visited nominal states (the envelope's extent along `s`).
    pub s_envelope: f64,
    /// Does the `r_ult` ball lie inside the envelope (`bound <= sup |s|` visited)?
    pub ball_inside: Option<bool>,
    /// Parameters where `|alpha|` comes closest to 1 (the binding side).
    pub worst_case: BTreeMap<String, f64>,
    /// `alpha` there.
    pub worst_alpha: f64,
    /// Random-sampling alone for `sup alpha`, `inf alpha` (the search is never below it).
    pub sampling_alpha: (f64, f64),
}

/// Both sliding modules at one level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuleBounds {
    /// Base sliding mode.
    pub base: ModuleBound,
    /// Actuator sliding mode.
    pub actuator: ModuleBound,
}

/// Robustness margins: the largest box scaling for which each module's verdict still holds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuleMargins {
    /// Base.
    pub base: Margin,
    /// Actuator.
    pub actuator: Margin,
}

/// Margins at both levels (level B only when asked: each step is a full box search).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Margins {
    /// Level A.
    pub level_a: ModuleMargins,
    /// Level B over the nominal states.
    pub level_b: Option<ModuleMargins>,
}

/// The overall worst case: the level and module whose `|alpha|` comes closest to 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorstCase {
    /// `"level_a"` or `"level_b"`.
    pub level: String,
    /// Module.
    pub module: Module,
    /// `alpha` there.
    pub alpha: f64,
    /// The parameters.
    pub params: BTreeMap<String, f64>,
}

/// The per-coordinate box of the visited states of one module.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoordBox {
    /// Coordinate names.
    pub names: Vec<String>,
    /// Lower ends.
    pub lo: Vec<f64>,
    /// Upper ends.
    pub hi: Vec<f64>,
}

/// The envelope `Z`: what states the bounds hold over.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// Level-A states (visited nominal samples) per module.
    pub level_a_states: usize,
    /// Level-B snapshots of the nominal run for `alpha_B` (`beta_B` uses every
    /// `stride_b_beta`-th sample).
    pub level_b_states: usize,
    /// From this time on, s.
    pub t_from: f64,
    /// Per-coordinate box of the base's level-A states.
    pub base_box: CoordBox,
    /// Per-coordinate box of the actuator's level-A states.
    pub actuator_box: CoordBox,
    /// Draws whose level-A states stayed in the (widened) per-coordinate boxes (base, actuator).
    pub draws_in_box: (usize, usize),
    /// Per draw, in order: did it stay in the base's and the actuator's envelope?
    pub draw_in_envelope: Vec<(bool, bool)>,
    /// Per-coordinate box of the plant states `[x, x', y, y', F, F']` of the level-B snapshots
    /// (the controller's internal state is part of each snapshot too, not boxed).
    pub level_b_state_box: Option<CoordBox>,
}

/// Level B per run: its own states.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LevelBRuns {
    /// One entry per draw, in order; `None` for a draw that ended (diverged) before any
    /// instant could be evaluated.
    pub runs: Vec<Option<RunB>>,
    /// Draws whose base `max alpha_B < 1`.
    pub base_pass: usize,
    /// Draws whose actuator `max alpha_B < 1`.
    pub actuator_pass: usize,
}

/// The whole Theorem 2 result (`robust` in `check.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobustReport {
    /// Level A, the paper's: each module alone.
    pub level_a: ModuleBounds,
    /// Level B: the closed loop over P at the nominal states.
    pub level_b: ModuleBounds,
    /// Level B on each draw's own states (empty without draws).
    pub level_b_runs: LevelBRuns,
    /// Robustness margins.
    pub margin: Margins,
    /// The overall worst case.
    pub worst_case: WorstCase,
    /// The envelope.
    pub envelope: Envelope,
    /// Both levels pass over P at the nominal states.
    pub pass: bool,
}

/// Options of the analysis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobustOptions {
    /// Search options of every sup and inf.
    pub search: SearchOptions,
    /// Lighter search options for level B (each evaluation is a closed-loop step per state).
    pub search_b: SearchOptions,
    /// States from this time on, s (after the start-up transient).
    pub t_from: f64,
    /// Level-A states: every this many samples.
    pub stride_a: usize,
    /// Level-B nominal snapshots for `alpha_B`: every this many samples.
    pub stride_b: usize,
    /// Level-B nominal snapshots for `beta_B`: every this many samples (denser: `beta_B` peaks
    /// in the few samples after a reference jump, which a sparse set misses).
    pub stride_b_beta: usize,
    /// Level B per run: every this many samples.
    pub stride_run_b: usize,
    /// Finite-difference options of level B.
    pub level_b: LevelBOptions,
    /// Largest box scaling tried by the margin bisection (clipped to the sign-preserving one).
    pub margin_max: f64,
    /// Relative tolerance of the margin.
    pub margin_tol: f64,
    /// Also bound `beta` over the per-coordinate box of Z (a joint search, costlier).
    pub box_envelope: bool,
    /// Also bisect the level-B margins.
    pub level_b_margin: bool,
    /// A draw stays in the level-A envelope when each of its state coordinates lies in the
    /// nominal per-coordinate box widened by this fraction of the box width on each side (a
    /// strict box rejects every draw: some coordinate always moves a little).
    pub envelope_slack: f64,
}

impl Default for RobustOptions {
    fn default() -> Self {
        Self {
            search: SearchOptions::default(),
            search_b: SearchOptions {
                starts: 6,
                evals_per_start: 120,
                max_vertex_dim: 8,
                samples: 256,
                ..SearchOptions::default()
            },
            t_from: 0.5,
            stride_a: 10,
            stride_b: 100,
            stride_b_beta: 20,
            stride_run_b: 20,
            level_b: LevelBOptions::default(),
            margin_max: 8.0,
            margin_tol: 1e-3,
            box_envelope: true,
            level_b_margin: false,
            envelope_slack: 0.25,
        }
    }
}

impl RobustOptions {
    /// Check the numeric options (finite-difference steps positive, tolerances and the margin
    /// cap positive, slack non-negative).
    pub fn validate(&self) -> Result<(), RobustError> {
        let pos = [
            ("level_b.eps_velocity", self.level_b.eps_velocity),
            ("level_b.eps_force_rate", self.level_b.eps_force_rate),
            ("margin_max", self.margin_max),
            ("margin_tol", self.margin_tol),
            ("search.step_tol", self.search.step_tol),
            ("search_b.step_tol", self.search_b.step_tol),
        ];
        for (name, value) in pos {
            if !(value.is_finite() && value > 0.0) {
                return Err(RobustError::BadOption {
                    name,
                    value,
                    reason: "must be finite and > 0",
                });
            }
        }
        if !(self.envelope_slack.is_finite() && self.envelope_slack >= 0.0) {
            return Err(RobustError::BadOption {
                name: "envelope_slack",
                value: self.envelope_slack,
                reason: "must be finite and >= 0",
            });
        }
        if !self.t_from.is_finite() {
            return Err(RobustError::BadOption {
                name: "t_from",
                value: self.t_from,
                reason: "must be finite",
            });
        }
        if self.level_b.substeps == 0 {
            return Err(RobustError::BadOption {
                name: "level_b.substeps",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        Ok(())
    }
}
