//! The figures of `mmi sensitivity`: [`SensitivityBars`] (one panel per output, the first-order
//! and total Sobol indices of every parameter as horizontal bars with their 95 % intervals,
//! parameters sorted by the total index) and [`Failures`] (where the failing draws lie: per
//! parameter, its distribution among the failing draws against all draws), which `mmi check`
//! writes too.
use super::figures::{chart, mesh, titled};
use super::plot::{de, ensure_font, line, save_both, Figure, Saved, FONT, LABEL_PX, TICK_PX};
use super::plot::{RESPONSE, UNSTABLE};
use super::ReportError;
use crate::config::Experiment;
use crate::montecarlo::runner::RunRecord;
use crate::montecarlo::sensitivity::{failing, SensitivityResult, INFLUENTIAL};
use crate::montecarlo::sobol_indices::ParamIndices;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// One panel of [`SensitivityBars`]: one output.
#[derive(Clone, Debug, PartialEq)]
pub struct IndexPanel {
    /// The output's name.
    pub output: String,
    /// Per parameter (name, indices), sorted by the total index, largest first.
    pub rows: Vec<(String, ParamIndices)>,
    /// Why there are no indices, if there are none.
    pub note: Option<String>,
}

/// The Sobol indices of every output.
#[derive(Clone, Debug, PartialEq)]
pub struct SensitivityBars {
    /// Figure title.
    pub title: String,
    /// One panel per output.
    pub panels: Vec<IndexPanel>,
}

impl SensitivityBars {
    /// The panels of a result, in the order of its outputs.
    pub fn of(r: &SensitivityResult) -> Self {
        let panels = r
            .output_order
            .iter()
            .filter_map(|name| {
                let o = r.outputs.get(name)?;
                let mut rows: Vec<(String, ParamIndices)> =
                    o.indices.iter().map(|(n, p)| (n.clone(), *p)).collect();
                let key = |p: &ParamIndices| p.ST.unwrap_or(f64::NEG_INFINITY);
                rows.sort_by(|a, b| key(&b.1).total_cmp(&key(&a.1)).then(a.0.cmp(&b.0)));
                let note = o
                    .params_missing()
                    .then(|| o.note.clone().unwrap_or_else(|| "no indices".to_string()));
                Some(IndexPanel {
                    output: name.clone(),
                    rows,
                    note,
                })
            })
            .collect();
        Self {
            title: format!(
                "Sobol indices: {} plant, {} reference, N = {} ({} simulations); bars S1 and ST, whiskers 95 % bootstrap intervals",
                r.plant, r.reference, r.samples, r.simulations
            ),
            panels,
        }
    }

    /// Pixel size: two columns of panels, each tall enough for its parameters.
    pub fn size(&self) -> (u32, u32) {
        let d = self.panels.first().map_or(1, |p| p.rows.len()) as u32;
        let cols = if self.panels.len() > 1 { 2 } else { 1 };
        let rows = self.panels.len().div_ceil(cols).max(1) as u32;
        let panel_h = (34 * d + 130).clamp(260, 1400);
        (
            if cols == 2 { 1600 } else { 900 },
            (rows * panel_h + 50).min(super::plot::MAX_SIDE),
        )
    }
}

/// An index and its interval, of a parameter's indices.
type IndexOf = fn(&ParamIndices) -> (Option<f64>, Option<[f64; 2]>);

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &IndexPanel,
) -> Result<(), ReportError> {
    let d = p.rows.len().max(1);
    let vals = p.rows.iter().flat_map(|(_, x)| {
        [x.S1, x.ST]
            .into_iter()
            .flatten()
            .chain(x.S1_ci.into_iter().flatten())
            .chain(x.ST_ci.into_iter().flatten())
    });
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((0.0f64, 1.0f64), |(l, h), v| (l.min(v), h.max(v)));
    let (lo, hi) = (lo.max(-0.5) - 0.02, hi.min(1.5) + 0.02);
    let caption = match &p.note {
        Some(n) => format!("{} ({n})", p.output),
        None => p.output.clone(),
    };
    let (w, _) = area.dim_in_pixel();
    let (_, right) = area.split_horizontally(190.min(w / 3));
    let mut c = chart(&right, &caption, (lo, hi), (-0.5, d as f64 - 0.5))?;
    c.configure_mesh()
        .disable_y_mesh()
        .y_labels(0)
        .x_desc("Sobol index")
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .x_label_formatter(&super::figures::tick)
        .max_light_lines(2)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()
        .map_err(de)?;
    // the page's threshold
    c.draw_series(std::iter::once(PathElement::new(
        vec![(INFLUENTIAL, -0.5), (INFLUENTIAL, d as f64 - 0.5)],
        line(RGBColor(150, 150, 150), 1),
    )))
    .map_err(de)?;
    let y_of = |i: usize| (d - 1 - i) as f64;
    let bars: [(&str, RGBColor, f64, IndexOf); 2] = [
        ("S1 (first order)", RESPONSE[0], 0.19, |x| (x.S1, x.S1_ci)),
        ("ST (total)", RESPONSE[1], -0.19, |x| (x.ST, x.ST_ci)),
    ];
    for (label, colour, off, get) in bars {
        let rects: Vec<_> = p
            .rows
            .iter()
            .enumerate()
            .filter_map(|(i, (_, x))| {
                let v = get(x).0?;
                let y = y_of(i) + off;
                Some(Rectangle::new(
                    [(0.0, y - 0.17), (v.clamp(lo, hi), y + 0.17)],
                    colour.filled(),
                ))
            })
            .collect();
        c.draw_series(rects)
            .map_err(de)?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 18, y + 6)], colour.filled()));
        let whisker = line(BLACK, 1);
        let mut paths = Vec::new();
        for (i, (_, x)) in p.rows.iter().enumerate() {
            let Some([a, b]) = get(x).1 else { continue };
            let (a, b) = (a.clamp(lo, hi), b.clamp(lo, hi));
            let y = y_of(i) + off;
            paths.push(PathElement::new(vec![(a, y), (b, y)], whisker));
            paths.push(PathElement::new(vec![(a, y - 0.1), (a, y + 0.1)], whisker));
            paths.push(PathElement::new(vec![(b, y - 0.1), (b, y + 0.1)], whisker));
        }
        c.draw_series(paths).map_err(de)?;
    }
    // parameter names left of the axis
    let style = TextStyle::from((FONT, TICK_PX + 1))
        .color(&BLACK)
        .pos(Pos::new(HPos::Right, VPos::Center));
    c.draw_series(p.rows.iter().enumerate().map(|(i, (n, _))| {
        EmptyElement::at((lo, y_of(i))) + Text::new(n.clone(), (-10, 0), style.clone())
    }))
    .map_err(de)?;
    c.configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .label_font((FONT, TICK_PX))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(150, 150, 150))
        .draw()
        .map_err(de)
}

impl Figure for SensitivityBars {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        ensure_font()?;
        if self.panels.is_empty() {
            return Err(ReportError::NoData {
                figure: "Sobol indices",
                reason: "no output".into(),
            });
        }
        let root = titled(root, &self.title)?;
        let cols = if self.panels.len() > 1 { 2 } else { 1 };
        let rows = self.panels.len().div_ceil(cols);
        let areas = root.split_evenly((rows, cols));
        for (p, a) in self.panels.iter().zip(&areas) {
            panel(a, p)?;
        }
        Ok(())
    }
}

/// Per parameter, its distribution among the failing draws against all draws (histograms of
/// the share of each set per bin, in percent from the nominal).
#[derive(Clone, Debug, PartialEq)]
pub struct Failures {
    /// Figure title.
    pub title: String,
    /// Per parameter: name, nominal, values of all draws.
    pub params: Vec<(String, f64, Vec<f64>)>,
    /// Per draw: does it fail?
    pub failing: Vec<bool>,
}

/// Histogram bins of [`Failures`].
pub const FAILURE_BINS: usize = 10;

impl Figure for Failures {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        ensure_font()?;
        let n_fail = self.failing.iter().filter(|&&f| f).count();
        if self.params.is_empty() || n_fail == 0 {
            return Err(ReportError::NoData {
                figure: "failures",
                reason: "no parameter or no failing draw".into(),
            });
        }
        let root = titled(root, &self.title)?;
        let cols = self.params.len().min(4);
        let rows = self.params.len().div_ceil(cols);
        let areas = root.split_evenly((rows, cols));
        for ((name, nominal, v), area) in self.params.iter().zip(&areas) {
            // percent from the nominal (the raw value where the nominal is 0)
            let rel = |x: f64| {
                if *nominal != 0.0 {
                    100.0 * (x / nominal - 1.0)
                } else {
                    x
                }
            };
            let xs: Vec<f64> = v.iter().map(|&x| rel(x)).collect();
            let (mut lo, mut hi) = xs
                .iter()
                .filter(|x| x.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                    (l.min(x), h.max(x))
                });
            if !(lo.is_finite() && hi.is_finite()) {
                continue;
            }
            if hi <= lo {
                (lo, hi) = (lo - 1.0, hi + 1.0);
            }
            let w = (hi - lo) / FAILURE_BINS as f64;
            let bin = |x: f64| (((x - lo) / w) as usize).min(FAILURE_BINS - 1);
            let mut all = [0.0; FAILURE_BINS];
            let mut bad = [0.0; FAILURE_BINS];
            let (mut n_all, mut n_bad) = (0.0, 0.0);
            for (&x, &f) in xs.iter().zip(&self.failing) {
                if !x.is_finite() {
                    continue;
                }
                all[bin(x)] += 1.0;
                n_all += 1.0;
                if f {
                    bad[bin(x)] += 1.0;
                    n_bad += 1.0;
                }
            }
            let share = |h: [f64; FAILURE_BINS], n: f64| h.map(|c| 100.0 * c / f64::max(n, 1.0));
            let (all, bad) = (share(all, n_all), share(bad, n_bad));
            // head room for the key above the tallest bar
            let top = all.iter().chain(&bad).fold(0.0f64, |a, &b| a.max(b)) * 1.45;
            let desc = if *nominal != 0.0 {
                "% from nominal"
            } else {
                "value"
            };
            let mut c = chart(area, name, (lo, hi), (0.0, top.max(1.0)))?;
            mesh(&mut c, desc, "share of draws (%)")?;
            let grey = RGBColor(170, 170, 170);
            c.draw_series((0..FAILURE_BINS).map(|i| {
                let x0 = lo + i as f64 * w;
                Rectangle::new([(x0, 0.0), (x0 + w, all[i])], grey.mix(0.6).filled())
            }))
            .map_err(de)?
            .label(format!("all {}", n_all as usize))
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 18, y + 6)], grey.filled()));
            c.draw_series((0..FAILURE_BINS).map(|i| {
                let x0 = lo + (i as f64 + 0.2) * w;
                Rectangle::new([(x0, 0.0), (x0 + 0.6 * w, bad[i])], UNSTABLE.filled())
            }))
            .map_err(de)?
            .label(format!("failing {}", n_bad as usize))
            .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 18, y + 6)], UNSTABLE.filled()));
            c.configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font((FONT, TICK_PX))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(150, 150, 150))
                .draw()
                .map_err(de)?;
        }
        Ok(())
    }
}

/// Write `sensitivity.png/.svg` of a result into `out`.
pub fn sensitivity_figure(out: &Path, r: &SensitivityResult) -> Result<Saved, ReportError> {
    let fig = SensitivityBars::of(r);
    save_both(out, "sensitivity", fig.size(), &fig)
}

/// Write `failures.png/.svg` into `out` when some of `records` fail (the decisive Theorem 1
/// verdict or the ground truth); `None`, and nothing written, when none fails. `what` names
/// the draws in the title.
pub fn failures_figure(
    out: &Path,
    exp: &Experiment,
    records: &[RunRecord],
    what: &str,
) -> Result<Option<Saved>, ReportError> {
    let fails: Vec<bool> = records.iter().map(failing).collect();
    let n_fail = fails.iter().filter(|&&f| f).count();
    if n_fail == 0 || exp.uncertainty.items.is_empty() {
        return Ok(None);
    }
    let fig = Failures {
        title: format!(
            "Where failures live: {n_fail} of {} draws fail (Theorem 1 or the ground truth); {what}",
            records.len()
        ),
        params: exp
            .uncertainty
            .items
            .iter()
            .enumerate()
            .map(|(j, it)| {
                (
                    it.name.clone(),
                    it.nominal,
                    records
                        .iter()
                        .map(|r| r.values.get(j).copied().unwrap_or(f64::NAN))
                        .collect(),
                )
            })
            .collect(),
        failing: fails,
    };
    let cols = fig.params.len().min(4) as u32;
    let rows = fig.params.len().div_ceil(4) as u32;
    let size = (
        (cols * 420).max(640),
        (rows * 330 + 50).min(super::plot::MAX_SIDE),
    );
    save_both(out, "failures", size, &fig).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::plot::render_svg;

    #[test]
    fn failures_draw_one_panel_per_parameter_and_need_a_failure() {
        let v: Vec<f64> = (0..50).map(|i| 1.0 + 0.004 * i as f64).collect();
        let fig = Failures {
            title: "t".into(),
            params: vec![
                ("plant.k1".into(), 1.1, v.clone()),
                ("plant.k3".into(), 0.0, v),
            ],
            failing: (0..50).map(|i| i > 45).collect(),
        };
        let svg = render_svg(&fig, (900, 400)).unwrap();
        assert!(svg.contains("plant.k1") && svg.contains("plant.k3"));
        assert!(
            svg.contains("failing 4"),
            "four failing draws in the legend"
        );
        let none = Failures {
            failing: vec![false; 50],
            ..fig
        };
        assert!(matches!(
            render_svg(&none, (900, 400)),
            Err(ReportError::NoData { .. })
        ));
    }

    #[test]
    fn index_bars_name_every_parameter() {
        let p = |s: f64| ParamIndices {
            S1: Some(s),
            S1_ci: Some([s - 0.1, s + 0.1]),
            ST: Some(s + 0.05),
            ST_ci: Some([s, s + 0.1]),
        };
        let fig = SensitivityBars {
            title: "t".into(),
            panels: vec![IndexPanel {
                output: "tip_rms_error_m".into(),
                rows: vec![
                    ("plant.tip_mass".into(), p(0.6)),
                    ("plant.k1".into(), p(0.0)),
                ],
                note: None,
            }],
        };
        let svg = render_svg(&fig, fig.size()).unwrap();
        for s in [
            "tip_rms_error_m",
            "plant.tip_mass",
            "plant.k1",
            "ST (total)",
        ] {
            assert!(svg.contains(s), "{s}");
        }
    }
}
