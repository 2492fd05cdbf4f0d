//! `mmi simulate`: one run of an experiment written to a folder (trace, metrics, figures).
use crate::cli::SimulateArgs;
use crate::config::{Experiment, PlantKind};
use crate::sim::run::RunContext;

/// `mmi simulate`.
pub fn run_simulate(args: &SimulateArgs, quiet: bool) -> anyhow::Result<()> {
    let exp = Experiment::load(&args.experiment)?;
    let reference = exp.reference(args.reference)?;
    // refused (exit 2) when --out holds anything mmi did not write (crate::io::out)
    let staged = crate::io::out::OutDir::prepare(&args.out, "simulate")?;
    let ctx = RunContext::new(&exp, args.plant == PlantKind::Fe)?;
    let setup = ctx.setup(reference, Vec::new(), exp.seed);
    let (trace, m) = ctx.run(args.plant, args.controller, &exp.plant, &setup)?;
    let out = staged.path();
    if args.no_figures {
        crate::report::timeseries::write_timeseries_csv(&out.join("timeseries.csv"), &trace)?;
    } else {
        let title = format!(
            "{} / {} / {}",
            args.plant.as_str(),
            args.controller.as_str(),
            setup.reference.name()
        );
        crate::report::run::write_run(
            out,
            &crate::report::run::RunReport {
                trace: &trace,
                metrics: &m,
                u_max: exp.plant.u_max,
                fig2_lam: 1.0,
                title,
                size: (1200, 800),
                fig6_instants: None,
            },
        )?;
    }
    // metrics.json: the metrics at the top level, plus what produced them
    let mut json = serde_json::to_value(&m)?;
    if let Some(obj) = json.as_object_mut() {
        obj.insert("experiment".into(), exp.name.clone().into());
        obj.insert("hash".into(), exp.hash.clone().into());
        obj.insert("seed".into(), exp.seed.into());
        obj.insert("plant".into(), args.plant.as_str().into());
        obj.insert("controller".into(), args.controller.as_str().into());
        obj.insert("stop_detail".into(), serde_json::to_value(&trace.stop)?);
        if args.plant == PlantKind::Fe {
            obj.insert("modes".into(), ctx.modes.into());
        }
        if let Some(g) = &ctx.gauges {
            obj.insert(
                "gauges".into(),
                serde_json::json!({ "coeffs": g.coeffs, "fit": g.fit, "validation": g.validation }),
            );
        }
    }
    crate::io::write_json(&out.join("metrics.json"), &json)?;
    let out = staged.finish()?;
    if trace.stop.diverged() {
        eprintln!("warning: the run {}", trace.stop);
    }
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    println!(
        "{} {} {}: tip RMS error {} residual {} settling {} overshoot {} peak |u| {} saturated {} stop {}",
        args.plant.as_str(),
        args.controller.as_str(),
        setup.reference.name(),
        fmt_opt(m.tip_rms_error_m, 1e3, "mm"),
        fmt_opt(m.residual_vibration_m, 1e3, "mm"),
        fmt_opt(m.settling_time_s, 1.0, "s"),
        fmt_opt(m.overshoot_fraction, 100.0, "%"),
        fmt_opt(m.peak_command_n, 1.0, "N"),
        fmt_opt(m.saturated_fraction, 100.0, "%"),
        trace.stop.label(),
    );
    Ok(())
}

fn fmt_opt(v: Option<f64>, scale: f64, unit: &str) -> String {
    v.map_or("n/a".into(), |x| format!("{:.4} {unit}", x * scale))
}
