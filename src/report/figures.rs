//! The paper's figures of one run, each generic over the plotters backend:
//! Figure 8 ([`fig8_time`]: tip, cart and beam nodes; force and command with the bounds),
//! Figure 6 ([`fig6_span`]: deflection along the span at chosen instants), Figure 7
//! ([`fig7_gauge`]: gauge estimate against the true tip deflection) and Figure 2
//! ([`fig2_generalized`]: the generalized error for exponents below, at and above 1).
//! Each has a [`Figure`] wrapper for [`super::plot::save_both`].
use super::plot::{
    de, decimate, ensure_font, line, padded_range, ramp, Figure, BOUND, BOUND_DASH, CAPTION_PX,
    FILTERED, FONT, LABEL_PX, REFERENCE, REF_DASH, RESPONSE, TICK_PX,
};
use super::ReportError;
use crate::controller::generalized::GParams;
use crate::sim::Trace;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// A 2-D chart on f64 axes, shared by the figure modules.
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Points kept per series after decimation ([`decimate`]: the minimum and the maximum of each
/// of 750 buckets, so peaks survive): about 1.5 per horizontal pixel of the 1100 px report
/// figures, which keeps the report's SVGs small.
const MAX_POINTS: usize = 1500;

/// `root` with `title` as its caption (unchanged when the title is empty).
pub(crate) fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>, ReportError> {
    if title.is_empty() {
        Ok(root.clone())
    } else {
        root.titled(title, (FONT, CAPTION_PX)).map_err(de)
    }
}

/// A chart on `area` with the house margins and label areas.
pub(crate) fn chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<Chart<'a, DB>, ReportError> {
    let mut b = ChartBuilder::on(area);
    b.margin(12).x_label_area_size(48).y_label_area_size(80);
    if !caption.is_empty() {
        b.caption(caption, (FONT, LABEL_PX + 1));
    }
    b.build_cartesian_2d(x.0..x.1, y.0..y.1).map_err(de)
}

/// The house mesh: axis descriptions, tick labels, light grid.
pub(crate) fn mesh<'a, DB: DrawingBackend + 'a>(
    c: &mut Chart<'a, DB>,
    x_desc: &str,
    y_desc: &str,
) -> Result<(), ReportError> {
    c.configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style((FONT, LABEL_PX))
        .label_style((FONT, TICK_PX))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .max_light_lines(2)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()
        .map_err(de)
}

/// Tick labels: at most six decimals, trailing zeros dropped, never `-0`.
pub fn tick(v: &f64) -> String {
    let s = format!("{v:.6}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s.as_str()
    };
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

fn legend<'a, DB: DrawingBackend + 'a>(
    c: &mut Chart<'a, DB>,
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

fn solid<'a, DB: DrawingBackend + 'a>(
    c: &mut Chart<'a, DB>,
    pts: Vec<(f64, f64)>,
    color: RGBColor,
    width: u32,
    label: &str,
) -> Result<(), ReportError> {
    let style = line(color, width);
    let s = c.draw_series(LineSeries::new(pts, style)).map_err(de)?;
    if !label.is_empty() {
        s.label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
    }
    Ok(())
}

fn dashed<'a, DB: DrawingBackend + 'a>(
    c: &mut Chart<'a, DB>,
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

/// Indices of the samples of `trace` with `t` in `range` (all of them for `None`).
fn window(trace: &Trace, range: Option<(f64, f64)>) -> Vec<usize> {
    let s = &trace.samples;
    match range {
        None => (0..s.len()).collect(),
        Some((a, b)) => (0..s.len())
            .filter(|&k| s[k].t >= a && s[k].t <= b)
            .collect(),
    }
}

fn series(trace: &Trace, idx: &[usize], f: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> = idx.iter().map(|&k| (trace.samples[k].t, f(k))).collect();
    decimate(&pts, MAX_POINTS)
}

fn no_data(figure: &'static str, reason: impl Into<String>) -> ReportError {
    ReportError::NoData {
        figure,
        reason: reason.into(),
    }
}

/// Options of [`fig8_time`].
#[derive(Clone, Debug, PartialEq)]
pub struct Fig8Options {
    /// Command bound `u_max`, N (drawn as dashed `+-u_max`; skipped when not finite and
    /// positive).
    pub u_max: f64,
    /// Time window, s (the whole run for `None`).
    pub t_range: Option<(f64, f64)>,
    /// At most this many beam nodes (stations other than the clamp), evenly spread.
    pub max_nodes: usize,
    /// Add a panel (c) with the deflection relative to the cart (tip and nodes, mm): at the
    /// metre scale of (a) the beam's millimetres are invisible.
    pub deflection_panel: bool,
    /// Figure title (none if empty).
    pub title: String,
}

impl Default for Fig8Options {
    fn default() -> Self {
        Self {
            u_max: 3000.0,
            t_range: None,
            max_nodes: 4,
            deflection_panel: true,
            title: String::new(),
        }
    }
}

/// Station indices for the node curves: up to `max` of those strictly beyond the clamp,
/// evenly spread and always including the outermost.
pub fn pick_stations(stations: &[f64], max: usize) -> Vec<usize> {
    let cand: Vec<usize> = (0..stations.len()).filter(|&i| stations[i] > 0.0).collect();
    spread(&cand, max)
}

/// Up to `max` of `cand`, evenly spread, the last always kept.
fn spread(cand: &[usize], max: usize) -> Vec<usize> {
    if max == 0 || cand.is_empty() {
        return Vec::new();
    }
    if cand.len() <= max {
        return cand.to_vec();
    }
    let mut out: Vec<usize> = (1..=max)
        .map(|j| cand[(j * cand.len()).div_ceil(max) - 1])
        .collect();
    out.dedup();
    out
}

/// The paper's Figure 8: (a) tip `y`, cart `x`, prescribed `y_d`, filtered `y_f` and the absolute
/// position `x + w(s)` of several beam nodes; (b) actuator force `F` and command `u` with the
/// `+-u_max` bounds; optionally (c) the tip and node deflections relative to the cart.
pub fn fig8_time<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    trace: &Trace,
    opts: &Fig8Options,
) -> Result<(), ReportError> {
    ensure_font()?;
    let idx = window(trace, opts.t_range);
    if idx.is_empty() {
        return Err(no_data("figure 8", "no samples in the time window"));
    }
    let s = &trace.samples;
    let (t0, t1) = (s[idx[0]].t, s[idx[idx.len() - 1]].t);
    let t1 = if t1 > t0 {
        t1
    } else {
        t0 + trace.sample_period.max(1e-9)
    };
    let n_st = trace.stations.len();
    let nodes = if n_st > 0 && trace.stations_w.len() == n_st * s.len() {
        // a station at the tip repeats the tip curve: leave it to the tip
        let is_tip = |j: usize| {
            idx.iter().all(|&k| {
                let d = trace.stations_w[k * n_st + j] - s[k].w;
                d.abs() <= 1e-12 + 1e-9 * s[k].w.abs()
            })
        };
        let cand: Vec<usize> = (0..n_st)
            .filter(|&j| trace.stations[j] > 0.0 && !is_tip(j))
            .collect();
        spread(&cand, opts.max_nodes)
    } else {
        Vec::new()
    };
    let node_pos = |k: usize, j: usize| s[k].x + trace.stations_w[k * n_st + j];

    let root = titled(root, &opts.title)?;
    let (_, h) = root.dim_in_pixel();
    let (top, bottom, third) = if opts.deflection_panel {
        let (a, rest) = root.split_vertically(h * 2 / 5);
        let (b, c) = rest.split_vertically(h * 3 / 10);
        (a, b, Some(c))
    } else {
        let (a, b) = root.split_vertically(h / 2);
        (a, b, None)
    };

    // (a) positions
    let mut vals: Vec<f64> = Vec::with_capacity(idx.len() * (4 + nodes.len()));
    for &k in &idx {
        vals.extend([s[k].y, s[k].x, s[k].y_d, s[k].y_f]);
        vals.extend(nodes.iter().map(|&j| node_pos(k, j)));
    }
    let yr = padded_range(vals, 0.05).ok_or_else(|| no_data("figure 8", "no finite position"))?;
    let mut c = chart(&top, "(a) tip, cart and beam nodes", (t0, t1), yr)?;
    mesh(&mut c, "time t (s)", "position (m)")?;
    // the prescribed reference after the filtered one, so it shows where they coincide
    dashed(
        &mut c,
        series(trace, &idx, |k| s[k].y_f),
        FILTERED,
        REF_DASH,
        "filtered y_f",
    )?;
    dashed(
        &mut c,
        series(trace, &idx, |k| s[k].y_d),
        REFERENCE,
        REF_DASH,
        "prescribed y_d",
    )?;
    for (i, &j) in nodes.iter().enumerate() {
        let label = format!("node at s = {:.2} m", trace.stations[j]);
        let pts = series(trace, &idx, |k| node_pos(k, j));
        solid(&mut c, pts, ramp(i, nodes.len()), 1, &label)?;
    }
    solid(
        &mut c,
        series(trace, &idx, |k| s[k].x),
        RESPONSE[1],
        2,
        "cart x",
    )?;
    solid(
        &mut c,
        series(trace, &idx, |k| s[k].y),
        RESPONSE[0],
        2,
        "tip y",
    )?;
    legend(&mut c, SeriesLabelPosition::UpperRight)?;

    // (b) force and command
    let bound = (opts.u_max.is_finite() && opts.u_max > 0.0).then_some(opts.u_max);
    let mut vals: Vec<f64> = idx.iter().flat_map(|&k| [s[k].f, s[k].u]).collect();
    if let Some(b) = bound {
        vals.extend([b, -b]);
    }
    let yr = padded_range(vals, 0.05).ok_or_else(|| no_data("figure 8", "no finite force"))?;
    let mut c = chart(&bottom, "(b) actuator force and command", (t0, t1), yr)?;
    mesh(&mut c, "time t (s)", "force (N)")?;
    solid(
        &mut c,
        series(trace, &idx, |k| s[k].u),
        RESPONSE[1],
        1,
        "command u",
    )?;
    solid(
        &mut c,
        series(trace, &idx, |k| s[k].f),
        RESPONSE[0],
        2,
        "actuator force F",
    )?;
    if let Some(b) = bound {
        dashed(
            &mut c,
            vec![(t0, b), (t1, b)],
            BOUND,
            BOUND_DASH,
            "bounds ±u_max",
        )?;
        dashed(&mut c, vec![(t0, -b), (t1, -b)], BOUND, BOUND_DASH, "")?;
    }
    legend(&mut c, SeriesLabelPosition::UpperRight)?;

    // (c) deflection relative to the cart
    if let Some(area) = third {
        let mm = 1e3;
        let mut vals: Vec<f64> = idx.iter().map(|&k| s[k].w * mm).collect();
        for &j in &nodes {
            vals.extend(idx.iter().map(|&k| trace.stations_w[k * n_st + j] * mm));
        }
        let yr =
            padded_range(vals, 0.05).ok_or_else(|| no_data("figure 8", "no finite deflection"))?;
        let mut c = chart(&area, "(c) deflection relative to the cart", (t0, t1), yr)?;
        mesh(&mut c, "time t (s)", "deflection w (mm)")?;
        for (i, &j) in nodes.iter().enumerate() {
            let label = format!("node at s = {:.2} m", trace.stations[j]);
            let pts = series(trace, &idx, |k| trace.stations_w[k * n_st + j] * mm);
            solid(&mut c, pts, ramp(i, nodes.len()), 1, &label)?;
        }
        solid(
            &mut c,
            series(trace, &idx, |k| s[k].w * mm),
            RESPONSE[0],
            2,
            "tip w = y - x",
        )?;
        legend(&mut c, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

/// [`fig8_time`] as a [`Figure`].
pub struct Fig8Time<'a> {
    /// The run.
    pub trace: &'a Trace,
    /// Options.
    pub opts: Fig8Options,
}

impl Figure for Fig8Time<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        fig8_time(root, self.trace, &self.opts)
    }
}

/// Options of [`fig6_span`].
#[derive(Clone, Debug, PartialEq)]
pub struct Fig6Options {
    /// Instants, s; each is drawn at the nearest recorded sample.
    pub instants: Vec<f64>,
    /// Figure title (none if empty).
    pub title: String,
}

/// `n` instants evenly spread over `(t_first, t_last]` of the run (a default for Figure 6).
pub fn even_instants(trace: &Trace, n: usize) -> Vec<f64> {
    let (Some(a), Some(b)) = (trace.samples.first(), trace.samples.last()) else {
        return Vec::new();
    };
    (1..=n)
        .map(|i| a.t + (b.t - a.t) * i as f64 / n as f64)
        .collect()
}

fn nearest_sample(trace: &Trace, t: f64) -> Option<usize> {
    let s = &trace.samples;
    if s.is_empty() || !t.is_finite() {
        return None;
    }
    let i = s.partition_point(|x| x.t < t);
    let cand = [i.saturating_sub(1), i.min(s.len() - 1)];
    cand.into_iter()
        .min_by(|&a, &b| (s[a].t - t).abs().total_cmp(&(s[b].t - t).abs()))
}

/// The paper's Figure 6: relative deflection `w(s)` of the beam along the span at chosen
/// instants, one curve per instant.
pub fn fig6_span<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    trace: &Trace,
    opts: &Fig6Options,
) -> Result<(), ReportError> {
    ensure_font()?;
    let n_st = trace.stations.len();
    if n_st < 2 || trace.stations_w.len() != n_st * trace.samples.len() {
        return Err(no_data(
            "figure 6",
            format!(
                "needs at least 2 stations with a deflection per sample (stations {n_st}, values {}, samples {})",
                trace.stations_w.len(),
                trace.samples.len()
            ),
        ));
    }
    let mut ks: Vec<usize> = opts
        .instants
        .iter()
        .filter_map(|&t| nearest_sample(trace, t))
        .collect();
    ks.dedup();
    if ks.is_empty() {
        return Err(no_data("figure 6", "no instant inside the run"));
    }
    let root = titled(root, &opts.title)?;
    let xr = padded_range(trace.stations.iter().copied(), 0.02)
        .ok_or_else(|| no_data("figure 6", "no finite station"))?;
    let yr = padded_range(
        ks.iter()
            .flat_map(|&k| trace.stations_at(k).iter().map(|w| w * 1e3))
            .chain([0.0]),
        0.08,
    )
    .ok_or_else(|| no_data("figure 6", "no finite deflection"))?;
    let mut c = chart(&root, "beam deflection along the span", xr, yr)?;
    mesh(
        &mut c,
        "position along the beam s (m)",
        "relative deflection w (mm)",
    )?;
    for (i, &k) in ks.iter().enumerate() {
        let pts: Vec<(f64, f64)> = trace
            .stations
            .iter()
            .zip(trace.stations_at(k))
            .map(|(&s, &w)| (s, w * 1e3))
            .filter(|p| p.1.is_finite())
            .collect();
        let label = format!("t = {:.3} s", trace.samples[k].t);
        solid(&mut c, pts, ramp(i, ks.len()), 2, &label)?;
    }
    legend(&mut c, SeriesLabelPosition::UpperLeft)?;
    Ok(())
}

/// [`fig6_span`] as a [`Figure`].
pub struct Fig6Span<'a> {
    /// The run.
    pub trace: &'a Trace,
    /// Options.
    pub opts: Fig6Options,
}

impl Figure for Fig6Span<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        fig6_span(root, self.trace, &self.opts)
    }
}

/// A calibration or validation series for Figure 7: true tip deflection and its gauge
/// estimate, sampled at `t` (any source: a run, or the FE calibration data).
#[derive(Clone, Copy, Debug)]
pub struct GaugeSeries<'a> {
    /// Time, s; empty to plot against the sample index (calibration data without a clock).
    pub t: &'a [f64],
    /// True tip deflection, m.
    pub w_true: &'a [f64],
    /// Gauge estimate, m.
    pub w_gauge: &'a [f64],
}

/// The columns `(t, w, w_gauge)` of a run, for [`GaugeSeries`].
pub fn gauge_columns(trace: &Trace) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let s = &trace.samples;
    (
        s.iter().map(|x| x.t).collect(),
        s.iter().map(|x| x.w).collect(),
        s.iter().map(|x| x.w_gauge).collect(),
    )
}

/// Agreement of a gauge estimate with the truth over the finite pairs.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct GaugeFit {
    /// Mean of `w_gauge - w`, m.
    pub bias_m: f64,
    /// RMS of `w_gauge - w`, m.
    pub rms_error_m: f64,
    /// `1 - SS_res / SS_tot`.
    pub r2: f64,
    /// Number of finite pairs.
    pub n: usize,
}

/// [`GaugeFit`] of two series (`None` without finite pairs).
pub fn gauge_fit(w_true: &[f64], w_gauge: &[f64]) -> Option<GaugeFit> {
    let pairs: Vec<(f64, f64)> = w_true
        .iter()
        .zip(w_gauge)
        .map(|(&a, &b)| (a, b))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let n = pairs.len();
    if n == 0 {
        return None;
    }
    let nf = n as f64;
    let mean_t = pairs.iter().map(|p| p.0).sum::<f64>() / nf;
    let bias = pairs.iter().map(|p| p.1 - p.0).sum::<f64>() / nf;
    let ss_res: f64 = pairs.iter().map(|p| (p.1 - p.0).powi(2)).sum();
    let ss_tot: f64 = pairs.iter().map(|p| (p.0 - mean_t).powi(2)).sum();
    Some(GaugeFit {
        bias_m: bias,
        rms_error_m: (ss_res / nf).sqrt(),
        r2: if ss_tot > 0.0 {
            1.0 - ss_res / ss_tot
        } else {
            f64::NAN
        },
        n,
    })
}

/// Options of [`fig7_gauge`].
#[derive(Clone, Debug, PartialEq)]
pub struct Fig7Options {
    /// Add the scatter of the estimate against the truth with the 1:1 line.
    pub scatter: bool,
    /// Figure title (none if empty).
    pub title: String,
}

impl Default for Fig7Options {
    fn default() -> Self {
        Self {
            scatter: true,
            title: String::new(),
        }
    }
}

/// The paper's Figure 7: the gauge estimate of the tip deflection over the true one against
/// time and, optionally, as a scatter with the 1:1 line (its caption gives R², bias and RMS).
pub fn fig7_gauge<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &GaugeSeries<'_>,
    opts: &Fig7Options,
) -> Result<(), ReportError> {
    ensure_font()?;
    let n = data.w_true.len();
    if data.w_gauge.len() != n || !(data.t.is_empty() || data.t.len() == n) {
        return Err(ReportError::Invalid {
            what: "gauge series lengths",
            value: format!("{}, {n}, {}", data.t.len(), data.w_gauge.len()),
            reason: "w_true and w_gauge must have the same length, and t too unless empty",
        });
    }
    let index: Vec<f64>;
    let (t, x_desc) = if data.t.is_empty() {
        index = (0..n).map(|i| i as f64).collect();
        (index.as_slice(), "sample index")
    } else {
        (data.t, "time t (s)")
    };
    let fit = gauge_fit(data.w_true, data.w_gauge)
        .ok_or_else(|| no_data("figure 7", "no sample with a finite true and gauge value"))?;
    let root = titled(root, &opts.title)?;
    let (w, _) = root.dim_in_pixel();
    let (left, right) = if opts.scatter {
        let (a, b) = root.split_horizontally(w * 3 / 5);
        (a, Some(b))
    } else {
        (root.clone(), None)
    };
    let mm = |v: f64| v * 1e3;
    let tr = padded_range(t.iter().copied(), 0.0)
        .ok_or_else(|| no_data("figure 7", "no finite time"))?;
    let both = || data.w_true.iter().chain(data.w_gauge).map(|&v| mm(v));
    let yr = padded_range(both(), 0.05).ok_or_else(|| no_data("figure 7", "no finite value"))?;
    let mut c = chart(&left, "tip deflection: gauge estimate and truth", tr, yr)?;
    mesh(&mut c, x_desc, "tip deflection (mm)")?;
    let pts = |v: &[f64]| {
        let p: Vec<(f64, f64)> = t.iter().zip(v).map(|(&t, &w)| (t, mm(w))).collect();
        decimate(&p, MAX_POINTS)
    };
    solid(&mut c, pts(data.w_true), RESPONSE[0], 3, "true w = y - x")?;
    solid(
        &mut c,
        pts(data.w_gauge),
        RESPONSE[2],
        1,
        "gauge estimate w_gauge",
    )?;
    legend(&mut c, SeriesLabelPosition::UpperRight)?;

    if let Some(right) = right {
        let caption = format!(
            "R² = {:.5}, bias = {:.3} µm, RMS = {:.3} µm",
            fit.r2,
            fit.bias_m * 1e6,
            fit.rms_error_m * 1e6
        );
        let mut c = chart(&right, &caption, yr, yr)?;
        mesh(&mut c, "true tip deflection w (mm)", "gauge estimate (mm)")?;
        let stride = n.div_ceil(MAX_POINTS).max(1);
        let dots: Vec<(f64, f64)> = data
            .w_true
            .iter()
            .zip(data.w_gauge)
            .step_by(stride)
            .map(|(&a, &b)| (mm(a), mm(b)))
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let dot = RESPONSE[2].mix(0.6).filled();
        c.draw_series(dots.into_iter().map(|p| Circle::new(p, 2, dot)))
            .map_err(de)?
            .label("samples")
            .legend(move |(x, y)| Circle::new((x + 11, y), 3, dot));
        dashed(
            &mut c,
            vec![(yr.0, yr.0), (yr.1, yr.1)],
            REFERENCE,
            REF_DASH,
            "1:1",
        )?;
        legend(&mut c, SeriesLabelPosition::UpperLeft)?;
    }
    Ok(())
}

/// [`fig7_gauge`] as a [`Figure`].
pub struct Fig7Gauge<'a> {
    /// The series.
    pub data: GaugeSeries<'a>,
    /// Options.
    pub opts: Fig7Options,
}

impl Figure for Fig7Gauge<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        fig7_gauge(root, &self.data, &self.opts)
    }
}

/// Options of [`fig2_generalized`].
#[derive(Clone, Debug, PartialEq)]
pub struct Fig2Options {
    /// Gain `lam`, the same for every curve.
    pub lam: f64,
    /// Exponents `gam`, one curve each.
    pub gammas: Vec<f64>,
    /// Errors from `-e_max` to `e_max`, m.
    pub e_max: f64,
    /// Figure title (none if empty).
    pub title: String,
}

impl Default for Fig2Options {
    fn default() -> Self {
        Self {
            lam: 1.0,
            gammas: vec![0.6, 1.0, 1.5],
            e_max: 2.0,
            title: String::new(),
        }
    }
}

/// The paper's Figure 2: `G(e, 0) = lam |e|^gam sgn(e)` against `e` for each exponent, from
/// [`GParams::eval`].
pub fn fig2_generalized<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    opts: &Fig2Options,
) -> Result<(), ReportError> {
    ensure_font()?;
    if !(opts.e_max.is_finite() && opts.e_max > 0.0) {
        return Err(ReportError::Invalid {
            what: "e_max",
            value: opts.e_max.to_string(),
            reason: "must be finite and positive",
        });
    }
    if !(opts.lam.is_finite() && opts.lam != 0.0) {
        return Err(ReportError::Invalid {
            what: "lam",
            value: opts.lam.to_string(),
            reason: "must be finite and non-zero",
        });
    }
    if opts.gammas.is_empty() || opts.gammas.iter().any(|g| !(g.is_finite() && *g > 0.0)) {
        return Err(ReportError::Invalid {
            what: "gammas",
            value: format!("{:?}", opts.gammas),
            reason: "need at least one exponent, each finite and positive",
        });
    }
    let n = 801;
    let es: Vec<f64> = (0..n)
        .map(|i| -opts.e_max + 2.0 * opts.e_max * i as f64 / (n - 1) as f64)
        .collect();
    let curves: Vec<(f64, Vec<(f64, f64)>)> = opts
        .gammas
        .iter()
        .map(|&gam| {
            let g = GParams {
                lam: opts.lam,
                gam,
                mu: 0.0,
                nu: 1.0,
                h: 0.0,
            };
            (gam, es.iter().map(|&e| (e, g.eval(e, 0.0))).collect())
        })
        .collect();
    let yr = padded_range(curves.iter().flat_map(|c| c.1.iter().map(|p| p.1)), 0.05)
        .ok_or_else(|| no_data("figure 2", "no finite value of G"))?;
    let root = titled(root, &opts.title)?;
    let caption = format!(
        "generalized error G(e, 0) = λ |e|^γ sgn(e), λ = {}",
        opts.lam
    );
    let mut c = chart(&root, &caption, (-opts.e_max, opts.e_max), yr)?;
    mesh(&mut c, "tracking error e (m)", "G(e, 0) (m/s²)")?;
    for (i, (gam, pts)) in curves.into_iter().enumerate() {
        let regime = if gam < 1.0 {
            "< 1"
        } else if gam > 1.0 {
            "> 1"
        } else {
            "= 1, linear"
        };
        let label = format!("γ = {gam} ({regime})");
        solid(&mut c, pts, RESPONSE[i % RESPONSE.len()], 2, &label)?;
    }
    legend(&mut c, SeriesLabelPosition::UpperLeft)?;
    Ok(())
}

/// [`fig2_generalized`] as a [`Figure`].
pub struct Fig2Generalized {
    /// Options.
    pub opts: Fig2Options,
}

impl Figure for Fig2Generalized {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError> {
        fig2_generalized(root, &self.opts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick(&-0.0), "0");
        assert_eq!(tick(&-1e-9), "0");
        assert_eq!(tick(&3000.0), "3000");
        assert_eq!(tick(&0.25), "0.25");
        assert_eq!(tick(&-1.5e-5), "-0.000015");
    }

    #[test]
    fn stations_are_spread_and_skip_the_clamp() {
        let st: Vec<f64> = (0..=10).map(|i| i as f64 * 0.1).collect();
        let p = pick_stations(&st, 4);
        assert_eq!(p.len(), 4);
        assert!(!p.contains(&0));
        assert_eq!(*p.last().unwrap(), 10);
        assert!(p.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(pick_stations(&st, 0), Vec::<usize>::new());
        assert_eq!(pick_stations(&st[..3], 5), vec![1, 2]);
    }

    #[test]
    fn gauge_fit_of_exact_and_biased_estimates() {
        let w: Vec<f64> = (0..100).map(|i| (i as f64 * 0.1).sin()).collect();
        let f = gauge_fit(&w, &w).unwrap();
        assert_eq!((f.bias_m, f.rms_error_m, f.r2), (0.0, 0.0, 1.0));
        let g: Vec<f64> = w.iter().map(|v| v + 0.01).collect();
        let f = gauge_fit(&w, &g).unwrap();
        assert!((f.bias_m - 0.01).abs() < 1e-12 && (f.rms_error_m - 0.01).abs() < 1e-12);
        assert!(f.r2 < 1.0);
        assert_eq!(gauge_fit(&[f64::NAN], &[1.0]), None);
    }
}
