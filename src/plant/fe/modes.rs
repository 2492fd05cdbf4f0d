//! How many modes the modal plant keeps: modes are added until one more changes the tip
//! response of a representative forced run by less than the tolerance (RMS of the change over
//! RMS of the response). Also `mmi modes`, which prints the frequencies beside the exact
//! frequency equation and the rigid equivalent, and the convergence table.
use super::model::{exact_frequencies_hz, FeModel};
use super::plant::FePlant;
use super::FeError;
use crate::plant::Plant;
use serde::Serialize;
use std::f64::consts::PI;

/// Description of the forced run the mode count is judged on.
pub const CONVERGENCE_RUN: &str = "2 s, cart under a PD force (kp 400 N/m, kd 120 N s/m) \
    tracking a 0.1 m square wave at 1 Hz through the actuator; tip deflection per sample";

/// Most modes tried by the automatic count.
const MAX_MODES: usize = 40;

/// One row of the convergence table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConvergenceRow {
    /// Modes kept.
    pub modes: usize,
    /// Frequency of the highest kept mode, Hz.
    pub highest_hz: f64,
    /// RMS of the tip deflection, m.
    pub tip_rms_m: f64,
    /// RMS change of the tip response from `modes - 1` to `modes` modes, over the RMS
    /// response with `modes` (NaN for the first row).
    pub rel_change: f64,
}

/// The outcome of the automatic mode count.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModeConvergence {
    /// Modes chosen: the smallest `n` for which adding mode `n + 1` changes the tip response by
    /// less than the tolerance.
    pub chosen: usize,
    /// The tolerance.
    pub tolerance: f64,
    /// The forced run compared.
    pub run: &'static str,
    /// One row per mode count tried.
    pub table: Vec<ConvergenceRow>,
}

/// Tip deflection, one value per sample, of the representative forced run with `modes` modes.
pub fn convergence_response(
    model: &FeModel,
    modes: usize,
    sample_period: f64,
    substeps: usize,
) -> Result<Vec<f64>, FeError> {
    let mut plant = FePlant::from_model(model, modes, sample_period, substeps)?;
    let n = (2.0 / sample_period).round() as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * sample_period;
        let r = if (2.0 * PI * t).sin() >= 0.0 {
            0.1
        } else {
            -0.1
        };
        let o = plant.outputs();
        let u = 400.0 * (r - o.x) - 120.0 * o.xd;
        plant.advance(u, 0.0);
        let w = plant.tip_deflection();
        if !w.is_finite() {
            return Err(FeError::Diverged {
                what: "mode-convergence",
                sample: k,
            });
        }
        out.push(w);
    }
    Ok(out)
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}

/// Choose the mode count by convergence of the tip response (see [`CONVERGENCE_RUN`]).
pub fn choose_modes(
    model: &FeModel,
    tolerance: f64,
    sample_period: f64,
    substeps: usize,
) -> Result<ModeConvergence, FeError> {
    if !(tolerance.is_finite() && tolerance > 0.0) {
        return Err(FeError::Invalid {
            field: "fe.mode_tolerance".into(),
            value: tolerance,
            reason: "must be finite and positive",
        });
    }
    let max = model.modes_available().min(MAX_MODES);
    let hz = model.frequencies_hz();
    let mut prev = convergence_response(model, 1, sample_period, substeps)?;
    let mut table = vec![ConvergenceRow {
        modes: 1,
        highest_hz: hz[0],
        tip_rms_m: rms(prev.iter().copied()),
        rel_change: f64::NAN,
    }];
    let mut last = f64::NAN;
    for m in 2..=max {
        let cur = convergence_response(model, m, sample_period, substeps)?;
        let scale = rms(cur.iter().copied());
        last = rms(cur.iter().zip(&prev).map(|(a, b)| a - b)) / scale;
        table.push(ConvergenceRow {
            modes: m,
            highest_hz: hz[m - 1],
            tip_rms_m: scale,
            rel_change: last,
        });
        if last < tolerance {
            return Ok(ModeConvergence {
                chosen: m - 1,
                tolerance,
                run: CONVERGENCE_RUN,
                table,
            });
        }
        prev = cur;
    }
    Err(FeError::NoConvergence {
        tried: max,
        tolerance,
        last_change: last,
    })
}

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
