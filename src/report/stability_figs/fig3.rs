//! Figure 3: the class-conditional histograms and 1-D KDEs of a module's error and rate.
use super::*;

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

pub(super) fn letter(i: usize) -> char {
    (b'a' + (i % 26) as u8) as char
}

/// The caption's note on the samples beyond the drawn range (the bulk's 0.1 % and 99.9 %
/// quantiles widened by 5 bandwidths).
pub(super) fn outside_note(n: u64) -> String {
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
