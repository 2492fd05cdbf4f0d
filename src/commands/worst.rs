//! `mmi worst`: the plant of the uncertainty box with the lowest robustness score (see
//! [`crate::montecarlo::worst`]), written as `worst.json` and Figure 8 of that plant.
use crate::cli::WorstArgs;
use crate::commands::InputError;
use crate::config::{Experiment, ReferenceKind};
use crate::montecarlo::worst::{worst, worst_table, WorstReport, WorstSpec};
use crate::sim::run::RunContext;
use anyhow::Context as _;
use std::path::Path;

/// Create an output folder of these commands (`worst/`, `fragility/` in `mmi run`'s report).
pub(crate) fn prepare_out(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}

/// Write `worst.json` and Figure 8 of the worst plant (`worst_fig8.png/.svg`); the stems
/// written.
pub fn write_worst(
    dir: &Path,
    r: &WorstReport,
    trace: Option<&crate::sim::Trace>,
    u_max: f64,
    figures: bool,
) -> anyhow::Result<Vec<String>> {
    prepare_out(dir)?;
    crate::io::write_json(&dir.join("worst.json"), r)
        .with_context(|| format!("writing {}", dir.join("worst.json").display()))?;
    let mut stems = Vec::new();
    if let (true, Some(tr)) = (figures, trace) {
        let fig = crate::report::figures::Fig8Time {
            trace: tr,
            opts: crate::report::figures::Fig8Options {
                u_max,
                title: format!(
                    "worst plant ({}, {}, level {}, rho {:.3}): tracking (Figure 8)",
                    r.plant.as_str(),
                    r.reference,
                    r.level,
                    r.score
                ),
                ..Default::default()
            },
        };
        crate::report::plot::save_both(dir, "worst_fig8", (1100, 760), &fig)?;
        stems.push("worst_fig8".to_string());
    }
    Ok(stems)
}

/// `mmi worst`.
pub fn run_worst(args: &WorstArgs, quiet: bool) -> anyhow::Result<()> {
    let mut exp = Experiment::load(&args.experiment)?;
    if let Some(s) = args.seed {
        exp.seed = s;
    }
    if args.budget == 0 {
        return Err(InputError("--budget must be at least 1".into()).into());
    }
    if args.target.reference == ReferenceKind::File {
        return Err(
            InputError("mmi worst runs the harmonic or the rectangular reference".into()).into(),
        );
    }
    exp.uncertainty
        .at_level(args.level)
        .map_err(|why| InputError(format!("--level: {why}")))?;
    // --out checked before the runs (crate::io::out)
    let staged = crate::io::out::OutDir::prepare(&args.out, "worst")?;
    let ctx = RunContext::new(&exp, false)?;
    let spec = WorstSpec {
        budget: args.budget,
        plant: args.target.plant,
        reference: args.target.reference,
        level: args.level,
        stop_at_failure: false,
    };
    let (r, trace) = worst(&ctx, &spec, quiet)?;
    write_worst(
        staged.path(),
        &r,
        trace.as_ref(),
        exp.plant.u_max,
        !args.no_figures,
    )?;
    let out = staged.finish()?;
    print!("{}", worst_table(&r));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
