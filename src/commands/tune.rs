//! `mmi tune`: one reproducible search of a controller's parameters (see
//! [`crate::montecarlo::tune`]), written as `tune.json` and `best.toml`.
use super::progress::Terminal;
use crate::cli::{Exponents, TuneReference};
use crate::commands::InputError;
use crate::config::{ControllerKind, Experiment, ReferenceKind};
use crate::montecarlo::tune::*;
use anyhow::Context as _;

/// `mmi tune`.
pub fn run_tune(args: &crate::cli::TuneArgs, quiet: bool) -> anyhow::Result<()> {
    if args.budget == 0 {
        return Err(InputError("--budget must be at least 1".into()).into());
    }
    if args.draws == 0 {
        return Err(InputError("--draws must be at least 1".into()).into());
    }
    let exp = Experiment::load(&args.experiment)?;
    let references = match args.reference {
        TuneReference::Harmonic => vec![ReferenceKind::Harmonic],
        TuneReference::Rectangular => vec![ReferenceKind::Rectangular],
        TuneReference::Both => {
            vec![ReferenceKind::Harmonic, ReferenceKind::Rectangular]
        }
    };
    let exponents = args.exponents == Exponents::Free;
    if exponents && args.controller != ControllerKind::Mmi {
        return Err(InputError(format!(
            "--exponents free is MMI's (gam, nu of its generalized functions); {} has none",
            args.controller.as_str()
        ))
        .into());
    }
    let staged = crate::io::out::OutDir::prepare(&args.out, "tune")?;
    let spec = TuneSpec {
        controller: args.controller,
        budget: args.budget,
        draws: args.draws,
        references,
        exponents,
        seed: args.seed.unwrap_or(exp.seed),
    };
    let (result, cfg) = tune(&exp, &spec, &Terminal::unless(quiet))?;
    crate::io::write_json(&staged.path().join("tune.json"), &result)
        .context("writing tune.json")?;
    crate::io::write_atomic_str(
        &staged.path().join("best.toml"),
        &best_toml(args.controller, &cfg, &result, &exp.plant),
    )
    .context("writing best.toml")?;
    let out = staged.finish()?;
    println!(
        "{}: best score {:.6} of {} evaluations (candidate 0: {:.6}){}",
        result.controller,
        result.best_score,
        result.evaluations,
        result.history[0].score,
        if result.history.iter().any(|h| h.meets_bounds) {
            ""
        } else {
            "; no candidate met every ground-truth bound on the nominal plant"
        }
    );
    for (n, v) in &result.best {
        println!("  {n} = {v}");
    }
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
