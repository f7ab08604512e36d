//! Figures of a run and of a comparison, as PNG (the paper's Figures 7–11 and 13).
//!
//! Everything is drawn with `plotters` into an in-memory RGB bitmap, encoded with `png` and
//! written atomically ([`crate::output::write_atomic`]). Text uses DejaVu Sans embedded in the
//! binary (`assets/DejaVuSans.ttf`, licence in `assets/DejaVuSans-LICENSE.txt`) through
//! plotters' `ab_glyph` font backend: no system font, fontconfig or font-kit code is compiled
//! in, so the figures render the same on a bare machine.
//!
//! Long series (WLTC at 100 Hz is 180 000 samples) are reduced per pixel column to the first,
//! smallest, largest and last sample of each column (the "M4" reduction), which draws the same
//! picture as the full series at a few thousand points.
//!
//! Every figure has a title, axis labels with units, and a legend in a strip above the plot so
//! that it never covers the data.

use crate::error::{Error, Result};
use crate::metrics::Summary;
use crate::output::{create_dir, write_atomic};
use crate::sim::Sample;
use crate::units::G;
use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Width of every figure, px.
pub const FIGURE_WIDTH: u32 = 1200;
/// Height of every figure, px.
pub const FIGURE_HEIGHT: u32 = 600;

/// The embedded font (DejaVu Sans 2.37, Bitstream Vera licence).
static FONT_TTF: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
/// The family name the font is registered under (plotters' `FontFamily::SansSerif`).
const FAMILY: &str = "sans-serif";

/// What kind of run the series comes from; a stop adds the deceleration figure and zooms on
/// the brake onset instead of the cycle's strongest braking.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunKind {
    /// A drive cycle.
    Cycle,
    /// A single hard stop.
    Stop,
}

/// The embedded font, parsed once, and registered with plotters under [`FAMILY`] (so that
/// plotters' own text styles resolve to it too); `None` if it could not be parsed (never for
/// the shipped file).
fn font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT_TTF).ok()?;
        FontRef::try_from_slice(FONT_TTF).ok()
    })
    .as_ref()
}

/// The bitmap backend with our own text: plotters 0.3.7's `ab_glyph` renderer drops each
/// glyph's side bearing and rounds the pen to whole pixels, which spaces letters unevenly
/// ("tim e"). Here every glyph sits at its exact advance and kerning, at sub-pixel positions,
/// anchored and rotated as plotters asks; everything else is the bitmap backend's.
struct Canvas<'a> {
    inner: BitMapBackend<'a>,
    font: &'static FontRef<'static>,
}

/// Glyphs of `text` at `size` px with their pen positions, and the line's width and
/// (ascent, descent) in px.
fn layout(font: &FontRef<'static>, size: f32, text: &str) -> (Vec<(ab_glyph::GlyphId, f32)>, f32, (f32, f32)) {
    let sf = font.as_scaled(PxScale::from(size));
    let mut glyphs = Vec::with_capacity(text.len());
    let mut x = 0.0f32;
    let mut prev: Option<ab_glyph::GlyphId> = None;
    for c in text.chars() {
        let id = sf.glyph_id(c);
        if let Some(p) = prev {
            x += sf.kern(p, id);
        }
        glyphs.push((id, x));
        x += sf.h_advance(id);
        prev = Some(id);
    }
    (glyphs, x, (sf.ascent(), sf.descent()))
}

impl<'a> DrawingBackend for Canvas<'a> {
    type ErrorType = <BitMapBackend<'a> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }
    fn draw_pixel(
        &mut self,
        p: BackendCoord,
        c: BackendColor,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(p, c)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        style: &S,
        fill: bool,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(a, b, style, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        style: &S,
        fill: bool,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(c, r, style, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn estimate_text_size<TStyle: BackendTextStyle>(
        &self,
        text: &str,
        style: &TStyle,
    ) -> std::result::Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        let (_, w, (asc, desc)) = layout(self.font, style.size() as f32, text);
        Ok((w.ceil() as u32, (asc - desc).ceil() as u32))
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        let colour = style.color();
        if colour.alpha == 0.0 {
            return Ok(());
        }
        let size = style.size() as f32;
        let (glyphs, width, (asc, desc)) = layout(self.font, size, text);
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0.0,
            HPos::Center => -0.5 * width,
            HPos::Right => -width,
        };
        let top = match anchor.v_pos {
            VPos::Top => 0.0,
            VPos::Center => -0.5 * (asc - desc),
            VPos::Bottom => desc - asc,
        };
        let baseline = top + asc;
        let trans = style.transform();
        let (w, h) = self.inner.get_size();
        let mut result = Ok(());
        for (id, x) in glyphs {
            let glyph = id.with_scale_and_position(PxScale::from(size), point(dx + x, baseline));
            let Some(outline) = self.font.outline_glyph(glyph) else {
                continue;
            };
            let bb = outline.px_bounds();
            let inner = &mut self.inner;
            outline.draw(|gx, gy, cov| {
                if cov <= 0.0 || result.is_err() {
                    return;
                }
                let (tx, ty) = trans.transform(bb.min.x as i32 + gx as i32, bb.min.y as i32 + gy as i32);
                let (px, py) = (pos.0 + tx, pos.1 + ty);
                if px >= 0 && py >= 0 && (px as u32) < w && (py as u32) < h {
                    let c = BackendColor {
                        alpha: colour.alpha * f64::from(cov.min(1.0)),
                        rgb: colour.rgb,
                    };
                    result = inner.draw_pixel((px, py), c);
                }
            });
            result
                .as_ref()
                .map_err(|_| DrawingErrorKind::FontError("drawing text failed".into()))?;
        }
        result
    }
}

/// Tableau-10 colours, distinct for up to ten strategies.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
/// The target speed: a wide light-grey band under the actual speed.
const TARGET: RGBColor = RGBColor(150, 150, 150);
/// Reference lines (slip limit, MFDD).
const REFERENCE: RGBColor = RGBColor(0, 0, 0);

/// The colour of the `i`-th run.
fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// One line of a figure.
struct Line {
    label: String,
    colour: RGBColor,
    width: u32,
    dashed: bool,
    points: Vec<(f64, f64)>,
}

/// One figure, ready to draw.
struct Figure {
    title: String,
    x_label: String,
    y_label: String,
    x_range: (f64, f64),
    lines: Vec<Line>,
    /// Also label the y axis in g on the right (deceleration figures).
    y_in_g: bool,
}

/// A time window and the words that say why it was chosen.
#[derive(Debug, Clone, PartialEq)]
struct Window {
    start_s: f64,
    end_s: f64,
    what: String,
}

/// Time span of a series, starting at a whole second (or (0, 1) when empty).
fn full_range(series: &[Sample]) -> (f64, f64) {
    match (series.first(), series.last()) {
        (Some(a), Some(b)) if b.time_s > a.time_s => (a.time_s.floor(), b.time_s),
        (Some(a), _) => (a.time_s - 0.5, a.time_s + 0.5),
        _ => (0.0, 1.0),
    }
}

/// The series' samples reduced to at most about 4 points per pixel column over `x_range`
/// (first, min, max, last of each column, in time order), with the line cut exactly at the
/// window edges. `f` picks the plotted value; non-finite values are skipped.
fn reduce(series: &[Sample], x_range: (f64, f64), f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    let (x0, x1) = x_range;
    let i0 = series.partition_point(|s| s.time_s < x0);
    let i1 = series.partition_point(|s| s.time_s <= x1);
    let point = |s: &Sample| (s.time_s, f(s));
    let lerp = |a: &Sample, b: &Sample, x: f64| {
        let (ya, yb) = (f(a), f(b));
        let w = if b.time_s > a.time_s {
            (x - a.time_s) / (b.time_s - a.time_s)
        } else {
            0.0
        };
        (x, ya + w * (yb - ya))
    };
    let mut out = Vec::new();
    if i0 > 0 && i0 < series.len() {
        out.push(lerp(&series[i0 - 1], &series[i0], x0));
    }
    let inside = &series[i0..i1.max(i0)];
    let columns = FIGURE_WIDTH as usize;
    if inside.len() <= 4 * columns {
        out.extend(inside.iter().map(point));
    } else {
        let width = (x1 - x0).max(f64::MIN_POSITIVE);
        let mut start = 0;
        while start < inside.len() {
            let col = (((inside[start].time_s - x0) / width) * columns as f64).floor();
            let mut end = start + 1;
            while end < inside.len() && (((inside[end].time_s - x0) / width) * columns as f64).floor() <= col {
                end += 1;
            }
            let chunk = &inside[start..end];
            let (mut lo, mut hi) = (0, 0);
            for (k, s) in chunk.iter().enumerate() {
                if f(s) < f(&chunk[lo]) {
                    lo = k;
                }
                if f(s) > f(&chunk[hi]) {
                    hi = k;
                }
            }
            let mut picks = [0, lo.min(hi), lo.max(hi), chunk.len() - 1];
            picks.sort_unstable();
            let mut last = usize::MAX;
            for k in picks {
                if k != last {
                    out.push(point(&chunk[k]));
                    last = k;
                }
            }
            start = end;
        }
    }
    if i1 > 0 && i1 < series.len() && i1 > i0 {
        out.push(lerp(&series[i1 - 1], &series[i1], x1));
    }
    out.retain(|p| p.0.is_finite() && p.1.is_finite());
    out
}

/// The zoom window of paper Fig. 8. A cycle: the braking event (a stretch where the target
/// speed falls) with the strongest target deceleration, ties going to the larger speed drop,
/// with a few seconds either side. A stop: the brake onset and the first 1.7 s of braking.
fn zoom_window(series: &[Sample], kind: RunKind) -> Window {
    let (t0, t1) = full_range(series);
    let clip = |a: f64, b: f64, what: String| Window {
        start_s: a.max(t0),
        end_s: b.min(t1),
        what,
    };
    match kind {
        RunKind::Stop => match series.iter().find(|s| s.demand_nm > 0.0) {
            Some(s) => clip(
                s.time_s - 0.3,
                s.time_s + 1.7,
                format!("brake onset at {:.2} s", s.time_s),
            ),
            None => clip(t0, t1, "no braking in this run".into()),
        },
        RunKind::Cycle => {
            // Target deceleration between consecutive samples, m/s².
            let decel: Vec<f64> = series
                .windows(2)
                .map(|w| {
                    let dt = w[1].time_s - w[0].time_s;
                    if dt > 0.0 {
                        (w[0].target_speed_kmh - w[1].target_speed_kmh) / 3.6 / dt
                    } else {
                        0.0
                    }
                })
                .collect();
            // Events: runs of decelerating samples, merged across gaps shorter than 2 s.
            struct Event {
                start: usize,
                end: usize,
                peak: f64,
                peak_at: usize,
            }
            let mut events: Vec<Event> = Vec::new();
            for (i, &d) in decel.iter().enumerate() {
                if d <= 0.05 {
                    continue;
                }
                match events.last_mut() {
                    Some(e) if series[i].time_s - series[e.end].time_s < 2.0 => {
                        e.end = i + 1;
                        if d > e.peak {
                            e.peak = d;
                            e.peak_at = i;
                        }
                    }
                    _ => events.push(Event {
                        start: i,
                        end: i + 1,
                        peak: d,
                        peak_at: i,
                    }),
                }
            }
            let drop = |e: &Event| series[e.start].target_speed_kmh - series[e.end].target_speed_kmh;
            let best = events.iter().max_by(|a, b| {
                let (pa, pb) = ((a.peak * 100.0).round(), (b.peak * 100.0).round());
                pa.total_cmp(&pb).then(drop(a).total_cmp(&drop(b)))
            });
            match best {
                None => clip(t0, t1, "no braking in the target".into()),
                Some(e) => {
                    let (mut a, mut b) = (series[e.start].time_s - 4.0, series[e.end].time_s + 4.0);
                    if b - a > 80.0 {
                        let c = series[e.peak_at].time_s;
                        a = (c - 40.0).max(a);
                        b = a + 80.0;
                    }
                    if b - a < 15.0 {
                        let c = 0.5 * (a + b);
                        (a, b) = (c - 7.5, c + 7.5);
                    }
                    clip(
                        a,
                        b,
                        format!(
                            "strongest braking (hardest target deceleration), {:.0} → {:.0} km/h at up to {:.2} m/s²",
                            series[e.start].target_speed_kmh, series[e.end].target_speed_kmh, e.peak
                        ),
                    )
                }
            }
        }
    }
}

/// Number of decimals for tick labels spaced about `step` apart.
fn decimals(step: f64) -> usize {
    if !(step.is_finite() && step > 0.0) {
        return 0;
    }
    (-step.log10()).ceil().clamp(0.0, 6.0) as usize
}

/// y range covering every line, padded by 6 % (±1 % of the value, or ±1, when flat).
fn y_range(lines: &[Line]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in lines.iter().flat_map(|l| &l.points) {
        lo = lo.min(p.1);
        hi = hi.max(p.1);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * hi.abs().max(1.0) {
        let pad = if hi.abs() > 0.0 { 0.01 * hi.abs() } else { 1.0 };
        return (lo - pad, hi + pad);
    }
    (lo - 0.06 * span, hi + 0.06 * span)
}

/// Renders `fig` into an RGB buffer of FIGURE_WIDTH × FIGURE_HEIGHT.
fn render(fig: &Figure) -> std::result::Result<Vec<u8>, String> {
    let font = font().ok_or("the embedded font could not be loaded")?;
    let (w, h) = (FIGURE_WIDTH, FIGURE_HEIGHT);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = Canvas {
            inner: BitMapBackend::with_buffer(&mut buf, (w, h)),
            font,
        }
        .into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let y_label_area = 90;
        let legend_rows = draw_header(&root, fig, y_label_area).map_err(|e| e.to_string())?;
        let header = 44 + 28 * legend_rows;
        let (_, body) = root.split_vertically(header);
        let (x0, x1) = fig.x_range;
        let (y0, y1) = y_range(&fig.lines);
        let x_dec = decimals((x1 - x0) / 10.0);
        let y_dec = decimals((y1 - y0) / 8.0);
        let x_fmt = move |v: &f64| format!("{v:.x_dec$}");
        let y_fmt = move |v: &f64| format!("{v:.y_dec$}");
        let mut chart = ChartBuilder::on(&body)
            .margin_left(10)
            .margin_right(if fig.y_in_g { 10 } else { 30 })
            .margin_bottom(8)
            .margin_top(4)
            .x_label_area_size(56)
            .y_label_area_size(y_label_area)
            .right_y_label_area_size(if fig.y_in_g { 80 } else { 0 })
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?
            // A second y scale in g; it takes the right label area from the primary axis,
            // which would otherwise repeat its labels there.
            .set_secondary_coord(x0..x1, (y0 / G)..(y1 / G));
        chart
            .configure_mesh()
            .x_desc(fig.x_label.as_str())
            .y_desc(fig.y_label.as_str())
            .x_labels(10)
            .y_labels(8)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .label_style((FAMILY, 15))
            .axis_desc_style((FAMILY, 17))
            .bold_line_style(RGBColor(210, 210, 210))
            .light_line_style(RGBColor(238, 238, 238))
            .max_light_lines(4)
            .draw()
            .map_err(|e| e.to_string())?;
        for line in &fig.lines {
            let px: Vec<BackendCoord> = line.points.iter().map(|p| chart.backend_coord(p)).collect();
            stroke(&root, &px, line.colour, line.width, line.dashed).map_err(|e| e.to_string())?;
        }
        if fig.y_in_g {
            let g_dec = decimals((y1 - y0) / G / 8.0);
            let g_fmt = move |v: &f64| format!("{v:.g_dec$}");
            chart
                .configure_secondary_axes()
                .y_desc("deceleration (g)")
                .y_labels(8)
                .y_label_formatter(&g_fmt)
                .label_style((FAMILY, 15))
                .axis_desc_style((FAMILY, 17))
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(buf)
}

/// Dash and gap lengths of dashed lines, px.
const DASH: (f64, f64) = (12.0, 7.0);

/// Strokes the pixel polyline `px` with a round brush `width` px wide, solid or dashed.
/// (plotters' own wide lines are polygons built from integer points, which fray along a
/// dense series; a brush of offset one-pixel lines stays even at any point density.)
fn stroke<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    px: &[BackendCoord],
    colour: RGBColor,
    width: u32,
    dashed: bool,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let mut pts: Vec<BackendCoord> = Vec::with_capacity(px.len());
    for &p in px {
        if pts.last() != Some(&p) {
            pts.push(p);
        }
    }
    // Pieces to draw: the whole polyline, or its dashes.
    let pieces: Vec<Vec<BackendCoord>> = if !dashed {
        vec![pts]
    } else {
        let mut pieces = Vec::new();
        let (mut on, mut left) = (true, DASH.0);
        let mut cur: Vec<BackendCoord> = pts.first().copied().into_iter().collect();
        for w in pts.windows(2) {
            let (a, b) = ((w[0].0 as f64, w[0].1 as f64), (w[1].0 as f64, w[1].1 as f64));
            let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
            let mut done = 0.0;
            while len - done > left {
                done += left;
                let q = (a.0 + (b.0 - a.0) * done / len, a.1 + (b.1 - a.1) * done / len);
                let q = (q.0.round() as i32, q.1.round() as i32);
                if on {
                    cur.push(q);
                    pieces.push(std::mem::take(&mut cur));
                } else {
                    cur = vec![q];
                }
                on = !on;
                left = if on { DASH.0 } else { DASH.1 };
            }
            left -= len - done;
            if on {
                cur.push(w[1]);
            }
        }
        if on && cur.len() > 1 {
            pieces.push(cur);
        }
        pieces
    };
    let c = if width.is_multiple_of(2) { 0.5 } else { 0.0 };
    let (lo, hi) = (-((width as i32 - 1) / 2), width as i32 / 2);
    let r2 = (width as f64 / 2.0).powi(2).max(0.25);
    let style = Color::stroke_width(&colour, 1);
    for dx in lo..=hi {
        for dy in lo..=hi {
            if (dx as f64 - c).powi(2) + (dy as f64 - c).powi(2) > r2 {
                continue;
            }
            for piece in &pieces {
                if piece.len() < 2 {
                    continue;
                }
                let shifted: Vec<BackendCoord> = piece.iter().map(|&(x, y)| (x + dx, y + dy)).collect();
                area.draw(&PathElement::new(shifted, style))?;
            }
        }
    }
    Ok(())
}

/// Draws the title and, below it, the legend (wrapped into rows starting at the plot's left
/// edge); returns the number of legend rows.
fn draw_header<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    left: i32,
) -> std::result::Result<i32, DrawingAreaErrorKind<DB::ErrorType>> {
    let title = TextStyle::from((FAMILY, 21).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
    root.draw_text(&fig.title, &title, (FIGURE_WIDTH as i32 / 2, 10))?;
    let text = TextStyle::from((FAMILY, 16).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    let (sample, gap, spacing) = (36, 8, 28);
    let right = FIGURE_WIDTH as i32 - 20;
    let (mut x, mut row) = (left, 0);
    for line in fig.lines.iter().filter(|l| !l.label.is_empty()) {
        let (tw, _) = root.estimate_text_size(&line.label, &text)?;
        let width = sample + gap + tw as i32;
        if x > left && x + width > right {
            x = left;
            row += 1;
        }
        let y = 44 + 14 + 28 * row;
        stroke(
            root,
            &[(x, y), (x + sample, y)],
            line.colour,
            line.width.max(2),
            line.dashed,
        )?;
        root.draw_text(&line.label, &text, (x + sample + gap, y))?;
        x += width + spacing;
    }
    Ok(if fig.lines.iter().any(|l| !l.label.is_empty()) {
        row + 1
    } else {
        0
    })
}

/// Renders `fig` and writes it to `path` as PNG, atomically.
fn write_figure(path: &Path, fig: &Figure) -> Result<()> {
    let fail = |msg: String| Error::io(path, std::io::Error::other(msg));
    let rgb = render(fig).map_err(|e| fail(format!("cannot draw the figure: {e}")))?;
    let mut png_bytes = Vec::with_capacity(rgb.len() / 8);
    {
        let mut enc = png::Encoder::new(&mut png_bytes, FIGURE_WIDTH, FIGURE_HEIGHT);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut writer = enc
            .write_header()
            .map_err(|e| fail(format!("cannot encode PNG: {e}")))?;
        writer
            .write_image_data(&rgb)
            .map_err(|e| fail(format!("cannot encode PNG: {e}")))?;
        writer.finish().map_err(|e| fail(format!("cannot encode PNG: {e}")))?;
    }
    write_atomic(path, &png_bytes)
}

fn no_series() -> Error {
    Error::Usage("no time series to plot (the run was not recorded)".into())
}

/// Time-axis label.
const TIME: &str = "time (s)";
const SPEED: &str = "speed (km/h)";
const SOC: &str = "state of charge (fraction)";
const TORQUE: &str = "motor torque T_m (N·m), < 0 regenerating";
const SLIP: &str = "slip (%), < 0 braking";
const DECEL: &str = "deceleration −dv/dt (m/s²)";

/// The target-speed line over `range`.
fn target_line(series: &[Sample], range: (f64, f64), kind: RunKind) -> Line {
    Line {
        label: match kind {
            RunKind::Cycle => "target (cycle)".into(),
            RunKind::Stop => "target (0 from brake onset)".into(),
        },
        colour: TARGET,
        width: 5,
        dashed: false,
        points: reduce(series, range, |s| s.target_speed_kmh),
    }
}

/// A dashed horizontal reference line at `y` over `range`.
fn reference(label: String, y: f64, range: (f64, f64)) -> Line {
    Line {
        label,
        colour: REFERENCE,
        width: 2,
        dashed: true,
        points: vec![(range.0, y), (range.1, y)],
    }
}

/// Writes the figures of one run into `dir` (created if missing): `speed.png` (target vs
/// actual, paper Fig. 7), `speed_zoom.png` (Fig. 8; the window is named in the title),
/// `soc.png` (Fig. 9), `motor_torque.png` (actual and command, Fig. 10), `slip.png` (front and
/// rear with the limit −s_max, Fig. 11) and, for stops, `deceleration.png` (Fig. 13).
/// Returns the paths written, in that order.
pub fn run_figures(dir: &Path, series: &[Sample], summary: &Summary, kind: RunKind) -> Result<Vec<PathBuf>> {
    if series.is_empty() {
        return Err(no_series());
    }
    create_dir(dir)?;
    let ctx = RunFigureContext {
        series,
        summary,
        kind,
        full: full_range(series),
        who: format!("{}, {}", summary.strategy, summary.cycle),
    };
    let [speed, speed_zoom] = speed_figures(&ctx);
    let mut figs = vec![
        speed,
        speed_zoom,
        soc_figure(&ctx),
        motor_torque_figure(&ctx),
        slip_figure(&ctx),
    ];
    if kind == RunKind::Stop {
        figs.push(deceleration_figure(&ctx));
    }
    write_all(dir, figs)
}

/// What every figure of one run needs.
struct RunFigureContext<'a> {
    series: &'a [Sample],
    summary: &'a Summary,
    kind: RunKind,
    /// The run's whole time range, s.
    full: (f64, f64),
    /// "strategy, cycle" for the titles.
    who: String,
}

/// The run's actual speed over `range`, km/h.
fn actual_speed(ctx: &RunFigureContext, range: (f64, f64)) -> Line {
    Line {
        label: format!("actual ({})", ctx.summary.strategy),
        colour: colour(0),
        width: 2,
        dashed: false,
        points: reduce(ctx.series, range, |s| s.speed_kmh),
    }
}

/// Target and actual speed over the run and over the zoom window.
fn speed_figures(ctx: &RunFigureContext) -> [(&'static str, Figure); 2] {
    let (series, summary, kind, full, who) = (ctx.series, ctx.summary, ctx.kind, ctx.full, &ctx.who);
    let zoom = zoom_window(series, kind);
    let zr = (zoom.start_s, zoom.end_s);
    let actual = |range| actual_speed(ctx, range);
    [
        (
            "speed.png",
            Figure {
                title: format!("Target and actual speed — {who}"),
                x_label: TIME.into(),
                y_label: SPEED.into(),
                x_range: full,
                lines: vec![target_line(series, full, kind), actual(full)],
                y_in_g: false,
            },
        ),
        (
            "speed_zoom.png",
            Figure {
                title: format!(
                    "Speed, zoom {:.1}–{:.1} s: {} — {}",
                    zr.0, zr.1, zoom.what, summary.strategy
                ),
                x_label: TIME.into(),
                y_label: SPEED.into(),
                x_range: zr,
                lines: vec![target_line(series, zr, kind), actual(zr)],
                y_in_g: false,
            },
        ),
    ]
}

/// The state of charge over the run.
fn soc_figure(ctx: &RunFigureContext) -> (&'static str, Figure) {
    let (series, summary, full, who) = (ctx.series, ctx.summary, ctx.full, &ctx.who);
    let c = colour(0);
    (
        "soc.png",
        Figure {
            title: format!(
                "Battery state of charge {:.4} → {:.4} — {who}",
                summary.soc_start, summary.soc_end
            ),
            x_label: TIME.into(),
            y_label: SOC.into(),
            x_range: full,
            lines: vec![Line {
                label: String::new(),
                colour: c,
                width: 2,
                dashed: false,
                points: reduce(series, full, |s| s.soc),
            }],
            y_in_g: false,
        },
    )
}

/// Motor torque command and actual.
fn motor_torque_figure(ctx: &RunFigureContext) -> (&'static str, Figure) {
    let (series, summary, full, who) = (ctx.series, ctx.summary, ctx.full, &ctx.who);
    let c = colour(0);
    (
        "motor_torque.png",
        Figure {
            title: format!(
                "Motor torque, peak braking {:.1} N·m — {who}",
                summary.motor_brake_torque_max_nm
            ),
            x_label: TIME.into(),
            y_label: TORQUE.into(),
            x_range: full,
            lines: vec![
                Line {
                    label: "command".into(),
                    colour: TARGET,
                    width: 4,
                    dashed: false,
                    points: reduce(series, full, |s| s.motor_cmd_nm),
                },
                Line {
                    label: "actual (motor shaft)".into(),
                    colour: c,
                    width: 2,
                    dashed: false,
                    points: reduce(series, full, |s| s.motor_torque_nm),
                },
            ],
            y_in_g: false,
        },
    )
}

/// Front and rear slip against the limit −s_max.
fn slip_figure(ctx: &RunFigureContext) -> (&'static str, Figure) {
    let (series, summary, full, who) = (ctx.series, ctx.summary, ctx.full, &ctx.who);
    let c = colour(0);
    (
        "slip.png",
        Figure {
            title: format!(
                "Wheel slip, front min {:.2} %, rear min {:.2} % — {who}",
                100.0 * summary.slip_front_min,
                100.0 * summary.slip_rear_min
            ),
            x_label: TIME.into(),
            y_label: SLIP.into(),
            x_range: full,
            lines: vec![
                Line {
                    label: "front".into(),
                    colour: c,
                    width: 2,
                    dashed: false,
                    points: reduce(series, full, |s| 100.0 * s.slip_front),
                },
                Line {
                    label: "rear".into(),
                    colour: colour(1),
                    width: 2,
                    dashed: false,
                    points: reduce(series, full, |s| 100.0 * s.slip_rear),
                },
                reference(
                    format!("limit −s_max = −{:.0} %", 100.0 * summary.slip_limit),
                    -100.0 * summary.slip_limit,
                    full,
                ),
            ],
            y_in_g: false,
        },
    )
}

/// A stop's deceleration against its MFDD.
fn deceleration_figure(ctx: &RunFigureContext) -> (&'static str, Figure) {
    let (series, summary, full, who) = (ctx.series, ctx.summary, ctx.full, &ctx.who);
    let c = colour(0);
    let mut lines = vec![Line {
        label: format!("deceleration ({})", summary.strategy),
        colour: c,
        width: 2,
        dashed: false,
        points: reduce(series, full, |s| -s.accel_mps2),
    }];
    let mut title = format!("Deceleration — {who}");
    if let Some(stop) = summary.stop.as_ref().filter(|s| s.mfdd_mps2 > 0.0) {
        lines.push(reference(
            format!("MFDD {:.2} m/s² ({:.3} g)", stop.mfdd_mps2, stop.mfdd_mps2 / G),
            stop.mfdd_mps2,
            full,
        ));
        title = format!(
            "Deceleration, stop in {:.1} m / {:.2} s — {who}",
            stop.stopping_distance_m, stop.time_to_stop_s
        );
    }
    (
        "deceleration.png",
        Figure {
            title,
            x_label: TIME.into(),
            y_label: DECEL.into(),
            x_range: full,
            lines,
            y_in_g: true,
        },
    )
}

fn write_all(dir: &Path, figs: Vec<(&str, Figure)>) -> Result<Vec<PathBuf>> {
    let mut paths = Vec::with_capacity(figs.len());
    for (name, fig) in figs {
        let p = dir.join(name);
        write_figure(&p, &fig)?;
        paths.push(p);
    }
    Ok(paths)
}

/// Writes the comparison figures of several runs of the same scenario into `dir`, the
/// strategies overlaid with a legend and distinct colours: `compare_speed.png` (with the
/// target), `compare_speed_zoom.png` (window from the first run's target, named in the
/// title), `compare_soc.png`, `compare_motor_torque.png`, `compare_slip_front.png` (with the
/// limit −`slip_limit`) and, for stops, `compare_deceleration.png`. `runs` are (label, series).
pub fn compare_figures(dir: &Path, runs: &[(&str, &[Sample])], slip_limit: f64, kind: RunKind) -> Result<Vec<PathBuf>> {
    let Some((_, first)) = runs.iter().find(|(_, s)| !s.is_empty()) else {
        return Err(no_series());
    };
    create_dir(dir)?;
    let (mut t0, mut t1) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, s) in runs.iter().filter(|(_, s)| !s.is_empty()) {
        let (a, b) = full_range(s);
        t0 = t0.min(a);
        t1 = t1.max(b);
    }
    let full = (t0, t1);
    let zoom = zoom_window(first, kind);
    let zr = (zoom.start_s, zoom.end_s);
    let names = runs.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(" vs ");
    // Earlier runs are drawn wider, so a run covered by a later one still shows at its edges.
    let n = runs.len();
    let per_run = |range: (f64, f64), f: &dyn Fn(&Sample) -> f64| -> Vec<Line> {
        runs.iter()
            .enumerate()
            .map(|(i, (name, s))| Line {
                label: (*name).to_string(),
                colour: colour(i),
                width: 2 + (n - 1 - i).min(3) as u32,
                dashed: false,
                points: reduce(s, range, f),
            })
            .collect()
    };
    let with_target = |range| {
        let mut l = vec![target_line(first, range, kind)];
        l.extend(per_run(range, &|s| s.speed_kmh));
        l
    };
    // Each run's most negative front slip while moving (v > 0.5 m/s, as in the metrics) goes
    // into its legend entry: on a cycle the curves sit far above the limit line.
    let mut slip_lines = per_run(full, &|s| 100.0 * s.slip_front);
    for (line, (_, s)) in slip_lines.iter_mut().zip(runs) {
        let min = s
            .iter()
            .filter(|x| x.speed_kmh > 1.8 && x.slip_front.is_finite())
            .map(|x| x.slip_front)
            .fold(f64::INFINITY, f64::min);
        if min.is_finite() {
            line.label = format!("{} (min {:.2} %)", line.label, 100.0 * min);
        }
    }
    slip_lines.push(reference(
        format!("limit −s_max = −{:.0} %", 100.0 * slip_limit),
        -100.0 * slip_limit,
        full,
    ));
    let fig = |title: String, y_label: &str, x_range, lines| Figure {
        title,
        x_label: TIME.into(),
        y_label: y_label.into(),
        x_range,
        lines,
        y_in_g: false,
    };
    let mut figs = vec![
        (
            "compare_speed.png",
            fig(format!("Speed: {names}"), SPEED, full, with_target(full)),
        ),
        (
            "compare_speed_zoom.png",
            fig(
                format!("Speed, zoom {:.1}–{:.1} s: {}", zr.0, zr.1, zoom.what),
                SPEED,
                zr,
                with_target(zr),
            ),
        ),
        (
            "compare_soc.png",
            fig(
                format!("Battery state of charge: {names}"),
                SOC,
                full,
                per_run(full, &|s| s.soc),
            ),
        ),
        (
            "compare_motor_torque.png",
            fig(
                format!("Motor torque (actual, motor shaft): {names}"),
                TORQUE,
                full,
                per_run(full, &|s| s.motor_torque_nm),
            ),
        ),
        (
            "compare_slip_front.png",
            fig(format!("Front wheel slip: {names}"), SLIP, full, slip_lines),
        ),
    ];
    if kind == RunKind::Stop {
        let mut f = fig(
            format!("Deceleration: {names}"),
            DECEL,
            full,
            per_run(full, &|s| -s.accel_mps2),
        );
        f.y_in_g = true;
        figs.push(("compare_deceleration.png", f));
    }
    write_all(dir, figs)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sample with `time_s` and both speeds set, the rest from a real run (so that new
    /// fields of `Sample` need no change here).
    fn sample(t: f64, target: f64) -> Sample {
        static BASE: OnceLock<Sample> = OnceLock::new();
        let base = *BASE.get_or_init(|| {
            let car = crate::config::VehicleConfig::default();
            let settings = crate::sim::SimSettings::default();
            let plant = crate::plant::Plant::new(&car, settings.road).unwrap();
            let mut s = crate::strategy::StrategyKind::Friction.build(&crate::vehicle_model::VehicleModel::of(&plant));
            let stop = crate::sim::StopSpec {
                from_kmh: 10.0,
                ..Default::default()
            };
            crate::sim::run_stop(&car, &stop, s.as_mut(), &settings).unwrap().series[0]
        });
        Sample {
            time_s: t,
            target_speed_kmh: target,
            speed_kmh: target,
            ..base
        }
    }

    #[test]
    fn reduction_keeps_every_extreme_and_few_points() {
        // 180 000 samples of a fast oscillation plus one spike.
        let mut s: Vec<Sample> = (0..180_000)
            .map(|i| sample(i as f64 * 0.01, (i as f64 * 0.7).sin()))
            .collect();
        s[123_457].target_speed_kmh = 5.0;
        let r = reduce(&s, full_range(&s), |x| x.target_speed_kmh);
        assert!(r.len() <= 4 * FIGURE_WIDTH as usize + 2, "{} points", r.len());
        assert!(r.iter().any(|p| p.1 == 5.0), "the spike is kept");
        let lo = r.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        assert!(lo < -0.999);
        assert!(r.windows(2).all(|w| w[1].0 >= w[0].0), "time order kept");
    }

    #[test]
    fn reduction_cuts_the_line_at_the_window_edges() {
        let s: Vec<Sample> = (0..11).map(|i| sample(i as f64, 10.0 * i as f64)).collect();
        let r = reduce(&s, (2.5, 7.5), |x| x.target_speed_kmh);
        assert_eq!(r.first(), Some(&(2.5, 25.0)));
        assert_eq!(r.last(), Some(&(7.5, 75.0)));
    }

    #[test]
    fn zoom_picks_the_strongest_target_deceleration() {
        // 0–100 s: gentle stop from 50 km/h at 0.5 m/s²; 200–300 s: hard stop at 1.5 m/s².
        let target = |t: f64| -> f64 {
            let gentle = (50.0 - 1.8 * (t - 20.0).max(0.0)).max(0.0);
            let hard = (80.0 - 5.4 * (t - 250.0).max(0.0)).max(0.0);
            if t < 150.0 {
                gentle
            } else if t < 200.0 {
                80.0 * (t - 150.0) / 50.0
            } else {
                hard
            }
        };
        let s: Vec<Sample> = (0..30_000)
            .map(|i| sample(i as f64 * 0.01, target(i as f64 * 0.01)))
            .collect();
        let w = zoom_window(&s, RunKind::Cycle);
        assert!(
            w.start_s > 240.0 && w.start_s < 250.0 && w.end_s > 264.0 && w.end_s < 275.0,
            "{w:?}"
        );
        assert!(w.what.contains("1.50 m/s²"), "{}", w.what);
    }
}
