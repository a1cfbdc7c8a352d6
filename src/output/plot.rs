//! PNG chart output with no system font or graphics libraries.
//!
//! Rendering uses `plotters` with its pure-Rust bitmap backend and the
//! `ab_glyph` text renderer; the DejaVu Sans font is compiled into the binary
//! (see `assets/DejaVuSans-LICENSE.txt`) and PNG encoding uses the `png` crate.
//! Nothing here panics on bad data: non-finite values are skipped, degenerate
//! ranges are widened, and every failure is reported as a [`PlotError`].

use std::collections::HashMap;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use plotters::coord::ranged1d::{AsRangedCoord, DefaultFormatting, KeyPointHint, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle};
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};
// `plotters_backend::BackendStyle` is named in full: imported, its `stroke_width` would clash
// with that of plotters' `Color` on the figures' colours.

/// One line in a panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text for this line.
    pub label: String,
    /// `(x, y)` samples, drawn in the given order; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Solid or dashed stroke.
    pub style: LineStyle,
}

/// Solid or dashed (e.g. a reference trajectory drawn dashed), or a limit line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineStyle {
    /// Continuous line.
    Solid,
    /// Dashed line.
    Dashed,
    /// A limit or threshold (e.g. a muscle's `a_max`): a thin dashed line in the colour of the
    /// data series before it in the panel (grey when it comes first). It takes no colour of the
    /// palette, so the data series keep theirs.
    Limit,
}

/// Figure-wide drawing options of [`line_panels_with`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(crate) struct LineOptions {
    /// Draw a marker at every data point of the data series (not of [`LineStyle::Limit`]
    /// lines), e.g. to show the grid points of a sweep. Default: off.
    pub markers: bool,
}

/// One sub-plot: its own title, y-axis label and lines; the k-th data series gets colour `k`
/// of the palette ([`LineStyle::Limit`] lines are not counted).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Panel {
    /// Title drawn above the panel.
    pub title: String,
    /// Label of the y axis.
    pub y_label: String,
    /// Lines of this panel; data series `k` gets colour `k` of the built-in palette.
    pub series: Vec<Series>,
    /// Use a logarithmic y axis (non-positive values are skipped).
    pub log_y: bool,
}

/// Failure to produce a plot, carrying the output path and the reason (hand-written `Display`/`Error` impl).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlotError {
    /// The output file that could not be written.
    pub path: PathBuf,
    /// Human-readable description of what went wrong.
    pub reason: String,
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "cannot write plot {}: {}", self.path.display(), self.reason)
    }
}

impl std::error::Error for PlotError {}

// ---------------------------------------------------------------------------
// Constants

/// Font family name under which the bundled font is registered.
const FONT: &str = "sans-serif";
/// The bundled font (DejaVu Sans, Bitstream Vera licence).
static FONT_BYTES: &[u8] = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/DejaVuSans.ttf"));

/// Line / bar colours (matplotlib "tab10").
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

const CELL_W: u32 = 600;
const CELL_H: u32 = 350;
const FIG_TITLE_H: u32 = 44;
const MAX_DIM: u32 = 12_000;
/// Smallest y span of a log panel, in decades (so that tick labels appear).
const MIN_DECADES: f64 = 0.6;

const FIG_TITLE_SIZE: f64 = 26.0;
const PANEL_TITLE_SIZE: f64 = 19.0;
const AXIS_LABEL_SIZE: f64 = 16.0;
const TICK_SIZE: f64 = 14.0;
const LEGEND_SIZE: f64 = 14.0;
const LINE_WIDTH: u32 = 2;
const LIMIT_LINE_WIDTH: u32 = 1;
/// Radius of point markers (px).
const MARKER_RADIUS: u32 = 4;
/// Colour of a limit line with no data series before it.
const LIMIT_GREY: RGBColor = RGBColor(90, 90, 90);

fn colour(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

/// Registers the bundled font once; returns an error text if it is unusable.
fn ensure_font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            register_font(FONT, FontStyle::Normal, FONT_BYTES)
                .map_err(|_| "bundled font could not be parsed".to_string())
        })
        .clone()
}

fn font(size: f64) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

// ---------------------------------------------------------------------------
// The backend

/// The backend the figures draw on: `inner` (plotters' bitmap backend) with two shortcuts
/// for what dominated the figures' drawing time, each drawing exactly the pixels of
/// plotters' own code:
///
/// - a polygon (plotters draws every line wider than a pixel as the polygon of its outline)
///   is filled by [`fill_polygon`], plotters' sweep without its allocations and sorts per
///   pixel column;
/// - a text is rasterised once per process and text style ([`TEXT_CACHE`]): a tick label,
///   an axis label or a muscle's name recurs in every panel and figure; the cached pixels
///   are those plotters' renderer gives, placed as plotters places them.
///
/// Everything else is `inner`'s (or, where `inner` takes plotters' default, as a circle or a
/// path, that default, drawing through these).
pub(crate) struct Quick<DB> {
    inner: DB,
}

impl<DB: DrawingBackend> Quick<DB> {
    /// `inner` with the shortcuts.
    pub(crate) fn new(inner: DB) -> Quick<DB> {
        Quick { inner }
    }
}

/// The pixels of one text as plotters' font renderer draws it at (0, 0) (before the anchor
/// and the rotation are applied), with its layout box.
struct RenderedText {
    layout: ((i32, i32), (i32, i32)),
    pixels: Vec<(i32, i32, BackendColor)>,
}

/// What a text's pixels depend on: the text, the font family, style and size, the colour.
#[derive(Clone, PartialEq, Eq, Hash)]
struct TextKey {
    text: String,
    family: String,
    style: String,
    size: u64,
    rgba: (u8, u8, u8, u64),
}

/// Texts rendered in this process ([`Quick`]); emptied when it holds [`TEXT_CACHE_LEN`]
/// texts, so that a long-lived process drawing many figures keeps a bounded set.
static TEXT_CACHE: OnceLock<Mutex<HashMap<TextKey, Arc<RenderedText>>>> = OnceLock::new();
/// Most texts kept in [`TEXT_CACHE`].
const TEXT_CACHE_LEN: usize = 4096;

impl<DB: DrawingBackend> Quick<DB> {
    /// The pixels of `text` in `style`, from [`TEXT_CACHE`] or rendered (and kept).
    fn rendered<S: BackendTextStyle>(
        text: &str,
        style: &S,
    ) -> Result<Arc<RenderedText>, DrawingErrorKind<DB::ErrorType>> {
        let c = style.color();
        let key = TextKey {
            text: text.to_string(),
            family: style.family().as_str().to_string(),
            style: style.style().as_str().to_string(),
            size: style.size().to_bits(),
            rgba: (c.rgb.0, c.rgb.1, c.rgb.2, c.alpha.to_bits()),
        };
        let cache = TEXT_CACHE.get_or_init(|| Mutex::new(HashMap::new()));
        if let Some(r) = cache.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return Ok(r);
        }
        let r = Arc::new(render_text(text, style)?);
        if let Ok(mut m) = cache.lock() {
            if m.len() >= TEXT_CACHE_LEN {
                m.clear();
            }
            m.insert(key, Arc::clone(&r));
        }
        Ok(r)
    }
}

/// `text` in `style` rendered by plotters' font renderer at (0, 0): [`RenderedText`].
fn render_text<S: BackendTextStyle, E: std::error::Error + Send + Sync>(
    text: &str,
    style: &S,
) -> Result<RenderedText, DrawingErrorKind<E>> {
    let font_error = |e: S::FontError| DrawingErrorKind::FontError(Box::new(e));
    let layout = style.layout_box(text).map_err(font_error)?;
    let mut pixels = Vec::new();
    let drawn = style
        .draw(text, (0, 0), |x, y, c| {
            pixels.push((x, y, c));
            Ok::<(), std::convert::Infallible>(())
        })
        .map_err(font_error)?;
    if let Err(never) = drawn {
        match never {}
    }
    Ok(RenderedText { layout, pixels })
}

impl<DB: DrawingBackend> DrawingBackend for Quick<DB> {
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

    fn draw_line<S: plotters_backend::BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: plotters_backend::BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn fill_polygon<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let vertices: Vec<BackendCoord> = vert.into_iter().collect();
        fill_polygon(&mut self.inner, &vertices, style)
    }

    /// plotters' `draw_text` on the pixels of [`TEXT_CACHE`].
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        if style.color().alpha == 0.0 {
            return Ok(());
        }
        let r = Self::rendered(text, style)?;
        let ((min_x, min_y), (max_x, max_y)) = r.layout;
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
        let trans = style.transform();
        let (w, h) = self.get_size();
        for &(x, y, color) in &r.pixels {
            let (x, y) = trans.transform(x + dx - min_x, y + dy - min_y);
            let (x, y) = (pos.0 + x, pos.1 + y);
            if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 {
                self.inner.draw_pixel((x, y), color)?;
            }
        }
        Ok(())
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        (iw, ih): (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, (iw, ih), src)
    }
}

/// `edges` stable-sorted by `key`, a sweep line in `low ..= high` (as `sort_by_key` sorts
/// them), by counting: a thick line's outline has thousands of edges on a few hundred lines.
/// A span of lines much longer than the edges are many is sorted by `sort_by_key`.
fn sorted_by_line<T: Copy>(mut edges: Vec<T>, key: impl Fn(&T) -> i32, low: i32, high: i32) -> Vec<T> {
    let span = (i64::from(high) - i64::from(low) + 1) as usize;
    if edges.len() < 2 || span > 4 * edges.len() + 4096 {
        edges.sort_by_key(key);
        return edges;
    }
    // starts[k]: the first slot of line `low + k` in the sorted edges.
    let mut starts = vec![0usize; span + 1];
    for e in &edges {
        starts[(key(e) - low) as usize + 1] += 1;
    }
    for k in 1..=span {
        starts[k] += starts[k - 1];
    }
    let mut sorted = edges.clone();
    for e in edges {
        let k = (key(&e) - low) as usize;
        sorted[starts[k]] = e;
        starts[k] += 1;
    }
    sorted
}

/// An edge of [`fill_polygon`]'s sweep: plotters' `Edge` (`rasterizer::polygon`), with its
/// position on the current sweep line computed once per line rather than at every comparison.
#[derive(Clone, Copy, Debug)]
struct Edge {
    epoch: u32,
    total_epoch: u32,
    slave_begin: i32,
    slave_end: i32,
    /// `slave_pos()` at the current epoch.
    pos: f64,
}

impl Edge {
    /// The edge from `from` to `to` swept along x (`None` when it is vertical).
    fn horizontal_sweep(mut from: BackendCoord, mut to: BackendCoord) -> Option<Edge> {
        if from.0 == to.0 {
            return None;
        }
        if from.0 > to.0 {
            std::mem::swap(&mut from, &mut to);
        }
        let mut e =
            Edge { epoch: 0, total_epoch: (to.0 - from.0) as u32, slave_begin: from.1, slave_end: to.1, pos: 0.0 };
        e.pos = e.slave_pos();
        Some(e)
    }

    /// The edge swept along y.
    fn vertical_sweep(from: BackendCoord, to: BackendCoord) -> Option<Edge> {
        Edge::horizontal_sweep((from.1, from.0), (to.1, to.0))
    }

    fn master_pos(&self) -> i32 {
        (self.total_epoch - self.epoch) as i32
    }

    /// plotters' formula, operation for operation (the pixels depend on its rounding).
    fn slave_pos(&self) -> f64 {
        f64::from(self.slave_begin)
            + (i64::from(self.slave_end - self.slave_begin) * i64::from(self.epoch)) as f64
                / f64::from(self.total_epoch)
    }
}

/// plotters' polygon fill (`plotters_backend::rasterizer::fill_polygon`, 0.3.7): the same
/// calls of `back` in the same order, so the same pixels. plotters allocates a new list of
/// active edges and sorts it (computing each edge's position at every comparison) on every
/// sweep line: with a 1300-point line's outline that was 17 % of the walk's figures. Here the
/// list is kept, each position is computed once per line, and the list (stable-sorted by
/// position, as plotters' `sort` does) is re-sorted by insertion: it is nearly sorted from one
/// line to the next; the edges are sorted by counting ([`sorted_by_line`]).
fn fill_polygon<DB: DrawingBackend, S: plotters_backend::BackendStyle>(
    back: &mut DB,
    vertices: &[BackendCoord],
    style: &S,
) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
    let Some(((x0, x1), (y0, y1))) = vertices.iter().fold(None, |res: Option<((i32, i32), (i32, i32))>, &(x, y)| {
        Some(res.map_or(((x, x), (y, y)), |((a, b), (c, d))| ((a.min(x), b.max(x)), (c.min(y), d.max(y)))))
    }) else {
        return Ok(());
    };
    // All the points on one vertical or horizontal line.
    if x0 == x1 || y0 == y1 {
        return back.draw_line((x0, y0), (x1, y1), style);
    }
    let horizontal = x1 - x0 > y1 - y0;
    let mut edges: Vec<(BackendCoord, BackendCoord)> = vertices.windows(2).map(|w| (w[0], w[1])).collect();
    edges.push((vertices[vertices.len() - 1], vertices[0]));
    let key = |&((xa, ya), (xb, yb)): &(BackendCoord, BackendCoord)| if horizontal { xa.min(xb) } else { ya.min(yb) };
    let (low, high) = if horizontal { (x0, x1) } else { (y0, y1) };
    let mut edges = sorted_by_line(edges, key, low, high);
    for e in edges.iter_mut() {
        let swap = if horizontal { e.0 .0 > e.1 .0 } else { e.0 .1 > e.1 .1 };
        if swap {
            std::mem::swap(&mut e.0, &mut e.1);
        }
    }
    let color = style.color();
    let mut idx = 0;
    let mut active: Vec<Edge> = Vec::new();
    for sweep in low..=high {
        active.retain_mut(|e| {
            let keep = e.master_pos() > 0;
            if keep {
                e.epoch += 1;
                e.pos = e.slave_pos();
            }
            keep
        });
        while let Some(&(from, to)) = edges.get(idx) {
            if (if horizontal { from.0 } else { from.1 }) > sweep {
                break;
            }
            let edge = if horizontal { Edge::horizontal_sweep(from, to) } else { Edge::vertical_sweep(from, to) };
            active.extend(edge);
            idx += 1;
        }
        // Stable insertion sort by position.
        for i in 1..active.len() {
            let mut j = i;
            while j > 0 && active[j - 1].pos > active[j].pos {
                active.swap(j - 1, j);
                j -= 1;
            }
        }
        let (mut first, mut second): (Option<usize>, Option<usize>) = (None, None);
        for i in 0..active.len() {
            if first.is_none() {
                first = Some(i);
            } else if second.is_none() {
                second = Some(i);
            }
            let (Some(ia), Some(ib)) = (first, second) else { continue };
            let (a, b) = (active[ia], active[ib]);
            if a.master_pos() == 0 && b.master_pos() != 0 {
                (first, second) = (Some(ib), None);
                continue;
            }
            if a.master_pos() != 0 && b.master_pos() == 0 {
                second = None;
                continue;
            }
            let (from, to) = (a.pos, b.pos);
            if a.master_pos() == 0 && b.master_pos() == 0 && to - from > 1.0 {
                (first, second) = (None, None);
                continue;
            }
            if horizontal {
                back.draw_line((sweep, from.ceil() as i32), (sweep, to.floor() as i32), &color)?;
                back.draw_pixel((sweep, from.floor() as i32), color.mix(from.ceil() - from))?;
                back.draw_pixel((sweep, to.ceil() as i32), color.mix(to - to.floor()))?;
            } else {
                back.draw_line((from.ceil() as i32, sweep), (to.floor() as i32, sweep), &color)?;
                back.draw_pixel((from.floor() as i32, sweep), color.mix(from.ceil() - from))?;
                back.draw_pixel((to.ceil() as i32, sweep), color.mix(to.floor() - to))?;
            }
            (first, second) = (None, None);
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Shared plumbing

type Msg = String;

fn err<E: fmt::Debug>(what: &str) -> impl FnOnce(E) -> Msg + '_ {
    move |e| format!("{what}: {e:?}")
}

/// The drawing area of a figure: an RGB buffer behind [`Quick`].
type Root<'a> = DrawingArea<Quick<BitMapBackend<'a>>, plotters::coord::Shift>;

/// Checks the output location, renders into an RGB buffer, encodes it as PNG in memory and
/// writes the file atomically ([`crate::io::atomic::write_atomic`]): a reader never sees a partly
/// written figure, and a failed write leaves no temporary file.
fn render_png<F>(path: &Path, width: u32, height: u32, draw: F) -> Result<(), PlotError>
where
    F: FnOnce(Root<'_>) -> Result<(), Msg>,
{
    let fail = |reason: String| PlotError { path: path.to_path_buf(), reason };
    check_parent(path)?;
    ensure_font().map_err(fail)?;
    let (width, height) = clamped(width, height);
    // The white background: the buffer starts white (no fill pass over the whole image).
    let mut buf = vec![255u8; width as usize * height as usize * 3];
    draw_on(&mut buf, (width, height), draw).map_err(fail)?;
    encode_and_write(path, width, height, &buf)
}

/// Encode the RGB buffer `buf` as PNG and write it to `path` atomically.
fn encode_and_write(path: &Path, width: u32, height: u32, buf: &[u8]) -> Result<(), PlotError> {
    encode_fed_and_write(path, width, height, buf, None)
}

/// [`encode_and_write`] with the first rows already fed to `fed` ([`encode_png`]).
fn encode_fed_and_write(
    path: &Path,
    width: u32,
    height: u32,
    buf: &[u8],
    fed: Option<PaethStream>,
) -> Result<(), PlotError> {
    let fail = |reason: String| PlotError { path: path.to_path_buf(), reason };
    let bytes = encode_png(width, height, buf, fed).map_err(fail)?;
    crate::io::atomic::write_atomic(path, &bytes).map_err(|e| match e {
        crate::SinewError::Io { source, .. } => fail(source.to_string()),
        other => fail(other.to_string()),
    })
}

/// PNG bytes (8-bit RGB) of an image `width × height` given row by row in `rgb`: fast
/// deflate with the Paeth filter, which on these figures (flat backgrounds, thin lines, text)
/// compresses 2.3× better than the Sub filter at the same speed (1.3 ms for 1200 × 744).
/// The bytes are those of the `png` crate's `write_image_data` with these settings; the rows
/// are filtered here ([`PaethStream`]), for less than half its filter's time.
/// The rows of `fed` (a stream of rows of this image's width, fed its first rows), if any,
/// are already filtered and compressed.
fn encode_png(width: u32, height: u32, rgb: &[u8], fed: Option<PaethStream>) -> Result<Vec<u8>, String> {
    let row = width as usize * 3;
    if rgb.len() != row * height as usize || row == 0 {
        return Err(format!("PNG data: {} bytes for {width} × {height} RGB pixels", rgb.len()));
    }
    let stream = match fed.filter(|f| f.row == row) {
        Some(f) => f,
        None => PaethStream::new(row, rgb.len()).map_err(|e| format!("PNG data: {e}"))?,
    };
    let idat = stream.finish(rgb).map_err(|e| format!("PNG data: {e}"))?;
    let mut out = Vec::with_capacity(idat.len() + 64);
    let mut writer = png_encoder(&mut out, width, height).write_header().map_err(|e| format!("PNG header: {e}"))?;
    // As `write_image_data` splits the stream.
    for part in idat.chunks((u32::MAX >> 1) as usize) {
        writer.write_chunk(png::chunk::IDAT, part).map_err(|e| format!("PNG data: {e}"))?;
    }
    writer.finish().map_err(|e| format!("PNG finish: {e}"))?;
    Ok(out)
}

/// The `png` encoder of the figures' settings (8-bit RGB, fast deflate, Paeth on every row)
/// writing to `w`.
fn png_encoder<W: std::io::Write>(w: W, width: u32, height: u32) -> png::Encoder<'static, W> {
    let mut enc = png::Encoder::new(w, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    enc.set_filter(png::FilterType::Paeth);
    enc.set_adaptive_filter(png::AdaptiveFilterType::NonAdaptive);
    enc
}

/// The PNG filter type byte of Paeth.
const PAETH: u8 = 4;

/// The zlib stream of the rows of `rgb` (`row` bytes each) filtered by Paeth, as the `png`
/// crate (0.17) makes it with `Compression::Fast`: fdeflate fed one filtered row (with its
/// filter byte) at a time, or the rows stored unfiltered when that is smaller. Fed in steps
/// ([`PaethStream::feed`]), e.g. the rows of a figure's top half as soon as they are drawn.
struct PaethStream {
    z: fdeflate::Compressor<std::io::Cursor<Vec<u8>>>,
    /// The filter byte and a filtered row.
    line: Vec<u8>,
    /// The row above the first row (zeros).
    zeros: Vec<u8>,
    row: usize,
    /// Rows fed so far.
    done: usize,
}

impl PaethStream {
    /// A stream of rows of `row` bytes, for an image of about `bytes` bytes.
    fn new(row: usize, bytes: usize) -> std::io::Result<PaethStream> {
        let z = fdeflate::Compressor::new(std::io::Cursor::new(Vec::with_capacity(bytes / 16)))?;
        let mut line = vec![0u8; row + 1];
        line[0] = PAETH;
        Ok(PaethStream { z, line, zeros: vec![0u8; row], row, done: 0 })
    }

    /// Feed the rows of `rgb` after those fed so far, up to row `to` (exclusive); the rows
    /// fed before must be those of `rgb`.
    fn feed(&mut self, rgb: &[u8], to: usize) -> std::io::Result<()> {
        let row = self.row;
        for r in self.done..to {
            let prev = if r == 0 { &self.zeros[..] } else { &rgb[(r - 1) * row..r * row] };
            paeth_row(prev, &rgb[r * row..(r + 1) * row], &mut self.line[1..]);
            self.z.write_data(&self.line)?;
        }
        self.done = self.done.max(to);
        Ok(())
    }

    /// The zlib stream of the image `rgb`, its remaining rows fed first.
    fn finish(mut self, rgb: &[u8]) -> std::io::Result<Vec<u8>> {
        let rows = rgb.len() / self.row;
        self.feed(rgb, rows)?;
        let compressed = self.z.finish()?.into_inner();
        if compressed.len() <= fdeflate::StoredOnlyCompressor::<()>::compressed_size((self.row + 1) * rows) {
            return Ok(compressed);
        }
        let mut stored = fdeflate::StoredOnlyCompressor::new(std::io::Cursor::new(Vec::new()))?;
        for cur in rgb.chunks_exact(self.row) {
            stored.write_data(&[0])?;
            stored.write_data(cur)?;
        }
        Ok(stored.finish()?.into_inner())
    }
}

/// Paeth-filter the RGB row `cur` under `prev` into `out`. A block of bytes equal to those
/// above it, as are the three bytes before it (a flat background, a vertical line: most of a
/// figure), filters to zeros without the predictor: with `x = b` and `a = c` the predictor
/// is `b` (or `a`, equal to it then).
fn paeth_row(prev: &[u8], cur: &[u8], out: &mut [u8]) {
    const BPP: usize = 3;
    const BLOCK: usize = 32;
    let n = cur.len();
    for k in 0..BPP.min(n) {
        out[k] = cur[k].wrapping_sub(paeth(0, prev[k], 0));
    }
    let mut i = BPP;
    while i < n {
        let end = (i + BLOCK).min(n);
        if cur[i - BPP..end] == prev[i - BPP..end] {
            out[i..end].fill(0);
        } else {
            let (a, b, c) = (&cur[i - BPP..end - BPP], &prev[i..end], &prev[i - BPP..end - BPP]);
            for ((((o, &x), &a), &b), &c) in out[i..end].iter_mut().zip(&cur[i..end]).zip(a).zip(b).zip(c) {
                *o = x.wrapping_sub(paeth(a, b, c));
            }
        }
        i = end;
    }
}

/// The Paeth predictor of a byte from the bytes left (`a`), above (`b`) and above left
/// (`c`), in unsigned bytes (FPNGE's form, as the `png` crate computes it).
#[inline(always)]
fn paeth(a: u8, b: u8, c: u8) -> u8 {
    let pa = b.max(c) - c.min(b);
    let pb = a.max(c) - c.min(a);
    let pc = if (a < c) == (c < b) { pa.max(pb) - pa.min(pb) } else { 255 };
    if pa <= pb && pa <= pc {
        a
    } else if pb <= pc {
        b
    } else {
        c
    }
}

/// Short, readable tick label; values within `span * 1e-9` of zero print as 0.
fn fmt_tick(v: f64, span: f64) -> String {
    if v == 0.0 || !v.is_finite() || v.abs() < span.abs() * 1e-9 {
        return "0".to_string();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.1e}");
        return s.replace(".0e", "e");
    }
    let s = if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.4}")
    };
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// `(lo, hi)` of the finite values, if any.
fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Linear range with `frac` padding on both sides; degenerate ranges widened.
fn padded_linear(ext: Option<(f64, f64)>, frac: f64) -> Range<f64> {
    let (lo, hi) = ext.unwrap_or((0.0, 1.0));
    let span = hi - lo;
    let (lo, hi) = if !span.is_finite() {
        (f64::MIN / 4.0, f64::MAX / 4.0)
    } else if span <= f64::EPSILON * lo.abs().max(hi.abs()).max(1e-300) {
        let d = (lo.abs() * 0.1).max(0.5);
        (lo - d, hi + d)
    } else {
        (lo - span * frac, hi + span * frac)
    };
    lo..hi
}

/// Logarithmic range (positive values) padded by a fraction of the decades.
fn padded_log(ext: Option<(f64, f64)>) -> Range<f64> {
    let (lo, hi) = ext.unwrap_or((1.0, 10.0));
    let (llo, lhi) = (lo.log10(), hi.log10());
    let span = lhi - llo;
    let (llo, lhi) = if span < MIN_DECADES {
        let mid = 0.5 * (llo + lhi);
        (mid - 0.5 * MIN_DECADES, mid + 0.5 * MIN_DECADES)
    } else {
        (llo - 0.05 * span, lhi + 0.05 * span)
    };
    10f64.powf(llo.max(-300.0))..10f64.powf(lhi.min(300.0))
}

/// Tick values for a log axis: `(labelled, grid-only)`.
fn log_ticks(r: &Range<f64>) -> (Vec<f64>, Vec<f64>) {
    let (lo, hi) = (r.start, r.end);
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return (Vec::new(), Vec::new());
    }
    let (e0, e1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let within = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
    let with_mantissas = |ms: &[f64]| -> Vec<f64> {
        (e0..=e1).flat_map(|e| ms.iter().map(move |m| m * 10f64.powi(e))).filter(within).collect()
    };
    let decades: Vec<f64> = with_mantissas(&[1.0]);
    let bold = if decades.len() >= 3 {
        let step = decades.len().div_ceil(7);
        decades.iter().copied().step_by(step).collect()
    } else {
        let t = with_mantissas(&[1.0, 2.0, 5.0]);
        if t.len() >= 3 {
            t
        } else {
            with_mantissas(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
        }
    };
    let light = if e1 - e0 <= 8 { with_mantissas(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]) } else { decades };
    (bold, light)
}

// ---------------------------------------------------------------------------
// Line panels

/// Several panels sharing one x-axis label, laid out in a grid of `columns` columns
/// (rows = ceil(panels/columns)); the whole figure has a title. Writes PNG.
///
/// Each cell is about 600x350 px. Non-finite points (and non-positive y values
/// on `log_y` panels) are skipped, breaking the line there. `columns == 0` is
/// treated as 1. Returns a [`PlotError`] if the file cannot be written. The same as
/// [`line_panels_with`] with the default [`LineOptions`] (no markers).
pub(crate) fn line_panels(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
    columns: usize,
) -> Result<(), PlotError> {
    line_panels_with(path, title, x_label, panels, columns, &LineOptions::default())
}

/// [`line_panels`] with drawing options, e.g. `LineOptions { markers: true }` for a marker at
/// every data point. Each panel carries its own title ([`Panel::title`]); `title` is the
/// figure's.
pub(crate) fn line_panels_with(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
    columns: usize,
    options: &LineOptions,
) -> Result<(), PlotError> {
    let layout = Layout::of(panels.len(), columns);
    render_png(path, layout.width, layout.height, |root| {
        draw_line_figure(&root, &layout, title, x_label, panels, options, Part::Whole).map(|_| ())
    })
}

/// The grid of a figure of line panels: `rows × cols` cells of `CELL_W × CELL_H` px under a
/// title band of `FIG_TITLE_H` px (the size before [`render_png`]'s clamp).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Layout {
    cols: usize,
    rows: usize,
    width: u32,
    height: u32,
}

impl Layout {
    fn of(n: usize, columns: usize) -> Layout {
        let cols = columns.clamp(1, n.max(1));
        let rows = n.div_ceil(cols).max(1);
        let width = CELL_W.saturating_mul(cols as u32);
        let height = CELL_H.saturating_mul(rows as u32).saturating_add(FIG_TITLE_H);
        Layout { cols, rows, width, height }
    }
}

/// Which part of a figure one drawing pass draws ([`line_panels_split`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Part {
    /// Everything.
    Whole,
    /// The title and the panels of the first `n` rows.
    Top(usize),
    /// The panels from row `n` on.
    Bottom(usize),
}

/// Draw `part` of the figure of `panels` in `layout` on `root`; returns the first pixel row
/// of the part's cells (the whole figure: 0).
fn draw_line_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    layout: &Layout,
    title: &str,
    x_label: &str,
    panels: &[Panel],
    options: &LineOptions,
    part: Part,
) -> Result<i32, Msg> {
    let (width, height) = (layout.width, layout.height);
    let (head, body) = root.split_vertically(FIG_TITLE_H);
    if !title.is_empty() && !matches!(part, Part::Bottom(_)) {
        let style = font(FIG_TITLE_SIZE).pos(Pos::new(HPos::Center, VPos::Center));
        head.draw_text(title, &style, (width as i32 / 2, FIG_TITLE_H as i32 / 2 + 2)).map_err(err("figure title"))?;
    }
    if panels.is_empty() {
        return body
            .draw_text(
                "(no panels)",
                &font(AXIS_LABEL_SIZE).pos(Pos::new(HPos::Center, VPos::Center)),
                (width as i32 / 2, (height - FIG_TITLE_H) as i32 / 2),
            )
            .map(|_| 0)
            .map_err(err("empty figure"));
    }
    let cells = body.split_evenly((layout.rows, layout.cols));
    let (first, last) = match part {
        Part::Whole => (0, panels.len()),
        Part::Top(rows) => (0, (rows * layout.cols).min(panels.len())),
        Part::Bottom(rows) => ((rows * layout.cols).min(panels.len()), panels.len()),
    };
    for (panel, cell) in panels.iter().zip(cells.iter()).take(last).skip(first) {
        draw_line_panel(cell, panel, x_label, options)?;
    }
    Ok(match part {
        Part::Whole => 0,
        Part::Top(rows) | Part::Bottom(rows) => {
            cells.get(rows * layout.cols).map_or(height as i32, |c| c.get_pixel_range().1.start)
        }
    })
}

/// The RGB pixel buffers of a figure of `line_panels_split`, made ahead of time (e.g. on a
/// thread while the figure's data are computed): the bundled font is parsed and the buffers'
/// memory is touched, so that drawing starts at once. The top pass's buffer is the whole
/// figure, white; the bottom pass's is black (zero, memory not touched yet): it is made white
/// from the first pixel row of its panels on when that pass starts (the calling thread has
/// time to spare then, the thread making the canvas may not).
#[derive(Debug)]
pub struct Canvas {
    width: u32,
    height: u32,
    /// Panel rows of the top pass.
    split: usize,
    /// First byte of the bottom pass's pixel rows.
    cut: usize,
    top: Vec<u8>,
    bottom: Vec<u8>,
}

impl Canvas {
    /// The canvas of a figure of `n` panels in `columns` columns (see `line_panels`).
    pub fn for_panels(n: usize, columns: usize) -> Canvas {
        let layout = Layout::of(n, columns);
        let (width, height) = clamped(layout.width, layout.height);
        // The font's error, if any, comes again when the figure is drawn.
        let _ = ensure_font();
        let bytes = width as usize * height as usize * 3;
        let mut top = vec![255u8; bytes];
        let split = layout.rows / 2;
        // The first pixel row of the bottom panels, from the layout on the top buffer (nothing
        // is drawn).
        let row = if (width, height) == (layout.width, layout.height) && n > 0 {
            let root = BitMapBackend::with_buffer(&mut top, (width, height)).into_drawing_area();
            let (_, body) = root.split_vertically(FIG_TITLE_H);
            let cells = body.split_evenly((layout.rows, layout.cols));
            cells.get(split * layout.cols).map_or(height as i32, |c| c.get_pixel_range().1.start)
        } else {
            0
        };
        let cut = row.clamp(0, height as i32) as usize * width as usize * 3;
        Canvas { width, height, split, cut, top, bottom: vec![0u8; bytes] }
    }
}

/// Pixel rows on each side of the cut between the passes of [`line_panels_split`] checked
/// for drawing of the other pass (a panel draws within its cell; a line or a glyph at its
/// edge would overhang by a few pixels at most).
const CHECKED_ROWS: usize = 64;

/// Whether every byte of `b` is `v` (in blocks, without a branch per byte).
fn all_bytes(b: &[u8], v: u8) -> bool {
    b.chunks(1 << 12).all(|c| c.iter().fold(0u8, |acc, &x| acc | (x ^ v)) == 0)
}

/// The figure's size as drawn: at least 64 px, at most `MAX_DIM`, each way.
fn clamped(width: u32, height: u32) -> (u32, u32) {
    (width.clamp(64, MAX_DIM), height.clamp(64, MAX_DIM))
}

/// [`line_panels`] drawn by two threads, with `beside` (other work of the caller, e.g.
/// writing tables) run first on the calling thread: a thread of its own draws the title and
/// the panels of the top half of the rows, the calling thread runs `beside` and then draws
/// the rest on a second buffer; the bottom rows are copied over and the figure is encoded and
/// written, unless `beside` failed (then no file is written). The pixels are those of
/// [`line_panels`]: each pass must have drawn only in its own rows (the other buffer's rows
/// are checked to be still white), else the bottom panels are drawn again over the top ones,
/// in [`line_panels`]'s order. `canvas` (from [`Canvas::for_panels`] with the same
/// `panels.len()` and `columns`) saves making the buffers here. Returns `beside`'s result and
/// the figure's.
///
/// The bottom pass's buffer is black above its rows: a pass that drew there in anything but
/// black would show, and so would the top pass's drawing in any colour but white below its
/// rows (64 rows on each side of the cut are checked). Neither happens (a panel
/// draws within its cell: caption, axes and legend inside); tests compare the two ways of
/// drawing.
pub(crate) fn line_panels_split<T, E>(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
    columns: usize,
    canvas: Option<Canvas>,
    beside: impl FnOnce() -> Result<T, E>,
) -> (Result<T, E>, Result<(), PlotError>) {
    let layout = Layout::of(panels.len(), columns);
    let (width, height) = clamped(layout.width, layout.height);
    let fail = |reason: String| PlotError { path: path.to_path_buf(), reason };
    let canvas = canvas.filter(|c| (c.width, c.height) == (width, height));
    if layout.rows < 2 || (width, height) != (layout.width, layout.height) {
        let done = beside();
        let drawn = if done.is_ok() { line_panels(path, title, x_label, panels, columns) } else { Ok(()) };
        return (done, drawn);
    }
    if let Err(e) = check_parent(path).and_then(|()| ensure_font().map_err(fail)) {
        return (beside(), Err(e));
    }
    let Canvas { split, cut, mut top, mut bottom, .. } =
        canvas.unwrap_or_else(|| Canvas::for_panels(panels.len(), columns));
    let options = LineOptions::default();
    let pass = |buf: &mut Vec<u8>, part: Part| {
        draw_on(buf, (width, height), |root| draw_line_figure(&root, &layout, title, x_label, panels, &options, part))
    };
    let (done, drawn_top, drawn_bottom, fed) = std::thread::scope(|s| {
        // The top pass's rows above the cut are the figure's unless a pass strayed (then
        // the figure is encoded anew): this thread filters and compresses them meanwhile.
        let top_pass = s.spawn(|| {
            let drawn = pass(&mut top, Part::Top(split));
            let row = width as usize * 3;
            let fed = drawn.is_ok().then(|| PaethStream::new(row, top.len()).ok()).flatten().and_then(|mut f| {
                f.feed(&top, cut / row).ok()?;
                Some(f)
            });
            (drawn, fed)
        });
        let done = beside();
        let drawn_bottom = if done.is_ok() {
            bottom[cut..].fill(255);
            pass(&mut bottom, Part::Bottom(split))
        } else {
            Ok(0)
        };
        let (drawn_top, fed) = top_pass.join().unwrap_or_else(|_| (Err("plotting backend panicked".to_string()), None));
        (done, drawn_top, drawn_bottom, fed)
    });
    if done.is_err() {
        return (done, Ok(()));
    }
    let result = (|| {
        let row = drawn_top.map_err(fail)?;
        drawn_bottom.map_err(fail)?;
        let same_cut = row.clamp(0, height as i32) as usize * width as usize * 3 == cut;
        // The rows next to the cut, where a pass that strayed would show.
        let near = CHECKED_ROWS * width as usize * 3;
        let (below, above) = (&top[cut..(cut + near).min(top.len())], &bottom[cut.saturating_sub(near)..cut]);
        if same_cut && all_bytes(below, 255) && all_bytes(above, 0) {
            top[cut..].copy_from_slice(&bottom[cut..]);
            encode_fed_and_write(path, width, height, &top, fed)
        } else {
            // A pass drew beyond its rows: the bottom panels again, over the top ones.
            pass(&mut top, Part::Bottom(split)).map_err(fail)?;
            encode_and_write(path, width, height, &top)
        }
    })();
    (done, result)
}

/// The check of [`render_png`] on the output location: its folder exists.
fn check_parent(path: &Path) -> Result<(), PlotError> {
    let missing_parent = path.parent().filter(|p| !p.as_os_str().is_empty() && !p.is_dir());
    match missing_parent {
        Some(parent) => Err(PlotError {
            path: path.to_path_buf(),
            reason: format!("parent directory {} does not exist", parent.display()),
        }),
        None => Ok(()),
    }
}

/// Draw with `draw` on the RGB buffer `buf` of `size`; a panic of the backend is an error.
fn draw_on<F, R>(buf: &mut [u8], size: (u32, u32), draw: F) -> Result<R, Msg>
where
    F: FnOnce(Root<'_>) -> Result<R, Msg>,
{
    let drawn = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let root = Quick::new(BitMapBackend::with_buffer(buf, size)).into_drawing_area();
        let r = draw(root.clone())?;
        root.present().map_err(err("finish drawing"))?;
        Ok(r)
    }));
    drawn.unwrap_or_else(|_| Err("plotting backend panicked".to_string()))
}

/// Contiguous runs of drawable points of one series.
fn runs(points: &[(f64, f64)], log_y: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() && (!log_y || y > 0.0) {
            cur.push((x, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn draw_line_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel,
    x_label: &str,
    options: &LineOptions,
) -> Result<(), Msg> {
    let series_runs: Vec<Vec<Vec<(f64, f64)>>> = panel.series.iter().map(|s| runs(&s.points, panel.log_y)).collect();
    let all = || series_runs.iter().flatten().flatten();
    let xext = extent(all().map(|p| p.0));
    let yext = extent(all().map(|p| p.1));
    let x_range = padded_linear(xext, 0.0);
    let legend_pos = {
        let labels: Vec<&str> = panel.series.iter().map(|s| s.label.as_str()).filter(|l| !l.is_empty()).collect();
        let y_range = if panel.log_y { padded_log(yext) } else { padded_linear(yext, 0.06) };
        best_legend_corner(&series_runs, &x_range, &y_range, panel.log_y, &labels)
    };
    if panel.log_y {
        let span = 0.0;
        let y_range = padded_log(yext);
        draw_panel_with(
            area,
            panel,
            x_label,
            x_range,
            {
                let (bold, light) = log_ticks(&y_range);
                y_range.log_scale().with_key_points(bold).with_light_points(light)
            },
            &series_runs,
            (legend_pos, span, options),
        )
    } else {
        let y_range = padded_linear(yext, 0.06);
        let span = y_range.end - y_range.start;
        draw_panel_with(area, panel, x_label, x_range, y_range, &series_runs, (legend_pos, span, options))
    }
}

fn draw_panel_with<DB, Y>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel,
    x_label: &str,
    x_range: Range<f64>,
    y_spec: Y,
    series_runs: &[Vec<Vec<(f64, f64)>>],
    (legend_pos, y_span, options): (SeriesLabelPosition, f64, &LineOptions),
) -> Result<(), Msg>
where
    DB: DrawingBackend,
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let x_span = x_range.end - x_range.start;
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, font(PANEL_TITLE_SIZE))
        .margin(10)
        .margin_right(22)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x_range, y_spec)
        .map_err(err("panel layout"))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .axis_desc_style(font(AXIS_LABEL_SIZE))
        .label_style(font(TICK_SIZE))
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&|v| fmt_tick(*v, x_span))
        .y_label_formatter(&|v| fmt_tick(*v, y_span))
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(BLACK.mix(0.04))
        .draw()
        .map_err(err("panel axes"))?;

    let mut any_label = false;
    let mut slot = 0;
    let mut last_colour = LIMIT_GREY;
    for (series, rs) in panel.series.iter().zip(series_runs) {
        let limit = series.style == LineStyle::Limit;
        let c = if limit {
            last_colour
        } else {
            slot += 1;
            last_colour = colour(slot - 1);
            last_colour
        };
        let style = c.stroke_width(if limit { LIMIT_LINE_WIDTH } else { LINE_WIDTH });
        let markers = options.markers && !limit;
        // Draw the runs; the legend entry is attached to the first (possibly
        // empty) element so that series without data still appear in it.
        let mut first = true;
        let empty = [Vec::new()];
        let rs: &[Vec<(f64, f64)>] = if rs.is_empty() { &empty } else { rs };
        for run in rs {
            let pts = run.clone();
            if markers || run.len() == 1 {
                chart
                    .draw_series(run.iter().map(|p| Circle::new(*p, MARKER_RADIUS, c.filled())))
                    .map_err(err("marker"))?;
            }
            let anno = match series.style {
                LineStyle::Solid => chart.draw_series(LineSeries::new(pts, style)).map_err(err("line"))?,
                LineStyle::Dashed => {
                    chart.draw_series(DashedLineSeries::new(pts, 9, 6, style)).map_err(err("dashed line"))?
                }
                LineStyle::Limit => {
                    chart.draw_series(DashedLineSeries::new(pts, 5, 5, style)).map_err(err("limit line"))?
                }
            };
            if first && !series.label.is_empty() {
                any_label = true;
                let dashed = series.style != LineStyle::Solid;
                // Legend sample: two segments, with a gap when dashed; a dot when marked.
                let (e1, s2) = if dashed { (7, 11) } else { (9, 9) };
                anno.label(series.label.as_str()).legend(move |(x, y)| {
                    let dot = c.mix(if markers { 1.0 } else { 0.0 }).filled();
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (e1, 0)], style)
                        + PathElement::new(vec![(s2, 0), (18, 0)], style)
                        + Circle::new((9, 0), MARKER_RADIUS - 1, dot)
                });
            }
            first = false;
        }
    }
    if any_label {
        chart
            .configure_series_labels()
            .position(legend_pos)
            .label_font(font(LEGEND_SIZE))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(err("legend"))?;
    }
    Ok(())
}

/// The step (a fraction of the plot's width and height) at which [`best_legend_corner`]
/// samples a line between its points.
const LEGEND_STEP: f64 = 0.02;

/// Picks the plot corner whose legend-sized box covers the fewest data samples.
fn best_legend_corner(
    series_runs: &[Vec<Vec<(f64, f64)>>],
    x: &Range<f64>,
    y: &Range<f64>,
    log_y: bool,
    labels: &[&str],
) -> SeriesLabelPosition {
    use SeriesLabelPosition::{LowerLeft, LowerRight, UpperLeft, UpperRight};
    if labels.is_empty() {
        return UpperRight;
    }
    // Approximate plot area of one cell and legend size, in pixels.
    let (plot_w, plot_h) = (f64::from(CELL_W) - 110.0, f64::from(CELL_H) - 110.0);
    let longest = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    let bw = ((longest as f64 * 8.5 + 50.0) / plot_w).min(1.0);
    let bh = ((labels.len() as f64 * 19.0 + 14.0) / plot_h).min(1.0);
    let ty = |v: f64| if log_y { v.log10() } else { v };
    let (x0, xs) = (x.start, x.end - x.start);
    let (y0, ys) = (ty(y.start), ty(y.end) - ty(y.start));
    let norm = |(px, py): (f64, f64)| ((px - x0) / xs, (ty(py) - y0) / ys);
    // (position, x-interval, y-interval) in normalised coordinates.
    let corners = [
        (UpperRight, (1.0 - bw, 1.0), (1.0 - bh, 1.0)),
        (UpperLeft, (0.0, bw), (1.0 - bh, 1.0)),
        (LowerRight, (1.0 - bw, 1.0), (0.0, bh)),
        (LowerLeft, (0.0, bw), (0.0, bh)),
    ];
    let mut hits = [0usize; 4];
    let mut count = |p: (f64, f64)| {
        for (h, (_, (xa, xb), (ya, yb))) in hits.iter_mut().zip(corners.iter()) {
            if p.0 >= *xa && p.0 <= *xb && p.1 >= *ya && p.1 <= *yb {
                *h += 1;
            }
        }
    };
    for run in series_runs.iter().flatten() {
        let mut prev: Option<(f64, f64)> = None;
        for &pt in run {
            let q = norm(pt);
            if let Some(p) = prev {
                // Subdivide long segments so sparse lines are still seen. A dense line's
                // segments are shorter than a step (nothing to add): told apart without the
                // square root.
                let (dx, dy) = (q.0 - p.0, q.1 - p.1);
                let short = dx * dx + dy * dy < LEGEND_STEP * LEGEND_STEP * 0.999;
                if !short {
                    let len = dx.hypot(dy);
                    let steps = if len.is_finite() { (len / LEGEND_STEP).ceil().min(200.0) as usize } else { 1 };
                    for i in 1..steps {
                        let t = i as f64 / steps as f64;
                        count((p.0 + t * dx, p.1 + t * dy));
                    }
                }
            }
            count(q);
            prev = Some(q);
        }
    }
    let best = (0..4).min_by_key(|&i| hits[i]).unwrap_or(0);
    match best {
        1 => UpperLeft,
        2 => LowerRight,
        3 => LowerLeft,
        _ => UpperRight,
    }
}

// ---------------------------------------------------------------------------
// Grouped bars

/// Grouped bar chart: one group of bars per category (e.g. a muscle), one bar per group member
/// (e.g. a resolver), legend naming the members. `members[k] = (name, values)` with values.len() == categories.len().
///
/// Member `k` gets colour `k` of the built-in palette. Non-finite values are
/// left out (no bar). A length mismatch between a member's values and
/// `categories` is reported as a [`PlotError`], as is any write failure.
pub(crate) fn grouped_bars(
    path: &Path,
    title: &str,
    y_label: &str,
    categories: &[String],
    members: &[(String, Vec<f64>)],
) -> Result<(), PlotError> {
    if let Some((name, v)) = members.iter().find(|(_, v)| v.len() != categories.len()) {
        return Err(PlotError {
            path: path.to_path_buf(),
            reason: format!("member {name:?} has {} values but there are {} categories", v.len(), categories.len()),
        });
    }
    let n_cat = categories.len();
    let n_mem = members.len().max(1);
    let longest = categories.iter().map(|c| c.chars().count()).max().unwrap_or(0);
    let slot = (n_mem as u32 * 20 + 30).max(longest as u32 * 9 + 14).max(60);
    let width = (slot.saturating_mul(n_cat as u32) + 140).max(760);
    let height = 480;
    let yext = extent(members.iter().flat_map(|(_, v)| v.iter().copied()).chain([0.0]));
    let y_range = padded_linear(yext, 0.06);
    // Head room so the legend (upper right) does not cover bars.
    let plot_h = f64::from(height) - 130.0;
    let legend_frac = if members.is_empty() { 0.0 } else { ((members.len() as f64 * 19.0 + 24.0) / plot_h).min(0.6) };
    let y_range = if y_range.end > 0.0 {
        y_range.start..y_range.start + (y_range.end - y_range.start) / (1.0 - legend_frac)
    } else {
        y_range
    };

    let y_span = y_range.end - y_range.start;

    render_png(path, width, height, |root| {
        let mut chart = ChartBuilder::on(&root)
            .caption(title, font(FIG_TITLE_SIZE - 2.0))
            .margin(14)
            .margin_right(24)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(CategoryAxis { n: n_cat.max(1) }, y_range)
            .map_err(err("chart layout"))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .y_desc(y_label)
            .axis_desc_style(font(AXIS_LABEL_SIZE))
            .label_style(font(TICK_SIZE))
            .x_labels(n_cat.max(1))
            .y_labels(8)
            .x_label_formatter(&|v| {
                let i = v.round();
                if i >= 0.0 && (i as usize) < n_cat {
                    categories[i as usize].clone()
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|v| fmt_tick(*v, y_span))
            .bold_line_style(BLACK.mix(0.12))
            .light_line_style(BLACK.mix(0.04))
            .draw()
            .map_err(err("axes"))?;

        // Baseline at zero when the range straddles it.
        if y_range_straddles_zero(&chart) {
            chart
                .draw_series(LineSeries::new(
                    [(-0.5, 0.0), (n_cat.max(1) as f64 - 0.5, 0.0)],
                    BLACK.mix(0.6).stroke_width(1),
                ))
                .map_err(err("zero line"))?;
        }

        let group_w = 0.8;
        let bar_w = group_w / n_mem as f64;
        for (k, (name, values)) in members.iter().enumerate() {
            let c = colour(k);
            let x0 = -group_w / 2.0 + k as f64 * bar_w;
            let bars: Vec<Rectangle<(f64, f64)>> = values
                .iter()
                .enumerate()
                .filter(|(_, v)| v.is_finite())
                .map(|(i, &v)| {
                    let l = i as f64 + x0 + bar_w * 0.06;
                    let r = i as f64 + x0 + bar_w * 0.94;
                    Rectangle::new([(l, 0.0), (r, v)], c.filled())
                })
                .collect();
            chart
                .draw_series(bars)
                .map_err(err("bars"))?
                .label(name.as_str())
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], c.filled()));
        }
        if !members.is_empty() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font(font(LEGEND_SIZE))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.4))
                .draw()
                .map_err(err("legend"))?;
        }
        Ok(())
    })
}

fn y_range_straddles_zero<DB: DrawingBackend, X: plotters::coord::ranged1d::Ranged>(
    chart: &ChartContext<'_, DB, Cartesian2d<X, RangedCoordf64>>,
) -> bool {
    let r = chart.y_range();
    r.start < 0.0 && r.end > 0.0
}

/// Category x axis: `n` slots centred on `0, 1, .., n-1`, one tick per slot.
struct CategoryAxis {
    n: usize,
}

impl Ranged for CategoryAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let t = (value + 0.5) / self.n as f64;
        let px = f64::from(limit.0) + t * f64::from(limit.1 - limit.0);
        px.round().clamp(-1e6, 1e6) as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.max_num_points() == 0 {
            return Vec::new();
        }
        (0..self.n).map(|i| i as f64).collect()
    }

    fn range(&self) -> Range<f64> {
        -0.5..(self.n as f64 - 0.5)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel(style: LineStyle) -> Panel {
        Panel {
            title: "sweep".into(),
            y_label: "share".into(),
            series: vec![
                Series { label: "a".into(), points: vec![(0.1, 0.2), (0.4, 0.5), (1.0, 0.3)], style: LineStyle::Solid },
                Series { label: "limit".into(), points: vec![(0.1, 0.45), (1.0, 0.45)], style },
            ],
            log_y: false,
        }
    }

    #[test]
    fn markers_and_limit_lines_are_drawn() {
        let dir = std::env::temp_dir().join(format!("sinew-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (plain, marked) = (dir.join("plain.png"), dir.join("marked.png"));
        let panels = [panel(LineStyle::Limit)];
        line_panels(&plain, "t", "x", &panels, 1).unwrap();
        line_panels_with(&marked, "t", "x", &panels, 1, &LineOptions { markers: true }).unwrap();
        let (a, b) = (std::fs::read(&plain).unwrap(), std::fs::read(&marked).unwrap());
        assert!(a.starts_with(b"\x89PNG") && b.starts_with(b"\x89PNG"));
        assert_ne!(a, b, "markers change the figure");
        let left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
            .collect();
        assert!(left.is_empty());
    }

    fn pixels(path: &Path) -> Vec<u8> {
        let mut reader = png::Decoder::new(std::fs::File::open(path).unwrap()).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        buf
    }

    #[test]
    fn figures_drawn_by_two_threads_have_the_pixels_of_one() {
        let dir = std::env::temp_dir().join(format!("sinew-plot-split-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let wide = |k: usize| Panel {
            title: format!("panel {k}"),
            y_label: "activation".into(),
            series: vec![
                Series {
                    label: format!("muscle {k} with a long name"),
                    points: (0..200).map(|i| (i as f64 * 0.01, (i as f64 * 0.05 + k as f64).sin())).collect(),
                    style: LineStyle::Solid,
                },
                Series { label: "other".into(), points: vec![(0.0, 1.0), (2.0, -1.0)], style: LineStyle::Dashed },
            ],
            log_y: false,
        };
        for (n, columns) in [(3, 2), (4, 2), (5, 2), (2, 1), (7, 3), (1, 1)] {
            let panels: Vec<Panel> = (0..n).map(wide).collect();
            let (one, two) = (dir.join(format!("one{n}.png")), dir.join(format!("two{n}.png")));
            line_panels(&one, "A title", "time (s)", &panels, columns).unwrap();
            let canvas = (n % 2 == 1).then(|| Canvas::for_panels(n, columns));
            let (done, drawn) =
                line_panels_split(&two, "A title", "time (s)", &panels, columns, canvas, || Ok::<_, ()>(n));
            assert_eq!(done, Ok(n));
            drawn.unwrap();
            assert!(pixels(&one) == pixels(&two), "{n} panels in {columns} columns");
            // The top half's rows compressed on its thread: the same file.
            assert!(std::fs::read(&one).unwrap() == std::fs::read(&two).unwrap(), "{n} panels, bytes");
        }
        // A failure beside: no figure.
        let none = dir.join("none.png");
        let (done, drawn) = line_panels_split(&none, "t", "x", &[wide(0), wide(1)], 1, None, || Err::<(), _>("no"));
        assert_eq!((done, drawn), (Err("no"), Ok(())));
        assert!(!none.exists());
    }

    /// The RGB pixels of `panels` drawn by `draw_line_figure` on plotters' bitmap backend,
    /// with [`Quick`]'s shortcuts or without.
    fn drawn(panels: &[Panel], columns: usize, quick: bool) -> Vec<u8> {
        ensure_font().unwrap();
        let layout = Layout::of(panels.len(), columns);
        let mut buf = vec![255u8; layout.width as usize * layout.height as usize * 3];
        let size = (layout.width, layout.height);
        let options = LineOptions::default();
        let (title, x_label) = ("A title", "time (s)");
        if quick {
            draw_on(&mut buf, size, |root| {
                draw_line_figure(&root, &layout, title, x_label, panels, &options, Part::Whole)
            })
            .unwrap();
        } else {
            let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
            draw_line_figure(&root, &layout, title, x_label, panels, &options, Part::Whole).unwrap();
            root.present().unwrap();
        }
        buf
    }

    #[test]
    fn the_quick_backend_draws_the_pixels_of_plotters() {
        // A dense, jagged line (several points to a pixel column, as a 1300-record trace), a
        // dashed one, a steep one, a log panel, limits: every polygon and text of a figure.
        let jagged = |k: usize| Panel {
            title: format!("muscle_{k}_r and muscle_{k}_l"),
            y_label: "activation".into(),
            series: vec![
                Series { label: "a_max = 1".into(), points: vec![(0.0, 1.0), (1.3, 1.0)], style: LineStyle::Limit },
                Series {
                    label: format!("muscle_{k}_r"),
                    points: (0..1300)
                        .map(|i| {
                            let t = i as f64 * 1e-3;
                            (t, 0.5 + 0.45 * (t * (7.0 + k as f64)).sin() + 0.01 * ((i * 7919) % 13) as f64)
                        })
                        .collect(),
                    style: LineStyle::Solid,
                },
                Series {
                    label: format!("muscle_{k}_l"),
                    points: (0..1300).map(|i| (i as f64 * 1e-3, ((i / 100) % 2) as f64)).collect(),
                    style: LineStyle::Dashed,
                },
            ],
            log_y: k == 2,
        };
        let panels: Vec<Panel> = (0..3).map(jagged).collect();
        let plain = drawn(&panels, 2, false);
        // Twice: the texts are rendered the first time and come from the cache the second.
        for pass in 0..2 {
            assert!(drawn(&panels, 2, true) == plain, "pass {pass}");
        }
    }

    #[test]
    fn polygons_are_filled_as_plotters_fills_them() {
        // Outlines of thick lines of every direction and density, and plain polygons, on both
        // sweeps (wide and tall).
        let (w, h) = (160u32, 120u32);
        let mut shapes: Vec<Vec<BackendCoord>> = vec![
            vec![(10, 10), (150, 12), (80, 110)],
            vec![(20, 5), (25, 115), (30, 6), (35, 110)],
            vec![(5, 60), (155, 60), (155, 61), (5, 61)],
        ];
        for (k, step) in [(1usize, 1i32), (3, 2), (7, 1)] {
            let line: Vec<BackendCoord> = (0..140)
                .map(|i| (10 + i / step, 60 + ((i as f64 * 0.05 * k as f64).sin() * 50.0) as i32 + (i * 31 % 3)))
                .collect();
            shapes.push(plotters_backend::rasterizer::polygonize(&line, 2));
            let tall: Vec<BackendCoord> = line.iter().map(|&(x, y)| (y + 20, x)).collect();
            shapes.push(plotters_backend::rasterizer::polygonize(&tall, 3));
        }
        let colour = BackendColor { alpha: 1.0, rgb: (31, 119, 180) };
        for (n, shape) in shapes.iter().enumerate() {
            let (mut a, mut b) = (vec![255u8; (w * h * 3) as usize], vec![255u8; (w * h * 3) as usize]);
            {
                let mut plain = BitMapBackend::with_buffer(&mut a, (w, h));
                plotters_backend::rasterizer::fill_polygon(&mut plain, shape, &colour).unwrap();
            }
            {
                let mut quick = BitMapBackend::with_buffer(&mut b, (w, h));
                fill_polygon(&mut quick, shape, &colour).unwrap();
            }
            assert!(a.iter().any(|&v| v != 255), "shape {n} draws");
            assert!(a == b, "shape {n}");
        }
    }

    #[test]
    fn edges_are_sorted_by_line_as_sort_by_key_sorts_them() {
        // Ties in order of first appearance (stable); keys of a short span (counted) and of
        // a long one (sorted).
        for (n, spread) in [(3000usize, 400i32), (50, 1_000_000), (1, 5)] {
            let edges: Vec<(i32, usize)> = (0..n).map(|i| (((i * 7919) % 613) as i32 * spread / 613 - 7, i)).collect();
            let (low, high) = (edges.iter().map(|e| e.0).min().unwrap(), edges.iter().map(|e| e.0).max().unwrap());
            let mut expected = edges.clone();
            expected.sort_by_key(|e| e.0);
            assert_eq!(sorted_by_line(edges, |e| e.0, low, high), expected, "{n} edges over {spread}");
        }
    }

    /// PNG bytes of `rgb` from the `png` crate alone.
    fn png_crate_bytes(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        let mut writer = png_encoder(&mut out, width, height).write_header().unwrap();
        writer.write_image_data(rgb).unwrap();
        writer.finish().unwrap();
        out
    }

    #[test]
    fn figures_are_encoded_as_the_png_crate_encodes_them() {
        // A figure (flat areas, lines, text), noise (stored, not deflated) and odd widths.
        let panels = [panel(LineStyle::Dashed), panel(LineStyle::Limit)];
        let layout = Layout::of(panels.len(), 1);
        let figure = drawn(&panels, 1, true);
        let mut seed = 12345u32;
        let mut noise = |n: usize| -> Vec<u8> {
            (0..n)
                .map(|_| {
                    seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
                    (seed >> 16) as u8
                })
                .collect()
        };
        let striped: Vec<u8> = (0..67 * 5 * 3).map(|i| if (i / 3) % 67 < 40 { 255 } else { (i % 7) as u8 }).collect();
        let cases = [
            (layout.width, layout.height, figure),
            (64, 64, noise(64 * 64 * 3)),
            (67, 5, striped),
            (1, 3, vec![9, 200, 3, 9, 200, 3, 0, 0, 1]),
        ];
        for (w, h, rgb) in &cases {
            let expected = png_crate_bytes(*w, *h, rgb);
            assert!(encode_png(*w, *h, rgb, None).unwrap() == expected, "{w} × {h}");
            // The first rows fed ahead (as the top pass of a split figure does).
            let row = *w as usize * 3;
            let mut fed = PaethStream::new(row, rgb.len()).unwrap();
            fed.feed(rgb, *h as usize / 2).unwrap();
            assert!(encode_png(*w, *h, rgb, Some(fed)).unwrap() == expected, "{w} × {h}, fed");
        }
        assert!(encode_png(2, 2, &[0; 11], None).is_err());
    }

    #[test]
    fn a_missing_folder_is_a_plot_error() {
        let e = line_panels(Path::new("/nonexistent-sinew-dir/x.png"), "t", "x", &[panel(LineStyle::Dashed)], 1)
            .unwrap_err();
        assert!(e.reason.contains("does not exist"), "{e}");
    }
}
