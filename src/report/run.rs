//! Everything `mmi simulate` writes for one run, in one call: `timeseries.csv`,
//! `metrics.json` and the figures of the run (8, 6 when stations were recorded, 7 when a gauge
//! estimate exists, 2 for the controller's output law).
use super::figures::{
    even_instants, gauge_columns, Fig2Generalized, Fig2Options, Fig6Options, Fig6Span, Fig7Gauge,
    Fig7Options, Fig8Options, Fig8Time, GaugeSeries,
};
use super::plot::{save_both, Saved};
use super::ReportError;
use crate::sim::metrics::Metrics;
use crate::sim::Trace;
use std::path::{Path, PathBuf};

/// What to write for one run.
#[derive(Clone, Debug)]
pub struct RunReport<'a> {
    /// The run.
    pub trace: &'a Trace,
    /// Its metrics ([`crate::sim::metrics::compute`]).
    pub metrics: &'a Metrics,
    /// Command bound, N.
    pub u_max: f64,
    /// Gain of Figure 2's curves (for example the output law's `lam`; 1 draws the shapes).
    pub fig2_lam: f64,
    /// A title prefix for every figure (plant, controller, reference), may be empty.
    pub title: String,
    /// Figure size, px.
    pub size: (u32, u32),
    /// Instants of Figure 6, s (`None`: six spread evenly over the run).
    pub fig6_instants: Option<Vec<f64>>,
}

/// The files written.
#[derive(Clone, Debug, Default)]
pub struct RunFiles {
    /// `timeseries.csv`.
    pub timeseries: PathBuf,
    /// `metrics.json`.
    pub metrics: PathBuf,
    /// The figures, by stem.
    pub figures: Vec<(String, Saved)>,
    /// Figures skipped, with the reason (no stations, no gauge estimate).
    pub skipped: Vec<(String, String)>,
}

/// Write every output of one run into `dir`.
pub fn write_run(dir: &Path, r: &RunReport<'_>) -> Result<RunFiles, ReportError> {
    let mut files = RunFiles {
        timeseries: dir.join("timeseries.csv"),
        metrics: dir.join("metrics.json"),
        ..Default::default()
    };
    super::timeseries::write_timeseries_csv(&files.timeseries, r.trace)?;
    crate::io::write_json(&files.metrics, r.metrics).map_err(|cause| ReportError::Io {
        path: files.metrics.clone(),
        cause,
    })?;
    let title = |what: &str| {
        if r.title.is_empty() {
            what.to_string()
        } else {
            format!("{}: {what}", r.title)
        }
    };

    let fig8 = Fig8Time {
        trace: r.trace,
        opts: Fig8Options {
            u_max: r.u_max,
            title: title("tracking (Figure 8)"),
            ..Default::default()
        },
    };
    files.figures.push((
        "fig8_time".into(),
        save_both(dir, "fig8_time", r.size, &fig8)?,
    ));

    if r.trace.stations.len() >= 2 {
        let fig6 = Fig6Span {
            trace: r.trace,
            opts: Fig6Options {
                instants: r
                    .fig6_instants
                    .clone()
                    .unwrap_or_else(|| even_instants(r.trace, 6)),
                title: title("beam deflection (Figure 6)"),
            },
        };
        files.figures.push((
            "fig6_span".into(),
            save_both(dir, "fig6_span", r.size, &fig6)?,
        ));
    } else {
        files
            .skipped
            .push(("fig6_span".into(), "no beam stations recorded".into()));
    }

    let (t, w, wg) = gauge_columns(r.trace);
    if wg.iter().any(|v| v.is_finite()) {
        let fig7 = Fig7Gauge {
            data: GaugeSeries {
                t: &t,
                w_true: &w,
                w_gauge: &wg,
            },
            opts: Fig7Options {
                scatter: true,
                title: title("strain-gauge tip estimate (Figure 7)"),
            },
        };
        files.figures.push((
            "fig7_gauge".into(),
            save_both(dir, "fig7_gauge", r.size, &fig7)?,
        ));
    } else {
        files.skipped.push((
            "fig7_gauge".into(),
            "no gauge estimate (not calibrated)".into(),
        ));
    }

    let fig2 = Fig2Generalized {
        opts: Fig2Options {
            lam: r.fig2_lam,
            title: "generalized tracking error (Figure 2)".into(),
            ..Default::default()
        },
    };
    files.figures.push((
        "fig2_generalized".into(),
        save_both(dir, "fig2_generalized", r.size, &fig2)?,
    ));
    Ok(files)
}
