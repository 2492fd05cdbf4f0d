//! What every figure shares: the bundled font, the colour meaning, axis ranges, decimation of
//! long series, and [`save_both`], which writes one [`Figure`] as PNG and SVG atomically.
//!
//! Colour meaning, the same in every figure: stable samples [`STABLE`] blue, unstable
//! [`UNSTABLE`] red; prescribed references [`REFERENCE`] black dashed, filtered references
//! [`FILTERED`] grey dashed; saturation bounds [`BOUND`] dark grey long dashes; responses in
//! the [`RESPONSE`] colours (neither blue nor red, so they never read as a stability class).
use super::ReportError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// DejaVu Sans (open licence, `assets/fonts/DejaVu-LICENSE.txt`), compiled in so that text is
/// drawn by `ab_glyph` on a machine without system fonts or fontconfig.
pub(crate) static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static FONT_ONCE: Once = Once::new();
static FONT_OK: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// The font family every figure uses (registered from the bundled font).
pub const FONT: &str = "sans-serif";

/// Register the bundled font under [`FONT`] (once per process). Every drawing function calls
/// it, because plotters needs the font to measure text even on the SVG backend.
pub fn ensure_font() -> Result<(), ReportError> {
    FONT_ONCE.call_once(|| {
        let ok = plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok();
        FONT_OK.store(ok, std::sync::atomic::Ordering::SeqCst);
    });
    if FONT_OK.load(std::sync::atomic::Ordering::SeqCst) {
        Ok(())
    } else {
        Err(ReportError::Font)
    }
}

/// Stable samples (attraction).
pub const STABLE: RGBColor = RGBColor(0, 90, 200);
/// Unstable samples (repulsion).
pub const UNSTABLE: RGBColor = RGBColor(210, 30, 30);
/// Prescribed references, drawn dashed.
pub const REFERENCE: RGBColor = RGBColor(0, 0, 0);
/// Filtered (feasible) references, drawn dashed.
pub const FILTERED: RGBColor = RGBColor(120, 120, 120);
/// Saturation bounds, drawn with long dashes.
pub const BOUND: RGBColor = RGBColor(70, 70, 70);
/// Responses, in order (Okabe-Ito without its blue and vermillion).
pub const RESPONSE: [RGBColor; 6] = [
    RGBColor(0, 158, 115),
    RGBColor(230, 159, 0),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(130, 80, 20),
    RGBColor(170, 150, 0),
];

/// `i` of `n` along a light-to-dark purple ramp: a family of curves (beam nodes, instants).
pub fn ramp(i: usize, n: usize) -> RGBColor {
    let f = if n <= 1 {
        1.0
    } else {
        i as f64 / (n - 1) as f64
    };
    let lerp = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    RGBColor(lerp(215.0, 70.0), lerp(160.0, 0.0), lerp(230.0, 110.0))
}

/// Caption font size, px.
pub const CAPTION_PX: u32 = 22;
/// Axis description font size, px.
pub const LABEL_PX: u32 = 17;
/// Tick label font size, px.
pub const TICK_PX: u32 = 14;

/// A figure that can be drawn on any plotters backend (STYLE habit 8: tests draw it into an
/// SVG string).
pub trait Figure {
    /// Draw onto `root` (already filled white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), ReportError>;
}

/// Map a plotters error into ours.
pub fn de<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> ReportError {
    ReportError::Draw(e.to_string())
}

/// The two files written by [`save_both`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Saved {
    /// `DIR/STEM.png`.
    pub png: PathBuf,
    /// `DIR/STEM.svg`.
    pub svg: PathBuf,
}

/// Largest accepted figure side, px.
pub const MAX_SIDE: u32 = 8192;

/// Render `fig` into an SVG string of `size` (the testable path).
pub fn render_svg<F: Figure>(fig: &F, size: (u32, u32)) -> Result<String, ReportError> {
    check_size(size)?;
    ensure_font()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(de)?;
        fig.draw(&root)?;
        root.present().map_err(de)?;
    }
    Ok(svg)
}

/// Write `fig` as `dir/stem.png` and `dir/stem.svg`, each atomically: the SVG is rendered in
/// memory and written through [`crate::io::write_atomic`]; the PNG backend writes to a path,
/// so it renders to a hidden temporary name in `dir` that is renamed into place. The PNG text
/// goes through [`super::pixel::PixelFix`].
pub fn save_both<F: Figure + Sync>(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    fig: &F,
) -> Result<Saved, ReportError> {
    if stem.is_empty() || stem.contains(['/', '\\']) || stem.starts_with('.') {
        return Err(ReportError::Invalid {
            what: "figure stem",
            value: stem.to_string(),
            reason: "must be a plain, non-hidden file name",
        });
    }
    check_size(size)?;
    ensure_font()?;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |cause| ReportError::Io { path, cause }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let svg_path = dir.join(format!("{stem}.svg"));
    let png_path = dir.join(format!("{stem}.png"));

    // the SVG and the PNG drawn side by side (the PNG's encoding is most of the cost, so it
    // starts on this thread and the SVG is left to be stolen; the errors reported SVG first,
    // as when they ran one after the other)
    let svg = || -> Result<(), ReportError> {
        let svg = compact_svg(&render_svg(fig, size)?);
        crate::io::write_atomic(&svg_path, svg.as_bytes()).map_err(io(&svg_path))
    };
    // drawn into memory, encoded at the default deflate level with adaptive row filters (the
    // bitmap backend's own encoder writes files about 1.6 times larger), written atomically
    let png = || -> Result<(), ReportError> {
        let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
        {
            let root = super::pixel::PixelFix::new(BitMapBackend::with_buffer(&mut rgb, size))?
                .into_drawing_area();
            root.fill(&WHITE).map_err(de)?;
            fig.draw(&root)?;
            root.present().map_err(de)?;
        }
        let bytes = encode_png(&rgb, size).map_err(|e| ReportError::Draw(format!("PNG: {e}")))?;
        crate::io::write_atomic(&png_path, &bytes).map_err(io(&png_path))
    };
    let (png, svg) = rayon::join(png, svg);
    svg?;
    png?;
    Ok(Saved {
        png: png_path,
        svg: svg_path,
    })
}

/// The same drawing in fewer bytes, for the files [`save_both`] writes: drops the default
/// `opacity="1"` and `stroke="none"` attributes and, in every `points="..."` list (integer pixel coordinates on the
/// SVG backend), repeated points and the inner points of straight horizontal or vertical runs
/// that keep their direction. The path drawn is the same set of segments; a decimated time
/// series, which revisits its pixel column many times, shrinks by about half.
pub fn compact_svg(svg: &str) -> String {
    // `stroke="none"` is the SVG default too (the backend writes no groups that could inherit)
    let svg = svg
        .replace(" opacity=\"1\"", "")
        .replace(" stroke=\"none\"", "");
    let mut out = String::with_capacity(svg.len());
    let mut rest = svg.as_str();
    const KEY: &str = "points=\"";
    while let Some(i) = rest.find(KEY) {
        let (head, tail) = rest.split_at(i + KEY.len());
        out.push_str(head);
        let Some(end) = tail.find('"') else {
            rest = tail;
            break;
        };
        out.push_str(&compact_points(&tail[..end]));
        rest = &tail[end..];
    }
    out.push_str(rest);
    out
}

/// [`compact_svg`] on one point list `x,y x,y ...`; a list that is not all integer pairs is
/// returned unchanged.
fn compact_points(list: &str) -> String {
    let mut pts: Vec<(i64, i64)> = Vec::new();
    for tok in list.split_whitespace() {
        let parsed = tok
            .split_once(',')
            .and_then(|(a, b)| Some((a.parse::<i64>().ok()?, b.parse::<i64>().ok()?)));
        let Some(p) = parsed else {
            return list.to_string();
        };
        if pts.last() == Some(&p) {
            continue;
        }
        if let [.., a, b] = pts[..] {
            let same_dir = |u: i64, v: i64, w: i64| (v - u) * (w - v) >= 0;
            let straight = (a.0 == b.0 && b.0 == p.0 && same_dir(a.1, b.1, p.1))
                || (a.1 == b.1 && b.1 == p.1 && same_dir(a.0, b.0, p.0));
            if straight {
                *pts.last_mut().expect("two points") = p;
                continue;
            }
        }
        pts.push(p);
    }
    let mut s = String::with_capacity(list.len());
    for (x, y) in pts {
        s.push_str(&format!("{x},{y} "));
    }
    s
}

/// An 8-bit RGB image as PNG bytes: the default deflate level, adaptive row filters. On the
/// check's three figures the default level wrote files 0.7-0.8 % smaller than the best level
/// in a third of the time (fig3_kde 182 against 184 kB, 32 against 103 ms; the fast level
/// wrote 1.7-2.8 times the bytes), so the best level buys nothing here.
pub fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Default);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut writer = enc.write_header()?;
        writer.write_image_data(rgb)?;
    }
    Ok(out)
}

fn check_size((w, h): (u32, u32)) -> Result<(), ReportError> {
    if !(64..=MAX_SIDE).contains(&w) || !(64..=MAX_SIDE).contains(&h) {
        return Err(ReportError::Invalid {
            what: "figure size",
            value: format!("{w}x{h}"),
            reason: "each side must be 64..=8192 px",
        });
    }
    Ok(())
}

/// A padded `[lo, hi]` range covering the finite values of `values` (`None` if there are none).
/// A flat series gets a range of +-(10 % of its value, or 1e-9) so that the axis still has ticks.
pub fn padded_range(values: impl IntoIterator<Item = f64>, pad: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi {
        return None;
    }
    if hi - lo <= 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
        let d = (0.1 * hi.abs()).max(1e-9);
        return Some((lo - d, hi + d));
    }
    let d = pad * (hi - lo);
    Some((lo - d, hi + d))
}

/// Min-max decimation to at most about `max_points` points: each bucket of consecutive samples
/// keeps its minimum and maximum in time order, so a chattering signal keeps its envelope and
/// an SVG of a 10 s run stays small. Non-finite points are dropped.
pub fn decimate(points: &[(f64, f64)], max_points: usize) -> Vec<(f64, f64)> {
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    if points.len() <= max_points.max(4) {
        return points.iter().filter(finite).copied().collect();
    }
    let buckets = (max_points / 2).max(2);
    let size = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets);
    for chunk in points.chunks(size) {
        let mut lo: Option<(usize, f64)> = None;
        let mut hi: Option<(usize, f64)> = None;
        for (i, p) in chunk.iter().enumerate().filter(|(_, p)| finite(p)) {
            if lo.is_none_or(|(_, v)| p.1 < v) {
                lo = Some((i, p.1));
            }
            if hi.is_none_or(|(_, v)| p.1 > v) {
                hi = Some((i, p.1));
            }
        }
        if let (Some((il, _)), Some((ih, _))) = (lo, hi) {
            let (a, b) = if il <= ih { (il, ih) } else { (ih, il) };
            out.push(chunk[a]);
            if b != a {
                out.push(chunk[b]);
            }
        }
    }
    out
}

/// A solid line style of `width` px.
pub fn line(c: RGBColor, width: u32) -> ShapeStyle {
    c.stroke_width(width)
}

/// Dash length and gap (px) of references.
pub const REF_DASH: (u32, u32) = (6, 4);
/// Dash length and gap (px) of bounds.
pub const BOUND_DASH: (u32, u32) = (12, 6);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_extremes_and_bounds_size() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|k| (k as f64, if k == 4321 { 100.0 } else { (k % 7) as f64 }))
            .collect();
        let d = decimate(&pts, 500);
        assert!(d.len() <= 502, "{}", d.len());
        assert!(d.contains(&(4321.0, 100.0)));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
        let small = decimate(&pts[..10], 500);
        assert_eq!(small.len(), 10);
    }

    #[test]
    fn decimation_keeps_the_exact_min_and_max_of_every_bucket() {
        // an irregular signal: a chirp plus spikes, with NaNs in it
        let n: usize = 10_007;
        let pts: Vec<(f64, f64)> = (0..n)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let y = if k % 997 == 3 {
                    f64::NAN
                } else {
                    (t * t * 40.0).sin() + if k % 613 == 0 { 5.0 } else { 0.0 }
                };
                (t, y)
            })
            .collect();
        for max in [64, 500, 1500, 3000] {
            let d = decimate(&pts, max);
            assert!(d.len() <= max + 2, "{max}: {}", d.len());
            assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
            // the documented buckets: max/2 runs of ceil(n / (max/2)) consecutive samples
            let size = n.div_ceil(max / 2);
            for chunk in pts.chunks(size) {
                let fin: Vec<&(f64, f64)> = chunk.iter().filter(|p| p.1.is_finite()).collect();
                let lo = fin.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
                let hi = fin.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
                let (t0, t1) = (chunk[0].0, chunk[chunk.len() - 1].0);
                let kept: Vec<f64> = d
                    .iter()
                    .filter(|p| p.0 >= t0 && p.0 <= t1)
                    .map(|p| p.1)
                    .collect();
                assert!(kept.len() <= 2);
                assert!(
                    kept.contains(&lo) && kept.contains(&hi),
                    "{max}: {kept:?} {lo} {hi}"
                );
            }
        }
    }

    /// The segments a point list draws, each as an unordered pair, split into unit steps along
    /// horizontal and vertical runs (so that merging a run does not change the set).
    fn unit_segments(list: &str) -> std::collections::BTreeSet<((i64, i64), (i64, i64))> {
        let p: Vec<(i64, i64)> = list
            .split_whitespace()
            .map(|t| {
                let (a, b) = t.split_once(',').unwrap();
                (a.parse().unwrap(), b.parse().unwrap())
            })
            .collect();
        let mut out = std::collections::BTreeSet::new();
        for w in p.windows(2) {
            let (a, b) = (w[0], w[1]);
            if a == b {
                continue;
            }
            if a.0 == b.0 || a.1 == b.1 {
                let steps = (b.0 - a.0).abs().max((b.1 - a.1).abs());
                let d = ((b.0 - a.0).signum(), (b.1 - a.1).signum());
                for k in 0..steps {
                    let u = (a.0 + k * d.0, a.1 + k * d.1);
                    let v = (u.0 + d.0, u.1 + d.1);
                    out.insert((u.min(v), u.max(v)));
                }
            } else {
                out.insert((a.min(b), a.max(b)));
            }
        }
        out
    }

    #[test]
    fn compact_svg_draws_the_same_segments_in_fewer_points() {
        let list = "1,5 1,5 2,5 3,5 4,5 4,6 4,9 4,9 4,7 5,1 6,2 6,2 7,2 ";
        let c = compact_points(list);
        assert_eq!(unit_segments(&c), unit_segments(list));
        assert_eq!(c, "1,5 4,5 4,9 4,7 5,1 6,2 7,2 ");
        // the turn back (4,9 -> 4,7) is kept, the straight run 1,5 .. 4,5 is one segment
        let svg = format!(
            "<polyline fill=\"none\" opacity=\"1\" stroke=\"#000000\" points=\"{list}\"/><text opacity=\"0.5\">a</text>"
        );
        let out = compact_svg(&svg);
        assert!(out.contains(&format!("points=\"{c}\"")), "{out}");
        assert!(!out.contains("opacity=\"1\"") && out.contains("opacity=\"0.5\""));
        let r = compact_svg("<rect x=\"1\" fill=\"#FFFFFF\" stroke=\"none\"/><rect fill=\"none\" stroke=\"#000000\"/>");
        assert_eq!(
            r,
            "<rect x=\"1\" fill=\"#FFFFFF\"/><rect fill=\"none\" stroke=\"#000000\"/>"
        );
        // non-integer lists are left alone
        assert_eq!(compact_points("1.5,2 1.5,2"), "1.5,2 1.5,2");
    }

    #[test]
    fn padded_range_handles_flat_and_empty() {
        assert_eq!(padded_range([f64::NAN], 0.05), None);
        let (lo, hi) = padded_range([2.0, 2.0], 0.05).unwrap();
        assert!(lo < 2.0 && hi > 2.0);
        let (lo, hi) = padded_range([0.0, 10.0], 0.1).unwrap();
        assert_eq!((lo, hi), (-1.0, 11.0));
    }

    #[test]
    fn encoded_png_decodes_to_the_same_pixels() {
        let (w, h) = (37u32, 11u32);
        let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 7 % 251) as u8).collect();
        let bytes = encode_png(&rgb, (w, h)).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (w, h));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(&buf[..info.buffer_size()], &rgb[..]);
    }

    #[test]
    fn font_registers() {
        ensure_font().unwrap();
    }
}
