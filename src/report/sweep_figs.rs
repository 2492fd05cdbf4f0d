//! The figures of `mmi sweep` and of the sweeps of `mmi run`: [`sweep_figures`] puts a sweep's
//! results onto the sweep figures of [`super::stability_figs`] — on a grid the heat maps
//! ([`SweepHeatmap`]) and the Theorem 1 verdict map (pass blue, fail red, undecided amber,
//! [`SweepPassFail`]); over one parameter the line plots ([`SweepLines`]). Sobol points over two
//! parameters are not a grid: they get a dot map ([`SobolMap`]) in the same colours.
use super::figures::{chart, mesh, titled};
use super::plot::{de, ensure_font, padded_range, save_both, Figure};
use super::plot::{STABLE, UNSTABLE};
use super::stability_figs::{
    density_ramp, num, NamedSeries, SweepHeatmap, SweepLines, SweepPassFail, MISSING, UNDECIDED,
};
use super::ReportError;
use crate::montecarlo::sweep::PointResult;
use crate::stats::binomial::Decision;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Sobol points over two parameters: one dot per point, in a given colour, with a key.
#[derive(Clone, Debug)]
pub struct SobolMap {
    /// Figure title.
    pub title: String,
    /// First parameter.
    pub x_name: String,
    /// Second parameter.
    pub y_name: String,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
    /// The colour of each point.
    pub colours: Vec<RGBColor>,
    /// Key entries `(colour, text)`.
    pub key: Vec<(RGBColor, String)>,
}

impl Figure for SobolMap {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        ensure_font()?;
        if self.colours.len() != self.points.len() {
            return Err(ReportError::Invalid {
                what: "Sobol map colours",
                value: format!("{} for {} points", self.colours.len(), self.points.len()),
                reason: "one colour per point",
            });
        }
        let nodata = || ReportError::NoData {
            figure: "Sobol map",
            reason: "no finite parameter value".into(),
        };
        let xr = padded_range(self.points.iter().map(|p| p.0), 0.05).ok_or_else(nodata)?;
        let yr = padded_range(self.points.iter().map(|p| p.1), 0.05).ok_or_else(nodata)?;
        let root = titled(root, &self.title)?;
        let (w, _) = root.dim_in_pixel();
        let key_w = 170.min(w / 3);
        let (main, key) = root.split_horizontally(w - key_w);
        let mut c = chart(&main, "", xr, yr)?;
        mesh(&mut c, &self.x_name, &self.y_name)?;
        c.draw_series(
            self.points
                .iter()
                .zip(&self.colours)
                .map(|(&p, &col)| Circle::new(p, 7, col.filled())),
        )
        .map_err(de)?;
        super::stability_figs::colour_key(&key, &self.key)?;
        Ok(())
    }
}

/// Figure size of the sweep figures, px.
pub const SIZE: (u32, u32) = (1000, 800);

/// The distinct finite values of `v`, ascending.
fn axis(v: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut a: Vec<f64> = v.filter(|x| x.is_finite()).collect();
    a.sort_by(f64::total_cmp);
    a.dedup();
    a
}

/// The grid cell `ix * ny + iy` of each row (the grid's axes ascending, whatever the order of
/// the ranges).
fn cells(rows: &[PointResult], x: &[f64], y: &[f64]) -> Vec<Option<usize>> {
    let find = |a: &[f64], v: f64| a.iter().position(|&u| u == v);
    rows.iter()
        .map(|r| Some(find(x, r.values[0])? * y.len() + find(y, r.values[1])?))
        .collect()
}

/// A mapped metric: file stem, title, colour-bar label, value of a point.
type Metric = (
    &'static str,
    &'static str,
    &'static str,
    fn(&PointResult) -> f64,
);

/// log10 of the median tip RMS error in mm (NaN if there is none).
fn log_tip_mm(r: &PointResult) -> f64 {
    if r.tip_rms_median_m > 0.0 {
        (r.tip_rms_median_m * 1e3).log10()
    } else {
        f64::NAN
    }
}

/// Write the figures of a sweep: with two parameters the maps of `theorem1_pass_fraction`,
/// `ground_truth_fraction` and the median tip RMS error (log10, mm) plus the Theorem 1 verdict;
/// with one parameter the line plots of the fractions and of the tip RMS error; with more,
/// none. A grid sweep draws cells, a Sobol sweep dots. Returns the stems written.
pub fn sweep_figures(
    out: &Path,
    names: &[String],
    rows: &[PointResult],
    grid: bool,
) -> Result<Vec<String>, ReportError> {
    let mut stems = Vec::new();
    let metrics: [Metric; 3] = [
        (
            "sweep_theorem1_pass_fraction",
            "Theorem 1: share of passing runs",
            "share of runs passing Theorem 1",
            |r| r.theorem1_pass_fraction,
        ),
        (
            "sweep_ground_truth_fraction",
            "ground truth: share of runs meeting it",
            "share of runs meeting the ground truth",
            |r| r.ground_truth_fraction,
        ),
        // the tip error spans decades between tracking and chattering points
        (
            "sweep_tip_rms",
            "median tip RMS error, log10 (mm)",
            "log10 median tip RMS error (mm)",
            log_tip_mm,
        ),
    ];
    match names.len() {
        2 if grid => {
            let x = axis(rows.iter().map(|r| r.values[0]));
            let y = axis(rows.iter().map(|r| r.values[1]));
            let at = cells(rows, &x, &y);
            let n = x.len() * y.len();
            let layout = |f: &dyn Fn(&PointResult) -> f64| {
                let mut z = vec![f64::NAN; n];
                for (r, k) in rows.iter().zip(&at) {
                    if let Some(k) = k {
                        z[*k] = f(r);
                    }
                }
                z
            };
            for (stem, title, z_name, f) in metrics {
                let z = layout(&f);
                let fig = SweepHeatmap {
                    x_name: &names[0],
                    x: &x,
                    y_name: &names[1],
                    y: &y,
                    z: &z,
                    z_name,
                    annotate: true,
                    title: title.into(),
                };
                save_both(out, stem, SIZE, &fig)?;
                stems.push(stem.to_string());
            }
            let mut pass = vec![None; n];
            let mut undecided = vec![false; n];
            for (r, k) in rows.iter().zip(&at) {
                if let Some(k) = k {
                    pass[*k] = Some(r.theorem1);
                    undecided[*k] = r.theorem1_decision == Decision::Undecided;
                }
            }
            let share = layout(&|r| r.theorem1_pass_fraction);
            let fig = SweepPassFail {
                x_name: &names[0],
                x: &x,
                y_name: &names[1],
                y: &y,
                pass: &pass,
                undecided: &undecided,
                values: Some(&share),
                title: "Theorem 1 verdict (decisive), share of passing runs in the cells".into(),
            };
            save_both(out, "sweep_theorem1_verdict", SIZE, &fig)?;
            stems.push("sweep_theorem1_verdict".into());
        }
        2 => {
            let points: Vec<(f64, f64)> = rows.iter().map(|r| (r.values[0], r.values[1])).collect();
            for (stem, title, _, f) in metrics {
                let v: Vec<f64> = rows.iter().map(f).collect();
                let (lo, hi) = padded_range(v.iter().copied(), 0.0).unwrap_or((0.0, 1.0));
                let norm = |x: f64| if hi > lo { (x - lo) / (hi - lo) } else { 0.5 };
                let colours = v
                    .iter()
                    .map(|&x| {
                        if x.is_finite() {
                            density_ramp(norm(x))
                        } else {
                            MISSING
                        }
                    })
                    .collect();
                let fig = SobolMap {
                    title: title.into(),
                    x_name: names[0].clone(),
                    y_name: names[1].clone(),
                    points: points.clone(),
                    colours,
                    key: vec![
                        (density_ramp(0.0), format!("lowest {}", num(lo))),
                        (density_ramp(1.0), format!("highest {}", num(hi))),
                        (MISSING, "no value".into()),
                    ],
                };
                save_both(out, stem, SIZE, &fig)?;
                stems.push(stem.to_string());
            }
            let count = |d: Decision| rows.iter().filter(|r| r.theorem1_decision == d).count();
            let fig = SobolMap {
                title: "Theorem 1 verdict (decisive)".into(),
                x_name: names[0].clone(),
                y_name: names[1].clone(),
                points,
                colours: rows
                    .iter()
                    .map(|r| match r.theorem1_decision {
                        Decision::Pass => STABLE,
                        Decision::Fail => UNSTABLE,
                        Decision::Undecided => UNDECIDED,
                    })
                    .collect(),
                key: vec![
                    (STABLE, format!("pass ({})", count(Decision::Pass))),
                    (UNSTABLE, format!("fail ({})", count(Decision::Fail))),
                    (
                        UNDECIDED,
                        format!("undecided ({})", count(Decision::Undecided)),
                    ),
                ],
            };
            save_both(out, "sweep_theorem1_verdict", SIZE, &fig)?;
            stems.push("sweep_theorem1_verdict".into());
        }
        1 => {
            let mut sorted: Vec<&PointResult> = rows.iter().collect();
            sorted.sort_by(|a, b| a.values[0].total_cmp(&b.values[0]));
            let x: Vec<f64> = sorted.iter().map(|r| r.values[0]).collect();
            let col = |f: &dyn Fn(&PointResult) -> f64| sorted.iter().map(|r| f(r)).collect();
            let (t1, gt, sat): (Vec<f64>, Vec<f64>, Vec<f64>) = (
                col(&|r| r.theorem1_pass_fraction),
                col(&|r| r.ground_truth_fraction),
                col(&|r| r.saturated_fraction_median),
            );
            let fig = SweepLines {
                x_name: &names[0],
                x: &x,
                y_name: "share (of runs; saturated: of samples)",
                series: vec![
                    NamedSeries {
                        name: "Theorem 1 pass",
                        values: &t1,
                    },
                    NamedSeries {
                        name: "ground truth",
                        values: &gt,
                    },
                    NamedSeries {
                        name: "saturated fraction (median)",
                        values: &sat,
                    },
                ],
                threshold: None,
                log_y: false,
                title: "Theorem 1 and ground truth over the sweep".into(),
            };
            save_both(out, "sweep_fractions", SIZE, &fig)?;
            stems.push("sweep_fractions".into());
            let (med, p95): (Vec<f64>, Vec<f64>) = (
                col(&|r| r.tip_rms_median_m * 1e3),
                col(&|r| r.tip_rms_p95_m * 1e3),
            );
            if med.iter().chain(&p95).any(|v| v.is_finite() && *v > 0.0) {
                let fig = SweepLines {
                    x_name: &names[0],
                    x: &x,
                    y_name: "tip RMS error (mm)",
                    series: vec![
                        NamedSeries {
                            name: "median",
                            values: &med,
                        },
                        NamedSeries {
                            name: "95th percentile",
                            values: &p95,
                        },
                    ],
                    threshold: None,
                    log_y: true,
                    title: "tip RMS error over the sweep".into(),
                };
                save_both(out, "sweep_tip_rms", SIZE, &fig)?;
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

    fn row(point: usize, a: f64, b: f64, pass: bool) -> PointResult {
        PointResult {
            point,
            values: vec![a, b],
            runs: 4,
            diverged: 0,
            theorem1: pass,
            theorem1_pass_fraction: if pass { 1.0 } else { 0.25 },
            paper_criteria: pass,
            ground_truth_fraction: 0.5,
            tip_rms_median_m: 1e-3 * (1.0 + a),
            tip_rms_p95_m: 2e-3,
            residual_median_m: 1e-5,
            settling_median_s: f64::NAN,
            overshoot_median: f64::NAN,
            saturated_fraction_median: 0.0,
            theorem1_decision: if pass { Decision::Pass } else { Decision::Fail },
            theorem1_pass_ci: [0.0, 1.0],
            theorem1_pass_bound: 0.0,
            runs_needed: None,
            ground_truth_ci: [0.0, 1.0],
        }
    }

    #[test]
    fn a_descending_grid_lands_in_ascending_cells() {
        // ranges 2:1:2 and 10:20:2, last fastest: (2,10) (2,20) (1,10) (1,20)
        let rows = vec![
            row(0, 2.0, 10.0, true),
            row(1, 2.0, 20.0, false),
            row(2, 1.0, 10.0, false),
            row(3, 1.0, 20.0, true),
        ];
        let x = axis(rows.iter().map(|r| r.values[0]));
        let y = axis(rows.iter().map(|r| r.values[1]));
        assert_eq!((x.clone(), y.clone()), (vec![1.0, 2.0], vec![10.0, 20.0]));
        assert_eq!(
            cells(&rows, &x, &y),
            vec![Some(2), Some(3), Some(0), Some(1)]
        );
    }

    #[test]
    fn sobol_map_draws_one_dot_per_point_and_checks_colours() {
        let fig = SobolMap {
            title: "t".into(),
            x_name: "a".into(),
            y_name: "b".into(),
            points: vec![(0.0, 0.0), (1.0, 0.5), (0.3, 1.0)],
            colours: vec![STABLE, UNSTABLE, STABLE],
            key: vec![(STABLE, "pass (2)".into()), (UNSTABLE, "fail (1)".into())],
        };
        let svg = render_svg(&fig, (600, 400)).unwrap();
        assert_eq!(svg.matches("<circle").count(), 3, "{svg}");
        assert!(svg.contains("pass (2)") && svg.contains("fail (1)"));
        let bad = SobolMap {
            colours: vec![STABLE],
            ..fig
        };
        assert!(render_svg(&bad, (600, 400)).is_err());
    }
}
