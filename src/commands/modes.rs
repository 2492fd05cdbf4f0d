//! `mmi modes`: the FE beam's frequencies beside the exact frequency equation and the rigid
//! equivalent, and the mode count the plant keeps.
use crate::plant::fe::{choose_modes, exact_frequencies_hz, FeModel, ModeConvergence};
use serde::Serialize;
use std::f64::consts::PI;

#[derive(Serialize)]
struct ModesJson {
    fe_hz: Vec<f64>,
    exact_hz: Vec<f64>,
    rigid_hz: f64,
    modes_kept: usize,
    mode_choice: String,
    convergence: Option<ModeConvergence>,
}

/// `mmi modes`: FE frequencies beside the exact frequency equation and the rigid equivalent,
/// and the number of modes the plant keeps (with the convergence table when automatic).
pub fn run_modes(args: &crate::cli::ModesArgs) -> anyhow::Result<()> {
    let exp = crate::config::Experiment::load(&args.experiment)?;
    // the lowest modes by subspace iteration: cheaper, and ~20x closer to the exact roots on
    // mode 1 than the dense solver, whose round-off spans all 200 eigenvalues
    let dofs = 2 * exp.fe.elements;
    let count = args.count.clamp(1, dofs);
    let model = FeModel::build_lowest(&exp.plant, &exp.fe, count.max(16).min(dofs))?;
    let fe_hz: Vec<f64> = model.frequencies_hz()[..count].to_vec();
    let exact_hz = exact_frequencies_hz(&exp.plant, count);
    let rigid_hz = exp.plant.rigid_omega() / (2.0 * PI);
    let (modes_kept, convergence) = if exp.fe.modes == 0 {
        let c = choose_modes(
            &model,
            exp.fe.mode_tolerance,
            exp.sim.sample_period,
            exp.sim.substeps,
        )?;
        (c.chosen, Some(c))
    } else {
        (exp.fe.modes, None)
    };
    let mode_choice = match &convergence {
        Some(c) => format!(
            "automatic: {} modes, the first count for which one more mode changes the tip response by < {:e} relative ({})",
            c.chosen, c.tolerance, c.run
        ),
        None => format!("fixed by fe.modes = {modes_kept}"),
    };
    let mut out = std::io::stdout().lock();
    write_modes(
        &mut out,
        args.json,
        &ModesJson {
            fe_hz,
            exact_hz,
            rigid_hz,
            modes_kept,
            mode_choice,
            convergence,
        },
        exp.fe.elements,
    )?;
    Ok(())
}

fn write_modes(
    w: &mut impl std::io::Write,
    json: bool,
    m: &ModesJson,
    elements: usize,
) -> std::io::Result<()> {
    if json {
        let text = serde_json::to_string(m).map_err(std::io::Error::other)?;
        return writeln!(w, "{text}");
    }
    writeln!(w, "Clamped beam with tip mass, {elements} Hermite elements")?;
    writeln!(
        w,
        "{:>4}  {:>12}  {:>12}  {:>9}",
        "mode", "FE Hz", "exact Hz", "diff %"
    )?;
    for (i, f) in m.fe_hz.iter().enumerate() {
        match m.exact_hz.get(i) {
            Some(e) => writeln!(
                w,
                "{:>4}  {:>12.4}  {:>12.4}  {:>+10.2e}",
                i + 1,
                f,
                e,
                100.0 * (f - e) / e
            )?,
            None => writeln!(w, "{:>4}  {:>12.4}  {:>12}  {:>10}", i + 1, f, "-", "-")?,
        }
    }
    let f1 = m.fe_hz[0];
    writeln!(
        w,
        "rigid equivalent sqrt(k_e/m_e)/(2 pi) = {:.4} Hz ({:+.3} % of FE mode 1)",
        m.rigid_hz,
        100.0 * (m.rigid_hz - f1) / f1
    )?;
    writeln!(w, "modes kept: {}", m.mode_choice)?;
    if let Some(c) = &m.convergence {
        writeln!(
            w,
            "{:>5}  {:>12}  {:>12}  {:>12}",
            "modes", "highest Hz", "tip RMS m", "rel change"
        )?;
        for r in &c.table {
            writeln!(
                w,
                "{:>5}  {:>12.2}  {:>12.5e}  {:>12.3e}",
                r.modes, r.highest_hz, r.tip_rms_m, r.rel_change
            )?;
        }
    }
    Ok(())
}
