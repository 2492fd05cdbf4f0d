//! The figures of `mmi compare`: one bar chart per tracking metric (median, whisker to the 95th
//! percentile), the verdicts (share of draws meeting the ground truth, share passing the
//! decisive test), and the nominal responses of every controller overlaid (tip and command).
use super::plot::save_both;
use super::stability_figs::{BarGroup, BarValue, CompareBars, Responses, TimeSeries};
use crate::config::ControllerKind;
use crate::montecarlo::compare::{CompareResult, ControllerSummary};
use crate::sim::Trace;
use std::path::Path;

/// The tip responses are drawn from every this many samples.
pub const TIP_STRIDE: usize = 4;

/// The nominal responses are drawn over the first this many seconds.
pub const RESPONSE_WINDOW_S: f64 = 5.0;

type Getter = fn(&ControllerSummary) -> (Option<f64>, Option<f64>);

/// The metrics drawn: stem, axis label, scale to the axis unit, getter.
const METRICS: [(&str, &str, f64, Getter); 5] = [
    ("compare_tip_rms", "tip RMS error (mm)", 1e3, |c| {
        (c.tip_rms_error_m, c.tip_rms_error_m_p95)
    }),
    ("compare_residual", "residual vibration (mm)", 1e3, |c| {
        (c.residual_vibration_m, c.residual_vibration_m_p95)
    }),
    ("compare_settling", "settling time (s)", 1.0, |c| {
        (c.settling_time_s, c.settling_time_s_p95)
    }),
    ("compare_overshoot", "overshoot (%)", 100.0, |c| {
        (c.overshoot_fraction, c.overshoot_fraction_p95)
    }),
    ("compare_saturated", "saturated samples (%)", 100.0, |c| {
        (c.saturated_fraction, c.saturated_fraction_p95)
    }),
];

/// Write the comparison figures (PNG and SVG) into `out`; returns the stems written. A metric
/// no controller has (the settling time of a harmonic reference) is left out.
pub fn compare_figures(
    out: &Path,
    r: &CompareResult,
    order: &[ControllerKind],
    nominal: &[(ControllerKind, Trace)],
    u_max: f64,
) -> anyhow::Result<Vec<String>> {
    let mut stems = Vec::new();
    let summaries: Vec<(&str, &ControllerSummary)> = order
        .iter()
        .filter_map(|k| r.controllers.get(k.as_str()).map(|c| (k.as_str(), c)))
        .collect();
    let what = format!(
        "{} plant, {} reference, {} draws",
        r.plant, r.reference, r.runs
    );
    for (stem, label, scale, get) in METRICS {
        // a chart of zeros says nothing a table does not (saturation on the harmonic reference)
        let all_zero = summaries.iter().all(|(_, c)| {
            let (m, p) = get(c);
            m.unwrap_or(0.0) == 0.0 && p.unwrap_or(0.0) == 0.0
        });
        if all_zero {
            continue;
        }
        let groups: Vec<BarGroup> = summaries
            .iter()
            .filter_map(|(name, c)| {
                let (m, p) = get(c);
                m.map(|m| BarGroup {
                    name: name.to_string(),
                    bars: vec![BarValue {
                        value: m * scale,
                        whisker: p.map(|p| (m * scale, p * scale)),
                    }],
                })
            })
            .collect();
        if groups.is_empty() {
            continue;
        }
        // a log axis when the controllers differ by orders of magnitude
        let pos: Vec<f64> = groups
            .iter()
            .map(|g| g.bars[0].value)
            .filter(|v| *v > 0.0)
            .collect();
        let (lo, hi) = pos
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
        let log_y = pos.len() == groups.len() && hi / lo > 30.0;
        let fig = CompareBars {
            y_desc: label.to_string(),
            x_desc: String::new(),
            value_names: vec!["median (whisker: 95th percentile)".into()],
            groups,
            log_y,
            title: format!("{label}: {what}"),
        };
        save_both(out, stem, (900, 560), &fig)?;
        stems.push(stem.to_string());
    }
    let verdicts = CompareBars {
        y_desc: "share of draws (%)".into(),
        x_desc: String::new(),
        value_names: vec![
            "meet the ground truth".into(),
            "pass the decisive Theorem 1 test".into(),
        ],
        groups: summaries
            .iter()
            .map(|(name, c)| BarGroup {
                name: name.to_string(),
                bars: vec![
                    BarValue {
                        value: 100.0 * c.stable_fraction,
                        whisker: None,
                    },
                    BarValue {
                        value: 100.0 * c.theorem1_pass_fraction,
                        whisker: None,
                    },
                ],
            })
            .collect(),
        log_y: false,
        title: format!("Verdicts: {what}"),
    };
    save_both(out, "compare_verdicts", (900, 560), &verdicts)?;
    stems.push("compare_verdicts".into());

    // nominal responses over the first RESPONSE_WINDOW_S (the pattern repeats; report size)
    let shown = |tr: &Trace| -> Vec<crate::sim::Sample> {
        tr.samples
            .iter()
            .filter(|s| s.t <= RESPONSE_WINDOW_S)
            .copied()
            .collect()
    };
    // name, t, tip y, command u
    type Columns<'a> = (&'a str, Vec<f64>, Vec<f64>, Vec<f64>);
    let cols: Vec<Columns> = nominal
        .iter()
        .map(|(k, tr)| {
            let v = shown(tr);
            let t = v.iter().map(|s| s.t).collect();
            let y = v.iter().map(|s| s.y).collect();
            let u = v.iter().map(|s| s.u).collect();
            (k.as_str(), t, y, u)
        })
        .collect();
    // the tip moves slowly (its fastest content is the first mode, ~16 Hz): every
    // TIP_STRIDE-th sample draws it faithfully at a fraction of the file size; the command
    // keeps every sample (its chatter, if any, is what that figure must show)
    let tip_cols: Vec<(Vec<f64>, Vec<f64>)> = cols
        .iter()
        .map(|(_, t, y, _)| {
            (
                t.iter().step_by(TIP_STRIDE).copied().collect(),
                y.iter().step_by(TIP_STRIDE).copied().collect(),
            )
        })
        .collect();
    if let Some((_, tr)) = nominal.first() {
        let v = shown(tr);
        let t_ref: Vec<f64> = v.iter().map(|s| s.t).collect();
        let y_ref: Vec<f64> = v.iter().map(|s| s.y_d).collect();
        let tip = Responses {
            y_desc: "tip position y (m)",
            series: cols
                .iter()
                .zip(&tip_cols)
                .map(|((n, ..), (t, y))| TimeSeries { name: n, t, y })
                .collect(),
            reference: Some(TimeSeries {
                name: "reference y_d",
                t: &t_ref,
                y: &y_ref,
            }),
            bound: None,
            title: format!(
                "Tip, nominal {} plant, {} reference (first {RESPONSE_WINDOW_S} s)",
                r.plant, r.reference
            ),
        };
        save_both(out, "compare_tip", (1200, 640), &tip)?;
        stems.push("compare_tip".into());
        let cmd = Responses {
            y_desc: "command u (N)",
            series: cols
                .iter()
                .map(|(n, t, _, u)| TimeSeries { name: n, t, y: u })
                .collect(),
            reference: None,
            bound: Some(u_max),
            title: format!(
                "Command, nominal {} plant, {} reference (first {RESPONSE_WINDOW_S} s)",
                r.plant, r.reference
            ),
        };
        save_both(out, "compare_command", (1200, 640), &cmd)?;
        stems.push("compare_command".into());
    }
    Ok(stems)
}
