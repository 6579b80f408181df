//! Text on [`RgbImage`]s for the pictures the commands write (legends, titles, axis labels):
//! the 8x8 `font8x8` glyphs, scaled by whole pixels.

use crate::png_io::RgbImage;

/// Side of a glyph at scale 1, pixels.
pub const GLYPH: usize = 8;

fn glyph(c: char) -> [u8; 8] {
    let code = c as u32;
    match code {
        0x20..=0x7F => font8x8::legacy::BASIC_LEGACY[code as usize],
        0xA0..=0xFF => font8x8::legacy::LATIN_LEGACY[(code - 0xA0) as usize],
        _ => font8x8::legacy::BASIC_LEGACY[b'?' as usize],
    }
}

/// Width in pixels of `text` drawn with [`draw_text`] at `scale`.
pub fn text_width(text: &str, scale: usize) -> usize {
    text.chars().count() * GLYPH * scale.max(1)
}

/// Draws `text` with its top-left corner at (`x`, `y`), each glyph pixel a `scale` x `scale`
/// block; clipped to the image. Characters outside Latin-1 are drawn as '?'.
pub fn draw_text(img: &mut RgbImage, x: usize, y: usize, text: &str, scale: usize, rgb: [u8; 3]) {
    let s = scale.max(1);
    for (i, c) in text.chars().enumerate() {
        let g = glyph(c);
        let gx = x + i * GLYPH * s;
        for (row, bits) in g.iter().enumerate() {
            for col in 0..GLYPH {
                if bits & (1 << col) != 0 {
                    for dy in 0..s {
                        for dx in 0..s {
                            img.put(gx + col * s + dx, y + row * s + dy, rgb);
                        }
                    }
                }
            }
        }
    }
}
