//! The report layer on synthetic runs: metrics of a known trace through `compute`, every
//! figure rendered into an SVG string and checked for its labels and elements, PNG + SVG files
//! written and decoded, and the one-call run report.
use crate::util::svg::{count, curves, texts};
use mmi_workbench::config::MetricOptions;
use mmi_workbench::controller::Reference;
use mmi_workbench::report::figures::{
    fig2_generalized, fig6_span, fig7_gauge, fig8_time, gauge_columns, Fig2Generalized,
    Fig2Options, Fig6Options, Fig6Span, Fig7Gauge, Fig7Options, Fig8Options, Fig8Time, GaugeSeries,
};
use mmi_workbench::report::plot::{render_svg, save_both, Figure};
use mmi_workbench::report::run::{write_run, RunReport};
use mmi_workbench::report::ReportError;
use mmi_workbench::sim::metrics::compute;
use mmi_workbench::sim::{Sample, StopReason, Trace};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::f64::consts::PI;

const DT: f64 = 1e-3;

/// A plausible run: the tip follows the reference through a critically damped second-order
/// filter, the beam deflects in a first-mode shape (quasi-static part plus a decaying 15.7 Hz
/// ringing), the command chatters at 100 Hz on top of the force, the gauge estimate is the
/// truth with a small error.
fn synthetic(reference: &Reference, seconds: f64) -> Trace {
    let n = (seconds / DT).round() as usize;
    let stations: Vec<f64> = (0..=10).map(|i| i as f64 * 0.1).collect();
    let shape = |s: f64| 1.0 - (PI * s / 2.0).cos();
    let (wn, mut yf, mut yfd) = (20.0, 0.0, 0.0);
    let mut samples = Vec::with_capacity(n);
    let mut stations_w = Vec::with_capacity(n * stations.len());
    for k in 0..n {
        let t = k as f64 * DT;
        let y_d = reference.value(t);
        let ydd = wn * wn * (y_d - yf) - 2.0 * wn * yfd;
        yfd += DT * ydd;
        yf += DT * yfd;
        let w = -1e-3 * ydd / 400.0 + 80e-6 * (-t).exp() * (2.0 * PI * 15.7 * t).sin();
        let y = yf + 20e-6 * (2.0 * PI * 3.0 * t).sin();
        let f = 4.0 * ydd + 15.0;
        let u = f + 40.0 * (2.0 * PI * 100.0 * t).sin();
        stations_w.extend(stations.iter().map(|&s| w * shape(s)));
        samples.push(Sample {
            t,
            y_d,
            y_f: yf,
            y_f_rate: yfd,
            x_d: y - w,
            x_d_rate: yfd,
            f_d: f,
            f_f: f,
            y,
            yd: yfd,
            x: y - w,
            xd: yfd,
            f,
            u,
            u_raw: u,
            w,
            w_meas: w,
            w_gauge: w + 2e-6 * (2.0 * PI * 40.0 * t).sin(),
            ..Default::default()
        });
    }
    Trace {
        sample_period: DT,
        samples,
        stations,
        stations_w,
        stop: StopReason::Horizon,
    }
}

fn harmonic() -> Reference {
    Reference::Harmonic {
        amplitude: 0.7,
        omega: 4.398,
    }
}

fn rectangular() -> Reference {
    Reference::Rectangular {
        amplitude: 0.7,
        omega: 4.398,
    }
}

fn assert_labels(svg: &str, labels: &[&str]) {
    let t = texts(svg);
    for l in labels {
        assert!(t.iter().any(|x| x == l), "missing text {l:?} in {t:?}");
    }
}

#[test]
fn fig8_svg_has_labels_and_series() {
    let tr = synthetic(&harmonic(), 4.0);
    let fig = Fig8Time {
        trace: &tr,
        opts: Fig8Options {
            u_max: 3000.0,
            title: "nominal".into(),
            ..Default::default()
        },
    };
    let svg = render_svg(&fig, (1200, 900)).unwrap();
    assert_labels(
        &svg,
        &[
            "time t (s)",
            "position (m)",
            "force (N)",
            "tip y",
            "cart x",
            "prescribed y_d",
            "filtered y_f",
            "node at s = 0.90 m",
            "command u",
            "actuator force F",
            "bounds ±u_max",
            "deflection w (mm)",
            "tip w = y - x",
            "nominal",
        ],
    );
    // 4 nodes + tip + cart + force + command as solid curves (the references are dashed),
    // then 4 nodes + tip in the deflection panel
    assert_eq!(curves(&svg, 50), 13);
    let two = Fig8Time {
        trace: &tr,
        opts: Fig8Options {
            deflection_panel: false,
            ..Default::default()
        },
    };
    // the station at the tip repeats the tip: not drawn as a node
    assert!(!texts(&svg).iter().any(|x| x == "node at s = 1.00 m"));
    let svg2 = render_svg(&two, (1200, 900)).unwrap();
    assert_eq!(curves(&svg2, 50), 8);
    assert!(!texts(&svg2).iter().any(|x| x == "deflection w (mm)"));
    // decimation bounds each series: 8 series of 4000 samples must not produce 32000 points
    assert!(svg.len() < 2_000_000, "svg of {} bytes", svg.len());
}

#[test]
fn fig8_rejects_an_empty_window() {
    let tr = synthetic(&harmonic(), 1.0);
    let fig = Fig8Time {
        trace: &tr,
        opts: Fig8Options {
            t_range: Some((5.0, 6.0)),
            ..Default::default()
        },
    };
    assert!(matches!(
        render_svg(&fig, (800, 600)),
        Err(ReportError::NoData { .. })
    ));
}

#[test]
fn fig6_draws_one_curve_per_instant() {
    let tr = synthetic(&rectangular(), 2.0);
    let fig = Fig6Span {
        trace: &tr,
        opts: Fig6Options {
            instants: vec![0.1, 0.2, 0.3, 0.75, 99.0],
            title: String::new(),
        },
    };
    let svg = render_svg(&fig, (900, 600)).unwrap();
    assert_labels(
        &svg,
        &[
            "position along the beam s (m)",
            "relative deflection w (mm)",
            "t = 0.100 s",
            "t = 0.750 s",
            // an instant past the end is drawn at the last sample
            "t = 1.999 s",
        ],
    );
    // 5 curves of 11 stations each
    assert_eq!(curves(&svg, 11), 5);
    let mut no_st = tr.clone();
    no_st.stations.clear();
    no_st.stations_w.clear();
    let fig = Fig6Span {
        trace: &no_st,
        opts: Fig6Options {
            instants: vec![0.1],
            title: String::new(),
        },
    };
    assert!(matches!(
        render_svg(&fig, (900, 600)),
        Err(ReportError::NoData { .. })
    ));
}

#[test]
fn fig7_overlay_and_scatter() {
    let tr = synthetic(&harmonic(), 3.0);
    let (t, w, wg) = gauge_columns(&tr);
    let fig = Fig7Gauge {
        data: GaugeSeries {
            t: &t,
            w_true: &w,
            w_gauge: &wg,
        },
        opts: Fig7Options::default(),
    };
    let svg = render_svg(&fig, (1200, 600)).unwrap();
    assert_labels(
        &svg,
        &[
            "time t (s)",
            "tip deflection (mm)",
            "true tip deflection w (mm)",
            "gauge estimate (mm)",
            "1:1",
        ],
    );
    assert!(texts(&svg).iter().any(|x| x.starts_with("R² = 0.99")));
    // one dot per sample up to the scatter cap (1,500 of the 3,000 samples, plus the legend's)
    let dots = count(&svg, "circle");
    assert!((1400..=1600).contains(&dots), "{dots} circles");
    // calibration data without a clock: against the sample index
    let fig = Fig7Gauge {
        data: GaugeSeries {
            t: &[],
            w_true: &w,
            w_gauge: &wg,
        },
        opts: Fig7Options {
            scatter: false,
            title: String::new(),
        },
    };
    let svg = render_svg(&fig, (800, 600)).unwrap();
    assert_labels(&svg, &["sample index", "tip deflection (mm)"]);
    assert_eq!(count(&svg, "circle"), 0);
    let short = &wg[..10];
    let bad = Fig7Gauge {
        data: GaugeSeries {
            t: &t,
            w_true: &w,
            w_gauge: short,
        },
        opts: Fig7Options::default(),
    };
    assert!(matches!(
        render_svg(&bad, (800, 600)),
        Err(ReportError::Invalid { .. })
    ));
}

#[test]
fn fig2_three_regimes() {
    let fig = Fig2Generalized {
        opts: Fig2Options::default(),
    };
    let svg = render_svg(&fig, (800, 600)).unwrap();
    assert_labels(
        &svg,
        &[
            "tracking error e (m)",
            "G(e, 0) (m/s²)",
            "γ = 0.6 (< 1)",
            "γ = 1 (= 1, linear)",
            "γ = 1.5 (> 1)",
        ],
    );
    assert_eq!(curves(&svg, 801), 3);
    let bad = Fig2Generalized {
        opts: Fig2Options {
            gammas: vec![],
            ..Default::default()
        },
    };
    assert!(render_svg(&bad, (800, 600)).is_err());
}

/// A figure drawn through the generic function directly, on a bitmap in memory: the bundled
/// font must put ink on the pixels (no system font, no fontconfig).
#[test]
fn text_is_drawn_into_bitmaps() {
    struct OnlyText;
    impl Figure for OnlyText {
        fn draw<DB: DrawingBackend>(
            &self,
            root: &DrawingArea<DB, Shift>,
        ) -> Result<(), ReportError> {
            root.draw_text(
                "Figure 8",
                &("sans-serif", 40).into_font().color(&BLACK),
                (10, 10),
            )
            .map_err(mmi_workbench::report::plot::de)
        }
    }
    mmi_workbench::report::plot::ensure_font().unwrap();
    let (w, h) = (200u32, 80u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        OnlyText.draw(&root).unwrap();
        root.present().unwrap();
    }
    let ink = buf.chunks(3).filter(|p| p[0] < 128).count();
    assert!(ink > 200, "only {ink} dark pixels");
    // and the generic functions draw on a bitmap too
    let tr = synthetic(&harmonic(), 1.0);
    let mut big = vec![255u8; 800 * 600 * 3];
    let root = BitMapBackend::with_buffer(&mut big, (800, 600)).into_drawing_area();
    fig8_time(&root, &tr, &Fig8Options::default()).unwrap();
    fig6_span(
        &root,
        &tr,
        &Fig6Options {
            instants: vec![0.5],
            title: String::new(),
        },
    )
    .unwrap();
    let (t, w, wg) = gauge_columns(&tr);
    let g = GaugeSeries {
        t: &t,
        w_true: &w,
        w_gauge: &wg,
    };
    fig7_gauge(&root, &g, &Fig7Options::default()).unwrap();
    fig2_generalized(&root, &Fig2Options::default()).unwrap();
}

/// Pixels of the tip colour in the top rows (the figure title, outside every plot).
fn strays(fixed: bool) -> usize {
    use mmi_workbench::report::pixel::PixelFix;
    let tr = synthetic(&rectangular(), 10.0);
    let (t, w, wg) = gauge_columns(&tr);
    let fig = Fig7Gauge {
        data: GaugeSeries {
            t: &t,
            w_true: &w,
            w_gauge: &wg,
        },
        opts: Fig7Options {
            scatter: true,
            title: "title".into(),
        },
    };
    let (wd, ht) = (1400u32, 1000u32);
    let mut buf = vec![255u8; (wd * ht * 3) as usize];
    {
        let bm = BitMapBackend::with_buffer(&mut buf, (wd, ht));
        if fixed {
            let root = PixelFix::new(bm).unwrap().into_drawing_area();
            fig.draw(&root).unwrap();
            root.present().unwrap();
        } else {
            let root = bm.into_drawing_area();
            fig.draw(&root).unwrap();
            root.present().unwrap();
        }
    }
    let c = mmi_workbench::report::plot::RESPONSE[0];
    buf[..(wd * 30 * 3) as usize]
        .chunks(3)
        .filter(|p| p[0] == c.0 && p[1] == c.1 && p[2] == c.2)
        .count()
}

/// Regression: plotters' polygon of a 3 px polyline through the spikes of a sampled signal
/// shot lines across the whole figure; `PixelFix` draws segment by segment.
#[test]
fn thick_lines_stay_inside_their_plot() {
    assert_eq!(strays(true), 0);
    assert!(
        strays(false) > 0,
        "the plain backend no longer shows the defect"
    );
}

#[test]
fn png_and_svg_files_are_written_and_decode() {
    let dir = tempfile::tempdir().unwrap();
    let tr = synthetic(&rectangular(), 3.0);
    let fig = Fig8Time {
        trace: &tr,
        opts: Fig8Options::default(),
    };
    let saved = save_both(dir.path(), "fig8_time", (1000, 750), &fig).unwrap();
    let png = std::fs::read(&saved.png).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(png.len() > 20_000, "png of {} bytes", png.len());
    let img = image::load_from_memory(&png).unwrap();
    assert_eq!((img.width(), img.height()), (1000, 750));
    let svg = std::fs::read_to_string(&saved.svg).unwrap();
    assert!(svg.trim_start().starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(count(&svg, "svg"), 1);
    assert_eq!(count(&svg, "text"), svg.matches("</text>").count());
    // no temporary file is left behind
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    assert!(save_both(dir.path(), "../x", (800, 600), &fig).is_err());
    // a folder that is a file: an I/O error naming it, not a panic
    let file = dir.path().join("fig8_time.png");
    match save_both(&file, "y", (800, 600), &fig) {
        Err(ReportError::Io { path, .. }) => assert_eq!(path, file),
        other => panic!("{other:?}"),
    }
    assert!(save_both(dir.path(), "x", (10, 600), &fig).is_err());
}

#[test]
fn run_report_writes_everything() {
    let dir = tempfile::tempdir().unwrap();
    let r = rectangular();
    let tr = synthetic(&r, 4.0);
    let m = compute(&tr, &r, &MetricOptions::default(), 15.67, 3000.0);
    let files = write_run(
        dir.path(),
        &RunReport {
            trace: &tr,
            metrics: &m,
            u_max: 3000.0,
            fig2_lam: 1.0,
            title: "synthetic".into(),
            size: (900, 700),
            fig6_instants: Some(vec![0.75, 0.8, 0.85, 0.9]),
        },
    )
    .unwrap();
    assert_eq!(files.figures.len(), 4, "{:?}", files.skipped);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&files.metrics).unwrap()).unwrap();
    for key in [
        "tip_rms_error_m",
        "tip_max_error_m",
        "residual_vibration_m",
        "settling_time_s",
        "overshoot_fraction",
        "peak_command_n",
        "saturated_fraction",
        "chatter_hz",
        "chatter_amplitude_n",
        "stop",
        "diverged_at_s",
    ] {
        assert!(json.get(key).is_some(), "metrics.json lacks {key}");
    }
    // the synthetic command chatters at 100 Hz with 40 N; the force steps of 2240 N at each
    // jump leak into the spectrum, hence 5 %
    assert!((json["chatter_hz"].as_f64().unwrap() - 100.0).abs() < 0.2);
    let amp = json["chatter_amplitude_n"].as_f64().unwrap();
    assert!((amp - 40.0).abs() < 2.0, "{amp}");
    assert_eq!(json["stop"], "horizon");
    let csv = std::fs::read_to_string(&files.timeseries).unwrap();
    assert_eq!(csv.lines().count(), tr.samples.len() + 1);
    for (_, s) in &files.figures {
        assert!(s.png.exists() && s.svg.exists());
    }
}

/// Writes the figures of a synthetic run to `$MMI_FIGURE_DIR` for a look by eye (skipped when
/// the variable is unset).
#[test]
fn figures_for_inspection() {
    let Some(dir) = std::env::var_os("MMI_FIGURE_DIR") else {
        return;
    };
    for (name, r) in [("harmonic", harmonic()), ("rectangular", rectangular())] {
        let tr = synthetic(&r, 10.0);
        let m = compute(&tr, &r, &MetricOptions::default(), 15.67, 3000.0);
        write_run(
            &std::path::Path::new(&dir).join(name),
            &RunReport {
                trace: &tr,
                metrics: &m,
                u_max: 3000.0,
                fig2_lam: 1.0,
                title: format!("synthetic, {name}"),
                size: (1400, 1000),
                fig6_instants: None,
            },
        )
        .unwrap();
    }
}
