//! Pictures of an evaluation, for a person: confusion matrices (int8 and float side by side)
//! and overlays (RGB | ground truth | int8 prediction, with a legend), and cost maps.
//!
//! Text uses the font8x8 glyphs as the runner's pictures do (the runner's drawing code lives in
//! the `regolith` binary's crate, which depends on this one).

use crate::confusion::Confusion;
use crate::Task;
use regolith_core::cost::Cost;
use regolith_io::png_io::RgbImage;
use regolith_io::text::{draw_text, GLYPH};

const WHITE: [u8; 3] = [255, 255, 255];
const BLACK: [u8; 3] = [0, 0, 0];
/// Colour of unlabelled (255) pixels.
pub const NO_LABEL_COLOUR: [u8; 3] = [0, 0, 0];

/// Class colours of a task.
pub fn palette(task: Task) -> &'static [[u8; 3]] {
    match task {
        // soil, bedrock, sand, big rock
        Task::Semantic => &[
            [150, 100, 55],
            [110, 110, 130],
            [235, 205, 120],
            [210, 40, 40],
        ],
        // LV0 .. LV3: green to red
        Task::Roughness => &[[40, 160, 70], [215, 200, 40], [235, 125, 30], [200, 30, 30]],
    }
}

fn fill(img: &mut RgbImage, x: usize, y: usize, w: usize, h: usize, rgb: [u8; 3]) {
    for yy in y..y + h {
        for xx in x..x + w {
            img.put(xx, yy, rgb);
        }
    }
}

fn blit(dst: &mut RgbImage, src: &RgbImage, x0: usize, y0: usize) {
    for y in 0..src.height {
        for x in 0..src.width {
            dst.put(x0 + x, y0 + y, src.get(x, y));
        }
    }
}

/// A class map drawn in the task's colours (unlabelled or unknown classes black).
pub fn class_image(task: Task, classes: &[u8], width: usize, height: usize) -> RgbImage {
    let pal = palette(task);
    let mut img = RgbImage::new(width, height, BLACK);
    for (i, &c) in classes.iter().enumerate().take(width * height) {
        let rgb = pal.get(c as usize).copied().unwrap_or(NO_LABEL_COLOUR);
        img.put(i % width, i / width, rgb);
    }
    img
}

/// A cost map in grey (0 black, 1.0 white); unknown pixels in blue.
pub fn cost_image(costs: &[Cost], width: usize, height: usize) -> RgbImage {
    let mut img = RgbImage::new(width, height, BLACK);
    for (i, c) in costs.iter().enumerate().take(width * height) {
        let rgb = match c.to_f32() {
            Some(v) => {
                let g = (v * 255.0 + 0.5) as u8;
                [g, g, g]
            }
            None => [40, 60, 160],
        };
        img.put(i % width, i / width, rgb);
    }
    img
}

/// Scale of small frames in pictures, so that a 64-pixel frame is still readable.
fn zoom(width: usize) -> usize {
    (256 / width.max(1)).clamp(1, 4)
}

fn zoomed(img: &RgbImage, k: usize) -> RgbImage {
    let mut out = RgbImage::new(img.width * k, img.height * k, BLACK);
    for y in 0..out.height {
        for x in 0..out.width {
            out.put(x, y, img.get(x / k, y / k));
        }
    }
    out
}

/// Panels side by side under their titles, with a legend row of `(colour, name)` below.
pub fn panels(panels: &[(&str, RgbImage)], legend: &[([u8; 3], String)], title: &str) -> RgbImage {
    let k = panels.first().map_or(1, |(_, p)| zoom(p.width));
    let (pw, ph) = panels
        .first()
        .map_or((1, 1), |(_, p)| (p.width * k, p.height * k));
    let gap = 8;
    let head = 2 * (GLYPH + 6);
    let legend_h = GLYPH + 12;
    let width = panels.len() * (pw + gap) + gap;
    let width = width.max(legend_text_width(legend) + 2 * gap);
    let height = head + ph + gap + legend_h;
    let mut img = RgbImage::new(width, height, WHITE);
    draw_text(&mut img, gap, 4, title, 1, BLACK);
    for (i, (name, p)) in panels.iter().enumerate() {
        let x = gap + i * (pw + gap);
        draw_text(&mut img, x, 4 + GLYPH + 6, name, 1, BLACK);
        blit(&mut img, &zoomed(p, k), x, head);
    }
    let mut x = gap;
    let y = head + ph + gap;
    for (rgb, name) in legend {
        // A dark frame so that a white swatch shows on the white page.
        fill(&mut img, x, y, GLYPH + 2, GLYPH + 2, [90, 90, 90]);
        fill(&mut img, x + 1, y + 1, GLYPH, GLYPH, *rgb);
        x += GLYPH + 6;
        draw_text(&mut img, x, y + 1, name, 1, BLACK);
        x += name.len() * GLYPH + 12;
    }
    img
}

fn legend_text_width(legend: &[([u8; 3], String)]) -> usize {
    legend
        .iter()
        .map(|(_, n)| GLYPH + 6 + n.len() * GLYPH + 12)
        .sum()
}

/// The legend of a task's classes plus "no label".
pub fn class_legend(task: Task) -> Vec<([u8; 3], String)> {
    let mut v: Vec<([u8; 3], String)> = palette(task)
        .iter()
        .zip(task.class_names())
        .map(|(c, n)| (*c, n.to_string()))
        .collect();
    v.push((NO_LABEL_COLOUR, "no label".into()));
    v
}

/// One confusion matrix: cells shaded by the row share (truth normalised), with the share in
/// percent written in each cell.
fn confusion_panel(m: &Confusion, names: &[&str], title: &str) -> RgbImage {
    let n = m.classes();
    let cell = 76;
    let left = 10 * GLYPH;
    let top = 3 * GLYPH + 16;
    let mut img = RgbImage::new(left + n * cell + 8, top + n * cell + 2 * GLYPH + 12, WHITE);
    draw_text(&mut img, left, 2, title, 1, BLACK);
    draw_text(&mut img, left, GLYPH + 6, "predicted ->", 1, BLACK);
    for (p, name) in names.iter().enumerate().take(n) {
        let short: String = name.chars().take(cell / GLYPH - 1).collect();
        draw_text(
            &mut img,
            left + p * cell + 2,
            2 * GLYPH + 10,
            &short,
            1,
            BLACK,
        );
    }
    for t in 0..n {
        let row: u64 = (0..n).map(|p| m.get(t, p)).sum();
        let short: String = names.get(t).unwrap_or(&"?").chars().take(9).collect();
        draw_text(&mut img, 2, top + t * cell + cell / 2 - 4, &short, 1, BLACK);
        for p in 0..n {
            let share = if row > 0 {
                m.get(t, p) as f64 / row as f64
            } else {
                0.0
            };
            let shade = (255.0 * (1.0 - share)) as u8;
            let rgb = [shade, shade, 255];
            let (x, y) = (left + p * cell, top + t * cell);
            fill(&mut img, x + 1, y + 1, cell - 2, cell - 2, rgb);
            let text = if row > 0 {
                format!("{:.1}", 100.0 * share)
            } else {
                "-".into()
            };
            let ink = if share > 0.5 { WHITE } else { BLACK };
            draw_text(&mut img, x + 4, y + cell / 2 - 4, &text, 1, ink);
        }
    }
    draw_text(
        &mut img,
        2,
        top + n * cell + 6,
        "rows: truth (% of row)",
        1,
        BLACK,
    );
    img
}

/// The int8 and float confusion matrices of one task side by side.
pub fn confusion_picture(task: Task, int8: &Confusion, float: Option<&Confusion>) -> RgbImage {
    let names = task.class_names();
    let a = confusion_panel(int8, names, &format!("{} int8", task.name()));
    let b = float.map(|f| confusion_panel(f, names, &format!("{} float", task.name())));
    let width = a.width + b.as_ref().map_or(0, |b| b.width + 16);
    let height = a.height.max(b.as_ref().map_or(0, |b| b.height));
    let mut img = RgbImage::new(width, height, WHITE);
    blit(&mut img, &a, 0, 0);
    if let Some(b) = &b {
        blit(&mut img, b, a.width + 16, 0);
    }
    img
}
