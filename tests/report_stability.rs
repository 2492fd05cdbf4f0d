//! The statistical figures on synthetic data whose answer is known: Gaussian class densities
//! for Figure 3, a correlated 2-D Gaussian for Figure 9 (its 95 % highest-density region is an
//! ellipse of area `pi chi2_95 sqrt(det)`, which the marching-squares contour must enclose),
//! small sweep grids, bars and responses. Every figure is rendered into an SVG string and
//! checked for its labels and elements; PNG + SVG files are written and decoded.
use crate::util::svg::{count, curves, texts};
use mmi_workbench::report::plot::{render_svg, save_both, Figure, STABLE, UNSTABLE};
use mmi_workbench::report::stability_figs::{
    contour, polygon_area, BarGroup, BarValue, CompareBars, Fig3All, Fig3Module, Fig9All,
    Fig9Module, NamedSeries, Responses, SweepHeatmap, SweepLines, SweepPassFail, TimeSeries, Units,
    MISSING, UNDECIDED,
};
use mmi_workbench::report::ReportError;
use mmi_workbench::stability::theorem1::{Fig3Data, Fig9Data};
use plotters::style::RGBColor;
use std::f64::consts::PI;

/// chi-square quantile, 2 degrees of freedom, 0.95: `-2 ln 0.05`.
const CHI2_95: f64 = 5.991_464_547_107_979;

fn hex(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// The opening tag of the text element showing `label`.
fn text_tag<'a>(svg: &'a str, label: &str) -> Option<&'a str> {
    svg.split("<text").skip(1).find_map(|el| {
        let (tag, rest) = el.split_once('>')?;
        let body = rest.split("</text>").next()?;
        let body = body.trim().replace("&apos;", "'").replace("&#39;", "'");
        (body == label).then_some(tag)
    })
}

/// Rectangles filled with `c`.
fn filled_rects(svg: &str, c: RGBColor) -> usize {
    let key = format!("fill=\"{}\"", hex(c));
    svg.split("<rect")
        .skip(1)
        .filter(|el| el.split('>').next().is_some_and(|tag| tag.contains(&key)))
        .count()
}

fn assert_labels(svg: &str, labels: &[&str]) {
    let t = texts(svg);
    for l in labels {
        assert!(t.iter().any(|x| x == l), "missing text {l:?} in {t:?}");
    }
}

fn gauss(x: f64, s: f64) -> f64 {
    (-0.5 * (x / s).powi(2)).exp() / (s * (2.0 * PI).sqrt())
}

/// Stable errors broad (sigma 200 um), unstable narrow (100 um); rates 20 and 10 mm/s.
fn fig3_data(scale: f64) -> Fig3Data {
    let grid = |s: f64, n: usize| -> Vec<f64> {
        (0..n)
            .map(|i| -6.0 * s + 12.0 * s * i as f64 / (n - 1) as f64)
            .collect()
    };
    let (se, sr) = (2e-4 * scale, 2e-2 * scale);
    let e = grid(se, 401);
    let r = grid(sr, 401);
    let e_bins = grid(se, 60);
    let r_bins = grid(sr, 60);
    let dens = |g: &[f64], s: f64| g.iter().map(|&x| gauss(x, s)).collect::<Vec<_>>();
    Fig3Data {
        f_e: [dens(&e, se), dens(&e, 0.5 * se)],
        h_e: [dens(&e_bins, se), dens(&e_bins, 0.5 * se)],
        f_r: [dens(&r, sr), dens(&r, 0.5 * sr)],
        h_r: [dens(&r_bins, sr), dens(&r_bins, 0.5 * sr)],
        e,
        e_bins,
        r,
        r_bins,
        outside: [0, 0],
    }
}

/// A correlated 2-D Gaussian on a 257 x 257 grid over +-5 sigma, with the density level of its
/// 95 % highest-density region; returns also `sqrt(det)` of the covariance.
fn gaussian2(sx: f64, sy: f64, rho: f64, n: usize) -> (Fig9Data, f64) {
    let axis = |s: f64| -> Vec<f64> {
        (0..n)
            .map(|i| -5.0 * s + 10.0 * s * i as f64 / (n - 1) as f64)
            .collect()
    };
    let (x, y) = (axis(sx), axis(sy));
    let sdet = sx * sy * (1.0 - rho * rho).sqrt();
    let norm = 1.0 / (2.0 * PI * sdet);
    let maha = |a: f64, b: f64| {
        let (u, v) = (a / sx, b / sy);
        (u * u - 2.0 * rho * u * v + v * v) / (1.0 - rho * rho)
    };
    let mut z = Vec::with_capacity(n * n);
    for &a in &x {
        for &b in &y {
            z.push(norm * (-0.5 * maha(a, b)).exp());
        }
    }
    let level = norm * (-0.5 * CHI2_95).exp();
    (
        Fig9Data {
            x,
            y,
            z,
            level,
            ..Default::default()
        },
        sdet,
    )
}

/// HDR area per quadrant (I, II, III, IV) by counting grid cells above the level.
fn grid_areas(d: &Fig9Data) -> [f64; 4] {
    let (dx, dy) = (d.x[1] - d.x[0], d.y[1] - d.y[0]);
    let ny = d.y.len();
    let mut a = [0.0; 4];
    for (ix, &x) in d.x.iter().enumerate() {
        for (iy, &y) in d.y.iter().enumerate() {
            if d.z[ix * ny + iy] >= d.level {
                let q = match (x >= 0.0, y >= 0.0) {
                    (true, true) => 0,
                    (false, true) => 1,
                    (false, false) => 2,
                    (true, false) => 3,
                };
                a[q] += dx * dy;
            }
        }
    }
    a
}

#[test]
fn hdr_contour_of_a_gaussian_encloses_the_analytic_ellipse() {
    let (sx, sy, rho) = (1e-4, 2e-3, -0.6);
    let (d, sdet) = gaussian2(sx, sy, rho, 257);
    let lines = contour(&d.x, &d.y, &d.z, d.level).unwrap();
    assert_eq!(lines.len(), 1, "one closed loop expected");
    let l = &lines[0];
    assert_eq!(l.first(), l.last(), "the loop closes");
    assert!(l.len() > 100, "{} points", l.len());
    let exact = PI * CHI2_95 * sdet;
    let area = polygon_area(l);
    let rel = (area / exact - 1.0).abs();
    assert!(rel < 0.01, "area {area:e} against {exact:e} ({rel:.4})");
    // every point lies on the ellipse (linear interpolation between nodes)
    for &(a, b) in l {
        let (u, v) = (a / sx, b / sy);
        let m = (u * u - 2.0 * rho * u * v + v * v) / (1.0 - rho * rho);
        assert!((m / CHI2_95 - 1.0).abs() < 0.01, "Mahalanobis² {m}");
    }
    // a coarse grid is still within a few per cent
    let (c, sdet) = gaussian2(sx, sy, rho, 41);
    let coarse = contour(&c.x, &c.y, &c.z, c.level).unwrap();
    let rel = (polygon_area(&coarse[0]) / (PI * CHI2_95 * sdet) - 1.0).abs();
    assert!(rel < 0.03, "coarse grid off by {rel:.4}");
}

#[test]
fn contour_separates_blobs_and_leaves_open_lines_open() {
    // two bumps: two loops; a saddle between them must not join them
    let x: Vec<f64> = (0..81).map(|i| -4.0 + 0.1 * i as f64).collect();
    let y: Vec<f64> = (0..41).map(|i| -2.0 + 0.1 * i as f64).collect();
    let bump = |a: f64, b: f64, cx: f64| (-((a - cx).powi(2) + b * b)).exp();
    let z: Vec<f64> = x
        .iter()
        .flat_map(|&a| y.iter().map(move |&b| bump(a, b, -1.5) + bump(a, b, 1.5)))
        .collect();
    let lines = contour(&x, &y, &z, 0.5).unwrap();
    assert_eq!(lines.len(), 2);
    for l in &lines {
        assert_eq!(l.first(), l.last());
        // each loop is the circle r = sqrt(ln 2) about its centre (the other bump adds < 1e-3)
        let exact = PI * 2f64.ln();
        assert!((polygon_area(l) / exact - 1.0).abs() < 0.02);
    }
    // a plane crossing the grid: one open line from edge to edge
    let z: Vec<f64> = x.iter().flat_map(|&a| y.iter().map(move |_| a)).collect();
    let lines = contour(&x, &y, &z, 0.05).unwrap();
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0].len(), y.len());
    assert!(lines[0].iter().all(|p| (p.0 - 0.05).abs() < 1e-12));
    // nothing above the level: no line
    assert!(contour(&x, &y, &z, 100.0).unwrap().is_empty());
}

#[test]
fn contour_rejects_bad_grids() {
    let g = [0.0, 1.0, 2.0];
    let z = [0.0; 9];
    assert!(matches!(
        contour(&g, &g, &z[..8], 0.5),
        Err(ReportError::Invalid { .. })
    ));
    assert!(contour(&g, &g, &z, f64::NAN).is_err());
    assert!(contour(&[0.0, 2.0, 1.0], &g, &z, 0.5).is_err());
    assert!(contour(&[0.0], &g, &z[..3], 0.5).is_err());
    // NaN nodes count as outside, without a panic
    let mut z = [1.0; 9];
    z[4] = f64::NAN;
    let lines = contour(&g, &g, &z, 0.5).unwrap();
    assert_eq!(lines.len(), 1);
}

#[test]
fn fig3_module_svg_has_labels_bars_and_curves() {
    let d = fig3_data(1.0);
    let fig = Fig3Module::new("output", &d, Some(1.6e-4));
    let svg = render_svg(&fig, (1400, 500)).unwrap();
    assert_labels(
        &svg,
        &[
            "(a) output: error e",
            "(b) output: rate e'",
            "error e (µm)",
            "rate e' (mm/s)",
            "density (1/µm)",
            "density (1/(mm/s))",
            "stable, attraction (e e' < 0)",
            "unstable, repulsion (e e' > 0)",
            "±r_cross = 160 µm",
        ],
    );
    // two KDE curves per panel
    assert_eq!(curves(&svg, 100), 4);
    // histogram bars: 60 per class and panel, minus the empty tails clipped from the view
    let stable = filled_rects(&svg, STABLE);
    let unstable = filled_rects(&svg, UNSTABLE);
    assert!((60..=122).contains(&stable), "{stable} stable bars");
    assert!((30..=122).contains(&unstable), "{unstable} unstable bars");
    // no r_cross: no line, no label
    let fig = Fig3Module::new("output", &d, None);
    let svg = render_svg(&fig, (1400, 500)).unwrap();
    assert!(!texts(&svg).iter().any(|t| t.starts_with("±r_cross")));
}

#[test]
fn fig3_units_follow_the_module() {
    let d = fig3_data(1e4);
    let fig = Fig3Module::new("actuator", &d, None);
    let svg = render_svg(&fig, (1400, 500)).unwrap();
    assert_labels(
        &svg,
        &["error e (N)", "rate e' (N/s)", "(a) actuator: error e"],
    );
    assert_eq!(Units::of_module("base"), Some(Units::new("m", "m/s")));
    assert_eq!(Units::of_module("nonsense"), None);
}

#[test]
fn fig3_all_has_three_rows() {
    let (a, b, c) = (fig3_data(1.0), fig3_data(3.0), fig3_data(1e4));
    let fig = Fig3All {
        modules: vec![
            Fig3Module::new("output", &a, Some(1e-4)),
            Fig3Module::new("base", &b, None),
            Fig3Module::new("actuator", &c, Some(1.0)),
        ],
        title: "Figure 3".into(),
    };
    let svg = render_svg(&fig, (1400, 1500)).unwrap();
    assert_labels(
        &svg,
        &[
            "Figure 3",
            "(a) output: error e",
            "(c) base: error e",
            "(d) base: rate e'",
            "(f) actuator: rate e'",
            "error e (N)",
        ],
    );
    assert_eq!(curves(&svg, 100), 12);
    assert!(svg.len() < 1_000_000, "{} bytes", svg.len());
}

#[test]
fn fig3_rejects_bad_data_without_panic() {
    let mut d = fig3_data(1.0);
    d.f_e[1].pop();
    let fig = Fig3Module::new("output", &d, None);
    assert!(matches!(
        render_svg(&fig, (1000, 500)),
        Err(ReportError::Invalid { .. })
    ));
    let mut d = fig3_data(1.0);
    for v in d.f_e.iter_mut().chain(d.h_e.iter_mut()) {
        v.iter_mut().for_each(|x| *x = 0.0);
    }
    let fig = Fig3Module::new("output", &d, None);
    assert!(matches!(
        render_svg(&fig, (1000, 500)),
        Err(ReportError::NoData { .. })
    ));
    let fig = Fig3All {
        modules: vec![],
        title: String::new(),
    };
    assert!(render_svg(&fig, (1000, 500)).is_err());
}

#[test]
fn fig9_module_svg_has_heat_map_contour_and_quadrant_areas() {
    let (d, _) = gaussian2(1e-4, 2e-3, -0.6, 257);
    let areas = grid_areas(&d);
    // negative correlation: most of the region in the stable quadrants
    assert!(areas[1] + areas[3] > areas[0] + areas[2]);
    let fig = Fig9Module::new("output", &d, Some(areas));
    let svg = render_svg(&fig, (800, 650)).unwrap();
    assert_labels(
        &svg,
        &[
            "output: 2-D KDE of (e, e')",
            "error e (µm)",
            "rate e' (mm/s)",
            "density (1/(µm·mm/s))",
            "95 % HDR",
            "I unstable",
            "II stable",
            "III unstable",
            "IV stable",
        ],
    );
    for (label, colour) in [
        ("I unstable", UNSTABLE),
        ("II stable", STABLE),
        ("III unstable", UNSTABLE),
        ("IV stable", STABLE),
    ] {
        let tag = text_tag(&svg, label).unwrap();
        assert!(tag.contains(&hex(colour)), "{label}: {tag}");
    }
    // the area of quadrant II in µm·mm/s, with its share
    let total: f64 = areas.iter().sum();
    let t = texts(&svg);
    let ii = t
        .iter()
        .find(|s| s.ends_with(&format!("({:.1} %)", 100.0 * areas[1] / total)))
        .unwrap_or_else(|| panic!("no share of II in {t:?}"));
    assert!(ii.contains("µm·mm/s"), "{ii}");
    // the contour: one long polyline
    assert_eq!(curves(&svg, 200), 1);
    // banded heat map, run-length merged: far fewer cells than the 66049 nodes
    let cells = count(&svg, "rect");
    assert!((300..20_000).contains(&cells), "{cells} rects");
    assert!(svg.len() < 2_000_000, "{} bytes", svg.len());
}

#[test]
fn fig9_without_areas_or_level_and_bad_input() {
    let (mut d, _) = gaussian2(1.0, 1.0, 0.0, 65);
    let fig = Fig9Module::new("actuator", &d, None);
    let svg = render_svg(&fig, (800, 650)).unwrap();
    assert!(!texts(&svg).iter().any(|t| t.contains("stable")));
    assert_labels(&svg, &["error e (N)", "rate e' (N/s)"]);
    assert_eq!(curves(&svg, 50), 1);
    d.level = 0.0;
    let svg = render_svg(&Fig9Module::new("actuator", &d, None), (800, 650)).unwrap();
    assert_eq!(curves(&svg, 50), 0);
    d.level = f64::NAN;
    assert!(render_svg(&Fig9Module::new("actuator", &d, None), (800, 650)).is_err());
    d.level = 0.01;
    d.z.pop();
    assert!(render_svg(&Fig9Module::new("actuator", &d, None), (800, 650)).is_err());
    d.z = vec![0.0; 65 * 65];
    assert!(matches!(
        render_svg(&Fig9Module::new("actuator", &d, None), (800, 650)),
        Err(ReportError::NoData { .. })
    ));
}

#[test]
fn fig9_all_has_three_panels() {
    let (a, _) = gaussian2(1e-4, 2e-3, -0.6, 129);
    let (b, _) = gaussian2(1e-3, 1e-2, 0.3, 129);
    let (c, _) = gaussian2(20.0, 3000.0, -0.2, 129);
    let fig = Fig9All {
        modules: vec![
            Fig9Module::new("output", &a, Some(grid_areas(&a))),
            Fig9Module::new("base", &b, Some(grid_areas(&b))),
            Fig9Module::new("actuator", &c, Some(grid_areas(&c))),
        ],
        title: "Figure 9".into(),
    };
    let svg = render_svg(&fig, (2100, 650)).unwrap();
    assert_labels(
        &svg,
        &[
            "Figure 9",
            "(a) output: 2-D KDE of (e, e')",
            "(b) base: 2-D KDE of (e, e')",
            "(c) actuator: 2-D KDE of (e, e')",
            "rate e' (kN/s)",
        ],
    );
    assert_eq!(curves(&svg, 100), 3);
    assert_eq!(texts(&svg).iter().filter(|t| *t == "II stable").count(), 3);
}

fn sweep_axes() -> (Vec<f64>, Vec<f64>) {
    (vec![0.3, 0.4, 0.5, 0.6, 0.7], vec![1.0, 2.0, 4.0, 8.0])
}

#[test]
fn sweep_heatmap_colours_values_and_greys_nan() {
    let (x, y) = sweep_axes();
    let mut z: Vec<f64> = x
        .iter()
        .flat_map(|&a| y.iter().map(move |&b| a * b))
        .collect();
    z[7] = f64::NAN;
    let fig = SweepHeatmap {
        x_name: "controller.base.rho (-)",
        x: &x,
        y_name: "uncertainty (%)",
        y: &y,
        z: &z,
        z_name: "tip RMS error (mm)",
        annotate: true,
        title: "sweep".into(),
    };
    let svg = render_svg(&fig, (900, 650)).unwrap();
    assert_labels(
        &svg,
        &[
            "sweep",
            "controller.base.rho (-)",
            "uncertainty (%)",
            "tip RMS error (mm)",
            "n/a",
            "5.60",
            "0.300",
        ],
    );
    assert_eq!(filled_rects(&svg, MISSING), 1);
    let t = texts(&svg);
    assert_eq!(t.iter().filter(|s| *s == "n/a").count(), 1);
    // 20 cell values printed
    let printed = z
        .iter()
        .filter(|v| v.is_finite())
        .filter(|v| t.contains(&mmi_workbench::report::stability_figs::num(**v)))
        .count();
    assert_eq!(printed, 19);
    // without annotation no value is printed
    let quiet = SweepHeatmap {
        annotate: false,
        ..fig.clone()
    };
    let svg = render_svg(&quiet, (900, 650)).unwrap();
    assert!(!texts(&svg).iter().any(|s| s == "n/a"));
    // a wrong grid is an error, not a panic
    let bad = SweepHeatmap {
        z: &z[..19],
        ..fig.clone()
    };
    assert!(matches!(
        render_svg(&bad, (900, 650)),
        Err(ReportError::Invalid { .. })
    ));
    let unsorted = [0.5, 0.3, 0.7, 0.4, 0.6];
    let bad = SweepHeatmap {
        x: &unsorted,
        ..fig
    };
    assert!(render_svg(&bad, (900, 650)).is_err());
}

#[test]
fn sweep_passfail_is_blue_and_red() {
    let (x, y) = sweep_axes();
    let pass: Vec<Option<bool>> = (0..20)
        .map(|k| if k == 3 { None } else { Some(k % 3 != 0) })
        .collect();
    let share: Vec<f64> = (0..20).map(|k| k as f64 / 20.0).collect();
    let fig = SweepPassFail {
        x_name: "rho (-)",
        x: &x,
        y_name: "box (%)",
        y: &y,
        pass: &pass,
        undecided: &[],
        values: Some(&share),
        title: String::new(),
    };
    let svg = render_svg(&fig, (900, 650)).unwrap();
    let n_pass = pass.iter().filter(|p| **p == Some(true)).count();
    let n_fail = pass.iter().filter(|p| **p == Some(false)).count();
    assert_labels(
        &svg,
        &[
            "rho (-)",
            "box (%)",
            &format!("pass ({n_pass})"),
            &format!("fail ({n_fail})"),
            "not evaluated (1)",
            "0.950",
        ],
    );
    // cells plus the key's swatch
    assert_eq!(filled_rects(&svg, STABLE), n_pass + 1);
    assert_eq!(filled_rects(&svg, UNSTABLE), n_fail + 1);
    assert_eq!(filled_rects(&svg, MISSING), 2);
    let bad = SweepPassFail {
        values: Some(&share[..3]),
        ..fig.clone()
    };
    assert!(render_svg(&bad, (900, 650)).is_err());
    // undecided cells get their own colour and key entry, whatever their pass flag says
    let undecided: Vec<bool> = (0..20).map(|k| k == 1 || k == 2 || k == 3).collect();
    let with = SweepPassFail {
        undecided: &undecided,
        ..fig.clone()
    };
    let svg = render_svg(&with, (900, 650)).unwrap();
    // cells 1 and 2 were passes; cell 3 is not evaluated and stays grey
    assert_labels(
        &svg,
        &[
            &format!("pass ({})", n_pass - 2),
            "undecided (2)",
            "not evaluated (1)",
        ],
    );
    assert_eq!(filled_rects(&svg, UNDECIDED), 2 + 1);
    assert_eq!(filled_rects(&svg, STABLE), n_pass - 2 + 1);
    let bad = SweepPassFail {
        undecided: &undecided[..4],
        ..fig
    };
    assert!(render_svg(&bad, (900, 650)).is_err());
}

#[test]
fn sweep_lines_linear_and_log() {
    let x: Vec<f64> = (0..9).map(|i| 0.3 + 0.05 * i as f64).collect();
    let a: Vec<f64> = x.iter().map(|v| 1e-3 * (v * 10.0).exp()).collect();
    let mut b: Vec<f64> = x.iter().map(|v| 0.02 / v).collect();
    b[4] = f64::NAN;
    let fig = SweepLines {
        x_name: "controller.base.rho (-)",
        x: &x,
        y_name: "tip error (mm)",
        series: vec![
            NamedSeries {
                name: "RMS",
                values: &a,
            },
            NamedSeries {
                name: "max",
                values: &b,
            },
        ],
        threshold: Some((1.0, "limit 1 mm")),
        log_y: false,
        title: String::new(),
    };
    let svg = render_svg(&fig, (900, 600)).unwrap();
    assert_labels(
        &svg,
        &[
            "controller.base.rho (-)",
            "tip error (mm)",
            "RMS",
            "max",
            "limit 1 mm",
        ],
    );
    // the NaN splits "max" into two lines of 4 points; "RMS" is one of 9
    assert_eq!(curves(&svg, 9), 1);
    assert_eq!(curves(&svg, 4), 3);
    assert_eq!(count(&svg, "circle"), 9 + 8 + 2);
    let log = SweepLines {
        log_y: true,
        ..fig.clone()
    };
    let svg = render_svg(&log, (900, 600)).unwrap();
    assert_labels(&svg, &["RMS", "tip error (mm)"]);
    assert_eq!(curves(&svg, 9), 1);
    let short = [1.0];
    let bad = SweepLines {
        series: vec![NamedSeries {
            name: "short",
            values: &short,
        }],
        ..fig.clone()
    };
    assert!(matches!(
        render_svg(&bad, (900, 600)),
        Err(ReportError::Invalid { .. })
    ));
    let empty = SweepLines {
        series: vec![],
        ..fig
    };
    assert!(render_svg(&empty, (900, 600)).is_err());
}

fn bars() -> CompareBars {
    let group = |name: &str, m: f64| BarGroup {
        name: name.into(),
        bars: vec![
            BarValue {
                value: m,
                whisker: Some((m, 2.0 * m)),
            },
            BarValue {
                value: 3.0 * m,
                whisker: None,
            },
        ],
    };
    CompareBars {
        y_desc: "tip RMS error (mm)".into(),
        x_desc: "controller".into(),
        value_names: vec!["harmonic".into(), "rectangular".into()],
        groups: vec![group("MMI", 0.05), group("PID", 0.8), group("LQR", 0.3)],
        log_y: false,
        title: "comparison".into(),
    }
}

#[test]
fn compare_bars_draws_groups_and_whiskers() {
    let fig = bars();
    let svg = render_svg(&fig, (900, 600)).unwrap();
    assert_labels(
        &svg,
        &[
            "comparison",
            "tip RMS error (mm)",
            "controller",
            "MMI",
            "PID",
            "LQR",
            "harmonic",
            "rectangular",
        ],
    );
    let colours = mmi_workbench::report::plot::RESPONSE;
    // three bars and a legend swatch per value name
    assert_eq!(filled_rects(&svg, colours[0]), 4);
    assert_eq!(filled_rects(&svg, colours[1]), 4);
    let log = CompareBars {
        log_y: true,
        ..bars()
    };
    let svg = render_svg(&log, (900, 600)).unwrap();
    assert_eq!(filled_rects(&svg, colours[0]), 4);
    assert_labels(&svg, &["MMI", "tip RMS error (mm)"]);
    // a non-positive bar is left out on a log axis
    let mut lz = log.clone();
    lz.groups[1].bars[0].value = 0.0;
    lz.groups[1].bars[0].whisker = None;
    let svg = render_svg(&lz, (900, 600)).unwrap();
    assert_eq!(filled_rects(&svg, colours[0]), 3);
    let mut bad = bars();
    bad.groups[0].bars.pop();
    assert!(matches!(
        render_svg(&bad, (900, 600)),
        Err(ReportError::Invalid { .. })
    ));
    let mut empty = bars();
    empty.groups.clear();
    assert!(render_svg(&empty, (900, 600)).is_err());
}

#[test]
fn responses_overlay_with_dashed_reference() {
    let t: Vec<f64> = (0..2001).map(|k| k as f64 * 1e-3).collect();
    let r: Vec<f64> = t.iter().map(|&s| if s < 0.5 { 0.0 } else { 0.1 }).collect();
    let y1: Vec<f64> = t
        .iter()
        .map(|&s| {
            if s < 0.5 {
                0.0
            } else {
                0.1 * (1.0 - (-(s - 0.5) * 20.0).exp())
            }
        })
        .collect();
    let y2: Vec<f64> = y1.iter().map(|v| v * 1.05).collect();
    let fig = Responses {
        y_desc: "tip y (m)",
        series: vec![
            TimeSeries {
                name: "MMI",
                t: &t,
                y: &y1,
            },
            TimeSeries {
                name: "PID",
                t: &t,
                y: &y2,
            },
        ],
        reference: Some(TimeSeries {
            name: "reference y_d",
            t: &t,
            y: &r,
        }),
        bound: None,
        title: String::new(),
    };
    let svg = render_svg(&fig, (900, 600)).unwrap();
    assert_labels(
        &svg,
        &["time t (s)", "tip y (m)", "MMI", "PID", "reference y_d"],
    );
    assert_eq!(curves(&svg, 1000), 2);
    // the reference is dashed: many short black pieces
    let black = svg
        .split("<polyline")
        .skip(1)
        .filter(|el| el.split('>').next().is_some_and(|t| t.contains("#000000")))
        .count();
    assert!(black > 20, "{black} black pieces");
    let bad = Responses {
        series: vec![TimeSeries {
            name: "bad",
            t: &t[..10],
            y: &y1,
        }],
        ..fig
    };
    assert!(render_svg(&bad, (900, 600)).is_err());
}

fn save_and_decode<F: Figure + Sync>(dir: &std::path::Path, stem: &str, size: (u32, u32), fig: &F) {
    let saved = save_both(dir, stem, size, fig).unwrap();
    let png = std::fs::read(&saved.png).unwrap();
    let img = image::load_from_memory(&png).unwrap();
    assert_eq!((img.width(), img.height()), size);
    // not blank: a share of the pixels carry ink
    let rgb = img.to_rgb8();
    let ink = rgb
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c < 200))
        .count();
    assert!(ink > 1000, "{stem}: {ink} inked pixels");
    let svg = std::fs::read_to_string(&saved.svg).unwrap();
    assert!(svg.trim_start().starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
}

#[test]
fn every_figure_writes_png_and_svg() {
    // MMI_FIG_PREVIEW=DIR keeps the files for a look
    let tmp = tempfile::tempdir().unwrap();
    let dir = std::env::var_os("MMI_FIG_PREVIEW")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| tmp.path().to_path_buf());
    let (a, b, c) = (fig3_data(1.0), fig3_data(3.0), fig3_data(1e4));
    let fig3 = Fig3All {
        modules: vec![
            Fig3Module::new("output", &a, Some(1.6e-4)),
            Fig3Module::new("base", &b, Some(4e-4)),
            Fig3Module::new("actuator", &c, None),
        ],
        title: String::new(),
    };
    save_and_decode(&dir, "fig3", (1400, 1400), &fig3);
    save_and_decode(&dir, "fig3_output", (1400, 480), &fig3.modules[0]);
    let (g1, _) = gaussian2(1e-4, 2e-3, -0.6, 257);
    let (g2, _) = gaussian2(1e-3, 1e-2, 0.3, 257);
    let (g3, _) = gaussian2(20.0, 3000.0, -0.2, 257);
    let fig9 = Fig9All {
        modules: vec![
            Fig9Module::new("output", &g1, Some(grid_areas(&g1))),
            Fig9Module::new("base", &g2, Some(grid_areas(&g2))),
            Fig9Module::new("actuator", &g3, Some(grid_areas(&g3))),
        ],
        title: String::new(),
    };
    save_and_decode(&dir, "fig9", (2100, 650), &fig9);
    save_and_decode(&dir, "fig9_output", (800, 650), &fig9.modules[0]);
    let (x, y) = sweep_axes();
    let z: Vec<f64> = x
        .iter()
        .flat_map(|&a| y.iter().map(move |&b| a * b))
        .collect();
    let heat = SweepHeatmap {
        x_name: "controller.base.rho (-)",
        x: &x,
        y_name: "uncertainty (%)",
        y: &y,
        z: &z,
        z_name: "tip RMS error (mm)",
        annotate: true,
        title: String::new(),
    };
    save_and_decode(&dir, "sweep_heat", (900, 650), &heat);
    let pass: Vec<Option<bool>> = z.iter().map(|v| Some(*v < 2.0)).collect();
    let pf = SweepPassFail {
        x_name: "controller.base.rho (-)",
        x: &x,
        y_name: "uncertainty (%)",
        y: &y,
        pass: &pass,
        undecided: &[],
        values: Some(&z),
        title: String::new(),
    };
    save_and_decode(&dir, "sweep_passfail", (900, 650), &pf);
    let xs: Vec<f64> = (0..9).map(|i| 0.3 + 0.05 * i as f64).collect();
    let s1: Vec<f64> = xs.iter().map(|v| 1e-3 * (v * 10.0).exp()).collect();
    let s2: Vec<f64> = xs.iter().map(|v| 0.02 / v).collect();
    let lines = SweepLines {
        x_name: "controller.base.rho (-)",
        x: &xs,
        y_name: "tip error (mm)",
        series: vec![
            NamedSeries {
                name: "RMS",
                values: &s1,
            },
            NamedSeries {
                name: "max",
                values: &s2,
            },
        ],
        threshold: Some((0.1, "limit")),
        log_y: true,
        title: String::new(),
    };
    save_and_decode(&dir, "sweep_lines", (900, 600), &lines);
    save_and_decode(&dir, "bars", (900, 600), &bars());
    let t: Vec<f64> = (0..2001).map(|k| k as f64 * 1e-3).collect();
    let r: Vec<f64> = t.iter().map(|&s| (2.0 * PI * s).sin()).collect();
    let y1: Vec<f64> = t.iter().map(|&s| (2.0 * PI * (s - 0.02)).sin()).collect();
    let resp = Responses {
        y_desc: "tip y (m)",
        series: vec![TimeSeries {
            name: "MMI",
            t: &t,
            y: &y1,
        }],
        reference: Some(TimeSeries {
            name: "reference",
            t: &t,
            y: &r,
        }),
        bound: Some(1.2),
        title: String::new(),
    };
    save_and_decode(&dir, "responses", (900, 600), &resp);
}

/// Damped oscillators from evenly spread phases, `e = a exp(-t/2) cos(2 pi t + phi)`, pooled
/// into the Theorem 1 accumulators of one module at scale `a`.
fn oscillator_criteria(a: f64) -> mmi_workbench::stability::theorem1::ModuleCriteria {
    use mmi_workbench::stability::theorem1::{criteria, ModuleAccum, ModuleLimits};
    let w = 2.0 * PI;
    let mut acc = ModuleAccum::new(ModuleLimits::symmetric(1.2 * a, 1.2 * a * (w + 0.5))).unwrap();
    for j in 0..40 {
        let phi = 2.0 * PI * j as f64 / 40.0;
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            let env = a * (-0.5 * t).exp();
            let e = env * (w * t + phi).cos();
            let r = -0.5 * e - env * w * (w * t + phi).sin();
            acc.add(e, r).unwrap();
        }
    }
    criteria(&acc, 0.95).unwrap()
}

#[test]
fn figures_from_theorem1_criteria_of_damped_oscillators() {
    let c = [
        oscillator_criteria(1e-3),
        oscillator_criteria(2e-2),
        oscillator_criteria(50.0),
    ];
    let fig3 = Fig3All::from_criteria(&c, "").unwrap();
    let svg = render_svg(&fig3, (1400, 1400)).unwrap();
    assert_labels(
        &svg,
        &[
            "(a) output: error e",
            "(f) actuator: rate e'",
            "error e (N)",
        ],
    );
    assert_eq!(curves(&svg, 100), 12);
    let fig9 = Fig9All::from_criteria(&c, "").unwrap();
    let svg = render_svg(&fig9, (2100, 650)).unwrap();
    assert_labels(&svg, &["(c) actuator: 2-D KDE of (e, e')", "IV stable"]);
    assert!(svg.len() < 3_000_000, "{} bytes", svg.len());
    // the drawn contour encloses the area the criteria report
    let d = c[0].fig9.as_ref().unwrap();
    let lines = contour(&d.x, &d.y, &d.z, d.level).unwrap();
    // the region is an annulus (the envelope decays from a to a/e): the outer loop less the hole
    let mut areas: Vec<f64> = lines
        .iter()
        .filter(|l| l.first() == l.last())
        .map(|l| polygon_area(l))
        .collect();
    areas.sort_by(|a, b| b.total_cmp(a));
    assert_eq!(areas.len(), 2, "{areas:?}");
    let drawn = areas[0] - areas[1];
    let reported = c[0].area_stable + c[0].area_unstable;
    assert!(
        (drawn / reported - 1.0).abs() < 0.03,
        "contour {drawn:e}, criteria {reported:e}"
    );
    let tmp = tempfile::tempdir().unwrap();
    let dir = std::env::var_os("MMI_FIG_PREVIEW")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| tmp.path().to_path_buf());
    save_and_decode(&dir, "fig3_oscillators", (1400, 1400), &fig3);
    save_and_decode(&dir, "fig9_oscillators", (2100, 650), &fig9);
    // criteria without figure data are an error, not a panic
    let mut empty = c[0].clone();
    empty.fig3 = None;
    empty.fig9 = None;
    assert!(matches!(
        Fig3Module::from_criteria("output", &empty),
        Err(ReportError::NoData { .. })
    ));
    assert!(Fig9Module::from_criteria("output", &empty).is_err());
    assert!(Fig3All::from_criteria(&c[..2], "").is_err());
}
