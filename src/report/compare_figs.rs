//! The figures of `mmi compare`: one bar chart per tracking metric (median, whisker to the 95th
//! percentile), the verdicts (share of draws meeting the ground truth, share passing the
//! decisive test), the trade-off across controllers (tip error against residual vibration and
//! peak command, medians with their 95 % ranges over the draws), and the nominal responses of
//! every controller overlaid (tip and command).
use super::figures::tick;
use super::plot::{de, line, save_both, Figure, FONT, LABEL_PX, TICK_PX};
use super::stability_figs::{BarGroup, BarValue, CompareBars, Responses, TimeSeries};
use super::ReportError;
use crate::config::ControllerKind;
use crate::montecarlo::compare::{CompareResult, ControllerSummary};
use crate::montecarlo::runner::RunRecord;
use crate::sim::Trace;
use crate::stats::quantile::quantile;
use plotters::coord::Shift;
use plotters::prelude::*;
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

/// One controller's marker of the trade-off figure: per axis the median and the 2.5 % and
/// 97.5 % quantiles over the draws.
#[derive(Clone, Debug, PartialEq)]
pub struct TradeoffPoint {
    /// The controller.
    pub name: String,
    /// Tip error (harmonic RMS, mm; with jumps, the worst settling time, s).
    pub tip: [f64; 3],
    /// Residual vibration, mm.
    pub residual: [f64; 3],
    /// Peak command, N.
    pub peak: [f64; 3],
}

/// The trade-off figure: two panels, tip error against residual vibration and against peak
/// command, log axes, one marker per controller with its 95 % ranges as bars.
pub struct Tradeoff {
    /// The markers.
    pub points: Vec<TradeoffPoint>,
    /// The tip error's axis label.
    pub tip_desc: String,
    /// Title.
    pub title: String,
}

/// `[q 0.025, median, q 0.975]` of the positive values (log axes), `None` when there are none.
fn range95(v: &[f64]) -> Option<[f64; 3]> {
    let v: Vec<f64> = v
        .iter()
        .copied()
        .filter(|x| *x > 0.0 && x.is_finite())
        .collect();
    Some([
        quantile(&v, 0.025)?,
        quantile(&v, 0.5)?,
        quantile(&v, 0.975)?,
    ])
}

/// The trade-off markers of the controllers' records (`has_jumps`: the tip error is the
/// settling time, else the harmonic RMS). A controller without a value on an axis is left out.
pub fn tradeoff_points(
    records: &[(ControllerKind, Vec<RunRecord>)],
    has_jumps: bool,
) -> Vec<TradeoffPoint> {
    records
        .iter()
        .filter_map(|(k, recs)| {
            let col = |f: &dyn Fn(&RunRecord) -> Option<f64>| -> Vec<f64> {
                recs.iter().filter_map(f).collect()
            };
            let tip = if has_jumps {
                range95(&col(&|r| r.settling_time_s))?
            } else {
                range95(&col(&|r| r.tip_rms_error_m.map(|v| v * 1e3)))?
            };
            Some(TradeoffPoint {
                name: k.as_str().to_string(),
                tip,
                residual: range95(&col(&|r| r.residual_vibration_m.map(|v| v * 1e3)))?,
                peak: range95(&col(&|r| r.peak_command_n))?,
            })
        })
        .collect()
}

fn log_range(v: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = v.fold((f64::INFINITY, 0.0f64), |(l, h), x| (l.min(x), h.max(x)));
    let (lo, hi) = if lo.is_finite() && hi > 0.0 {
        (lo, hi)
    } else {
        (1.0, 10.0)
    };
    // a decade at least, padded by 20 % on the log scale each side
    let (lo, hi) = if hi / lo < 10.0 {
        let m = (lo * hi).sqrt();
        (m / 10f64.sqrt(), m * 10f64.sqrt())
    } else {
        (lo, hi)
    };
    let pad = (hi / lo).powf(0.08);
    (lo / pad)..(hi * pad)
}

/// Each controller's colour (Okabe-Ito) and marker shape in the trade-off figure, by name, so
/// that a controller looks the same in every comparison.
pub fn controller_style(name: &str) -> (RGBColor, Marker) {
    match name {
        "mmi" => (RGBColor(213, 94, 0), Marker::Circle),
        "pd" => (RGBColor(0, 0, 0), Marker::Square),
        "zv" => (RGBColor(230, 159, 0), Marker::TriangleUp),
        "zvd" => (RGBColor(0, 158, 115), Marker::TriangleDown),
        "lqr" => (RGBColor(0, 114, 178), Marker::Diamond),
        "mpc" => (RGBColor(204, 121, 167), Marker::Cross),
        _ => (RGBColor(86, 180, 233), Marker::Circle),
    }
}

/// A marker shape of the trade-off figure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    /// Filled circle.
    Circle,
    /// Filled square.
    Square,
    /// Filled triangle, point up.
    TriangleUp,
    /// Filled triangle, point down.
    TriangleDown,
    /// Filled diamond.
    Diamond,
    /// A thick diagonal cross.
    Cross,
}

/// The outline of marker `m` of half-size `s` px, in pixels around its centre (one polygon for
/// every shape, the circle a 20-gon).
fn marker_points(m: Marker, s: i32) -> Vec<(i32, i32)> {
    let (s1, t) = (s + 1, 3);
    match m {
        Marker::Circle => (0..20)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 20.0;
                (
                    (s as f64 * a.cos()).round() as i32,
                    (s as f64 * a.sin()).round() as i32,
                )
            })
            .collect(),
        Marker::Square => vec![
            (-s + 1, -s + 1),
            (s - 1, -s + 1),
            (s - 1, s - 1),
            (-s + 1, s - 1),
        ],
        Marker::TriangleUp => vec![(0, -s1), (s1, s), (-s1, s)],
        Marker::TriangleDown => vec![(0, s1), (s1, -s), (-s1, -s)],
        Marker::Diamond => vec![(0, -s1), (s1, 0), (0, s1), (-s1, 0)],
        Marker::Cross => vec![
            (-s, -s + t),
            (-s + t, -s),
            (0, -t),
            (s - t, -s),
            (s, -s + t),
            (t, 0),
            (s, s - t),
            (s - t, s),
            (0, t),
            (-s + t, s),
            (-s, s - t),
            (-t, 0),
        ],
    }
}

/// Height of the legend strip under the panels, px.
const LEGEND_PX: u32 = 40;

impl Figure for Tradeoff {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        let root = super::figures::titled(root, &self.title)?;
        // the legend gets a strip of its own under the panels: it covers no marker
        let (w, h) = root.dim_in_pixel();
        let (plots, strip) = root.split_vertically(h.saturating_sub(LEGEND_PX));
        let panels = plots.split_evenly((1, 2));
        let xr = log_range(self.points.iter().flat_map(|p| [p.tip[0], p.tip[2]]));
        type Get = fn(&TradeoffPoint) -> [f64; 3];
        let ys: [(&str, Get); 2] = [
            ("residual vibration (mm)", |p| p.residual),
            ("peak command |u| (N)", |p| p.peak),
        ];
        for (panel, (y_desc, get)) in panels.iter().zip(ys) {
            let yr = log_range(self.points.iter().flat_map(|p| [get(p)[0], get(p)[2]]));
            let mut c = ChartBuilder::on(panel)
                .margin(12)
                .x_label_area_size(48)
                .y_label_area_size(70)
                .build_cartesian_2d(xr.clone().log_scale(), yr.log_scale())
                .map_err(de)?;
            c.configure_mesh()
                .x_desc(self.tip_desc.as_str())
                .y_desc(y_desc)
                .axis_desc_style((FONT, LABEL_PX))
                .label_style((FONT, TICK_PX))
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .light_line_style(RGBColor(240, 240, 240))
                .bold_line_style(RGBColor(205, 205, 205))
                .draw()
                .map_err(de)?;
            for p in &self.points {
                let (col, m) = controller_style(&p.name);
                let y = get(p);
                let (xm, ym) = (p.tip[1], y[1]);
                c.draw_series([
                    PathElement::new(vec![(p.tip[0], ym), (p.tip[2], ym)], line(col, 2)),
                    PathElement::new(vec![(xm, y[0]), (xm, y[2])], line(col, 2)),
                ])
                .map_err(de)?;
                c.draw_series(std::iter::once(
                    EmptyElement::at((xm, ym)) + Polygon::new(marker_points(m, 6), col.filled()),
                ))
                .map_err(de)?;
            }
        }
        // the legend: one entry per controller, centred in the strip
        let entry = 110i32;
        let n = self.points.len() as i32;
        let x0 = (w as i32 - n * entry) / 2;
        let yc = LEGEND_PX as i32 / 2;
        for (i, p) in self.points.iter().enumerate() {
            let (col, m) = controller_style(&p.name);
            let x = x0 + i as i32 * entry;
            strip
                .draw(
                    &(EmptyElement::at((x + 8, yc))
                        + Polygon::new(marker_points(m, 6), col.filled())),
                )
                .map_err(de)?;
            strip
                .draw(&Text::new(
                    p.name.as_str(),
                    (x + 22, yc - LABEL_PX as i32 / 2 + 1),
                    (FONT, LABEL_PX),
                ))
                .map_err(de)?;
        }
        Ok(())
    }
}

/// Write the comparison figures (PNG and SVG) into `out`; returns the stems written. A metric
/// no controller has (the settling time of a harmonic reference) is left out. `records` (each
/// controller's runs) give the trade-off figure `compare_tradeoff`.
pub fn compare_figures(
    out: &Path,
    r: &CompareResult,
    order: &[ControllerKind],
    nominal: &[(ControllerKind, Trace)],
    records: &[(ControllerKind, Vec<RunRecord>)],
    u_max: f64,
) -> Result<Vec<String>, ReportError> {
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

    // the summary's tip RMS error is null exactly on a reference with jumps
    let has_jumps = r.controllers.values().all(|c| c.tip_rms_error_m.is_none());
    let points = tradeoff_points(records, has_jumps);
    if !points.is_empty() {
        let fig = Tradeoff {
            points,
            tip_desc: if has_jumps {
                "worst settling time (s)".into()
            } else {
                "tip RMS error (mm)".into()
            },
            title: format!("Trade-off, medians and 95 % ranges: {what}"),
        };
        save_both(out, "compare_tradeoff", (1200, 560), &fig)?;
        stems.push("compare_tradeoff".into());
    }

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

#[cfg(test)]
mod tests {
    use super::*;

    fn record(tip: f64, resid: f64, peak: f64) -> RunRecord {
        RunRecord {
            tip_rms_error_m: Some(tip),
            residual_vibration_m: Some(resid),
            peak_command_n: Some(peak),
            ..RunRecord::fixture()
        }
    }

    #[test]
    fn tradeoff_markers_are_the_medians_and_95_percent_ranges() {
        // 41 draws with tip 1..=41 mm: numpy's quantiles at 2.5 %, 50 %, 97.5 % are 2, 21, 40
        let recs: Vec<RunRecord> = (1..=41)
            .map(|i| record(i as f64 * 1e-3, i as f64 * 1e-4, 10.0 * i as f64))
            .collect();
        let pts = tradeoff_points(&[(ControllerKind::Pd, recs)], false);
        assert_eq!(pts.len(), 1);
        let p = &pts[0];
        assert_eq!(p.name, "pd");
        for (got, want) in p.tip.iter().zip([2.0, 21.0, 40.0]) {
            assert!((got - want).abs() < 1e-9, "{:?}", p.tip);
        }
        for (got, want) in p.residual.iter().zip([0.2, 2.1, 4.0]) {
            assert!((got - want).abs() < 1e-9, "{:?}", p.residual);
        }
        for (got, want) in p.peak.iter().zip([20.0, 210.0, 400.0]) {
            assert!((got - want).abs() < 1e-9, "{:?}", p.peak);
        }
        // with jumps the tip axis is the settling time: none here, so no marker
        let recs = vec![record(1e-3, 1e-4, 10.0)];
        assert!(tradeoff_points(&[(ControllerKind::Pd, recs)], true).is_empty());
    }

    #[test]
    fn every_controller_has_its_own_colour_and_marker() {
        let styles: Vec<_> = ["mmi", "pd", "zv", "zvd", "lqr", "mpc"]
            .iter()
            .map(|n| controller_style(n))
            .collect();
        for (i, a) in styles.iter().enumerate() {
            for b in &styles[i + 1..] {
                assert!(a.0 != b.0 && a.1 != b.1, "{a:?} and {b:?} look alike");
            }
        }
    }

    #[test]
    fn tradeoff_figure_names_every_controller() {
        let recs = |s: f64| -> Vec<RunRecord> {
            (1..=20)
                .map(|i| record(s * i as f64 * 1e-3, 1e-5 * i as f64, 100.0 * i as f64))
                .collect()
        };
        let fig = Tradeoff {
            points: tradeoff_points(
                &[
                    (ControllerKind::Mmi, recs(0.1)),
                    (ControllerKind::Lqr, recs(3.0)),
                ],
                false,
            ),
            tip_desc: "tip RMS error (mm)".into(),
            title: "t".into(),
        };
        let svg = super::super::plot::render_svg(&fig, (1200, 560)).unwrap();
        assert!(
            svg.contains("mmi") && svg.contains("lqr"),
            "the legend names both"
        );
    }
}
