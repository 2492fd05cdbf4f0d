//! The strain gauges' tip estimate (P21), `w_tip_hat = a0 + a1 eps_1 + a2 eps_2`: coefficients
//! by least squares (SVD) over a calibration run, judged on a second run with another seed.
use super::model::FeModel;
use super::plant::FePlant;
use super::FeError;
use crate::plant::{PhysicalParams, Plant};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

/// Length of each calibration and validation run, s.
pub const CALIBRATION_SECONDS: f64 = 5.0;

/// Quality of a tip estimate over one run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FitStats {
    /// Mean of `estimate - true`, m.
    pub bias: f64,
    /// RMS of `estimate - true`, m.
    pub rms_error: f64,
    /// Coefficient of determination `1 - SS_res / SS_tot`.
    pub r2: f64,
    /// RMS of the true tip deflection, m (the scale of the other numbers).
    pub rms_tip: f64,
}

/// The gauge calibration: coefficients, the fit on the calibration run, the check on an
/// independent validation run, and that run's series (for the gauge-estimate figure).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GaugeCalibration {
    /// `[a0, a1, a2]` of (P21): m, m per unit strain, m per unit strain.
    pub coeffs: [f64; 3],
    /// Modes of the plant used.
    pub modes: usize,
    /// Seed of the calibration run (the validation run uses `seed + 1`).
    pub seed: u64,
    /// Fit statistics on the calibration run.
    pub fit: FitStats,
    /// Statistics of the estimate on the validation run.
    pub validation: FitStats,
    /// Validation run: time, s.
    pub t: Vec<f64>,
    /// Validation run: true tip deflection, m.
    pub true_tip: Vec<f64>,
    /// Validation run: gauge estimate of the tip deflection, m.
    pub estimated_tip: Vec<f64>,
}

/// The tip deflection estimated from the two gauge strains, (P21).
pub fn estimate_tip(coeffs: &[f64; 3], gauges: [f64; 2]) -> f64 {
    coeffs[0] + coeffs[1] * gauges[0] + coeffs[2] * gauges[1]
}

/// A random excitation run: the cart held near the origin by a PD force on a random
/// piecewise-constant reference (levels +/-0.1 m held 0.05-0.3 s), plus first-order low-passed
/// (20 Hz) white noise on the command, 100 N RMS. Returns (tip deflection, gauges) per sample.
fn excitation_run(
    plant: &mut FePlant,
    sample_period: f64,
    seed: u64,
) -> Result<(Vec<f64>, Vec<[f64; 2]>), FeError> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let n = (CALIBRATION_SECONDS / sample_period).round() as usize;
    plant.reset(&Default::default());
    let (mut r, mut hold_until, mut noise) = (0.0, 0.0, 0.0);
    let a = (-2.0 * std::f64::consts::PI * 20.0 * sample_period).exp();
    // stationary RMS of the low-passed noise is sigma * sqrt((1-a)/(1+a)) times the input's
    let gain = 100.0 / ((1.0 - a) / (1.0 + a)).sqrt();
    let (mut tip, mut gauges) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let t = k as f64 * sample_period;
        if t >= hold_until {
            let z: f64 = StandardNormal.sample(&mut rng);
            let h: f64 = rand::Rng::random_range(&mut rng, 0.05..0.3);
            r = 0.1 * z.clamp(-1.0, 1.0);
            hold_until = t + h;
        }
        let z: f64 = StandardNormal.sample(&mut rng);
        noise = a * noise + (1.0 - a) * gain * z;
        let o = plant.outputs();
        plant.advance(400.0 * (r - o.x) - 120.0 * o.xd + noise, 0.0);
        let o = plant.outputs();
        if !o.is_finite() {
            return Err(FeError::Diverged {
                what: "gauge-calibration",
                sample: k,
            });
        }
        tip.push(o.tip_deflection());
        gauges.push(o.gauges);
    }
    Ok((tip, gauges))
}

fn stats(truth: &[f64], est: &[f64]) -> FitStats {
    let n = truth.len().max(1) as f64;
    let mean = truth.iter().sum::<f64>() / n;
    let ss_tot: f64 = truth.iter().map(|v| (v - mean).powi(2)).sum();
    let err: Vec<f64> = est.iter().zip(truth).map(|(e, t)| e - t).collect();
    let ss_res: f64 = err.iter().map(|e| e * e).sum();
    FitStats {
        bias: err.iter().sum::<f64>() / n,
        rms_error: (ss_res / n).sqrt(),
        r2: 1.0 - ss_res / ss_tot,
        rms_tip: (truth.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
    }
}

/// Least squares `tip ~ a0 + a1 eps1 + a2 eps2` by SVD, columns scaled to unit RMS first
/// (strains are ~1e-4, the constant 1: unscaled, the SVD threshold would see them as rank loss).
fn fit(tip: &[f64], gauges: &[[f64; 2]]) -> Result<[f64; 3], FeError> {
    let n = tip.len();
    let scale = |j: usize| {
        let s = (gauges.iter().map(|g| g[j] * g[j]).sum::<f64>() / n.max(1) as f64).sqrt();
        if s > 0.0 {
            s
        } else {
            1.0
        }
    };
    let (s1, s2) = (scale(0), scale(1));
    let x = DMatrix::from_fn(n, 3, |i, j| match j {
        0 => 1.0,
        1 => gauges[i][0] / s1,
        _ => gauges[i][1] / s2,
    });
    let y = DVector::from_column_slice(tip);
    let c = x
        .svd(true, true)
        .solve(&y, 1e-12)
        .map_err(|_| FeError::NotPositiveDefinite {
            what: "gauge least-squares system",
        })?;
    Ok([c[0], c[1] / s1, c[2] / s2])
}

/// Calibrate the gauge estimate on `model` with `modes` modes: fit on a random run of
/// [`CALIBRATION_SECONDS`] seeded with `seed`, validate on one seeded with `seed + 1`.
pub fn calibrate_gauges_with(
    model: &FeModel,
    modes: usize,
    sample_period: f64,
    substeps: usize,
    seed: u64,
) -> Result<GaugeCalibration, FeError> {
    let mut plant = FePlant::from_model(model, modes, sample_period, substeps)?;
    let (tip, g) = excitation_run(&mut plant, sample_period, seed)?;
    let coeffs = fit(&tip, &g)?;
    let est: Vec<f64> = g.iter().map(|&gi| estimate_tip(&coeffs, gi)).collect();
    let fit_stats = stats(&tip, &est);
    let (vtip, vg) = excitation_run(&mut plant, sample_period, seed.wrapping_add(1))?;
    let vest: Vec<f64> = vg.iter().map(|&gi| estimate_tip(&coeffs, gi)).collect();
    let validation = stats(&vtip, &vest);
    let t = (1..=vtip.len()).map(|k| k as f64 * sample_period).collect();
    Ok(GaugeCalibration {
        coeffs,
        modes,
        seed,
        fit: fit_stats,
        validation,
        t,
        true_tip: vtip,
        estimated_tip: vest,
    })
}

/// Build the model of `p`, choose the mode count as `fe` says, and calibrate the gauges
/// ([`calibrate_gauges_with`]).
pub fn calibrate_gauges(
    p: &PhysicalParams,
    fe: &super::FeOptions,
    sample_period: f64,
    substeps: usize,
    seed: u64,
) -> Result<GaugeCalibration, FeError> {
    let (model, modes) = super::model_and_modes(p, fe, sample_period, substeps)?;
    calibrate_gauges_with(&model, modes, sample_period, substeps, seed)
}
