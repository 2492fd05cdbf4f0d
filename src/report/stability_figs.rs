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

/// One module's Figure 3: what [`fig3_module`] draws.
#[derive(Clone, Debug)]
pub struct Fig3Module<'a> {
    /// Module name (`output`, `base`, `actuator`).
    pub name: &'a str,
    /// Units of the error and rate.
    pub units: Units,
    /// Histograms and KDEs from [`crate::stability::theorem1::criteria`].
    pub data: &'a Fig3Data,
    /// The crossover radius, drawn as dotted lines at `+-r_cross` on the error panel (skipped
    /// when `None`, not finite or not positive).
    pub r_cross: Option<f64>,
    /// Figure title (none if empty).
    pub title: String,
}

impl<'a> Fig3Module<'a> {
    /// A module's figure with the units of [`Units::of_module`] (`m`, `m/s` for an unknown
    /// name), without a title.
    pub fn new(name: &'a str, data: &'a Fig3Data, r_cross: Option<f64>) -> Self {
        Self {
            name,
            units: Units::of_module(name).unwrap_or_else(|| Units::new("m", "m/s")),
            data,
            r_cross,
            title: String::new(),
        }
    }
}

impl<'a> Fig3Module<'a> {
    /// A module's figure from its criteria (its Figure 3 data and `r_cross`); `NoData` when
    /// the criteria carry no Figure 3 data (a class without samples).
    pub fn from_criteria(name: &'a str, c: &'a ModuleCriteria) -> Result<Self, ReportError> {
        let data = c.fig3.as_ref().ok_or_else(|| {
            no_data(
                "figure 3",
                format!("{name}: no class densities (samples {:?})", c.samples),
            )
        })?;
        Ok(Self::new(name, data, Some(c.r_cross)))
    }
}

/// One panel of Figure 3: histogram bars and KDE of each class on a common axis.
struct ClassPanel<'a> {
    caption: String,
    var: &'a str,
    unit: &'a str,
    grid: &'a [f64],
    kde: &'a [Vec<f64>; 2],
    bins: &'a [f64],
    hist: &'a [Vec<f64>; 2],
    cross: Option<f64>,
}

fn class_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &ClassPanel<'_>,
) -> Result<(), ReportError> {
    let n = p.grid.len();
    if n < 2 || p.kde.iter().any(|f| f.len() != n) {
        return Err(invalid(
            "figure 3 KDE lengths",
            format!("grid {n}, {}, {}", p.kde[0].len(), p.kde[1].len()),
            "need a grid of at least 2 points and one density value per point and class",
        ));
    }
    let nb = p.bins.len();
    if p.hist.iter().any(|h| h.len() != nb) {
        return Err(invalid(
            "figure 3 histogram lengths",
            format!("bins {nb}, {}, {}", p.hist[0].len(), p.hist[1].len()),
            "need one density per bin and class",
        ));
    }
    let fin = |v: f64| if v.is_finite() { v } else { 0.0 };
    let fmax = p
        .kde
        .iter()
        .chain(p.hist.iter())
        .flatten()
        .fold(0.0f64, |a, &b| a.max(fin(b)));
    if fmax <= 0.0 {
        return Err(no_data(
            "figure 3",
            format!("{}: every density is zero", p.caption),
        ));
    }
    // the accumulator grids carry a margin around the data: show where the densities are
    let thr = 1e-3 * fmax;
    let support = (0..n)
        .filter(|&i| p.kde.iter().any(|f| fin(f[i]) > thr))
        .map(|i| p.grid[i])
        .chain(
            (0..nb)
                .filter(|&i| p.hist.iter().any(|h| fin(h[i]) > thr))
                .map(|i| p.bins[i]),
        );
    let cross = p.cross.filter(|r| r.is_finite() && *r > 0.0);
    let (lo, hi) = padded_range(support.chain(cross.into_iter().flat_map(|r| [r, -r])), 0.05)
        .ok_or_else(|| no_data("figure 3", "no finite grid point"))?;
    let s = si_scale(lo.abs().max(hi.abs()), p.unit);
    let k = s.factor;
    let xr = (lo * k, hi * k);
    // room above the curves for the legend
    let yr = (0.0, 1.35 * fmax / k);
    let mut c = chart(area, &p.caption, xr, yr)?;
    let density_unit = if s.unit.contains('/') {
        format!("1/({})", s.unit)
    } else {
        format!("1/{}", s.unit)
    };
    mesh(
        &mut c,
        &format!("{} ({})", p.var, s.unit),
        &format!("density ({density_unit})"),
    )?;
    let width = if nb >= 2 {
        (p.bins[nb - 1] - p.bins[0]) / (nb - 1) as f64
    } else {
        (hi - lo) / 50.0
    };
    let names = [
        "stable, attraction (e e' < 0)",
        "unstable, repulsion (e e' > 0)",
    ];
    for (cls, colour) in [STABLE, UNSTABLE].into_iter().enumerate() {
        let fill = colour.mix(0.28).filled();
        let bars: Vec<_> = (0..nb)
            .filter(|&i| {
                let h = p.hist[cls][i];
                h.is_finite()
                    && h > 0.0
                    && p.bins[i] + 0.5 * width > lo
                    && p.bins[i] - 0.5 * width < hi
            })
            .map(|i| {
                let x0 = ((p.bins[i] - 0.5 * width) * k).max(xr.0);
                let x1 = ((p.bins[i] + 0.5 * width) * k).min(xr.1);
                Rectangle::new([(x0, 0.0), (x1, p.hist[cls][i] / k)], fill)
            })
            .collect();
        c.draw_series(bars).map_err(de)?;
        let pts: Vec<(f64, f64)> = (0..n)
            .filter(|&i| p.grid[i] >= lo && p.grid[i] <= hi && p.kde[cls][i].is_finite())
            .map(|i| (p.grid[i] * k, p.kde[cls][i] / k))
            .collect();
        let style = line(colour, 2);
        c.draw_series(LineSeries::new(pts, style))
            .map_err(de)?
            .label(names[cls])
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + Rectangle::new([(0, -6), (22, 6)], fill)
                    + PathElement::new(vec![(0, 0), (22, 0)], style)
            });
    }
    if let Some(r) = cross {
        // stop short of the legend's corner
        let top = 1.08 * fmax / k;
        let label = format!("±r_cross = {} {}", num(r * k), s.unit);
        dashed(
            &mut c,
            vec![(r * k, 0.0), (r * k, top)],
            CROSS,
            CROSS_DASH,
            &label,
        )?;
        dashed(
            &mut c,
            vec![(-r * k, 0.0), (-r * k, top)],
            CROSS,
            CROSS_DASH,
            "",
        )?;
    }
    legend(&mut c, SeriesLabelPosition::UpperRight)
}

fn letter(i: usize) -> char {
    (b'a' + (i % 26) as u8) as char
}

/// The caption's note on the samples beyond the drawn range (the bulk's 0.1 % and 99.9 %
/// quantiles widened by 5 bandwidths).
fn outside_note(n: u64) -> String {
    if n == 0 {
        String::new()
    } else {
        format!(" ({n} samples outside the range drawn)")
    }
}

fn fig3_row<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    m: &Fig3Module<'_>,
    first_letter: usize,
) -> Result<(), ReportError> {
    let (w, _) = area.dim_in_pixel();
    let (left, right) = area.split_horizontally(w / 2);
    let d = m.data;
    class_panel(
        &left,
        &ClassPanel {
            caption: format!(
                "({}) {}: error e{}",
                letter(first_letter),
                m.name,
                outside_note(d.outside[0])
            ),
            var: "error e",
            unit: &m.units.error,
            grid: &d.e,
            kde: &d.f_e,
            bins: &d.e_bins,
            hist: &d.h_e,
            cross: m.r_cross,
        },
    )?;
    class_panel(
        &right,
        &ClassPanel {
            caption: format!(
                "({}) {}: rate e'{}",
                letter(first_letter + 1),
                m.name,
                outside_note(d.outside[1])
            ),
            var: "rate e'",
            unit: &m.units.rate,
            grid: &d.r,
            kde: &d.f_r,
            bins: &d.r_bins,
            hist: &d.h_r,
            cross: None,
        },
    )
}

/// The paper's Figure 3 for one module: left, the histogram (bars) and KDE (line) of the error
/// `e` of the stable (blue) and unstable (red) samples, each normalized to its class, with
/// `+-r_cross`; right, the same for the rate `e'`.
pub fn fig3_module<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Fig3Module<'_>,
) -> Result<(), ReportError> {
    ensure_font()?;
    let root = titled(root, &fig.title)?;
    fig3_row(&root, fig, 0)
}

impl Figure for Fig3Module<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        fig3_module(root, self)
    }
}

/// Figure 3 of several modules, one row each (the paper's Figures 3(a)-(f): output, base,
/// actuator); each row's own title is ignored.
#[derive(Clone, Debug)]
pub struct Fig3All<'a> {
    /// The rows, top to bottom.
    pub modules: Vec<Fig3Module<'a>>,
    /// Figure title (none if empty).
    pub title: String,
}

impl<'a> Fig3All<'a> {
    /// One row per module from the criteria of `output`, `base`, `actuator` (in that order,
    /// as [`crate::stability::theorem1::names`]).
    pub fn from_criteria(c: &'a [ModuleCriteria], title: &str) -> Result<Self, ReportError> {
        let names = crate::stability::theorem1::names();
        if c.len() != names.len() {
            return Err(invalid(
                "module criteria",
                format!("{} modules", c.len()),
                "need output, base and actuator",
            ));
        }
        Ok(Self {
            modules: names
                .iter()
                .zip(c)
                .map(|(n, m)| Fig3Module::from_criteria(n, m))
                .collect::<Result<_, _>>()?,
            title: title.into(),
        })
    }
}

/// Draw [`Fig3All`].
pub fn fig3_all<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Fig3All<'_>,
) -> Result<(), ReportError> {
    ensure_font()?;
    if fig.modules.is_empty() {
        return Err(no_data("figure 3", "no module"));
    }
    let root = titled(root, &fig.title)?;
    let rows = root.split_evenly((fig.modules.len(), 1));
    for (i, (m, area)) in fig.modules.iter().zip(&rows).enumerate() {
        fig3_row(area, m, 2 * i)?;
    }
    Ok(())
}

impl Figure for Fig3All<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        fig3_all(root, self)
    }
}

// ---------------------------------------------------------------------------------------------
// contour (marching squares)

/// The iso-lines `z = level` of a grid by marching squares with linear interpolation along the
/// cell edges, joined into polylines. `z` is row-major `[ix][iy]` (index `ix * y.len() + iy`);
/// a node is inside when `z >= level`, and a non-finite node is outside. A closed loop repeats
/// its first point at the end; a line that leaves the grid stays open. A saddle cell is split by
/// the mean of its corners.
pub fn contour(
    x: &[f64],
    y: &[f64],
    z: &[f64],
    level: f64,
) -> Result<Vec<Vec<(f64, f64)>>, ReportError> {
    check_axis("contour x grid", x, 2)?;
    check_axis("contour y grid", y, 2)?;
    let (nx, ny) = (x.len(), y.len());
    if z.len() != nx * ny {
        return Err(invalid(
            "contour z length",
            format!("{} for {nx} x {ny}", z.len()),
            "must be x.len() * y.len()",
        ));
    }
    if !level.is_finite() {
        return Err(invalid(
            "contour level",
            level.to_string(),
            "must be finite",
        ));
    }
    let at = |ix: usize, iy: usize| z[ix * ny + iy];
    let inside = |v: f64| v.is_finite() && v >= level;
    // a crossing point is named by its grid edge, which two neighbouring cells share
    let v_edge = |ix: usize, iy: usize| 2 * (ix * ny + iy);
    let h_edge = |ix: usize, iy: usize| 2 * (ix * ny + iy) + 1;
    let cross = |p0: (f64, f64), z0: f64, p1: (f64, f64), z1: f64| {
        let t = if z0.is_finite() && z1.is_finite() && z1 != z0 {
            ((level - z0) / (z1 - z0)).clamp(0.0, 1.0)
        } else {
            0.5
        };
        (p0.0 + t * (p1.0 - p0.0), p0.1 + t * (p1.1 - p0.1))
    };
    let mut points: HashMap<usize, (f64, f64)> = HashMap::new();
    let mut segments: Vec<(usize, usize)> = Vec::new();
    for ix in 0..nx - 1 {
        for iy in 0..ny - 1 {
            let (za, zb, zc, zd) = (
                at(ix, iy),
                at(ix + 1, iy),
                at(ix + 1, iy + 1),
                at(ix, iy + 1),
            );
            let code = usize::from(inside(za))
                | usize::from(inside(zb)) << 1
                | usize::from(inside(zc)) << 2
                | usize::from(inside(zd)) << 3;
            if code == 0 || code == 15 {
                continue;
            }
            let (pa, pb, pc, pd) = (
                (x[ix], y[iy]),
                (x[ix + 1], y[iy]),
                (x[ix + 1], y[iy + 1]),
                (x[ix], y[iy + 1]),
            );
            // edges 0: a-b, 1: b-c, 2: d-c, 3: a-d
            let ids = [
                h_edge(ix, iy),
                v_edge(ix + 1, iy),
                h_edge(ix, iy + 1),
                v_edge(ix, iy),
            ];
            let ends = [
                (pa, za, pb, zb),
                (pb, zb, pc, zc),
                (pd, zd, pc, zc),
                (pa, za, pd, zd),
            ];
            let crossed: Vec<usize> = (0..4)
                .filter(|&e| inside(ends[e].1) != inside(ends[e].3))
                .collect();
            for &e in &crossed {
                let (p0, z0, p1, z1) = ends[e];
                points
                    .entry(ids[e])
                    .or_insert_with(|| cross(p0, z0, p1, z1));
            }
            let pairs: Vec<(usize, usize)> = if crossed.len() == 2 {
                vec![(crossed[0], crossed[1])]
            } else {
                let centre_in = inside(0.25 * (za + zb + zc + zd));
                // code 5: a and c inside; code 10: b and d inside
                if (code == 5) == centre_in {
                    vec![(0, 1), (2, 3)]
                } else {
                    vec![(3, 0), (1, 2)]
                }
            };
            segments.extend(pairs.into_iter().map(|(p, q)| (ids[p], ids[q])));
        }
    }
    let mut adjacent: HashMap<usize, Vec<usize>> = HashMap::new();
    for (s, &(p, q)) in segments.iter().enumerate() {
        adjacent.entry(p).or_default().push(s);
        adjacent.entry(q).or_default().push(s);
    }
    let mut used = vec![false; segments.len()];
    let mut lines = Vec::new();
    let walk = |start: usize, used: &mut Vec<bool>| -> Vec<(f64, f64)> {
        let mut node = start;
        let mut out = vec![points[&node]];
        while let Some(&s) = adjacent[&node].iter().find(|&&s| !used[s]) {
            used[s] = true;
            let (p, q) = segments[s];
            node = if p == node { q } else { p };
            out.push(points[&node]);
        }
        out
    };
    // open lines first, from their ends, so that none is cut in two
    let mut ends: Vec<usize> = adjacent
        .iter()
        .filter(|(_, v)| v.len() == 1)
        .map(|(&k, _)| k)
        .collect();
    ends.sort_unstable();
    for e in ends {
        if adjacent[&e].iter().any(|&s| !used[s]) {
            lines.push(walk(e, &mut used));
        }
    }
    for s in 0..segments.len() {
        if !used[s] {
            lines.push(walk(segments[s].0, &mut used));
        }
    }
    Ok(lines)
}

/// The area enclosed by a polygon (shoelace formula, absolute value; the closing edge is implied).
pub fn polygon_area(p: &[(f64, f64)]) -> f64 {
    if p.len() < 3 {
        return 0.0;
    }
    let n = p.len();
    let twice: f64 = (0..n)
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % n]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum();
    0.5 * twice.abs()
}

// ---------------------------------------------------------------------------------------------
// Figure 9

/// One module's Figure 9: what [`fig9_module`] draws.
#[derive(Clone, Debug)]
pub struct Fig9Module<'a> {
    /// Module name.
    pub name: &'a str,
    /// Units of the error and rate.
    pub units: Units,
    /// The 2-D KDE and its HDR level from [`crate::stability::theorem1::criteria`].
    pub data: &'a Fig9Data,
    /// Area of the highest-density region per quadrant (order I, II, III, IV), annotated in
    /// each quadrant when given.
    pub areas: Option<[f64; 4]>,
    /// Probability mass of the highest-density region (0.95), for the labels.
    pub hdr_mass: f64,
    /// Figure title (none if empty).
    pub title: String,
}

impl<'a> Fig9Module<'a> {
    /// A module's figure with the units of [`Units::of_module`] (`m`, `m/s` for an unknown
    /// name), the 95 % region, without a title.
    pub fn new(name: &'a str, data: &'a Fig9Data, areas: Option<[f64; 4]>) -> Self {
        Self {
            name,
            units: Units::of_module(name).unwrap_or_else(|| Units::new("m", "m/s")),
            data,
            areas,
            hdr_mass: 0.95,
            title: String::new(),
        }
    }
}

impl<'a> Fig9Module<'a> {
    /// A module's figure from its criteria (its 2-D KDE and quadrant areas); `NoData` when
    /// the criteria carry no Figure 9 data.
    pub fn from_criteria(name: &'a str, c: &'a ModuleCriteria) -> Result<Self, ReportError> {
        let data = c
            .fig9
            .as_ref()
            .ok_or_else(|| no_data("figure 9", format!("{name}: no 2-D KDE")))?;
        Ok(Self::new(name, data, c.area_quadrants))
    }
}

fn fig9_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    m: &Fig9Module<'_>,
    caption_letter: Option<usize>,
) -> Result<(), ReportError> {
    let d = m.data;
    check_axis("figure 9 x grid", &d.x, 2)?;
    check_axis("figure 9 y grid", &d.y, 2)?;
    let (nx, ny) = (d.x.len(), d.y.len());
    if d.z.len() != nx * ny {
        return Err(invalid(
            "figure 9 z length",
            format!("{} for {nx} x {ny}", d.z.len()),
            "must be x.len() * y.len()",
        ));
    }
    if !d.level.is_finite() {
        return Err(invalid(
            "figure 9 level",
            d.level.to_string(),
            "must be finite",
        ));
    }
    let zmax =
        d.z.iter()
            .filter(|v| v.is_finite())
            .fold(0.0f64, |a, &b| a.max(b));
    if zmax <= 0.0 {
        return Err(no_data(
            "figure 9",
            format!("{}: the density is zero", m.name),
        ));
    }
    let lines = if d.level > 0.0 {
        contour(&d.x, &d.y, &d.z, d.level)?
    } else {
        Vec::new()
    };
    // the KDE grid carries a margin: show the density's support, the contour and the origin
    let thr = 1e-3 * zmax;
    let mut xs = vec![0.0];
    let mut ys = vec![0.0];
    for ix in 0..nx {
        for iy in 0..ny {
            let v = d.z[ix * ny + iy];
            if v.is_finite() && v > thr {
                xs.push(d.x[ix]);
                ys.push(d.y[iy]);
            }
        }
    }
    for p in lines.iter().flatten() {
        xs.push(p.0);
        ys.push(p.1);
    }
    let clamp =
        |r: (f64, f64), g: &[f64]| (r.0.max(g[0].min(0.0)), r.1.min(g[g.len() - 1].max(0.0)));
    let xr = clamp(
        padded_range(xs, 0.05).unwrap_or((d.x[0], d.x[nx - 1])),
        &d.x,
    );
    let yr = clamp(
        padded_range(ys, 0.05).unwrap_or((d.y[0], d.y[ny - 1])),
        &d.y,
    );
    let sx = si_scale(xr.0.abs().max(xr.1.abs()), &m.units.error);
    let sy = si_scale(yr.0.abs().max(yr.1.abs()), &m.units.rate);
    let (kx, ky) = (sx.factor, sy.factor);

    let (w, _) = area.dim_in_pixel();
    // wide enough for the HDR mark's label on the bar
    let bar_w = 170.min(w / 3);
    let (main, bar) = area.split_horizontally(w - bar_w);
    let mut caption = match caption_letter {
        Some(i) => format!("({}) {}: 2-D KDE of (e, e')", letter(i), m.name),
        None => format!("{}: 2-D KDE of (e, e')", m.name),
    };
    if let Some(r) = &d.unresolved {
        caption.push_str(&format!(", 95 % region NOT RESOLVED ({r})"));
    }
    caption.push_str(&outside_note(d.outside));
    let mut c = chart(
        &main,
        &caption,
        (xr.0 * kx, xr.1 * kx),
        (yr.0 * ky, yr.1 * ky),
    )?;
    c.configure_mesh()
        .x_desc(format!("error e ({})", sx.unit))
        .y_desc(format!("rate e' ({})", sy.unit))
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .disable_mesh()
        .draw()
        .map_err(de)?;

    let band = |v: f64| -> usize {
        if v.is_finite() && v > 0.0 {
            ((v / zmax * DENSITY_BANDS as f64) as usize).min(DENSITY_BANDS - 1)
        } else {
            0
        }
    };
    let colour = |b: usize| density_ramp(b as f64 / (DENSITY_BANDS - 1) as f64);
    let ex = cell_edges(&d.x);
    let ey = cell_edges(&d.y);
    // runs of one band along y in each column, merged with the same run of the next columns
    // (rows start, end and band equal): one rectangle for each, far fewer in the SVG
    let mut cells = Vec::new();
    let mut open: HashMap<(usize, usize, usize), f64> = HashMap::new();
    let mut close = |open: &mut HashMap<(usize, usize, usize), f64>,
                     keep: &dyn Fn(&(usize, usize, usize)) -> bool,
                     x1: f64| {
        let mut done: Vec<_> = open.keys().filter(|k| !keep(k)).copied().collect();
        done.sort_unstable();
        for k in done {
            let x0 = open.remove(&k).expect("open run");
            let (y0, y1) = (ey[k.0].max(yr.0), ey[k.1].min(yr.1));
            if y1 > y0 && x1 > x0 {
                cells.push(Rectangle::new(
                    [(x0 * kx, y0 * ky), (x1 * kx, y1 * ky)],
                    colour(k.2).filled(),
                ));
            }
        }
    };
    let mut last_x1 = xr.0;
    for ix in 0..nx {
        let (x0, x1) = (ex[ix].max(xr.0), ex[ix + 1].min(xr.1));
        if x1 <= x0 {
            continue;
        }
        let mut runs = Vec::new();
        let mut iy = 0;
        while iy < ny {
            let b = band(d.z[ix * ny + iy]);
            let start = iy;
            while iy < ny && band(d.z[ix * ny + iy]) == b {
                iy += 1;
            }
            // band 0 is the white of the background: skipping it keeps the SVG small
            if b > 0 {
                runs.push((start, iy, b));
            }
        }
        close(&mut open, &|k| runs.contains(k), x0);
        for r in runs {
            open.entry(r).or_insert(x0);
        }
        last_x1 = x1;
    }
    close(&mut open, &|_| false, last_x1);
    c.draw_series(cells).map_err(de)?;

    let axis = line(RGBColor(90, 90, 90), 1);
    c.draw_series([
        PathElement::new(vec![(xr.0 * kx, 0.0), (xr.1 * kx, 0.0)], axis),
        PathElement::new(vec![(0.0, yr.0 * ky), (0.0, yr.1 * ky)], axis),
    ])
    .map_err(de)?;
    let pct = format!("{} %", tick(&(100.0 * m.hdr_mass)));
    let contour_style = line(BLACK, 2);
    for l in &lines {
        let pts: Vec<(f64, f64)> = l.iter().map(|p| (p.0 * kx, p.1 * ky)).collect();
        c.draw_series(std::iter::once(PathElement::new(pts, contour_style)))
            .map_err(de)?;
    }

    if let Some(a) = m.areas {
        let total: f64 = a.iter().filter(|v| v.is_finite()).sum();
        let area_unit = format!("{}·{}", sx.unit, sy.unit);
        let corners = [
            ((xr.1, yr.1), HPos::Right, VPos::Top, -8, 6),
            ((xr.0, yr.1), HPos::Left, VPos::Top, 8, 6),
            ((xr.0, yr.0), HPos::Left, VPos::Bottom, 8, -6),
            ((xr.1, yr.0), HPos::Right, VPos::Bottom, -8, -6),
        ];
        let quadrant = ["I", "II", "III", "IV"];
        for (q, ((cx, cy), h, v, dx, dy)) in corners.into_iter().enumerate() {
            let stable = q % 2 == 1;
            let colour = if stable { STABLE } else { UNSTABLE };
            let style = TextStyle::from((FONT, TICK_PX))
                .color(&colour)
                .pos(Pos::new(h, v));
            let head = format!(
                "{} {}",
                quadrant[q],
                if stable { "stable" } else { "unstable" }
            );
            let share = if total > 0.0 {
                format!(" ({} %)", num(100.0 * a[q] / total))
            } else {
                String::new()
            };
            let body = format!("{} {area_unit}{share}", num(a[q] * kx * ky));
            // the two lines stack away from the corner
            let (first, second) = if matches!(v, VPos::Top) {
                (head, body)
            } else {
                (body, head)
            };
            let line_h = TICK_PX as i32 + 3;
            let anchor = (cx * kx, cy * ky);
            c.draw_series([
                EmptyElement::at(anchor) + Text::new(first, (dx, dy), style.clone()),
                EmptyElement::at(anchor)
                    + Text::new(second, (dx, dy + line_h * dy.signum()), style),
            ])
            .map_err(de)?;
        }
    }
    let zk = 1.0 / (kx * ky);
    let density_unit = format!("density (1/({}·{}))", sx.unit, sy.unit);
    let mark = format!("{pct} HDR");
    colour_bar(
        &bar,
        (0.0, zmax * zk),
        &density_unit,
        &density_ramp,
        (d.level > 0.0).then_some((d.level * zk, mark.as_str())),
        true,
    )
}

/// The paper's Figure 9 for one module: the 2-D KDE of `(e, e')` as a heat map (light for low
/// density) with a colour bar, the highest-density region's contour (black), the quadrant axes
/// and, when given, the region's area in each quadrant (II and IV blue, stable; I and III red,
/// unstable).
pub fn fig9_module<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Fig9Module<'_>,
) -> Result<(), ReportError> {
    ensure_font()?;
    let root = titled(root, &fig.title)?;
    fig9_panel(&root, fig, None)
}

impl Figure for Fig9Module<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        fig9_module(root, self)
    }
}

/// Figure 9 of several modules side by side (output, base, actuator); each panel's own title
/// is ignored.
#[derive(Clone, Debug)]
pub struct Fig9All<'a> {
    /// The panels, left to right.
    pub modules: Vec<Fig9Module<'a>>,
    /// Figure title (none if empty).
    pub title: String,
}

impl<'a> Fig9All<'a> {
    /// One panel per module from the criteria of `output`, `base`, `actuator` (in that order).
    pub fn from_criteria(c: &'a [ModuleCriteria], title: &str) -> Result<Self, ReportError> {
        let names = crate::stability::theorem1::names();
        if c.len() != names.len() {
            return Err(invalid(
                "module criteria",
                format!("{} modules", c.len()),
                "need output, base and actuator",
            ));
        }
        Ok(Self {
            modules: names
                .iter()
                .zip(c)
                .map(|(n, m)| Fig9Module::from_criteria(n, m))
                .collect::<Result<_, _>>()?,
            title: title.into(),
        })
    }
}

/// Draw [`Fig9All`].
pub fn fig9_all<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Fig9All<'_>,
) -> Result<(), ReportError> {
    ensure_font()?;
    if fig.modules.is_empty() {
        return Err(no_data("figure 9", "no module"));
    }
    let root = titled(root, &fig.title)?;
    let cols = root.split_evenly((1, fig.modules.len()));
    for (i, (m, area)) in fig.modules.iter().zip(&cols).enumerate() {
        fig9_panel(area, m, Some(i))?;
    }
    Ok(())
}

impl Figure for Fig9All<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        fig9_all(root, self)
    }
}

// ---------------------------------------------------------------------------------------------
// sweeps

/// A metric over a 2-parameter grid: what [`sweep_heatmap`] draws.
#[derive(Clone, Debug)]
pub struct SweepHeatmap<'a> {
    /// First parameter's axis description, with its unit.
    pub x_name: &'a str,
    /// First parameter's values (strictly increasing).
    pub x: &'a [f64],
    /// Second parameter's axis description, with its unit.
    pub y_name: &'a str,
    /// Second parameter's values (strictly increasing).
    pub y: &'a [f64],
    /// The metric, row-major `[ix][iy]` (index `ix * y.len() + iy`); NaN cells grey.
    pub z: &'a [f64],
    /// The metric's name and unit, on the colour bar.
    pub z_name: &'a str,
    /// Print each cell's value in it (only for grids of at most 144 cells).
    pub annotate: bool,
    /// Figure title (none if empty).
    pub title: String,
}

fn check_grid(x: &[f64], y: &[f64], n: usize) -> Result<(), ReportError> {
    check_axis("sweep x values", x, 1)?;
    check_axis("sweep y values", y, 1)?;
    if n != x.len() * y.len() {
        return Err(invalid(
            "sweep grid size",
            format!("{n} cells for {} x {}", x.len(), y.len()),
            "must be x.len() * y.len()",
        ));
    }
    Ok(())
}

/// Tick labels of an index axis: the value at an integer position, nothing between.
fn index_label(v: &[f64]) -> impl Fn(&f64) -> String + '_ {
    move |p: &f64| {
        let i = p.round();
        if (p - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < v.len() {
            short(v[i as usize])
        } else {
            String::new()
        }
    }
}

/// A grid of coloured cells with optional text in each (shared by the sweep maps).
fn cell_map<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x_name: &str,
    x: &[f64],
    y_name: &str,
    y: &[f64],
    colours: &[RGBColor],
    texts: Option<Vec<String>>,
) -> Result<(), ReportError> {
    // cells of equal size in index coordinates, ticks labelled with the parameter values: a
    // log-spaced sweep reads as evenly as a linear one
    let (nx, ny) = (x.len(), y.len());
    let ex: Vec<f64> = (0..=nx).map(|i| i as f64 - 0.5).collect();
    let ey: Vec<f64> = (0..=ny).map(|i| i as f64 - 0.5).collect();
    let (fx, fy) = (index_label(x), index_label(y));
    let mut c = chart(area, "", (ex[0], ex[nx]), (ey[0], ey[ny]))?;
    c.configure_mesh()
        .x_desc(x_name)
        .y_desc(y_name)
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .x_labels(nx.min(12) + 1)
        .y_labels(ny.min(12) + 1)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .disable_mesh()
        .draw()
        .map_err(de)?;
    c.draw_series((0..nx).flat_map(|ix| {
        let ex = &ex;
        let ey = &ey;
        (0..ny).map(move |iy| {
            Rectangle::new(
                [(ex[ix], ey[iy]), (ex[ix + 1], ey[iy + 1])],
                colours[ix * ny + iy].filled(),
            )
        })
    }))
    .map_err(de)?;
    // thin white gaps between cells
    c.draw_series((0..nx).flat_map(|ix| {
        let ex = &ex;
        let ey = &ey;
        (0..ny).map(move |iy| {
            Rectangle::new(
                [(ex[ix], ey[iy]), (ex[ix + 1], ey[iy + 1])],
                WHITE.stroke_width(1),
            )
        })
    }))
    .map_err(de)?;
    if let Some(t) = texts {
        let mut els = Vec::new();
        for ix in 0..nx {
            for iy in 0..ny {
                let k = ix * ny + iy;
                let col: &'static RGBColor = if dark(colours[k]) { &WHITE } else { &BLACK };
                els.push(Text::new(
                    t[k].clone(),
                    (ix as f64, iy as f64),
                    TextStyle::from((FONT, TICK_PX))
                        .color(col)
                        .pos(Pos::new(HPos::Center, VPos::Center)),
                ));
            }
        }
        c.draw_series(els).map_err(de)?;
    }
    Ok(())
}

/// A heat map of a metric over a 2-parameter sweep grid with its colour bar (a light-to-dark
/// ramp over the finite values; NaN cells grey).
pub fn sweep_heatmap<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &SweepHeatmap<'_>,
) -> Result<(), ReportError> {
    ensure_font()?;
    check_grid(fig.x, fig.y, fig.z.len())?;
    let (lo, hi) = fig
        .z
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let span = hi - lo;
    let colours: Vec<RGBColor> = fig
        .z
        .iter()
        .map(|&v| {
            if !v.is_finite() {
                MISSING
            } else if span > 0.0 {
                density_ramp((v - lo) / span)
            } else {
                density_ramp(0.5)
            }
        })
        .collect();
    let texts = (fig.annotate && fig.z.len() <= 144).then(|| {
        fig.z
            .iter()
            .map(|&v| if v.is_finite() { num(v) } else { "n/a".into() })
            .collect()
    });
    let root = titled(root, &fig.title)?;
    let (w, _) = root.dim_in_pixel();
    let bar_w = 130.min(w / 3);
    let (main, bar) = root.split_horizontally(w - bar_w);
    cell_map(&main, fig.x_name, fig.x, fig.y_name, fig.y, &colours, texts)?;
    if lo <= hi {
        colour_bar(&bar, (lo, hi), fig.z_name, &density_ramp, None, false)?;
    }
    Ok(())
}

impl Figure for SweepHeatmap<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        sweep_heatmap(root, self)
    }
}

/// A colour key beside a map: a filled square and its text per entry, top down.
pub fn colour_key<DB: DrawingBackend>(
    key: &DrawingArea<DB, Shift>,
    entries: &[(RGBColor, String)],
) -> Result<(), ReportError> {
    for (i, (col, text)) in entries.iter().enumerate() {
        let y = 24 + 26 * i as i32;
        key.draw(&Rectangle::new([(8, y), (26, y + 18)], col.filled()))
            .map_err(de)?;
        key.draw(&Text::new(
            text.clone(),
            (32, y + 9),
            TextStyle::from((FONT, TICK_PX))
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(de)?;
    }
    Ok(())
}

/// A verdict over a 2-parameter sweep grid: what [`sweep_passfail`] draws.
#[derive(Clone, Debug)]
pub struct SweepPassFail<'a> {
    /// First parameter's axis description, with its unit.
    pub x_name: &'a str,
    /// First parameter's values (strictly increasing).
    pub x: &'a [f64],
    /// Second parameter's axis description, with its unit.
    pub y_name: &'a str,
    /// Second parameter's values (strictly increasing).
    pub y: &'a [f64],
    /// The verdict, row-major `[ix][iy]`; `None` for a point not evaluated (grey).
    pub pass: &'a [Option<bool>],
    /// Cells whose verdict is undecided (the confidence interval straddles the level), same
    /// layout, drawn amber whatever `pass` says; empty: none is.
    pub undecided: &'a [bool],
    /// Numbers printed in the cells (e.g. the share of passing runs), same layout; none if
    /// `None`.
    pub values: Option<&'a [f64]>,
    /// Figure title (none if empty).
    pub title: String,
}

/// A pass/fail map of a 2-parameter sweep: pass blue, fail red, undecided amber, not
/// evaluated grey, with a key.
pub fn sweep_passfail<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &SweepPassFail<'_>,
) -> Result<(), ReportError> {
    ensure_font()?;
    check_grid(fig.x, fig.y, fig.pass.len())?;
    if let Some(v) = fig.values {
        if v.len() != fig.pass.len() {
            return Err(invalid(
                "sweep values length",
                format!("{} for {} cells", v.len(), fig.pass.len()),
                "must match the verdicts",
            ));
        }
    }
    if !fig.undecided.is_empty() && fig.undecided.len() != fig.pass.len() {
        return Err(invalid(
            "sweep undecided length",
            format!("{} for {} cells", fig.undecided.len(), fig.pass.len()),
            "must match the verdicts (or be empty)",
        ));
    }
    let undecided = |k: usize| fig.undecided.get(k).copied().unwrap_or(false);
    let colours: Vec<RGBColor> = fig
        .pass
        .iter()
        .enumerate()
        .map(|(k, p)| match p {
            Some(_) if undecided(k) => UNDECIDED,
            Some(true) => STABLE,
            Some(false) => UNSTABLE,
            None => MISSING,
        })
        .collect();
    let texts = fig.values.filter(|v| v.len() <= 144).map(|v| {
        v.iter()
            .map(|&x| if x.is_finite() { num(x) } else { "n/a".into() })
            .collect()
    });
    let root = titled(root, &fig.title)?;
    let (w, _) = root.dim_in_pixel();
    let key_w = 150.min(w / 3);
    let (main, key) = root.split_horizontally(w - key_w);
    cell_map(&main, fig.x_name, fig.x, fig.y_name, fig.y, &colours, texts)?;
    let counts = |want: Option<bool>| {
        fig.pass
            .iter()
            .enumerate()
            .filter(|(k, p)| **p == want && (want.is_none() || !undecided(*k)))
            .count()
    };
    let n_undecided = (0..fig.pass.len())
        .filter(|&k| undecided(k) && fig.pass[k].is_some())
        .count();
    let mut entries = vec![
        (STABLE, format!("pass ({})", counts(Some(true)))),
        (UNSTABLE, format!("fail ({})", counts(Some(false)))),
    ];
    if !fig.undecided.is_empty() {
        entries.push((UNDECIDED, format!("undecided ({n_undecided})")));
    }
    entries.push((MISSING, format!("not evaluated ({})", counts(None))));
    colour_key(&key, &entries)?;
    Ok(())
}

impl Figure for SweepPassFail<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        sweep_passfail(root, self)
    }
}

/// A named series of values against the sweep parameter.
#[derive(Clone, Copy, Debug)]
pub struct NamedSeries<'a> {
    /// Legend entry.
    pub name: &'a str,
    /// One value per parameter value (NaN leaves a gap).
    pub values: &'a [f64],
}

/// Metrics over a 1-parameter sweep: what [`sweep_lines`] draws.
#[derive(Clone, Debug)]
pub struct SweepLines<'a> {
    /// The parameter's axis description, with its unit.
    pub x_name: &'a str,
    /// The parameter's values.
    pub x: &'a [f64],
    /// The metrics' axis description, with their unit.
    pub y_name: &'a str,
    /// The series, each one value per parameter value.
    pub series: Vec<NamedSeries<'a>>,
    /// A threshold drawn as a dark grey dashed line, with its legend entry.
    pub threshold: Option<(f64, &'a str)>,
    /// Logarithmic y axis (non-positive values are left out).
    pub log_y: bool,
    /// Figure title (none if empty).
    pub title: String,
}

/// Runs of consecutive drawable points (a NaN, or a non-positive value on a log axis, breaks
/// the line).
fn runs(x: &[f64], y: &[f64], log: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for (&a, &b) in x.iter().zip(y) {
        if a.is_finite() && b.is_finite() && (!log || b > 0.0) {
            cur.push((a, b));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// The y range of a possibly logarithmic axis.
fn y_range(values: impl IntoIterator<Item = f64>, log: bool) -> Option<(f64, f64)> {
    if log {
        let (lo, hi) = values
            .into_iter()
            .filter(|v| v.is_finite() && *v > 0.0)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        if lo > hi {
            return None;
        }
        let (l, h) = padded_range([lo.log10(), hi.log10()], 0.08)?;
        // a flat series still gets a decade
        let (l, h) = if h - l < 0.5 {
            (l - 0.5, h + 0.5)
        } else {
            (l, h)
        };
        Some((10f64.powf(l), 10f64.powf(h)))
    } else {
        padded_range(values, 0.06)
    }
}

fn sweep_lines_on<'a, DB, Y>(
    mut c: ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    fig: &SweepLines<'_>,
    xr: (f64, f64),
) -> Result<(), ReportError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    c.configure_mesh()
        .x_desc(fig.x_name)
        .y_desc(fig.y_name)
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .x_label_formatter(&tick)
        .y_label_formatter(&|v| short(*v))
        .max_light_lines(2)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()
        .map_err(de)?;
    if let Some((v, label)) = fig.threshold.filter(|t| t.0.is_finite()) {
        dashed(&mut c, vec![(xr.0, v), (xr.1, v)], BOUND, BOUND_DASH, label)?;
    }
    for (i, s) in fig.series.iter().enumerate() {
        let colour = RESPONSE[i % RESPONSE.len()];
        let style = line(colour, 2);
        let parts = runs(fig.x, s.values, fig.log_y);
        let dots: Vec<(f64, f64)> = parts.iter().flatten().copied().collect();
        for p in parts {
            c.draw_series(LineSeries::new(p, style)).map_err(de)?;
        }
        c.draw_series(dots.into_iter().map(|p| Circle::new(p, 4, colour.filled())))
            .map_err(de)?
            .label(s.name)
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (22, 0)], style)
                    + Circle::new((11, 0), 4, colour.filled())
            });
    }
    legend(&mut c, SeriesLabelPosition::UpperRight)
}

/// Line plot of a 1-parameter sweep: each series against the parameter, points marked.
pub fn sweep_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &SweepLines<'_>,
) -> Result<(), ReportError> {
    ensure_font()?;
    if fig.series.is_empty() {
        return Err(no_data("sweep line plot", "no series"));
    }
    if let Some(s) = fig.series.iter().find(|s| s.values.len() != fig.x.len()) {
        return Err(invalid(
            "sweep series length",
            format!(
                "{}: {} for {} parameter values",
                s.name,
                s.values.len(),
                fig.x.len()
            ),
            "one value per parameter value",
        ));
    }
    let xr = padded_range(fig.x.iter().copied(), 0.03)
        .ok_or_else(|| no_data("sweep line plot", "no finite parameter value"))?;
    let vals = fig
        .series
        .iter()
        .flat_map(|s| s.values.iter().copied())
        .chain(fig.threshold.map(|t| t.0));
    let yr =
        y_range(vals, fig.log_y).ok_or_else(|| no_data("sweep line plot", "no drawable value"))?;
    // headroom for the legend
    let yr = if fig.log_y {
        (yr.0, yr.1 * (yr.1 / yr.0).powf(0.25))
    } else {
        (yr.0, yr.1 + 0.25 * (yr.1 - yr.0))
    };
    let root = titled(root, &fig.title)?;
    let mut b = ChartBuilder::on(&root);
    b.margin(12).x_label_area_size(48).y_label_area_size(80);
    if fig.log_y {
        let c = b
            .build_cartesian_2d(xr.0..xr.1, (yr.0..yr.1).log_scale())
            .map_err(de)?;
        sweep_lines_on(c, fig, xr)
    } else {
        let c = b.build_cartesian_2d(xr.0..xr.1, yr.0..yr.1).map_err(de)?;
        sweep_lines_on(c, fig, xr)
    }
}

impl Figure for SweepLines<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        sweep_lines(root, self)
    }
}

// ---------------------------------------------------------------------------------------------
// comparison

/// One bar: a value (e.g. the median) and an optional whisker `(low, high)` (e.g. p5 to p95,
/// or the median to p95).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BarValue {
    /// Bar height.
    pub value: f64,
    /// Whisker ends.
    pub whisker: Option<(f64, f64)>,
}

/// A group of bars: one controller, one bar per value name of [`CompareBars::value_names`].
#[derive(Clone, Debug, PartialEq)]
pub struct BarGroup {
    /// The group's name (under its bars).
    pub name: String,
    /// One bar per value name.
    pub bars: Vec<BarValue>,
}

/// A grouped bar chart comparing controllers: what [`compare_bars`] draws.
#[derive(Clone, Debug, PartialEq)]
pub struct CompareBars {
    /// The y axis description, with its unit.
    pub y_desc: String,
    /// The x axis description (none if empty).
    pub x_desc: String,
    /// The bars of each group, in order (legend entries).
    pub value_names: Vec<String>,
    /// The groups, left to right.
    pub groups: Vec<BarGroup>,
    /// Logarithmic y axis (non-positive bars are left out).
    pub log_y: bool,
    /// Figure title (none if empty).
    pub title: String,
}

fn bars_on<'a, DB, Y>(
    mut c: ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    fig: &CompareBars,
    base: f64,
) -> Result<(), ReportError>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    c.configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .x_desc(fig.x_desc.as_str())
        .y_desc(fig.y_desc.as_str())
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .y_label_formatter(&|v| short(*v))
        .max_light_lines(2)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()
        .map_err(de)?;
    let nv = fig.value_names.len();
    let slot = 0.8 / nv as f64;
    let ok = |v: f64| v.is_finite() && (!fig.log_y || v > 0.0);
    for (j, name) in fig.value_names.iter().enumerate() {
        let colour = RESPONSE[j % RESPONSE.len()];
        let rects: Vec<_> = fig
            .groups
            .iter()
            .enumerate()
            .filter(|(_, g)| ok(g.bars[j].value))
            .map(|(i, g)| {
                let x0 = i as f64 + 0.1 + j as f64 * slot;
                Rectangle::new(
                    [
                        (x0 + 0.05 * slot, base),
                        (x0 + 0.95 * slot, g.bars[j].value),
                    ],
                    colour.filled(),
                )
            })
            .collect();
        c.draw_series(rects)
            .map_err(de)?
            .label(name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 18, y + 6)], colour.filled()));
        let whisker = line(BLACK, 1);
        let mut paths = Vec::new();
        for (i, g) in fig.groups.iter().enumerate() {
            let Some((lo, hi)) = g.bars[j].whisker else {
                continue;
            };
            if !(ok(lo) && ok(hi)) {
                continue;
            }
            let xc = i as f64 + 0.1 + (j as f64 + 0.5) * slot;
            let cap = 0.2 * slot;
            paths.push(PathElement::new(vec![(xc, lo), (xc, hi)], whisker));
            paths.push(PathElement::new(
                vec![(xc - cap, hi), (xc + cap, hi)],
                whisker,
            ));
            paths.push(PathElement::new(
                vec![(xc - cap, lo), (xc + cap, lo)],
                whisker,
            ));
        }
        c.draw_series(paths).map_err(de)?;
    }
    // group names under the axis, centred on their bars
    let style = TextStyle::from((FONT, LABEL_PX))
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Top));
    c.draw_series(fig.groups.iter().enumerate().map(|(i, g)| {
        EmptyElement::at((i as f64 + 0.5, base)) + Text::new(g.name.clone(), (0, 8), style.clone())
    }))
    .map_err(de)?;
    legend(&mut c, SeriesLabelPosition::UpperRight)
}

/// A grouped bar chart: one group per controller, one coloured bar per value name, black
/// whiskers, the group names under the axis.
pub fn compare_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &CompareBars,
) -> Result<(), ReportError> {
    ensure_font()?;
    if fig.groups.is_empty() || fig.value_names.is_empty() {
        return Err(no_data("comparison bar chart", "no group or no value name"));
    }
    let nv = fig.value_names.len();
    if let Some(g) = fig.groups.iter().find(|g| g.bars.len() != nv) {
        return Err(invalid(
            "bar group size",
            format!("{}: {} bars for {nv} value names", g.name, g.bars.len()),
            "one bar per value name",
        ));
    }
    let vals: Vec<f64> = fig
        .groups
        .iter()
        .flat_map(|g| g.bars.iter())
        .flat_map(|b| {
            let (l, h) = b.whisker.unwrap_or((b.value, b.value));
            [b.value, l, h]
        })
        .collect();
    let root = titled(root, &fig.title)?;
    let mut b = ChartBuilder::on(&root);
    b.margin(12).x_label_area_size(56).y_label_area_size(80);
    let xr = 0.0..fig.groups.len() as f64;
    if fig.log_y {
        let (lo, hi) = y_range(vals, true)
            .ok_or_else(|| no_data("comparison bar chart", "no positive value"))?;
        let hi = hi * (hi / lo).powf(0.3);
        let c = b.build_cartesian_2d(xr, (lo..hi).log_scale()).map_err(de)?;
        bars_on(c, fig, lo)
    } else {
        // bars start at zero
        let vmin = vals
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::min);
        let (lo, hi) = padded_range(vals.into_iter().chain([0.0]), 0.05)
            .ok_or_else(|| no_data("comparison bar chart", "no finite value"))?;
        // room above for the legend; no gap under zero unless a bar is negative
        let hi = hi + 0.3 * (hi - lo);
        let lo = if vmin < 0.0 { lo } else { 0.0 };
        let c = b.build_cartesian_2d(xr, lo..hi).map_err(de)?;
        bars_on(c, fig, 0.0)
    }
}

impl Figure for CompareBars {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        compare_bars(root, self)
    }
}

/// A named time series.
#[derive(Clone, Copy, Debug)]
pub struct TimeSeries<'a> {
    /// Legend entry.
    pub name: &'a str,
    /// Time, s.
    pub t: &'a [f64],
    /// Values.
    pub y: &'a [f64],
}

/// Several responses overlaid, with their reference: what [`responses`] draws.
#[derive(Clone, Debug)]
pub struct Responses<'a> {
    /// The y axis description, with its unit.
    pub y_desc: &'a str,
    /// The responses (e.g. one per controller), in the [`RESPONSE`] colours.
    pub series: Vec<TimeSeries<'a>>,
    /// The reference, black dashed.
    pub reference: Option<TimeSeries<'a>>,
    /// Saturation bounds `+-bound`, dark grey long dashes (skipped when `None`).
    pub bound: Option<f64>,
    /// Figure title (none if empty).
    pub title: String,
}

/// Overlaid time responses against time with the reference (black dashed) and optional bounds.
pub fn responses<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Responses<'_>,
) -> Result<(), ReportError> {
    ensure_font()?;
    if fig.series.is_empty() {
        return Err(no_data("responses", "no series"));
    }
    let all = fig.series.iter().chain(fig.reference.iter());
    for s in all.clone() {
        if s.t.len() != s.y.len() {
            return Err(invalid(
                "time series lengths",
                format!("{}: t {}, y {}", s.name, s.t.len(), s.y.len()),
                "t and y must have the same length",
            ));
        }
    }
    let pts = |s: &TimeSeries<'_>| {
        let p: Vec<(f64, f64)> = s.t.iter().copied().zip(s.y.iter().copied()).collect();
        decimate(&p, MAX_POINTS)
    };
    let tr = padded_range(all.clone().flat_map(|s| s.t.iter().copied()), 0.0)
        .ok_or_else(|| no_data("responses", "no finite time"))?;
    let bound = fig.bound.filter(|b| b.is_finite() && *b > 0.0);
    let yr = padded_range(
        all.flat_map(|s| s.y.iter().copied())
            .chain(bound.into_iter().flat_map(|b| [b, -b])),
        0.05,
    )
    .ok_or_else(|| no_data("responses", "no finite value"))?;
    let root = titled(root, &fig.title)?;
    let mut c = chart(&root, "", tr, yr)?;
    mesh(&mut c, "time t (s)", fig.y_desc)?;
    if let Some(r) = &fig.reference {
        dashed(&mut c, pts(r), REFERENCE, REF_DASH, r.name)?;
    }
    for (i, s) in fig.series.iter().enumerate() {
        let style = line(RESPONSE[i % RESPONSE.len()], 2);
        c.draw_series(LineSeries::new(pts(s), style))
            .map_err(de)?
            .label(s.name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
    }
    if let Some(b) = bound {
        dashed(
            &mut c,
            vec![(tr.0, b), (tr.1, b)],
            BOUND,
            BOUND_DASH,
            "bounds",
        )?;
        dashed(&mut c, vec![(tr.0, -b), (tr.1, -b)], BOUND, BOUND_DASH, "")?;
    }
    legend(&mut c, SeriesLabelPosition::UpperRight)
}

impl Figure for Responses<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        responses(root, self)
    }
}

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
