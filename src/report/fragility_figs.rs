//! The fragility curve (issue 15): P(fail) against the uncertainty level on a log scale, the
//! 95 % interval as a band and as whiskers; an upper bound (subset simulation that never reached
//! the failure domain) drawn as a hollow marker at the bound; an undecided level (no estimate:
//! subset simulation whose chains stalled) as an orange cross at the top of its interval, left
//! out of the line.
use super::figures::{tick, titled};
use super::plot::{de, ensure_font, line, Figure, FONT, LABEL_PX, STABLE, TICK_PX, UNSTABLE};
use super::ReportError;
use plotters::coord::Shift;
use plotters::prelude::*;

/// The colour of an undecided level (the page's `.undecided`).
const UNDECIDED: RGBColor = RGBColor(176, 111, 0);

/// What [`fragility_curve`] draws.
#[derive(Clone, Debug, PartialEq)]
pub struct FragilityCurve {
    /// Uncertainty levels (x).
    pub levels: Vec<f64>,
    /// P(fail) per level (NaN: undecided, only its interval is drawn).
    pub p: Vec<f64>,
    /// Its interval per level.
    pub ci: Vec<(f64, f64)>,
    /// `p` is an upper bound.
    pub upper_bound: Vec<bool>,
    /// Title.
    pub title: String,
}

/// Draw the curve. Zero estimates and zero interval ends sit at the axis floor (a decade below
/// the smallest positive value, at most 1e-9).
pub fn fragility_curve<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    f: &FragilityCurve,
) -> Result<(), ReportError> {
    ensure_font()?;
    let n = f.levels.len();
    if n == 0 || f.p.len() != n || f.ci.len() != n || f.upper_bound.len() != n {
        return Err(ReportError::Invalid {
            what: "fragility curve",
            value: format!("{n} levels"),
            reason: "one estimate, interval and bound flag per level, at least one level",
        });
    }
    let pos =
        f.p.iter()
            .chain(f.ci.iter().flat_map(|c| [&c.0, &c.1]))
            .copied()
            .filter(|v| v.is_finite() && *v > 0.0);
    let min_pos = pos.clone().fold(f64::INFINITY, f64::min);
    let floor = if min_pos.is_finite() {
        (min_pos / 10.0).min(1e-1)
    } else {
        1e-9
    };
    let top = 1.0f64;
    let clamp = |v: f64| {
        if v.is_finite() && v > floor {
            v.min(top)
        } else {
            floor
        }
    };
    let (x0, x1) = (
        f.levels.iter().copied().fold(f64::INFINITY, f64::min),
        f.levels.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let pad = if x1 > x0 {
        0.05 * (x1 - x0)
    } else {
        0.5 * x0.abs().max(0.5)
    };
    let root = titled(root, &f.title)?;
    let mut c = ChartBuilder::on(&root)
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d((x0 - pad)..(x1 + pad), (floor..top).log_scale())
        .map_err(de)?;
    c.configure_mesh()
        .x_desc("uncertainty level (1: the experiment's spread)")
        .y_desc("P(fail)")
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .x_label_formatter(&tick)
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()
        .map_err(de)?;
    // the band
    let mut band: Vec<(f64, f64)> = f
        .levels
        .iter()
        .zip(&f.ci)
        .map(|(&x, c)| (x, clamp(c.1)))
        .collect();
    band.extend(
        f.levels
            .iter()
            .zip(&f.ci)
            .rev()
            .map(|(&x, c)| (x, clamp(c.0))),
    );
    c.draw_series(std::iter::once(Polygon::new(
        band,
        STABLE.mix(0.18).filled(),
    )))
    .map_err(de)?
    .label("95 % interval")
    .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 22, y + 5)], STABLE.mix(0.18).filled()));
    for (&x, iv) in f.levels.iter().zip(&f.ci) {
        c.draw_series(std::iter::once(PathElement::new(
            vec![(x, clamp(iv.0)), (x, clamp(iv.1))],
            line(STABLE, 1),
        )))
        .map_err(de)?;
    }
    let pts: Vec<(f64, f64)> = f
        .levels
        .iter()
        .zip(&f.p)
        .filter(|(_, p)| !p.is_nan())
        .map(|(&x, &p)| (x, clamp(p)))
        .collect();
    c.draw_series(LineSeries::new(pts.clone(), line(STABLE, 2)))
        .map_err(de)?
        .label("P(fail)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], line(STABLE, 2)));
    let undecided: Vec<(f64, f64)> = f
        .levels
        .iter()
        .zip(&f.p)
        .zip(&f.ci)
        .filter(|((_, p), _)| p.is_nan())
        .map(|((&x, _), iv)| (x, clamp(iv.1)))
        .collect();
    if !undecided.is_empty() {
        c.draw_series(
            undecided
                .iter()
                .map(|&p| Cross::new(p, 7, line(UNDECIDED, 3))),
        )
        .map_err(de)?
        .label("undecided (interval: plain sampling)")
        .legend(|(x, y)| Cross::new((x + 11, y), 6, line(UNDECIDED, 3)));
    }
    let decided: Vec<bool> = f
        .upper_bound
        .iter()
        .zip(&f.p)
        .filter(|(_, p)| !p.is_nan())
        .map(|(&ub, _)| ub)
        .collect();
    for (p, &ub) in pts.iter().zip(&decided) {
        if ub {
            c.draw_series(std::iter::once(TriangleMarker::new(
                *p,
                7,
                line(UNSTABLE, 2),
            )))
            .map_err(de)?;
        } else {
            c.draw_series(std::iter::once(Circle::new(*p, 5, STABLE.filled())))
                .map_err(de)?;
        }
    }
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FONT, TICK_PX))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(190, 190, 190))
        .draw()
        .map_err(de)?;
    Ok(())
}

impl Figure for FragilityCurve {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        fragility_curve(root, self)
    }
}
