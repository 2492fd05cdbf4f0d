//! The checks of a `[sensitivity]` section (and of `mmi sensitivity`'s flags): the base sample
//! count of the Saltelli design, the number of parameters it can take, and the outputs, named
//! by the numeric columns of `runs.csv` ([`output_columns`]) or the drawn parameters. The
//! design and the estimators are in `crate::montecarlo::sobol_indices`, the column values in
//! `crate::montecarlo::sensitivity` (whose table of getters is tested to name exactly these
//! columns, in this order). `runs.csv`'s column list lives here, below the writer, because the
//! experiment file's outputs are checked against it.
use super::{ReferenceKind, SensitivityOptions};

/// The columns of `runs.csv` after `index`, `seed` and the drawn parameters, in order.
pub const RUNS_CSV_COLUMNS: &[&str] = &[
    "stop",
    "diverged_at_s",
    "tip_rms_error_m",
    "tip_max_error_m",
    "residual_vibration_m",
    "settling_time_s",
    "overshoot_fraction",
    "peak_command_n",
    "saturated_fraction",
    "chatter_hz",
    "chatter_amplitude_n",
    "decay_ratio_max_output",
    "decay_ratio_max_base",
    "decay_ratio_max_actuator",
    "decay_pass_output",
    "decay_pass_base",
    "decay_pass_actuator",
    "saturation_pass",
    "paper_pass",
    "theorem1",
    "ground_truth",
    "robustness",
];

/// The numeric columns of `runs.csv` an output may name (the drawn parameters aside):
/// `index`, `seed`, then [`RUNS_CSV_COLUMNS`] but `stop` (the run's end, a word).
pub fn output_columns() -> impl Iterator<Item = &'static str> {
    ["index", "seed"]
        .into_iter()
        .chain(RUNS_CSV_COLUMNS.iter().copied().filter(|c| *c != "stop"))
}

/// Base samples when neither the section nor `--samples` gives them.
pub const DEFAULT_SAMPLES: usize = 64;

/// Smallest number of base samples `N`.
pub const MIN_SAMPLES: usize = 16;

/// Largest number of base samples `N` (the Sobol sequence of `sobol_burley` has 2^16 points).
pub const MAX_SAMPLES: usize = 1 << 16;

/// Most parameters: the design needs `2 d` of the sequence's 256 dimensions.
pub const MAX_PARAMS: usize = 128;

/// Check a number of base samples: a power of two in `[16, 65536]`.
pub fn check_samples(n: usize) -> Result<(), String> {
    if !(MIN_SAMPLES..=MAX_SAMPLES).contains(&n) || !n.is_power_of_two() {
        return Err(format!(
            "{n} base samples: must be a power of two from {MIN_SAMPLES} to {MAX_SAMPLES} (the Sobol sequence is balanced at powers of two)"
        ));
    }
    Ok(())
}

/// Check a number of uncertain parameters for the design: at least one, at most
/// [`MAX_PARAMS`].
pub fn check_params(d: usize) -> Result<(), String> {
    if d == 0 {
        return Err("no uncertain parameter: the sensitivity of what?".into());
    }
    if d > MAX_PARAMS {
        return Err(format!(
            "{d} uncertain parameters: at most {MAX_PARAMS} (the design uses 2 d Sobol dimensions of 256)"
        ));
    }
    Ok(())
}

/// Check one output name against `runs.csv`'s numeric columns and the drawn parameters
/// (`params`, their `runs.csv` names); the error says what the numeric columns are.
pub fn check_output(name: &str, params: &[String]) -> Result<(), String> {
    if output_columns().any(|c| c == name) || params.iter().any(|p| p == name) {
        return Ok(());
    }
    Err(format!(
        "unknown output {name:?}: not a numeric column of runs.csv (one of {}, or a drawn parameter such as {})",
        output_columns().collect::<Vec<_>>().join(", "),
        params.first().map_or("plant.<name>", |s| s.as_str())
    ))
}

/// Check the outputs: known, not repeated, at least one.
pub fn check_outputs(outputs: &[String], params: &[String]) -> Result<(), String> {
    if outputs.is_empty() {
        return Err("no output named".into());
    }
    for (i, o) in outputs.iter().enumerate() {
        check_output(o, params)?;
        if outputs[..i].contains(o) {
            return Err(format!("output {o:?} is listed twice"));
        }
    }
    Ok(())
}

/// Validate a `[sensitivity]` section against the experiment's uncertain parameters
/// (`params`, their `runs.csv` names): `Err((field, value, reason))`.
pub fn validate_options(
    o: &SensitivityOptions,
    params: &[String],
) -> Result<(), (String, String, String)> {
    if params.is_empty() {
        return Err((
            "sensitivity".into(),
            "(section present)".into(),
            "the experiment has no uncertain parameter ([uncertainty] is empty or all fixed): there is nothing to be sensitive to".into(),
        ));
    }
    if let Some(n) = o.samples {
        check_samples(n).map_err(|r| ("sensitivity.samples".into(), n.to_string(), r))?;
    }
    if o.reference == Some(ReferenceKind::File) {
        return Err((
            "sensitivity.reference".into(),
            "\"file\"".into(),
            "the sensitivity runs the harmonic or the rectangular reference".into(),
        ));
    }
    if !o.outputs.is_empty() {
        check_outputs(&o.outputs, params)
            .map_err(|r| ("sensitivity.outputs".into(), format!("{:?}", o.outputs), r))?;
    }
    check_samples(o.samples.unwrap_or(DEFAULT_SAMPLES))
        .and_then(|()| check_params(params.len()))
        .map_err(|r| {
            (
                "sensitivity".into(),
                format!("{} parameters", params.len()),
                r,
            )
        })?;
    Ok(())
}
