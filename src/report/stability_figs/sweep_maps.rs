//! The sweep figures: the metric heat map, the pass/fail map and the line plots.
use super::*;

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
pub(super) fn y_range(values: impl IntoIterator<Item = f64>, log: bool) -> Option<(f64, f64)> {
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
