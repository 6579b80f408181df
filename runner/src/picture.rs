//! Pictures a person would want to look at: a scalar field (slope map, cost map, cost grid)
//! colour-mapped and upscaled, with a title, a colour bar with ticks and units, a swatch for
//! unknown cells and free-text notes, drawn with the 8x8 `font8x8` glyphs.
//!
//! Layout (white background, 16 px margins):
//!
//! ```text
//!  TITLE (16 px glyphs)
//!  +-----------------+   +--+ - 1
//!  |                 |   |  |
//!  |   the field,    |   |  | - 0.5      <- colour bar, max at the top
//!  |   scale x scale |   |  |
//!  |   per cell      |   +--+ - 0
//!  +-----------------+   units
//!                        [#] unknown label
//!  note line 1
//!  note line 2
//! ```
//!
//! Unknown values (NaN) are drawn mid grey with a subtle 4-pixel checker, which no colour map
//! here produces, so they cannot be mistaken for a cost. Values outside `[min, max]` clamp to
//! the ends of the colour map (so do +/- infinity).

use regolith_io::png_io::RgbImage;
pub use regolith_io::text::{draw_text, text_width, GLYPH};

/// A colour map from `[0, 1]` to RGB, defined by a few control points interpolated linearly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Colormap {
    /// Perceptually uniform dark purple -> blue -> green -> yellow (matplotlib's viridis, sampled).
    Viridis,
    /// Rainbow-like dark blue -> cyan -> green -> yellow -> red -> dark red (Google's turbo, sampled).
    Turbo,
    /// Traversability cost: green (0, traversable) -> yellow -> red (1, untraversable).
    CostGreenRed,
}

type Stop = (f32, [u8; 3]);

const VIRIDIS: &[Stop] = &[
    (0.0, [68, 1, 84]),
    (0.125, [71, 44, 122]),
    (0.25, [59, 81, 139]),
    (0.375, [44, 113, 142]),
    (0.5, [33, 144, 141]),
    (0.625, [39, 173, 129]),
    (0.75, [92, 200, 99]),
    (0.875, [170, 220, 50]),
    (1.0, [253, 231, 37]),
];

const TURBO: &[Stop] = &[
    (0.0, [48, 18, 59]),
    (0.1, [73, 88, 221]),
    (0.2, [47, 158, 245]),
    (0.3, [39, 215, 195]),
    (0.4, [78, 249, 131]),
    (0.5, [150, 250, 80]),
    (0.6, [223, 220, 50]),
    (0.7, [255, 163, 35]),
    (0.8, [244, 92, 23]),
    (0.9, [184, 32, 8]),
    (1.0, [122, 4, 3]),
];

const COST_GREEN_RED: &[Stop] = &[
    (0.0, [26, 152, 80]),
    (0.25, [145, 207, 96]),
    (0.5, [250, 220, 60]),
    (0.75, [245, 140, 50]),
    (1.0, [215, 25, 28]),
];

impl Colormap {
    fn stops(self) -> &'static [Stop] {
        match self {
            Colormap::Viridis => VIRIDIS,
            Colormap::Turbo => TURBO,
            Colormap::CostGreenRed => COST_GREEN_RED,
        }
    }

    /// The colour at `t` (clamped to `[0, 1]`; NaN gives the low end).
    pub fn rgb(self, t: f32) -> [u8; 3] {
        let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
        let stops = self.stops();
        for w in stops.windows(2) {
            let ((t0, c0), (t1, c1)) = (w[0], w[1]);
            if t <= t1 {
                let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
                let mut out = [0u8; 3];
                for k in 0..3 {
                    let v = c0[k] as f32 + f * (c1[k] as f32 - c0[k] as f32);
                    out[k] = v.round().clamp(0.0, 255.0) as u8;
                }
                return out;
            }
        }
        stops[stops.len() - 1].1
    }
}

/// A scalar field, row-major, `values.len() == width * height`; NaN means unknown.
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    pub width: usize,
    pub height: usize,
    pub values: &'a [f32],
}

/// How to draw a [`Field`].
#[derive(Debug, Clone, Copy)]
pub struct PictureSpec<'a> {
    /// Drawn at the top with 16 px glyphs; empty for none.
    pub title: &'a str,
    /// Written under the colour bar, e.g. "deg" or "cost"; empty for none.
    pub units: &'a str,
    /// Value drawn with the low end of the colour map.
    pub min: f32,
    /// Value drawn with the high end of the colour map (must exceed `min`, else every known value
    /// gets the low-end colour).
    pub max: f32,
    pub colormap: Colormap,
    /// Values to mark and label on the colour bar; those outside `[min, max]` are skipped.
    pub ticks: &'a [f32],
    /// Each cell becomes a `scale` x `scale` block (0 is treated as 1).
    pub scale: usize,
    /// Label of the unknown-value swatch, e.g. "unknown"; empty to leave the swatch out.
    pub unknown_label: &'a str,
    /// Draw row 0 of the field at the bottom (for grids whose row index grows upwards).
    pub flip_vertical: bool,
    /// Extra lines under the picture, e.g. "forward is up".
    pub notes: &'a [&'a str],
}

const MARGIN: usize = 16;
const TITLE_SCALE: usize = 2;
const LINE: usize = 12;
const BAR_W: usize = 18;
const BAR_MIN_H: usize = 128;
const LEGEND_GAP: usize = 20;
const TICK_LEN: usize = 5;
const SWATCH: usize = 16;
const CHECKER: usize = 4;

const WHITE: [u8; 3] = [255, 255, 255];
const INK: [u8; 3] = [25, 25, 25];
const FRAME: [u8; 3] = [90, 90, 90];
/// The two greys of the unknown-value checker.
pub const UNKNOWN_GREYS: [[u8; 3]; 2] = [[120, 120, 120], [138, 138, 138]];

fn fill_rect(img: &mut RgbImage, x: usize, y: usize, w: usize, h: usize, rgb: [u8; 3]) {
    for yy in y..y + h {
        for xx in x..x + w {
            img.put(xx, yy, rgb);
        }
    }
}

/// A 1-pixel frame just outside the rectangle (`x`, `y`, `w`, `h`).
fn frame_rect(img: &mut RgbImage, x: usize, y: usize, w: usize, h: usize, rgb: [u8; 3]) {
    if x == 0 || y == 0 {
        return;
    }
    fill_rect(img, x - 1, y - 1, w + 2, 1, rgb);
    fill_rect(img, x - 1, y + h, w + 2, 1, rgb);
    fill_rect(img, x - 1, y - 1, 1, h + 2, rgb);
    fill_rect(img, x + w, y - 1, 1, h + 2, rgb);
}

fn unknown_grey(px: usize, py: usize) -> [u8; 3] {
    UNKNOWN_GREYS[(px / CHECKER + py / CHECKER) % 2]
}

/// Formats a tick value compactly: "0", "0.25", "30", "-1.5", "1e-05".
pub fn format_tick(v: f32) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let a = v.abs();
    if !(1e-4..1e7).contains(&a) {
        return format!("{v:e}");
    }
    // Up to 4 decimals, trailing zeros dropped; enough for any tick a person would choose.
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

fn unit_value(v: f32, min: f32, max: f32) -> f32 {
    let d = max - min;
    if d.is_finite() && d > 0.0 {
        ((v - min) / d).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

struct Layout {
    width: usize,
    height: usize,
    scale: usize,
    field_x: usize,
    field_y: usize,
    field_w: usize,
    field_h: usize,
    legend_x: usize,
    bar_h: usize,
    units_y: usize,
    swatch_y: usize,
    notes_y: usize,
}

fn layout(field: &Field, spec: &PictureSpec) -> Layout {
    let scale = spec.scale.max(1);
    let field_w = field.width * scale;
    let field_h = field.height * scale;
    let field_x = MARGIN;
    let field_y = if spec.title.is_empty() {
        MARGIN
    } else {
        MARGIN + GLYPH * TITLE_SCALE + 12
    };
    let legend_x = field_x + field_w + LEGEND_GAP;
    let bar_h = field_h.max(BAR_MIN_H);
    let labels_w = spec
        .ticks
        .iter()
        .filter(|t| **t >= spec.min && **t <= spec.max)
        .map(|t| text_width(&format_tick(*t), 1))
        .max()
        .unwrap_or(0);
    let mut legend_w = BAR_W + TICK_LEN + 3 + labels_w;
    let mut y = field_y + bar_h + 10;
    let units_y = y;
    if !spec.units.is_empty() {
        legend_w = legend_w.max(text_width(spec.units, 1));
        y += GLYPH + 10;
    }
    let swatch_y = y;
    if !spec.unknown_label.is_empty() {
        legend_w = legend_w.max(SWATCH + 6 + text_width(spec.unknown_label, 1));
        y += SWATCH;
    }
    let content_bottom = (field_y + field_h).max(y);
    let notes_y = content_bottom + 14;
    let height = if spec.notes.is_empty() {
        content_bottom + MARGIN
    } else {
        notes_y + spec.notes.len() * LINE - 4 + MARGIN
    };
    let notes_w = spec
        .notes
        .iter()
        .map(|n| text_width(n, 1))
        .max()
        .unwrap_or(0);
    let width = (legend_x + legend_w + MARGIN)
        .max(2 * MARGIN + text_width(spec.title, TITLE_SCALE))
        .max(2 * MARGIN + notes_w);
    Layout {
        width,
        height,
        scale,
        field_x,
        field_y,
        field_w,
        field_h,
        legend_x,
        bar_h,
        units_y,
        swatch_y,
        notes_y,
    }
}

/// Where [`render_picture`] puts things, in picture pixels: rectangles are (x, y, w, h).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PictureLayout {
    /// Size of the whole picture.
    pub width: usize,
    pub height: usize,
    /// The upscaled field.
    pub field: (usize, usize, usize, usize),
    /// The colour bar (top row = `max`, bottom row = `min`).
    pub colour_bar: (usize, usize, usize, usize),
    /// The unknown-value swatch, if drawn.
    pub unknown_swatch: Option<(usize, usize, usize, usize)>,
}

/// The layout [`render_picture`] uses for `field` and `spec`.
pub fn picture_layout(field: &Field, spec: &PictureSpec) -> PictureLayout {
    let l = layout(field, spec);
    PictureLayout {
        width: l.width,
        height: l.height,
        field: (l.field_x, l.field_y, l.field_w, l.field_h),
        colour_bar: (l.legend_x, l.field_y, BAR_W, l.bar_h),
        unknown_swatch: (!spec.unknown_label.is_empty())
            .then_some((l.legend_x, l.swatch_y, SWATCH, SWATCH)),
    }
}

/// Where in the picture [`render_picture`] draws the field point (`col`, `row`), in cell units
/// with (0, 0) the top-left corner of cell 0 in the field's own row order (the centre of cell
/// (c, r) is (c + 0.5, r + 0.5)); honours `scale` and `flip_vertical`. Use it to place
/// [`draw_marker`], e.g. at (width / 2, height / 2) for a rover at the grid centre.
pub fn field_to_picture(field: &Field, spec: &PictureSpec, col: f32, row: f32) -> (usize, usize) {
    let l = layout(field, spec);
    let s = l.scale as f32;
    let r = if spec.flip_vertical {
        field.height as f32 - row
    } else {
        row
    };
    let px = (l.field_x as f32 + col * s).round().max(0.0) as usize;
    let py = (l.field_y as f32 + r * s).round().max(0.0) as usize;
    (px, py)
}

/// Draws `field` as described by `spec` (see the module documentation for the layout).
///
/// Panics if `field.values.len() != field.width * field.height`.
pub fn render_picture(field: &Field, spec: &PictureSpec) -> RgbImage {
    assert_eq!(
        field.values.len(),
        field.width * field.height,
        "render_picture: {}x{} field has {} values",
        field.width,
        field.height,
        field.values.len()
    );
    let l = layout(field, spec);
    let mut img = RgbImage::new(l.width, l.height, WHITE);

    if !spec.title.is_empty() {
        draw_text(&mut img, MARGIN, MARGIN, spec.title, TITLE_SCALE, INK);
    }

    // The field.
    for dy in 0..l.field_h {
        let disp_row = dy / l.scale;
        let row = if spec.flip_vertical {
            field.height - 1 - disp_row
        } else {
            disp_row
        };
        let py = l.field_y + dy;
        for dx in 0..l.field_w {
            let col = dx / l.scale;
            let v = field.values[row * field.width + col];
            let px = l.field_x + dx;
            let rgb = if v.is_nan() {
                unknown_grey(px, py)
            } else {
                spec.colormap.rgb(unit_value(v, spec.min, spec.max))
            };
            img.put(px, py, rgb);
        }
    }
    if l.field_w > 0 && l.field_h > 0 {
        frame_rect(&mut img, l.field_x, l.field_y, l.field_w, l.field_h, FRAME);
    }

    // The colour bar, max at the top.
    let bar_y = l.field_y;
    for i in 0..l.bar_h {
        let t = if l.bar_h > 1 {
            1.0 - i as f32 / (l.bar_h - 1) as f32
        } else {
            0.0
        };
        fill_rect(
            &mut img,
            l.legend_x,
            bar_y + i,
            BAR_W,
            1,
            spec.colormap.rgb(t),
        );
    }
    frame_rect(&mut img, l.legend_x, bar_y, BAR_W, l.bar_h, FRAME);
    for &tick in spec.ticks {
        if !(tick >= spec.min && tick <= spec.max) {
            continue;
        }
        let t = unit_value(tick, spec.min, spec.max);
        let ty = bar_y + ((1.0 - t) * (l.bar_h - 1) as f32).round() as usize;
        let tx = l.legend_x + BAR_W + 1;
        fill_rect(&mut img, tx, ty, TICK_LEN, 1, INK);
        draw_text(
            &mut img,
            tx + TICK_LEN + 2,
            ty.saturating_sub(GLYPH / 2 - 1),
            &format_tick(tick),
            1,
            INK,
        );
    }
    if !spec.units.is_empty() {
        draw_text(&mut img, l.legend_x, l.units_y, spec.units, 1, INK);
    }
    if !spec.unknown_label.is_empty() {
        for dy in 0..SWATCH {
            for dx in 0..SWATCH {
                let (px, py) = (l.legend_x + dx, l.swatch_y + dy);
                // Checker aligned to the swatch so it always shows both greys.
                img.put(px, py, UNKNOWN_GREYS[(dx / CHECKER + dy / CHECKER) % 2]);
            }
        }
        frame_rect(&mut img, l.legend_x, l.swatch_y, SWATCH, SWATCH, FRAME);
        draw_text(
            &mut img,
            l.legend_x + SWATCH + 6,
            l.swatch_y + (SWATCH - GLYPH) / 2,
            spec.unknown_label,
            1,
            INK,
        );
    }

    for (i, note) in spec.notes.iter().enumerate() {
        draw_text(&mut img, MARGIN, l.notes_y + i * LINE, note, 1, INK);
    }
    img
}

/// Draws a small cross centred at (`x`, `y`) in colour `rgb` with a dark outline so it shows on
/// any background; clipped to the image.
pub fn draw_marker(img: &mut RgbImage, x: usize, y: usize, rgb: [u8; 3]) {
    const ARM: isize = 6;
    let (cx, cy) = (x as isize, y as isize);
    let mut put = |px: isize, py: isize, c: [u8; 3]| {
        if px >= 0 && py >= 0 {
            img.put(px as usize, py as usize, c);
        }
    };
    // Outline: arms 3 px wide, one pixel longer.
    for d in -(ARM + 1)..=(ARM + 1) {
        for w in -1..=1 {
            put(cx + d, cy + w, [0, 0, 0]);
            put(cx + w, cy + d, [0, 0, 0]);
        }
    }
    for d in -ARM..=ARM {
        put(cx + d, cy, rgb);
        put(cx, cy + d, rgb);
    }
}
