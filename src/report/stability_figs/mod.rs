//! The statistical figures, each generic over the plotters backend: the paper's Figure 3
//! ([`fig3_module`], [`Fig3All`]: class-conditional histograms and KDEs of a module's error and
//! rate), Figure 9 ([`fig9_module`], [`Fig9All`]: the 2-D KDE of `(e, e')` with its 95 %
//! highest-density contour and the area per quadrant), the sweep maps ([`sweep_heatmap`],
//! [`sweep_passfail`]) and line plots ([`sweep_lines`]), the comparison bar chart
//! ([`compare_bars`]) and overlaid time responses ([`responses`]). Each has a [`Figure`] wrapper
//! for [`super::plot::save_both`]. [`contour`] is the marching-squares iso-line Figure 9 needs
//! (plotters has none).
//!
//! Colour meaning as in [`super::plot`]: stable blue, unstable red (pass blue, fail red),
//! references black dashed, bounds dark grey long dashes; densities and metrics on a light-to-dark
//! yellow-green ramp ([`density_ramp`]), which is neither blue nor red.
use super::figures::{chart, mesh, tick, titled};
use super::plot::{
    de, decimate, ensure_font, line, padded_range, Figure, BOUND, BOUND_DASH, FONT, LABEL_PX,
    REFERENCE, REF_DASH, RESPONSE, STABLE, TICK_PX, UNSTABLE,
};
use super::ReportError;
use crate::stability::theorem1::{Fig3Data, Fig9Data, ModuleCriteria};
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::collections::HashMap;

mod compare_bars;
mod contour;
mod fig3;
mod fig9;
mod sweep_maps;
pub use compare_bars::*;
pub use contour::*;
pub use fig3::*;
pub use fig9::*;
pub use sweep_maps::*;

/// Cells drawn grey: not a number, or not evaluated.
pub const MISSING: RGBColor = RGBColor(190, 190, 190);
/// Colour of an undecided verdict (the interval straddles the level): amber.
pub const UNDECIDED: RGBColor = RGBColor(235, 160, 0);
/// The crossover radius `+-r_cross` (dotted, so it reads as neither a bound nor a reference).
const CROSS: RGBColor = RGBColor(60, 60, 60);
const CROSS_DASH: (u32, u32) = (3, 3);
/// Bands of the Figure 9 heat map: quantized so that runs of equal colour merge into one
/// rectangle and the SVG of a 257 x 257 grid stays small.
const DENSITY_BANDS: usize = 24;
/// Points kept per time series after decimation.
const MAX_POINTS: usize = 3000;

// ---------------------------------------------------------------------------------------------
// shared helpers

/// Units of a module's error and of its rate.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Units {
    /// Unit of the error `e` (e.g. `m`, `N`).
    pub error: String,
    /// Unit of the rate `e'` (e.g. `m/s`, `N/s`).
    pub rate: String,
}

impl Units {
    /// Units from two strings.
    pub fn new(error: &str, rate: &str) -> Self {
        Self {
            error: error.into(),
            rate: rate.into(),
        }
    }

    /// The units of a module by name: `m`, `m/s` for `output` and `base`; `N`, `N/s` for
    /// `actuator`; `None` for another name.
    pub fn of_module(name: &str) -> Option<Self> {
        match name {
            "output" | "base" => Some(Self::new("m", "m/s")),
            "actuator" => Some(Self::new("N", "N/s")),
            _ => None,
        }
    }
}

/// A display scale: values are drawn multiplied by `factor`, in `unit`.
#[derive(Clone, Debug, PartialEq)]
pub struct Scale {
    /// Multiplier from the base unit to the displayed one.
    pub factor: f64,
    /// The displayed unit (SI prefix + base unit).
    pub unit: String,
}

/// The SI prefix that brings `max_abs` into `[1, 1000)` of `unit` (micrometres for a 63 um
/// error, so that tick labels stay short). An empty unit, or a non-finite or zero `max_abs`,
/// keeps factor 1.
pub fn si_scale(max_abs: f64, unit: &str) -> Scale {
    const PREFIX: [&str; 8] = ["p", "n", "µ", "m", "", "k", "M", "G"];
    if unit.is_empty() || !(max_abs.is_finite() && max_abs > 0.0) {
        return Scale {
            factor: 1.0,
            unit: unit.into(),
        };
    }
    let k = (max_abs.log10() / 3.0).floor().clamp(-4.0, 3.0) as i32;
    Scale {
        factor: 10f64.powi(-3 * k),
        unit: format!("{}{unit}", PREFIX[(k + 4) as usize]),
    }
}

/// A number with three significant digits, scientific outside `[0.01, 1e5)`.
pub fn num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (0.01..1e5).contains(&a) {
        let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.2e}")
    }
}

/// `f` in `[0, 1]` along a perceptual light-to-dark yellow-green ramp (ColorBrewer YlGn):
/// low densities light, high dark, and neither blue nor red.
pub fn density_ramp(f: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (255, 255, 229),
        (247, 252, 185),
        (217, 240, 163),
        (173, 221, 142),
        (120, 198, 121),
        (65, 171, 93),
        (35, 132, 67),
        (0, 104, 55),
        (0, 69, 41),
    ];
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = f * (STOPS.len() - 1) as f64;
    let i = (s.floor() as usize).min(STOPS.len() - 2);
    let t = s - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let lerp = |p: u8, q: u8| (p as f64 + (q as f64 - p as f64) * t).round() as u8;
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// A tick label: [`tick`] for moderate magnitudes, [`num`] (scientific) for tiny or huge ones.
fn short(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || (1e-3..1e5).contains(&a) {
        tick(&v)
    } else {
        num(v)
    }
}

fn dark(c: RGBColor) -> bool {
    0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * (c.2 as f64) < 120.0
}

fn no_data(figure: &'static str, reason: impl Into<String>) -> ReportError {
    ReportError::NoData {
        figure,
        reason: reason.into(),
    }
}

fn invalid(what: &'static str, value: impl Into<String>, reason: &'static str) -> ReportError {
    ReportError::Invalid {
        what,
        value: value.into(),
        reason,
    }
}

fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    c: &mut ChartContext<'a, DB, CT>,
    pos: SeriesLabelPosition,
) -> Result<(), ReportError> {
    c.configure_series_labels()
        .position(pos)
        .label_font((FONT, TICK_PX))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(150, 150, 150))
        .draw()
        .map_err(de)
}

fn dashed<'a, DB: DrawingBackend + 'a, CT: CoordTranslate<From = (f64, f64)>>(
    c: &mut ChartContext<'a, DB, CT>,
    pts: Vec<(f64, f64)>,
    color: RGBColor,
    dash: (u32, u32),
    label: &str,
) -> Result<(), ReportError> {
    let style = line(color, 2);
    let s = c
        .draw_series(DashedLineSeries::new(pts, dash.0, dash.1, style))
        .map_err(de)?;
    if !label.is_empty() {
        s.label(label).legend(move |(x, y)| {
            DashedPathElement::new(vec![(x, y), (x + 22, y)], dash.0, dash.1, style)
        });
    }
    Ok(())
}

/// Cell edges of grid points: midpoints between neighbours, half a step beyond the ends (a
/// single point gets +-10 % of its value, or +-0.5).
fn cell_edges(v: &[f64]) -> Vec<f64> {
    let n = v.len();
    if n == 1 {
        let h = if v[0] == 0.0 { 0.5 } else { 0.1 * v[0].abs() };
        return vec![v[0] - h, v[0] + h];
    }
    let mut e = Vec::with_capacity(n + 1);
    e.push(v[0] - 0.5 * (v[1] - v[0]));
    e.extend(v.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    e.push(v[n - 1] + 0.5 * (v[n - 1] - v[n - 2]));
    e
}

fn check_axis(what: &'static str, v: &[f64], min_len: usize) -> Result<(), ReportError> {
    if v.len() < min_len {
        return Err(invalid(
            what,
            format!("{} points", v.len()),
            "too few grid points",
        ));
    }
    if v.iter().any(|x| !x.is_finite()) || v.windows(2).any(|w| w[1] <= w[0]) {
        return Err(invalid(
            what,
            format!("{v:?}"),
            "must be finite and strictly increasing",
        ));
    }
    Ok(())
}

/// A vertical colour bar of `steps` bands over `[lo, hi]`, its axis described by `label`, with
/// an optional marked value (a black line and its label).
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (lo, hi): (f64, f64),
    label: &str,
    colour: &dyn Fn(f64) -> RGBColor,
    mark: Option<(f64, &str)>,
    captioned: bool,
) -> Result<(), ReportError> {
    let steps = 64;
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        let d = (0.1 * lo.abs()).max(1e-9);
        (lo - d, hi + d)
    };
    let mut b = ChartBuilder::on(area);
    // the top margin of the map beside it (with its caption), so both plotting areas line up
    let top = if captioned { 12 + LABEL_PX + 13 } else { 12 };
    b.margin(12)
        .margin_top(top)
        .margin_right(4)
        .x_label_area_size(48)
        .y_label_area_size(0)
        .right_y_label_area_size(78);
    let mut c = b.build_cartesian_2d(0.0..1.0, lo..hi).map_err(de)?;
    c.configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .x_labels(0)
        .y_desc(label)
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .y_label_formatter(&|v| short(*v))
        .draw()
        .map_err(de)?;
    let d = (hi - lo) / steps as f64;
    c.draw_series((0..steps).map(|i| {
        let v0 = lo + i as f64 * d;
        Rectangle::new(
            [(0.0, v0), (1.0, v0 + d)],
            colour((i as f64 + 0.5) / steps as f64).filled(),
        )
    }))
    .map_err(de)?;
    if let Some((v, text)) = mark.filter(|m| m.0.is_finite() && m.0 >= lo && m.0 <= hi) {
        c.draw_series(std::iter::once(PathElement::new(
            vec![(0.0, v), (1.0, v)],
            line(BLACK, 2),
        )))
        .map_err(de)?;
        c.draw_series(std::iter::once(Text::new(
            text.to_string(),
            (0.5, v),
            TextStyle::from((FONT, TICK_PX))
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Bottom)),
        )))
        .map_err(de)?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Figure 3

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn si_scale_picks_the_prefix() {
        assert_eq!(
            si_scale(6.3e-5, "m"),
            Scale {
                factor: 1e6,
                unit: "µm".into()
            }
        );
        assert_eq!(si_scale(0.2, "m/s").unit, "mm/s");
        assert_eq!(si_scale(3000.0, "N").unit, "kN");
        assert_eq!(si_scale(5.0, "N").factor, 1.0);
        assert_eq!(si_scale(0.0, "N").factor, 1.0);
        assert_eq!(si_scale(1e-3, "").factor, 1.0);
    }

    #[test]
    fn numbers_keep_three_digits() {
        assert_eq!(num(0.0), "0");
        assert_eq!(num(12.345), "12.3");
        assert_eq!(num(0.012345), "0.0123");
        assert_eq!(num(1234.5), "1234");
        assert_eq!(num(1.5e-5), "1.50e-5");
    }

    #[test]
    fn ramp_runs_light_to_dark() {
        let l = |c: RGBColor| c.0 as u32 + c.1 as u32 + c.2 as u32;
        let v: Vec<u32> = (0..=10).map(|i| l(density_ramp(i as f64 / 10.0))).collect();
        assert!(v.windows(2).all(|w| w[1] < w[0]), "{v:?}");
        assert_eq!(density_ramp(f64::NAN), density_ramp(0.0));
    }

    #[test]
    fn cell_edges_surround_points() {
        assert_eq!(cell_edges(&[0.0, 1.0, 3.0]), vec![-0.5, 0.5, 2.0, 4.0]);
        assert_eq!(cell_edges(&[2.0]), vec![1.8, 2.2]);
    }

    #[test]
    fn square_polygon_area() {
        let sq = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)];
        assert_eq!(polygon_area(&sq), 2.0);
        let mut closed = sq.to_vec();
        closed.push(sq[0]);
        assert_eq!(polygon_area(&closed), 2.0);
        assert_eq!(polygon_area(&sq[..2]), 0.0);
    }
}
