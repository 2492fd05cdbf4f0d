//! How many modes the modal plant keeps: modes are added until one more changes the tip
//! response of a representative forced run by less than the tolerance (RMS of the change over
//! RMS of the response). Also `mmi modes`, which prints the frequencies beside the exact
//! frequency equation and the rigid equivalent, and the convergence table.
use super::model::FeModel;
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
