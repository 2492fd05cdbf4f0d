//! Figures (plotters, generic over the drawing backend, PNG and SVG), the HTML index and the
//! JSON summaries. The report layer only reads result types.
//!
//! - [`plot`]: the bundled font, the colour meaning shared by every figure, [`plot::Figure`]
//!   and [`plot::save_both`] (one figure, written atomically as PNG and SVG);
//! - [`figures`]: the paper's figures of one run (2, 6, 7, 8);
//! - [`pixel`]: correct PNG text and thick lines (works around plotters 0.3.7);
//! - [`timeseries`]: `timeseries.csv` of a run;
//! - [`run`]: everything `mmi simulate` writes for one run, in one call.
pub mod compare_figs;
pub mod figures;
pub mod fragility_figs;
pub mod html;
pub mod pixel;
pub mod plot;
pub mod run;
pub mod sensitivity_figs;
pub mod stability_figs;
pub mod sweep_figs;
pub mod timeseries;

use std::path::PathBuf;

/// What can go wrong while writing a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The plotting backend failed.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// A file could not be written.
    #[error("cannot write {path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, so not also a `source`: the printed chain would repeat it).
        cause: std::io::Error,
    },
    /// The input holds nothing to draw (empty trace, no finite values, no stations ...).
    #[error("nothing to plot in {figure}: {reason}")]
    NoData {
        /// Which figure.
        figure: &'static str,
        /// Why.
        reason: String,
    },
    /// A parameter of a figure is out of range.
    #[error("invalid {what} = {value}: {reason}")]
    Invalid {
        /// The parameter.
        what: &'static str,
        /// Its value, printed.
        value: String,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// The bundled font could not be registered.
    #[error("the bundled font DejaVuSans.ttf could not be loaded")]
    Font,
    /// CSV encoding failed.
    #[error("csv: {0}")]
    Csv(#[from] csv::Error),
    /// JSON encoding failed.
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

impl crate::error::ExitStatus for ReportError {
    /// Never: the figures draw numbers the layers below produced (as today: exit code 1).
    fn is_user_input(&self) -> bool {
        false
    }
}

/// The figures of a check: the paper's Figure 3 (histograms and class KDEs of every module's
/// error and rate) and Figure 9 (2-D KDE with its 95 % highest-density region and quadrant
/// areas), all three modules in one figure each, PNG and SVG.
pub fn check_figures(
    out: &std::path::Path,
    crits: &[crate::stability::theorem1::ModuleCriteria],
) -> Result<Vec<String>, ReportError> {
    use stability_figs::{Fig3All, Fig9All};
    // a figure without data (an empty class in a short window) is skipped and named, not fatal;
    // the two figures are drawn and encoded side by side (the PNG encoding is most of their
    // cost, serial inside each)
    let (fig3, fig9) = rayon::join(
        || -> Result<Option<String>, ReportError> {
            match Fig3All::from_criteria(
                crits,
                "Figure 3: stable (blue) and unstable (red) samples",
            ) {
                Ok(fig3) => plot::save_both(out, "fig3_kde", (1500, 1500), &fig3).map(|_| None),
                Err(e) => Ok(Some(format!("fig3_kde: {e}"))),
            }
        },
        || -> Result<Option<String>, ReportError> {
            match Fig9All::from_criteria(
                crits,
                "Figure 9: 2-D KDE and its 95 % highest-density region",
            ) {
                Ok(fig9) => plot::save_both(out, "fig9_kde2d", (1800, 640), &fig9).map(|_| None),
                Err(e) => Ok(Some(format!("fig9_kde2d: {e}"))),
            }
        },
    );
    let skipped: Vec<String> = [fig3?, fig9?].into_iter().flatten().collect();
    for s in &skipped {
        eprintln!("warning: figure skipped: {s}");
    }
    Ok(skipped)
}
