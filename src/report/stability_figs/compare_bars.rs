//! The comparison bar chart of controllers and the overlaid time responses.
use super::*;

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
