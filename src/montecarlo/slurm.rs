//! `mmi slurm`: a ready Slurm job array for a sharded `mmi check` — one array task per shard,
//! numbered from 0 like Slurm's array indices and with the shard count written out (so that
//! re-submitting one index, `sbatch --array=K`, still means the same shard), and the merge as a
//! job that depends on the whole array.
use crate::cli::{InputError, SlurmArgs, SlurmCommand};
use crate::config::Experiment;
use anyhow::Context as _;
use std::path::{Path, PathBuf};

fn abs(p: &Path) -> anyhow::Result<PathBuf> {
    if p.is_absolute() {
        return Ok(p.to_path_buf());
    }
    Ok(std::env::current_dir()?.join(p))
}

fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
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
    let n = args.shards;
    let exp_path = abs(&args.experiment)?;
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
    let runs = args.runs.unwrap_or(exp.check.runs);
    let mut array = head(&format!("mmi-{}-check", exp.name));
    array += &format!("#SBATCH --array=0-{}\n", n - 1);
    array += &format!("#SBATCH --output={}/%A_%a.out\n", logs.display());
    array += "set -euo pipefail\n";
    array += &format!(
        "# shard ${{SLURM_ARRAY_TASK_ID}} of {n}; re-run one failed shard with: sbatch --array=K {}\n",
        out.join("array.sbatch").display()
    );
    array += &format!(
        "{} --quiet check {} --runs {runs} --plant {} --reference {} --shard \"${{SLURM_ARRAY_TASK_ID}}/{n}\" --out {}\n",
        quote(&mmi.display().to_string()),
        quote(&exp_path.display().to_string()),
        args.plant.as_str(),
        match args.reference {
            crate::config::ReferenceKind::Harmonic => "harmonic",
            crate::config::ReferenceKind::Rectangular => "rectangular",
            crate::config::ReferenceKind::File => "file",
        },
        quote(&parts.display().to_string()),
    );
    let mut merge = head(&format!("mmi-{}-merge", exp.name));
    merge += &format!("#SBATCH --output={}/merge-%j.out\n", logs.display());
    merge += "set -euo pipefail\n";
    let list: Vec<String> = (0..n)
        .map(|i| {
            quote(
                &parts
                    .join(format!("part-{i}-of-{n}.json"))
                    .display()
                    .to_string(),
            )
        })
        .collect();
    merge += &format!(
        "{} --quiet merge --out {} {}\n",
        quote(&mmi.display().to_string()),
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
    if args.command != SlurmCommand::Check {
        return Err(InputError(format!(
            "mmi slurm --command {:?}: only `check` is supported so far (the merge of sweep and compare shards is not built yet)",
            args.command
        ))
        .into());
    }
    if args.shards < 1 || args.shards > 100_000 {
        return Err(
            InputError(format!("--shards {}: must lie in [1, 100000]", args.shards)).into(),
        );
    }
    let exp = Experiment::load(&args.experiment)?;
    let mmi = std::env::current_exe().context("locating the mmi binary")?;
    let out = abs(&args.out)?;
    let s = scripts(args, &exp, &mmi, &out)?;
    std::fs::create_dir_all(out.join("parts"))?;
    std::fs::create_dir_all(out.join("logs"))?;
    // the merge finds the experiment beside the parts and checks its hash
    crate::io::write_atomic(
        &out.join("parts").join("experiment.toml"),
        &std::fs::read(&args.experiment)?,
    )?;
    crate::io::write_atomic_str(&out.join("array.sbatch"), &s.array)?;
    crate::io::write_atomic_str(&out.join("merge.sbatch"), &s.merge)?;
    crate::io::write_atomic_str(&out.join("submit.sh"), &s.submit)?;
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
