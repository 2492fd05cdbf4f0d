//! The figures of `mmi sweep`: a heat map with a colour bar ([`HeatMap`]), the pass/fail map
//! of the decisive Theorem 1 verdict (stable blue, unstable red, [`PassFailMap`]) and line
//! plots over one parameter ([`LinePlot`]). A grid sweep draws one cell per point; a Sobol
//! sweep draws one dot per point. [`sweep_figures`] writes them all for a sweep's results.
use super::plot::{
    de, ensure_font, line, padded_range, save_both, Figure, CAPTION_PX, FONT, LABEL_PX, RESPONSE,
    STABLE, TICK_PX, UNSTABLE,
};
use super::ReportError;
use crate::montecarlo::sweep::PointResult;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Tick labels: at most four significant decimals, no `-0`.
fn tick(v: &f64) -> String {
    // float noise of an axis end computed as lo - half-width
    if v.abs() < 1e-15 {
        return "0".into();
    }
    let s = if v.abs() >= 1e4 || (v.abs() < 1e-3 && *v != 0.0) {
        format!("{v:.2e}")
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// A light-yellow to dark-purple colour ramp at `f` in `[0, 1]` (viridis-like anchors).
pub fn colour(f: f64) -> RGBColor {
    const A: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = f * (A.len() - 1) as f64;
    let i = (x.floor() as usize).min(A.len() - 2);
    let t = x - i as f64;
    let l = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(
        l(A[i].0, A[i + 1].0),
        l(A[i].1, A[i + 1].1),
        l(A[i].2, A[i + 1].2),
    )
}

/// Cell half-widths of a grid axis: half the smallest gap between distinct values (or a tenth
/// of the value's size for a single value).
fn half_width(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    let gap = v
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    if gap.is_finite() {
        gap / 2.0
    } else {
        v.first().map_or(0.5, |x| (0.1 * x.abs()).max(1e-9))
    }
}

fn axis_range(values: &[f64], half: f64) -> Result<(f64, f64), ReportError> {
    let (lo, hi) =
        padded_range(values.iter().copied(), 0.0).ok_or_else(|| ReportError::NoData {
            figure: "sweep map",
            reason: "no finite parameter value".into(),
        })?;
    // cells reach half a step past the outer values; dots (half = 0) get a 5 % margin so that
    // the outer ones are not cut by the frame
    let pad = if half > 1e-12 { half } else { 0.05 * (hi - lo) };
    Ok((lo - pad, hi + pad))
}

/// A 2-parameter map of one metric.
pub struct HeatMap {
    /// Caption.
    pub title: String,
    /// Axis names (the dotted paths).
    pub x_name: String,
    /// Second parameter.
    pub y_name: String,
    /// Points `(x, y, value)`; a non-finite value is drawn grey.
    pub points: Vec<(f64, f64, f64)>,
    /// Cells (grid sweep) or dots (Sobol sweep).
    pub cells: bool,
    /// Colour range (`None`: the finite values' range).
    pub range: Option<(f64, f64)>,
}

impl Figure for HeatMap {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        ensure_font()?;
        let (lo, hi) = match self.range {
            Some(r) => r,
            None => padded_range(self.points.iter().map(|p| p.2), 0.0).unwrap_or((0.0, 1.0)),
        };
        let norm = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
        let (main, bar) = root.split_horizontally(root.dim_in_pixel().0.saturating_sub(140));
        let xs: Vec<f64> = self.points.iter().map(|p| p.0).collect();
        let ys: Vec<f64> = self.points.iter().map(|p| p.1).collect();
        let (hx, hy) = if self.cells {
            (half_width(&xs), half_width(&ys))
        } else {
            (0.0, 0.0)
        };
        let xr = axis_range(&xs, hx.max(1e-12))?;
        let yr = axis_range(&ys, hy.max(1e-12))?;
        let mut c = ChartBuilder::on(&main)
            .caption(&self.title, (FONT, CAPTION_PX))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(80)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(de)?;
        c.configure_mesh()
            .disable_mesh()
            .x_desc(self.x_name.as_str())
            .y_desc(self.y_name.as_str())
            .axis_desc_style((FONT, LABEL_PX))
            .label_style((FONT, TICK_PX))
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .draw()
            .map_err(de)?;
        let fill = |v: f64| {
            if v.is_finite() {
                colour(norm(v)).filled()
            } else {
                RGBColor(190, 190, 190).filled()
            }
        };
        if self.cells {
            c.draw_series(
                self.points.iter().map(|&(x, y, v)| {
                    Rectangle::new([(x - hx, y - hy), (x + hx, y + hy)], fill(v))
                }),
            )
            .map_err(de)?;
        } else {
            c.draw_series(
                self.points
                    .iter()
                    .map(|&(x, y, v)| Circle::new((x, y), 7, fill(v))),
            )
            .map_err(de)?;
        }
        // the colour bar: 100 bands from lo (bottom) to hi (top)
        let mut b = ChartBuilder::on(&bar)
            .margin_top(50)
            .margin_bottom(60)
            .margin_right(10)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..1.0, lo..(if hi > lo { hi } else { lo + 1.0 }))
            .map_err(de)?;
        b.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .label_style((FONT, TICK_PX))
            .y_label_formatter(&tick)
            .draw()
            .map_err(de)?;
        let top = if hi > lo { hi } else { lo + 1.0 };
        let n = 100;
        b.draw_series((0..n).map(|i| {
            let a = lo + (top - lo) * i as f64 / n as f64;
            let z = lo + (top - lo) * (i + 1) as f64 / n as f64;
            Rectangle::new(
                [(0.0, a), (1.0, z)],
                colour(i as f64 / (n - 1) as f64).filled(),
            )
        }))
        .map_err(de)?;
        Ok(())
    }
}

/// The decisive Theorem 1 verdict over two parameters: passing points blue, failing red.
pub struct PassFailMap {
    /// Caption.
    pub title: String,
    /// First parameter.
    pub x_name: String,
    /// Second parameter.
    pub y_name: String,
    /// Points `(x, y, pass)`.
    pub points: Vec<(f64, f64, bool)>,
    /// Cells (grid) or dots (Sobol).
    pub cells: bool,
}

impl Figure for PassFailMap {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        ensure_font()?;
        let xs: Vec<f64> = self.points.iter().map(|p| p.0).collect();
        let ys: Vec<f64> = self.points.iter().map(|p| p.1).collect();
        let (hx, hy) = if self.cells {
            (half_width(&xs), half_width(&ys))
        } else {
            (0.0, 0.0)
        };
        let xr = axis_range(&xs, hx.max(1e-12))?;
        let yr = axis_range(&ys, hy.max(1e-12))?;
        let mut c = ChartBuilder::on(root)
            .caption(&self.title, (FONT, CAPTION_PX))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(80)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(de)?;
        c.configure_mesh()
            .disable_mesh()
            .x_desc(self.x_name.as_str())
            .y_desc(self.y_name.as_str())
            .axis_desc_style((FONT, LABEL_PX))
            .label_style((FONT, TICK_PX))
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .draw()
            .map_err(de)?;
        for (pass, colour, label) in [(true, STABLE, "pass"), (false, UNSTABLE, "fail")] {
            let pts: Vec<(f64, f64)> = self
                .points
                .iter()
                .filter(|p| p.2 == pass)
                .map(|p| (p.0, p.1))
                .collect();
            if pts.is_empty() {
                continue;
            }
            let s = if self.cells {
                c.draw_series(pts.iter().map(|&(x, y)| {
                    Rectangle::new([(x - hx, y - hy), (x + hx, y + hy)], colour.filled())
                }))
                .map_err(de)?
            } else {
                c.draw_series(pts.iter().map(|&p| Circle::new(p, 7, colour.filled())))
                    .map_err(de)?
            };
            s.label(label).legend(move |(x, y)| {
                Rectangle::new([(x, y - 6), (x + 12, y + 6)], colour.filled())
            });
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, TICK_PX))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(150, 150, 150))
            .draw()
            .map_err(de)?;
        Ok(())
    }
}

/// Metrics over one parameter: one line (with dots) per series.
pub struct LinePlot {
    /// Caption.
    pub title: String,
    /// The parameter.
    pub x_name: String,
    /// The y axis.
    pub y_name: String,
    /// `(label, points)`, drawn in x order.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

impl Figure for LinePlot {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        ensure_font()?;
        let all = || self.series.iter().flat_map(|s| s.1.iter());
        let nodata = |what: &str| ReportError::NoData {
            figure: "sweep line plot",
            reason: format!("no finite {what}"),
        };
        let xr = padded_range(all().map(|p| p.0), 0.03).ok_or_else(|| nodata("parameter"))?;
        let yr = padded_range(all().map(|p| p.1), 0.05).ok_or_else(|| nodata("value"))?;
        let mut c = ChartBuilder::on(root)
            .caption(&self.title, (FONT, CAPTION_PX))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(80)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(de)?;
        c.configure_mesh()
            .x_desc(self.x_name.as_str())
            .y_desc(self.y_name.as_str())
            .axis_desc_style((FONT, LABEL_PX))
            .label_style((FONT, TICK_PX))
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()
            .map_err(de)?;
        for (i, (label, pts)) in self.series.iter().enumerate() {
            let mut pts: Vec<(f64, f64)> = pts
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let col = RESPONSE[i % RESPONSE.len()];
            let style = line(col, 2);
            c.draw_series(LineSeries::new(pts.clone(), style))
                .map_err(de)?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
            c.draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))
                .map_err(de)?;
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, TICK_PX))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(150, 150, 150))
            .draw()
            .map_err(de)?;
        Ok(())
    }
}

/// Figure size of the sweep figures, px.
pub const SIZE: (u32, u32) = (1000, 800);

/// Write the figures of a sweep: with two parameters the heat maps of
/// `theorem1_pass_fraction`, `ground_truth_fraction` and the median tip RMS error (log10) plus the
/// pass/fail map; with one parameter the line plots of the fractions and of the tip RMS
/// error; with more, none. Returns the stems written.
pub fn sweep_figures(
    out: &Path,
    names: &[String],
    rows: &[PointResult],
    grid: bool,
) -> Result<Vec<String>, ReportError> {
    let mut stems = Vec::new();
    match names.len() {
        2 => {
            let map = |title: &str, f: &dyn Fn(&PointResult) -> f64, range| HeatMap {
                title: title.into(),
                x_name: names[0].clone(),
                y_name: names[1].clone(),
                points: rows
                    .iter()
                    .map(|r| (r.values[0], r.values[1], f(r)))
                    .collect(),
                cells: grid,
                range,
            };
            let figs = [
                (
                    "sweep_theorem1_pass_fraction",
                    map(
                        "Theorem 1: share of passing runs",
                        &|r| r.theorem1_pass_fraction,
                        Some((0.0, 1.0)),
                    ),
                ),
                (
                    "sweep_ground_truth_fraction",
                    map(
                        "ground truth: share of runs meeting it",
                        &|r| r.ground_truth_fraction,
                        Some((0.0, 1.0)),
                    ),
                ),
                // the tip error spans decades between tracking and chattering points
                (
                    "sweep_tip_rms",
                    map(
                        "median tip RMS error, log10 (m)",
                        &|r| {
                            if r.tip_rms_median_m > 0.0 {
                                r.tip_rms_median_m.log10()
                            } else {
                                f64::NAN
                            }
                        },
                        None,
                    ),
                ),
            ];
            for (stem, fig) in &figs {
                save_both(out, stem, SIZE, fig)?;
                stems.push(stem.to_string());
            }
            let pf = PassFailMap {
                title: "Theorem 1 verdict (decisive)".into(),
                x_name: names[0].clone(),
                y_name: names[1].clone(),
                points: rows
                    .iter()
                    .map(|r| (r.values[0], r.values[1], r.theorem1))
                    .collect(),
                cells: grid,
            };
            save_both(out, "sweep_theorem1_verdict", SIZE, &pf)?;
            stems.push("sweep_theorem1_verdict".into());
        }
        1 => {
            let s = |label: &str, f: &dyn Fn(&PointResult) -> f64| {
                (
                    label.to_string(),
                    rows.iter().map(|r| (r.values[0], f(r))).collect(),
                )
            };
            let fr = LinePlot {
                title: "Theorem 1 and ground truth over the sweep".into(),
                x_name: names[0].clone(),
                y_name: "share (of runs; saturated: of samples)".into(),
                series: vec![
                    s("Theorem 1 pass", &|r| r.theorem1_pass_fraction),
                    s("ground truth", &|r| r.ground_truth_fraction),
                    s("saturated fraction (median)", &|r| {
                        r.saturated_fraction_median
                    }),
                ],
            };
            save_both(out, "sweep_fractions", SIZE, &fr)?;
            stems.push("sweep_fractions".into());
            let tip = LinePlot {
                title: "tip RMS error over the sweep".into(),
                x_name: names[0].clone(),
                y_name: "tip RMS error (m)".into(),
                series: vec![
                    s("median", &|r| r.tip_rms_median_m),
                    s("95th percentile", &|r| r.tip_rms_p95_m),
                ],
            };
            if tip
                .series
                .iter()
                .any(|s| s.1.iter().any(|p| p.1.is_finite()))
            {
                save_both(out, "sweep_tip_rms", SIZE, &tip)?;
                stems.push("sweep_tip_rms".into());
            }
        }
        _ => {}
    }
    Ok(stems)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::plot::render_svg;

    #[test]
    fn colour_ramp_ends_at_its_anchors() {
        assert_eq!(colour(0.0), RGBColor(68, 1, 84));
        assert_eq!(colour(1.0), RGBColor(253, 231, 37));
        assert_eq!(colour(f64::NAN), colour(0.0));
    }

    #[test]
    fn heat_map_and_pass_fail_map_render() {
        let pts = vec![
            (0.0, 0.0, 0.1),
            (1.0, 0.0, 0.5),
            (0.0, 1.0, f64::NAN),
            (1.0, 1.0, 1.0),
        ];
        let h = HeatMap {
            title: "t".into(),
            x_name: "a".into(),
            y_name: "b".into(),
            points: pts.clone(),
            cells: true,
            range: None,
        };
        let svg = render_svg(&h, (600, 400)).unwrap();
        assert!(svg.contains("<rect"));
        let p = PassFailMap {
            title: "v".into(),
            x_name: "a".into(),
            y_name: "b".into(),
            points: pts.iter().map(|p| (p.0, p.1, p.2 > 0.4)).collect(),
            cells: false,
        };
        let svg = render_svg(&p, (600, 400)).unwrap();
        assert!(svg.contains("pass") && svg.contains("fail"));
    }
}
