//! [`PixelFix`]: a backend wrapper for pixel backends that corrects two defects of plotters
//! 0.3.7's software rasteriser; everything else is delegated to the inner backend.
//!
//! - Text: the `ab_glyph` drawing places each glyph's bitmap at the pen position and ignores the
//!   glyph's left side bearing (`px_bounds().min.x`), so PNG text comes out with uneven letter
//!   spacing ("tim e"). `draw_text` is redone with plotters' own layout box (so anchors and label
//!   areas are unchanged) and its vertical convention.
//! - Thick polylines: a path wider than 1 px is turned into one polygon (`polygonize`), and on
//!   the spikes of a long sampled signal that polygon sends lines across the whole figure
//!   (seen on Figure 7 of a rectangular run). `draw_path` draws each segment as its own quad,
//!   with round joins from 3 px up.
//!
//! The SVG backend writes `<text>` and `<polyline>` elements and needs neither.
use super::plot::FONT_BYTES;
use super::ReportError;
use ab_glyph::{Font, FontRef, ScaleFont};
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};

/// A pixel backend whose text is rasterised from the bundled font with correct glyph
/// positions (every text is drawn in the bundled font, whatever family the style names).
pub struct PixelFix<DB> {
    inner: DB,
    font: FontRef<'static>,
}

impl<DB: DrawingBackend> PixelFix<DB> {
    /// Wrap `inner`.
    pub fn new(inner: DB) -> Result<Self, ReportError> {
        let font = FontRef::try_from_slice(FONT_BYTES).map_err(|_| ReportError::Font)?;
        Ok(Self { inner, font })
    }
}

impl<DB: DrawingBackend> DrawingBackend for PixelFix<DB> {
    type ErrorType = DB::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }
    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let width = style.stroke_width();
        if width <= 1 || style.color().alpha == 0.0 {
            return self.inner.draw_path(path, style);
        }
        let pts: Vec<BackendCoord> = path.into_iter().collect();
        for seg in pts.windows(2) {
            self.inner.draw_line(seg[0], seg[1], style)?;
        }
        if width >= 3 && pts.len() > 2 {
            let r = width / 2;
            for p in &pts[1..pts.len() - 1] {
                self.inner.draw_circle(*p, r, style, true)?;
            }
        }
        Ok(())
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }
    fn estimate_text_size<TStyle: BackendTextStyle>(
        &self,
        text: &str,
        style: &TStyle,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        self.inner.estimate_text_size(text, style)
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        // plotters' layout box, so that the anchor offsets match what the chart reserved
        let ((min_x, min_y), (max_x, max_y)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (width, height) = (max_x - min_x, max_y - min_y);
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -width,
            HPos::Center => -width / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let size = style.size() as f32;
        let font = self.font.as_scaled(size);
        let mut ink: Vec<(i32, i32, f32)> = Vec::new();
        let mut pen = 0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = prev {
                pen += font.kern(p, id);
            }
            prev = Some(id);
            let glyph = id.with_scale_and_position(font.scale(), ab_glyph::point(pen, 0.0));
            if let Some(q) = font.outline_glyph(glyph) {
                let b = q.px_bounds();
                // plotters' vertical convention: the baseline half the font size below the top
                let (x0, y0) = (b.min.x.floor() as i32, (size / 2.0 + b.min.y) as i32);
                q.draw(|x, y, cov| ink.push((x0 + x as i32, y0 + y as i32, cov)));
            }
            pen += font.h_advance(id);
        }
        let trans = style.transform();
        let (w, h) = self.get_size();
        for (x, y, cov) in ink {
            if cov <= 0.0 {
                continue;
            }
            let (x, y) = trans.transform(x + dx - min_x, y + dy - min_y);
            let (x, y) = (pos.0 + x, pos.1 + y);
            if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 {
                self.inner
                    .draw_pixel((x, y), color.mix(f64::from(cov.min(1.0))))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    /// Leftmost dark column of `text` drawn at x = 20 on a white bitmap.
    fn leftmost_ink(text: &str, fixed: bool) -> usize {
        super::super::plot::ensure_font().unwrap();
        let (w, h) = (300u32, 160u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let style = ("sans-serif", 100).into_font().color(&BLACK);
            if fixed {
                let root = PixelFix::new(BitMapBackend::with_buffer(&mut buf, (w, h)))
                    .unwrap()
                    .into_drawing_area();
                root.draw_text(text, &style, (20, 20)).unwrap();
                root.present().unwrap();
            } else {
                let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                root.draw_text(text, &style, (20, 20)).unwrap();
                root.present().unwrap();
            }
        }
        (0..w as usize)
            .find(|&x| (0..h as usize).any(|y| buf[(y * w as usize + x) * 3] < 128))
            .unwrap_or(usize::MAX)
    }

    /// Topmost dark row of a 3 px polyline with a sharp spike whose tip is at y = 100.
    fn spike_top(fixed: bool) -> usize {
        let (w, h) = (200u32, 200u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let style = Color::stroke_width(&BLACK, 3);
            let path = PathElement::new(vec![(96, 190), (100, 100), (101, 190)], style);
            if fixed {
                let root = PixelFix::new(BitMapBackend::with_buffer(&mut buf, (w, h)))
                    .unwrap()
                    .into_drawing_area();
                root.draw(&path).unwrap();
                root.present().unwrap();
            } else {
                let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                root.draw(&path).unwrap();
                root.present().unwrap();
            }
        }
        (0..h as usize)
            .find(|&y| (0..w as usize).any(|x| buf[(y * w as usize + x) * 3] < 128))
            .unwrap_or(usize::MAX)
    }

    #[test]
    fn thick_spikes_stay_near_their_tip() {
        let fixed = spike_top(true);
        assert!((97..=100).contains(&fixed), "{fixed}");
        // (the defect itself needs a long sampled signal: tests/report.rs reproduces it)
    }

    #[test]
    fn glyphs_keep_their_left_side_bearing() {
        let font = FontRef::try_from_slice(FONT_BYTES).unwrap();
        let f = font.as_scaled(100.0);
        let bearing = f.h_side_bearing(f.glyph_id('o'));
        assert!(bearing > 3.0, "{bearing}");
        let fixed = leftmost_ink("o", true) as f32;
        assert!(
            (fixed - (20.0 + bearing)).abs() <= 1.5,
            "{fixed} vs {}",
            20.0 + bearing
        );
        // the defect the wrapper exists for: plotters draws the bitmap at the pen position
        let plain = leftmost_ink("o", false) as f32;
        assert!(plain < fixed - 2.0, "plain {plain}, fixed {fixed}");
    }
}
