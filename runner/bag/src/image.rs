//! sensor_msgs/Image payloads to the frame the pipeline takes: RGB as `H x W x 3` bytes, depth
//! as `H x W` millimetres with 0 = invalid (REP-118).
//!
//! Colour: `rgb8` and `bgr8` (channels swapped). Depth: `16UC1` (and its alias `mono16`) in
//! millimetres, either byte order; `32FC1` in metres, converted as
//! `mm = round(m * 1000)` (ties away from zero) when `m` is finite, `> 0` and `mm <= 65535`,
//! else 0: NaN, +-inf, zero, negative and out-of-range readings all become "invalid", never a
//! clamped distance. Rows may carry padding (`step` larger than `width * bytes per pixel`).

use crate::messages::sensor_msgs::Image;

/// The supported colour encodings, for error lines.
pub const RGB_ENCODINGS: &str = "rgb8, bgr8";
/// The supported depth encodings, for error lines.
pub const DEPTH_ENCODINGS: &str = "16UC1 (mm), 32FC1 (m)";

/// Why an image cannot become a frame layer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ImageError {
    /// The `encoding` string is not one this layer takes.
    UnknownEncoding {
        encoding: String,
        supported: &'static str,
    },
    /// `width`, `height`, `step` and the data length disagree.
    WrongSize(String),
}

impl std::fmt::Display for ImageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ImageError::UnknownEncoding {
                encoding,
                supported,
            } => write!(f, "unknown encoding '{encoding}' (supported: {supported})"),
            ImageError::WrongSize(what) => write!(f, "frame of the wrong size: {what}"),
        }
    }
}

/// The rows of `img` (`height` slices of `width * bpp` bytes) after checking its geometry.
fn rows(img: &Image, bpp: usize) -> Result<impl Iterator<Item = &[u8]>, ImageError> {
    let width = img.width as usize;
    let height = img.height as usize;
    let step = img.step as usize;
    let row_bytes = width
        .checked_mul(bpp)
        .ok_or_else(|| ImageError::WrongSize(format!("width {width} overflows")))?;
    if width == 0 || height == 0 {
        return Err(ImageError::WrongSize(format!(
            "{width}x{height} image is empty"
        )));
    }
    if step < row_bytes {
        return Err(ImageError::WrongSize(format!(
            "step {step} is less than width {width} x {bpp} bytes"
        )));
    }
    let need = step
        .checked_mul(height)
        .ok_or_else(|| ImageError::WrongSize(format!("step {step} x height {height} overflows")))?;
    if img.data.len() != need {
        return Err(ImageError::WrongSize(format!(
            "{} data bytes for {width}x{height} with step {step} (expected {need})",
            img.data.len()
        )));
    }
    Ok(img.data.chunks_exact(step).map(move |r| &r[..row_bytes]))
}

/// The image as `H x W x 3` RGB bytes.
pub fn rgb_pixels(img: &Image) -> Result<Vec<u8>, ImageError> {
    let swap = match img.encoding.as_str() {
        "rgb8" => false,
        "bgr8" => true,
        _ => {
            return Err(ImageError::UnknownEncoding {
                encoding: img.encoding.clone(),
                supported: RGB_ENCODINGS,
            })
        }
    };
    let mut out = Vec::with_capacity(img.width as usize * img.height as usize * 3);
    for row in rows(img, 3)? {
        if swap {
            for px in row.chunks_exact(3) {
                out.extend_from_slice(&[px[2], px[1], px[0]]);
            }
        } else {
            out.extend_from_slice(row);
        }
    }
    Ok(out)
}

/// A metric depth reading as millimetres, 0 when it is not a valid distance in range.
pub fn metres_to_mm(m: f32) -> u16 {
    if !m.is_finite() || m <= 0.0 {
        return 0;
    }
    let mm = (f64::from(m) * 1000.0).round();
    if mm > f64::from(u16::MAX) {
        0
    } else {
        mm as u16
    }
}

/// The image as `H x W` depth in millimetres, 0 = invalid.
pub fn depth_mm(img: &Image) -> Result<Vec<u16>, ImageError> {
    let big = img.is_bigendian != 0;
    let mut out = Vec::with_capacity(img.width as usize * img.height as usize);
    match img.encoding.as_str() {
        "16UC1" | "mono16" => {
            for row in rows(img, 2)? {
                out.extend(row.chunks_exact(2).map(|b| {
                    let b = [b[0], b[1]];
                    if big {
                        u16::from_be_bytes(b)
                    } else {
                        u16::from_le_bytes(b)
                    }
                }));
            }
        }
        "32FC1" => {
            for row in rows(img, 4)? {
                out.extend(row.chunks_exact(4).map(|b| {
                    let b = [b[0], b[1], b[2], b[3]];
                    metres_to_mm(if big {
                        f32::from_be_bytes(b)
                    } else {
                        f32::from_le_bytes(b)
                    })
                }));
            }
        }
        _ => {
            return Err(ImageError::UnknownEncoding {
                encoding: img.encoding.clone(),
                supported: DEPTH_ENCODINGS,
            })
        }
    }
    Ok(out)
}

/// An `rgb8` image message of `H x W x 3` bytes.
pub fn rgb8_image(
    header: crate::messages::std_msgs::Header,
    width: u32,
    height: u32,
    rgb: Vec<u8>,
) -> Image {
    Image {
        header,
        height,
        width,
        encoding: "rgb8".to_string(),
        is_bigendian: 0,
        step: width * 3,
        data: rgb,
    }
}

/// A little-endian `16UC1` image message of depth in millimetres.
pub fn depth16_image(
    header: crate::messages::std_msgs::Header,
    width: u32,
    height: u32,
    depth: &[u16],
) -> Image {
    Image {
        header,
        height,
        width,
        encoding: "16UC1".to_string(),
        is_bigendian: 0,
        step: width * 2,
        data: depth.iter().flat_map(|d| d.to_le_bytes()).collect(),
    }
}
