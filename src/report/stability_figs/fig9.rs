//! Figure 9: the 2-D KDE of `(e, e')` with its 95 % highest-density contour and the area per
//! quadrant.
use super::*;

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
