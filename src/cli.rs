//! The command line (clap derive): flags parsed close to the text here, validated once into
//! the library's types, each subcommand dispatched to the module that owns it. Errors become
//! exit codes in [`main_entry`]: 2 for bad input (a file, a field, a flag), 1 for anything else.
pub use crate::commands::InputError;
use crate::config::ReferenceKind;
pub use crate::config::{ControllerKind, PlantKind};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;

/// Statistical stability workbench for the multimodule imitative (MMI) tracking controller.
#[derive(Debug, Parser)]
#[command(name = "mmi", version, about, long_about = None)]
pub struct Cli {
    /// Silence progress output (for scripts); results and errors are still printed.
    #[arg(long, global = true)]
    pub quiet: bool,
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The main job: modes, nominal runs, gauge calibration, the Theorem 1 / 2 check and the
    /// comparison of controllers on both references, the listed sweeps, written as
    /// `index.html` + `summary.json` (default `reports/<name>/`).
    Run(RunArgs),
    /// FE natural frequencies beside the exact frequency equation and the rigid equivalent.
    Modes(ModesArgs),
    /// One closed-loop run: time series, metrics and figures.
    Simulate(SimulateArgs),
    /// Kernel density estimate of a sample file (CSV or .npy), 1-D or 2-D.
    Kde(KdeArgs),
    /// Monte Carlo check of Theorem 1 (and Theorem 2): `check.json`, `runs.csv`, figures.
    Check(CheckArgs),
    /// Every controller (MMI and the baselines) on the same seeded Monte Carlo set:
    /// `compare.json`, `timing.json`, figures.
    Compare(CompareArgs),
    /// Merge the partial results of `--shard` runs into exactly what one machine produces.
    Merge(MergeArgs),
    /// Write a Slurm job array of a sharded `mmi check`, `mmi sweep`, `mmi compare`,
    /// `mmi sensitivity` or `mmi fragility` and its dependent merge job.
    Slurm(SlurmArgs),
    /// A Monte Carlo check batch at every point of a parameter grid or of Sobol points.
    Sweep(SweepArgs),
    /// The Theorem 1 criteria of a recorded time series (CSV).
    Analyze(AnalyzeArgs),
    /// Global sensitivity: first-order and total Sobol indices of chosen outputs with respect
    /// to every uncertain parameter (Saltelli design, bootstrap intervals):
    /// `sensitivity.json`, `runs.csv`, `sensitivity.png/.svg`, `failures.png/.svg`.
    Sensitivity(SensitivityArgs),
    /// The plant of the uncertainty box with the lowest robustness score (falsification: the
    /// box's centre and a two-level design of its vertices first, then Sobol starts and a
    /// coordinate search), plain Monte Carlo of the same budget as the yardstick: `worst.json`,
    /// Figure 8 of it.
    Worst(WorstArgs),
    /// A reproducible search of one controller's parameters on the FE plant (nominal plus the
    /// worst of `--draws` draws, one score for every controller): `tune.json`, `best.toml`.
    Tune(TuneArgs),
    /// P(fail) against the uncertainty level (plain Monte Carlo or subset simulation) and the
    /// Theorem 1 margin: `fragility.json`, `fragility.png/.svg`.
    Fragility(FragilityArgs),
}

/// `mmi sensitivity`.
#[derive(Debug, Args)]
pub struct SensitivityArgs {
    /// The experiment file (TOML).
    pub experiment: PathBuf,
    /// Base samples N, a power of two from 16 (N (d + 2) simulations for d parameters;
    /// default `[sensitivity].samples`, else 64).
    #[arg(long)]
    pub samples: Option<usize>,
    /// The plant: `rigid` or `fe` (default `[sensitivity].plant`, else `fe`).
    #[arg(long, value_enum)]
    pub plant: Option<PlantKind>,
    /// The reference: `harmonic` or `rectangular` (default `[sensitivity].reference`, else
    /// `harmonic`).
    #[arg(long, value_enum)]
    pub reference: Option<ReferenceKind>,
    /// The outputs, comma separated: numeric `runs.csv` columns (default
    /// `[sensitivity].outputs`, else robustness, tip_rms_error_m, residual_vibration_m,
    /// saturated_fraction, peak_command_n).
    #[arg(long, value_delimiter = ',')]
    pub outputs: Vec<String>,
    /// Seed of the Sobol scrambling and the bootstrap (default `[sensitivity].seed`, else the
    /// experiment's seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run only the simulations of shard `i/n` (numbered from 0) and write
    /// `DIR/sensitivity-part-i-of-n.json` for `mmi merge`.
    #[arg(long)]
    pub shard: Option<String>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// `mmi worst`.
#[derive(Debug, Args)]
pub struct WorstArgs {
    /// The experiment file (TOML).
    pub experiment: PathBuf,
    /// Simulations of the search (and of the Monte Carlo yardstick).
    #[arg(long, default_value_t = 200)]
    pub budget: usize,
    /// The plant and the reference.
    #[command(flatten)]
    pub target: TargetArgs,
    /// Uncertainty level: a scale factor on the experiment's uncertainty (1: as configured).
    #[arg(long, default_value_t = 1.0)]
    pub level: f64,
    /// Master seed (default: the experiment's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the figure.
    #[arg(long)]
    pub no_figures: bool,
}

/// The references `mmi tune` scores.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TuneReference {
    /// The harmonic reference only.
    Harmonic,
    /// The rectangular reference only.
    Rectangular,
    /// Both, one parameter set (the scores summed).
    Both,
}

/// MMI's exponents in `mmi tune`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Exponents {
    /// Kept as in the experiment.
    Fixed,
    /// `gam`, `nu` of every generalized function searched in [0.7, 1.5].
    Free,
}

/// `mmi tune`.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// The experiment file (TOML): its controller section is candidate 0.
    pub experiment: PathBuf,
    /// The controller tuned.
    #[arg(long, value_enum)]
    pub controller: ControllerKind,
    /// Evaluations (candidate 0, half the budget of Sobol points, then the pattern search).
    #[arg(long, default_value_t = 100)]
    pub budget: usize,
    /// Draws of the experiment's uncertainty per reference in the score (the worst counts).
    #[arg(long, default_value_t = 4)]
    pub draws: usize,
    /// The references scored: `harmonic`, `rectangular` or `both`.
    #[arg(long, value_enum, default_value_t = TuneReference::Both)]
    pub reference: TuneReference,
    /// MMI's exponents: `fixed` (as in the experiment) or `free`.
    #[arg(long, value_enum, default_value_t = Exponents::Fixed)]
    pub exponents: Exponents,
    /// Seed of the draws and the Sobol points (default: the experiment's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output folder: `tune.json`, `best.toml`.
    #[arg(long)]
    pub out: PathBuf,
}

/// `mmi fragility`.
#[derive(Debug, Args)]
pub struct FragilityArgs {
    /// The experiment file (TOML).
    pub experiment: PathBuf,
    /// Uncertainty levels, increasing and positive, comma separated (e.g. `0.5,1,2`).
    #[arg(
        long,
        value_delimiter = ',',
        required = true,
        allow_negative_numbers = true
    )]
    pub levels: Vec<f64>,
    /// Simulations per level (plain Monte Carlo) or per subset level (default: `check.runs`).
    #[arg(long)]
    pub runs: Option<usize>,
    /// `mc`, `subset` or `auto` (plain Monte Carlo, subset simulation below 10 failures).
    /// Subset simulation draws the plant and the pulse times and follows the subset score;
    /// after 8 levels without failure it reports `P < 1e-8` only while its chains progress,
    /// else `undecided` (`status`, `note`; docs/worst.md).
    #[arg(long, default_value = "auto")]
    pub method: String,
    /// Budget of each search of the margin's bisection (0: no margin).
    #[arg(long, default_value_t = 50)]
    pub margin_budget: usize,
    /// The plant and the reference.
    #[command(flatten)]
    pub target: TargetArgs,
    /// Master seed (default: the experiment's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run only shard `i/n` (numbered from 0) and write `DIR/fragility-part-i-of-n.json` for
    /// `mmi merge`: with `--method mc` a contiguous block of all levels' runs; `subset` and
    /// `auto` levels and the margin are sequential and run whole, unit `k` in shard `k mod n`.
    #[arg(long)]
    pub shard: Option<String>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the figure.
    #[arg(long)]
    pub no_figures: bool,
}

/// The plant and the reference of a batch (`mmi check`, `compare`, `sweep`, `slurm`, `worst`,
/// `fragility`).
#[derive(Clone, Copy, Debug, Args)]
pub struct TargetArgs {
    /// The plant: `rigid` or `fe`.
    #[arg(long, value_enum, default_value_t = PlantKind::Fe)]
    pub plant: PlantKind,
    /// The reference (one per call): `harmonic` or `rectangular`.
    #[arg(long, value_enum, default_value_t = ReferenceKind::Harmonic)]
    pub reference: ReferenceKind,
}

/// Where a sharded batch writes (`mmi check`, `compare`, `sweep`): one shard or the whole
/// batch, the output folder, the figures.
#[derive(Debug, Args)]
pub struct OutputArgs {
    /// Run only shard `i/n` (numbered from 0) and add its part file (`part-i-of-n.json`,
    /// `compare-part-i-of-n.json`, `sweep-part-i-of-n.csv/.json`) to DIR for `mmi merge`.
    #[arg(long)]
    pub shard: Option<String>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// `mmi sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The experiment file (TOML).
    pub experiment: PathBuf,
    /// A swept field: `NAME=START:STOP:N` (grid; NAME a dotted path into the experiment file,
    /// e.g. `controller.mmi.base.proximity=0.3:0.9:7`), or `NAME=START:STOP` with `--sobol`.
    /// Repeat for more parameters (grid: the Cartesian product).
    #[arg(long = "param", required = true)]
    pub params: Vec<String>,
    /// `M` Sobol points in the box of the `--param` ranges instead of the grid.
    #[arg(long)]
    pub sobol: Option<usize>,
    /// Monte Carlo runs per point (default: `check.runs` of the experiment).
    #[arg(long)]
    pub runs: Option<usize>,
    /// A fixed override `NAME=VALUE` applied before the sweep (e.g. `sim.duration=3`).
    #[arg(long = "set")]
    pub set: Vec<String>,
    /// The plant and the reference.
    #[command(flatten)]
    pub target: TargetArgs,
    /// The shard, the output folder, the figures.
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `mmi analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// The recorded time series: CSV with a header row.
    #[arg(long)]
    pub input: PathBuf,
    /// The time column.
    #[arg(long, default_value = "t")]
    pub time: String,
    /// A module `NAME=ERRCOL[,RATECOL]`; without RATECOL the rate is the low-pass derivative
    /// of the error. Repeat for more modules.
    #[arg(long = "module", required = true)]
    pub modules: Vec<String>,
    /// Time constant of the low-pass derivative, s (default: one sample period).
    #[arg(long)]
    pub tau: Option<f64>,
    /// Grid limits: the bulk's 0.1 % and 99.9 % quantiles of e and e' widened by 5 robust
    /// bandwidths (the box the region is judged on; binning 5 more), times this margin.
    #[arg(long, default_value_t = 1.0)]
    pub margin: f64,
    /// Pool only the samples at `t >= T_START` (a steady window; rates are still filtered from
    /// the first sample on).
    #[arg(long)]
    pub t_start: Option<f64>,
    /// Output folder: `analyze.json`.
    #[arg(long)]
    pub out: PathBuf,
}

/// `mmi check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The experiment file (TOML).
    pub experiment: PathBuf,
    /// Monte Carlo runs (default: `check.runs` of the experiment), or `auto`: index-ordered
    /// batches of 64 until the Theorem 1 verdict is decided or `--max-runs` is reached
    /// (a sequential rule, Bonferroni over the planned looks; not with `--shard`).
    #[arg(long)]
    pub runs: Option<RunsArg>,
    /// With `--runs auto`: the most runs (default 2000).
    #[arg(long)]
    pub max_runs: Option<usize>,
    /// The plant and the reference.
    #[command(flatten)]
    pub target: TargetArgs,
    /// The shard, the output folder, the figures.
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `--runs` of `mmi check` and `mmi slurm`: a run count or `auto`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunsArg {
    /// A fixed count.
    Count(usize),
    /// Batches until decided (`mmi check` only).
    Auto,
}

impl std::str::FromStr for RunsArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("auto") {
            return Ok(RunsArg::Auto);
        }
        t.parse::<usize>()
            .map(RunsArg::Count)
            .map_err(|_| format!("{s:?} is neither a run count nor `auto`"))
    }
}

/// `mmi compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The experiment file (TOML).
    pub experiment: PathBuf,
    /// Monte Carlo runs per controller (default: `check.runs` of the experiment).
    #[arg(long)]
    pub runs: Option<usize>,
    /// The plant and the reference.
    #[command(flatten)]
    pub target: TargetArgs,
    /// The controllers, comma separated (default: mmi,pd,zv,zvd,lqr,mpc).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub controllers: Vec<ControllerKind>,
    /// The shard, the output folder, the figures.
    #[command(flatten)]
    pub output: OutputArgs,
}

/// What `mmi slurm` shards.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SlurmCommand {
    /// `mmi check`.
    Check,
    /// `mmi sweep` (its points are sharded).
    Sweep,
    /// `mmi compare`.
    Compare,
    /// `mmi sensitivity` (its simulations are sharded).
    Sensitivity,
    /// `mmi fragility` (its plain Monte Carlo runs are sharded; `subset` / `auto` levels and
    /// the margin run whole, one task each).
    Fragility,
}

/// `mmi slurm`.
#[derive(Debug, Args)]
pub struct SlurmArgs {
    /// The experiment file (TOML).
    pub experiment: PathBuf,
    /// The command to shard.
    #[arg(long, value_enum)]
    pub command: SlurmCommand,
    /// Number of shards (array tasks 0..N-1).
    #[arg(long)]
    pub shards: usize,
    /// Slurm partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// Slurm time limit per task (e.g. 00:30:00).
    #[arg(long)]
    pub time: Option<String>,
    /// Monte Carlo runs (default: `check.runs`; for a sweep, per point). `auto` is refused:
    /// its batches depend on the results so far and cannot be split into array tasks.
    #[arg(long)]
    pub runs: Option<RunsArg>,
    /// `--command sweep`: a swept field `NAME=START:STOP:N` (or `NAME=START:STOP` with
    /// `--sobol`), as for `mmi sweep`; repeat for more parameters.
    #[arg(long = "param")]
    pub params: Vec<String>,
    /// `--command sweep`: `M` Sobol points instead of the grid.
    #[arg(long)]
    pub sobol: Option<usize>,
    /// `--command sweep`: a fixed override `NAME=VALUE`, as for `mmi sweep`.
    #[arg(long = "set")]
    pub set: Vec<String>,
    /// `--command compare`: the controllers, comma separated (default: all six).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub controllers: Vec<ControllerKind>,
    /// `--command sensitivity`: base samples N, as for `mmi sensitivity`.
    #[arg(long)]
    pub samples: Option<usize>,
    /// `--command sensitivity`: the outputs, comma separated, as for `mmi sensitivity`.
    #[arg(long, value_delimiter = ',')]
    pub outputs: Vec<String>,
    /// `--command sensitivity` or `fragility`: the seed, as for `mmi sensitivity` /
    /// `mmi fragility`.
    #[arg(long)]
    pub seed: Option<u64>,
    /// `--command fragility`: the levels, comma separated, as for `mmi fragility`.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub levels: Vec<f64>,
    /// `--command fragility`: `mc`, `subset` or `auto` (default `auto`), as for
    /// `mmi fragility`.
    #[arg(long)]
    pub method: Option<String>,
    /// `--command fragility`: the budget of each search of the margin (default 50; 0: no
    /// margin), as for `mmi fragility`.
    #[arg(long)]
    pub margin_budget: Option<usize>,
    /// The plant and the reference.
    #[command(flatten)]
    pub target: TargetArgs,
    /// Output folder: `array.sbatch`, `merge.sbatch`, `submit.sh`, `parts/`, `logs/`, `result/`.
    #[arg(long)]
    pub out: PathBuf,
    /// Submit both jobs (needs `sbatch` on the PATH).
    #[arg(long)]
    pub submit: bool,
}

/// `mmi merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The partial results (`part-i-of-n.json` of `mmi check`, `sweep-part-i-of-n.json` of
    /// `mmi sweep`, `compare-part-i-of-n.json` of `mmi compare`,
    /// `sensitivity-part-i-of-n.json` of `mmi sensitivity` or `fragility-part-i-of-n.json` of
    /// `mmi fragility`, one kind), every shard exactly once: part files, or the folders the
    /// shards wrote them into (every part in it).
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
    /// Output folder (replaced when it holds an earlier mmi output, refused when it holds
    /// anything else).
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// `mmi run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The experiment file (TOML).
    pub experiment: PathBuf,
    /// Output folder (default `reports/<experiment name>/`); replaced atomically at the end.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `mmi modes`.
#[derive(Debug, Args)]
pub struct ModesArgs {
    /// The experiment file (TOML).
    pub experiment: PathBuf,
    /// Print JSON `{"fe_hz": [..], "exact_hz": [..], "rigid_hz": x}` instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Number of modes listed.
    #[arg(long, default_value_t = 5)]
    pub count: usize,
}

/// `mmi simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// The experiment file (TOML).
    pub experiment: PathBuf,
    /// The plant: `rigid` (design model) or `fe` (finite-element beam).
    #[arg(long, value_enum, default_value_t = PlantKind::Fe)]
    pub plant: PlantKind,
    /// The tip reference: `harmonic`, `rectangular`, or `file` (the CSV of `reference.file`).
    #[arg(long, value_enum, default_value_t = ReferenceKind::Harmonic)]
    pub reference: ReferenceKind,
    /// The controller: `mmi` or the `pd` baseline.
    #[arg(long, value_enum, default_value_t = ControllerKind::Mmi)]
    pub controller: ControllerKind,
    /// Output folder: `timeseries.csv`, `metrics.json` and the figures (PNG and SVG).
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the figures (time series and metrics only).
    #[arg(long)]
    pub no_figures: bool,
}

/// `mmi kde`.
#[derive(Debug, Args)]
pub struct KdeArgs {
    /// Sample file: CSV with a header row, or NumPy `.npy` (float64, shape (n,) or (n, 2)).
    #[arg(long)]
    pub input: PathBuf,
    /// One or two columns: header names for CSV, indices for `.npy` (e.g. `e,rate` or `0,1`).
    /// Default: the first column (CSV) or every column (`.npy`).
    #[arg(long, value_delimiter = ',')]
    pub columns: Vec<String>,
    /// Grid points (1-D) or points per axis (2-D, N x N).
    #[arg(long, default_value_t = 512)]
    pub grid: usize,
    /// Bandwidth: `auto` (ISJ in 1-D, falling back to `robust-silverman` when ISJ finds no
    /// root; the robust kernel covariance in 2-D), `isj` (1-D only), `robust-silverman`
    /// (`0.9 min(sigma, IQR/1.349) n^(-1/5)` in 1-D, a robust covariance in 2-D), `scott`,
    /// `silverman` (scipy's `gaussian_kde`: moments over every sample) or a number (scipy's
    /// scalar `bw_method`: kernel covariance = factor^2 x data covariance).
    #[arg(long, default_value = "auto")]
    pub bandwidth: String,
    /// Output range `LO:HI` (1-D) or `LO:HI,LO:HI` (2-D, x then y); negative values as
    /// `--range=-3:3`. Default: the bulk's 0.1 % and 99.9 % quantiles widened by 5 bandwidths.
    #[arg(long)]
    pub range: Option<String>,
    /// Multiplier applied to the bandwidth the rule gives.
    #[arg(long, default_value_t = 1.0)]
    pub adjust: f64,
    /// Column of non-negative weights (CSV header name or `.npy` not supported).
    #[arg(long)]
    pub weights: Option<String>,
    /// Output CSV: `x,density` (1-D) or `x,y,density` (2-D).
    #[arg(long)]
    pub out: PathBuf,
    /// Print `{"n": .., "factor": .., "h": .., "rule": .., "rule_used": .., "outside": ..,
    /// "outside_fraction": .., "range": ..}` (`"H": [[..], [..]]` in 2-D) on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Run the command line; the binary's `main` calls this.
pub fn main_entry() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(crate::commands::exit_code(&e))
        }
    }
}

/// Dispatch a parsed command line.
pub fn run(cli: &Cli) -> anyhow::Result<()> {
    match &cli.command {
        Command::Run(a) => crate::commands::run::run_main_job(a, cli.quiet),
        Command::Modes(a) => crate::commands::modes::run_modes(a),
        Command::Simulate(a) => crate::commands::simulate::run_simulate(a, cli.quiet),
        Command::Kde(a) => crate::commands::kde::run_kde(a),
        Command::Check(a) => crate::commands::check::run_check(a, cli.quiet),
        Command::Compare(a) => crate::commands::compare::run_compare(a, cli.quiet),
        Command::Merge(a) => crate::commands::merge::run_merge(a, cli.quiet),
        Command::Slurm(a) => crate::commands::slurm::run_slurm(a, cli.quiet),
        Command::Sweep(a) => crate::commands::sweep::run_sweep(a, cli.quiet),
        Command::Analyze(a) => crate::commands::analyze::run_analyze(a, cli.quiet),
        Command::Sensitivity(a) => crate::commands::sensitivity::run_sensitivity(a, cli.quiet),
        Command::Worst(a) => crate::commands::worst::run_worst(a, cli.quiet),
        Command::Tune(a) => crate::commands::tune::run_tune(a, cli.quiet),
        Command::Fragility(a) => crate::commands::fragility::run_fragility(a, cli.quiet),
    }
}
