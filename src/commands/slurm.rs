//! `mmi slurm`: a ready Slurm job array for a sharded `mmi check`, `mmi sweep`, `mmi compare`,
//! `mmi sensitivity` or `mmi fragility` — one array
//! task per shard, numbered from 0 like Slurm's array indices and with the shard count written
//! out (so that re-submitting one index, `sbatch --array=K`, still means the same shard), and
//! the merge as a job that depends on the whole array.
//!
//! What differs between the commands is only the [`Task`]: the subcommand, its arguments and
//! the name of a shard's part file. The scripts around it are the same for every command.
use crate::cli::{SlurmArgs, SlurmCommand, SweepArgs};
use crate::commands::InputError;
use crate::config::{Experiment, ReferenceKind};
use crate::io::out::SharedDir;
use anyhow::Context as _;
use std::path::{Path, PathBuf};

fn abs(p: &Path) -> anyhow::Result<PathBuf> {
    if p.is_absolute() {
        return Ok(p.to_path_buf());
    }
    Ok(std::env::current_dir()?.join(p))
}

/// A word for bash, single-quoted (a `'` inside becomes `'\''`): nothing in it is expanded.
pub fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

fn reference_name(r: ReferenceKind) -> &'static str {
    match r {
        ReferenceKind::Harmonic => "harmonic",
        ReferenceKind::Rectangular => "rectangular",
        ReferenceKind::File => "file",
    }
}

/// What every array task runs, but for its shard.
#[derive(Clone, Debug)]
pub struct Task {
    /// The subcommand (`check`, `sweep`), also in the job names.
    pub command: &'static str,
    /// Its arguments after the subcommand, ready for bash (values quoted); the script appends
    /// `--shard "${SLURM_ARRAY_TASK_ID}/N" --out DIR/parts`.
    pub args: Vec<String>,
    /// The part file that shard `i` of `n` writes into `parts/`.
    pub part_file: fn(usize, usize) -> String,
}

/// The task of `--command`: one arm per command that shards.
pub fn task(args: &SlurmArgs, exp: &Experiment) -> anyhow::Result<Task> {
    if args.command != SlurmCommand::Sensitivity {
        let own = [
            (args.samples.is_some(), "--samples"),
            (!args.outputs.is_empty(), "--outputs"),
        ];
        if let Some((_, flag)) = own.iter().find(|(given, _)| *given) {
            return Err(InputError(format!("{flag} belongs to --command sensitivity")).into());
        }
    }
    if args.command != SlurmCommand::Fragility {
        if args.seed.is_some() && args.command != SlurmCommand::Sensitivity {
            return Err(InputError(
                "--seed belongs to --command sensitivity or --command fragility".into(),
            )
            .into());
        }
        let own = [
            (!args.levels.is_empty(), "--levels"),
            (args.method.is_some(), "--method"),
            (args.margin_budget.is_some(), "--margin-budget"),
        ];
        if let Some((_, flag)) = own.iter().find(|(given, _)| *given) {
            return Err(InputError(format!("{flag} belongs to --command fragility")).into());
        }
    }
    match args.command {
        SlurmCommand::Check => check_task(args, exp),
        SlurmCommand::Sweep => sweep_task(args),
        SlurmCommand::Compare => compare_task(args, exp),
        SlurmCommand::Sensitivity => sensitivity_task(args, exp),
        SlurmCommand::Fragility => fragility_task(args, exp),
    }
}

fn fragility_task(args: &SlurmArgs, exp: &Experiment) -> anyhow::Result<Task> {
    let foreign = [
        (!args.params.is_empty(), "--param"),
        (args.sobol.is_some(), "--sobol"),
        (!args.set.is_empty(), "--set"),
        (!args.controllers.is_empty(), "--controllers"),
    ];
    if let Some((_, flag)) = foreign.iter().find(|(given, _)| *given) {
        return Err(InputError(format!("{flag} does not belong to --command fragility")).into());
    }
    if args.levels.is_empty() {
        return Err(
            InputError("--command fragility needs --levels, e.g. --levels 0.5,1,2".into()).into(),
        );
    }
    let mut e = exp.clone();
    if let Some(s) = args.seed {
        e.seed = s;
    }
    // everything is checked now, not in the array tasks
    let spec = crate::montecarlo::fragility::resolve_spec(
        &e,
        &args.levels,
        fixed_runs(args.runs)?,
        args.method.as_deref().unwrap_or("auto"),
        args.margin_budget.unwrap_or(50),
        args.target.plant,
        args.target.reference,
    )?;
    if args.shards > spec.max_shards() {
        return Err(InputError(format!(
            "--shards {}: more shards than the fragility's {} work units ({} plain Monte Carlo \
             runs, {} run whole: subset / auto levels and the margin)",
            args.shards,
            spec.max_shards(),
            spec.mc_simulations(),
            spec.whole_units().len()
        ))
        .into());
    }
    let levels: Vec<String> = spec.levels.iter().map(|l| l.to_string()).collect();
    Ok(Task {
        command: "fragility",
        args: vec![
            quote(&abs(&args.experiment)?.display().to_string()),
            format!("--levels {}", levels.join(",")),
            format!("--runs {}", spec.runs),
            format!("--method {}", spec.method.as_str()),
            format!("--margin-budget {}", spec.margin_budget),
            format!("--plant {}", spec.plant.as_str()),
            format!("--reference {}", reference_name(spec.reference)),
            format!("--seed {}", e.seed),
        ],
        part_file: crate::montecarlo::fragility::part_file,
    })
}

fn sensitivity_task(args: &SlurmArgs, exp: &Experiment) -> anyhow::Result<Task> {
    let foreign = [
        (!args.params.is_empty(), "--param"),
        (args.sobol.is_some(), "--sobol"),
        (!args.set.is_empty(), "--set"),
        (!args.controllers.is_empty(), "--controllers"),
        (args.runs.is_some(), "--runs"),
    ];
    if let Some((_, flag)) = foreign.iter().find(|(given, _)| *given) {
        return Err(InputError(format!("{flag} does not belong to --command sensitivity")).into());
    }
    // everything is checked now, not in the array tasks
    let spec = crate::montecarlo::sensitivity::resolve_spec(
        exp,
        args.samples,
        Some(args.target.plant),
        Some(args.target.reference),
        &args.outputs,
        args.seed,
    )?;
    let sims = crate::montecarlo::sensitivity::design(exp, &spec)?.simulations();
    if args.shards > sims {
        return Err(InputError(format!(
            "--shards {}: more shards than the design's {sims} simulations",
            args.shards
        ))
        .into());
    }
    Ok(Task {
        command: "sensitivity",
        args: vec![
            quote(&abs(&args.experiment)?.display().to_string()),
            format!("--samples {}", spec.samples),
            format!("--plant {}", spec.plant.as_str()),
            format!("--reference {}", reference_name(spec.reference)),
            format!("--outputs {}", quote(&spec.outputs.join(","))),
            format!("--seed {}", spec.seed),
        ],
        part_file: crate::montecarlo::sensitivity::part_file,
    })
}

/// `--runs` as a fixed count: `auto` is refused (its batches depend on the results so far, so
/// it cannot be split into array tasks).
pub fn fixed_runs(runs: Option<crate::cli::RunsArg>) -> Result<Option<usize>, InputError> {
    match runs {
        None => Ok(None),
        Some(crate::cli::RunsArg::Count(n)) => Ok(Some(n)),
        Some(crate::cli::RunsArg::Auto) => Err(InputError(
            "mmi slurm: --runs auto is a sequential rule (batches of 64 until the verdict is decided) and cannot be split into array tasks; give a run count, e.g. --runs 2000, or run `mmi check --runs auto` on one machine".into(),
        )),
    }
}

fn check_task(args: &SlurmArgs, exp: &Experiment) -> anyhow::Result<Task> {
    let sweep_only = [
        (!args.params.is_empty(), "--param"),
        (args.sobol.is_some(), "--sobol"),
        (!args.set.is_empty(), "--set"),
    ];
    if let Some((_, flag)) = sweep_only.iter().find(|(given, _)| *given) {
        return Err(InputError(format!(
            "{flag} belongs to --command sweep, not --command {}",
            if args.command == SlurmCommand::Compare {
                "compare"
            } else {
                "check"
            }
        ))
        .into());
    }
    if args.command != SlurmCommand::Compare && !args.controllers.is_empty() {
        return Err(InputError("--controllers belongs to --command compare".into()).into());
    }
    if args.target.reference == ReferenceKind::File {
        return Err(
            InputError("mmi check runs the harmonic or the rectangular reference".into()).into(),
        );
    }
    let runs = fixed_runs(args.runs)?.unwrap_or(exp.check.runs);
    if runs == 0 {
        return Err(InputError("--runs must be at least 1".into()).into());
    }
    Ok(Task {
        command: "check",
        args: vec![
            quote(&abs(&args.experiment)?.display().to_string()),
            format!("--runs {runs}"),
            format!("--plant {}", args.target.plant.as_str()),
            format!("--reference {}", reference_name(args.target.reference)),
        ],
        part_file: |i, n| format!("part-{i}-of-{n}.json"),
    })
}

fn compare_task(args: &SlurmArgs, exp: &Experiment) -> anyhow::Result<Task> {
    // the same checks as check's (harmonic or rectangular, runs >= 1, no sweep flags)
    let mut t = check_task(args, exp)?;
    t.command = "compare";
    if !args.controllers.is_empty() {
        let names: Vec<&str> = args.controllers.iter().map(|c| c.as_str()).collect();
        t.args.push(format!("--controllers {}", names.join(",")));
    }
    t.part_file = |i, n| format!("compare-part-{i}-of-{n}.json");
    Ok(t)
}

fn sweep_task(args: &SlurmArgs) -> anyhow::Result<Task> {
    if !args.controllers.is_empty() {
        return Err(InputError("--controllers belongs to --command compare".into()).into());
    }
    let exp_path = abs(&args.experiment)?;
    let sa = SweepArgs {
        experiment: exp_path.clone(),
        params: args.params.clone(),
        sobol: args.sobol,
        runs: fixed_runs(args.runs)?,
        set: args.set.clone(),
        target: args.target,
        output: crate::cli::OutputArgs {
            shard: None,
            out: args.out.clone(),
            no_figures: true,
        },
    };
    // the ranges, overrides and every point are checked now, not in the array tasks
    let prep = super::sweep::prepare(&sa)?;
    if args.shards > prep.points.len() {
        return Err(InputError(format!(
            "--shards {}: more shards than the sweep's {} points",
            args.shards,
            prep.points.len()
        ))
        .into());
    }
    let mut a = vec![quote(&exp_path.display().to_string())];
    for p in &args.params {
        a.push(format!("--param {}", quote(p)));
    }
    if let Some(m) = args.sobol {
        a.push(format!("--sobol {m}"));
    }
    if let Some(r) = fixed_runs(args.runs)? {
        a.push(format!("--runs {r}"));
    }
    for s in &args.set {
        a.push(format!("--set {}", quote(s)));
    }
    a.push(format!("--plant {}", args.target.plant.as_str()));
    a.push(format!(
        "--reference {}",
        reference_name(args.target.reference)
    ));
    a.push("--no-figures".into());
    Ok(Task {
        command: "sweep",
        args: a,
        part_file: |i, n| format!("sweep-part-{i}-of-{n}.json"),
    })
}

/// The three files `mmi slurm` writes: the array, the merge and the submission script.
#[derive(Clone, Debug, PartialEq)]
pub struct SlurmScripts {
    /// `array.sbatch`.
    pub array: String,
    /// `merge.sbatch`.
    pub merge: String,
    /// `submit.sh`.
    pub submit: String,
}

/// Build the scripts (pure: tests read them).
pub fn scripts(
    args: &SlurmArgs,
    exp: &Experiment,
    mmi: &Path,
    out: &Path,
) -> anyhow::Result<SlurmScripts> {
    let task = task(args, exp)?;
    let n = args.shards;
    let parts = out.join("parts");
    let logs = out.join("logs");
    let head = |job: &str| {
        let mut h = format!("#!/bin/bash\n#SBATCH --job-name={job}\n");
        if let Some(p) = &args.partition {
            h += &format!("#SBATCH --partition={p}\n");
        }
        if let Some(t) = &args.time {
            h += &format!("#SBATCH --time={t}\n");
        }
        h
    };
    let mmi = quote(&mmi.display().to_string());
    let mut array = head(&format!("mmi-{}-{}", exp.name, task.command));
    array += &format!("#SBATCH --array=0-{}\n", n - 1);
    array += &format!("#SBATCH --output={}/%A_%a.out\n", logs.display());
    array += "set -euo pipefail\n";
    array += &format!(
        "# shard ${{SLURM_ARRAY_TASK_ID}} of {n}; re-run one failed shard with: sbatch --array=K {}\n",
        out.join("array.sbatch").display()
    );
    array += &format!(
        "{mmi} --quiet {} {} --shard \"${{SLURM_ARRAY_TASK_ID}}/{n}\" --out {}\n",
        task.command,
        task.args.join(" "),
        quote(&parts.display().to_string()),
    );
    let mut merge = head(&format!("mmi-{}-merge", exp.name));
    merge += &format!("#SBATCH --output={}/merge-%j.out\n", logs.display());
    merge += "set -euo pipefail\n";
    let list: Vec<String> = (0..n)
        .map(|i| quote(&parts.join((task.part_file)(i, n)).display().to_string()))
        .collect();
    merge += &format!(
        "{mmi} --quiet merge --out {} {}\n",
        quote(&out.join("result").display().to_string()),
        list.join(" ")
    );
    let submit = format!(
        "#!/bin/bash\n# submit the array, then the merge once every task has succeeded\nset -euo pipefail\njid=$(sbatch --parsable {})\njid=${{jid%%;*}}\nsbatch --parsable --dependency=afterok:$jid {}\necho \"array job $jid\"\n",
        quote(&out.join("array.sbatch").display().to_string()),
        quote(&out.join("merge.sbatch").display().to_string()),
    );
    Ok(SlurmScripts {
        array,
        merge,
        submit,
    })
}

/// `mmi slurm`.
pub fn run_slurm(args: &SlurmArgs, quiet: bool) -> anyhow::Result<()> {
    if args.shards < 1 || args.shards > 100_000 {
        return Err(
            InputError(format!("--shards {}: must lie in [1, 100000]", args.shards)).into(),
        );
    }
    let exp = Experiment::load(&args.experiment)?;
    let mmi = std::env::current_exe().context("locating the mmi binary")?;
    let out = abs(&args.out)?;
    let s = scripts(args, &exp, &mmi, &out)?;
    // shared folders (crate::io::out): the shards add their parts to `parts/`, Slurm its logs
    // to `logs/`, the merge job writes `result/`; nothing mmi did not write is overwritten
    let scripts_names = ["array.sbatch", "merge.sbatch", "submit.sh"];
    let root = SharedDir::open(&out, "slurm", &scripts_names)?;
    let parts = SharedDir::open(&out.join("parts"), "slurm", &["experiment.toml"])?;
    std::fs::create_dir_all(out.join("logs"))
        .with_context(|| format!("creating {}", out.join("logs").display()))?;
    // the merge of check parts finds the experiment beside them and checks its hash
    let exp_bytes = std::fs::read(&args.experiment)
        .map_err(|e| InputError(format!("{}: cannot read: {e}", args.experiment.display())))?;
    parts.write("experiment.toml", &exp_bytes)?;
    root.write_str("array.sbatch", &s.array)?;
    root.write_str("merge.sbatch", &s.merge)?;
    root.write_str("submit.sh", &s.submit)?;
    if args.submit {
        let have = std::process::Command::new("sh")
            .args(["-c", "command -v sbatch"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false);
        if !have {
            return Err(InputError("--submit: sbatch is not on the PATH".into()).into());
        }
        let st = std::process::Command::new("bash")
            .arg(out.join("submit.sh"))
            .status()
            .context("running submit.sh")?;
        if !st.success() {
            anyhow::bail!("submit.sh failed ({st})");
        }
    } else if !quiet {
        eprintln!(
            "wrote {}; submit with: bash {}",
            out.display(),
            out.join("submit.sh").display()
        );
    }
    Ok(())
}
