//! Reading and writing the PNG images the `regolith` command consumes and produces.
//!
//! * Colour images ([`read_rgb_png`]): 8-bit RGB, RGBA (alpha is dropped), grey (replicated
//!   into R, G and B), grey+alpha, and palette images (expanded to RGB) are accepted.
//!   16-bit colour or grey images are accepted too and reduced to 8 bits by keeping the high
//!   byte of every sample (`v >> 8`). Images with fewer than 8 bits per sample are expanded to 8.
//! * Depth images ([`read_depth_png`]): must be 16-bit single-channel grey PNGs holding
//!   millimetres, as ROS REP-118 `16UC1` depth; 0 means "no measurement". Anything else (8-bit,
//!   colour, alpha, palette) is refused, because silently rescaling it would invent distances.
//!
//! Every failure is a [`FileError`] that names the file and says in plain words what is wrong.
//!
//! # Bounds
//!
//! Reading is bounded by [`ReadLimits`]: the file is read through a cap of
//! [`ReadLimits::max_file_bytes`] (a device such as `/dev/zero` fails the signature check or the cap,
//! it is never read to the end), and the image header is checked before any pixel buffer is
//! allocated: the declared width x height must match the caller's expected size when one is given,
//! and the decoded bytes it implies must fit [`ReadLimits::max_decoded_bytes`]. Inflation stops at
//! the declared image size, so a zlib bomb costs no more than that.

use crate::atomic::write_atomic;
use crate::bounded::{bytes_in_words, open_capped};
use crate::error::{FileError, FileErrorKind};
use std::io::{BufReader, Cursor, Read, Write};
use std::path::Path;

/// An 8-bit RGB image, rows top to bottom, pixels interleaved `R G B R G B ...`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    /// `width * height * 3` bytes.
    pub data: Vec<u8>,
}

impl RgbImage {
    /// A `width` x `height` image filled with one colour.
    pub fn new(width: usize, height: usize, fill: [u8; 3]) -> RgbImage {
        let mut data = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            data.extend_from_slice(&fill);
        }
        RgbImage {
            width,
            height,
            data,
        }
    }

    /// The colour at column `x`, row `y` (panics if outside the image).
    pub fn get(&self, x: usize, y: usize) -> [u8; 3] {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {}x{}",
            self.width,
            self.height
        );
        let i = (y * self.width + x) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Sets the colour at column `x`, row `y`; does nothing if outside the image.
    pub fn put(&mut self, x: usize, y: usize, rgb: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = (y * self.width + x) * 3;
            self.data[i..i + 3].copy_from_slice(&rgb);
        }
    }

    /// Writes the image as an 8-bit RGB PNG.
    pub fn save_png(&self, path: &Path) -> Result<(), FileError> {
        write_rgb_png(path, self.width, self.height, &self.data)
    }
}

/// A depth image in millimetres (REP-118 `16UC1`), rows top to bottom; 0 = invalid / no return.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DepthImage {
    pub width: usize,
    pub height: usize,
    /// `width * height` values, millimetres.
    pub data: Vec<u16>,
}

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];

/// Limits on what a PNG reader accepts before it allocates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadLimits {
    /// Largest file read, bytes.
    pub max_file_bytes: u64,
    /// Largest decoded size the header may declare, bytes (the decoder's row buffer plus the
    /// returned image).
    pub max_decoded_bytes: u64,
    /// When set, the header's width and height must equal these (e.g. the camera file's).
    pub expect_size: Option<(usize, usize)>,
}

/// Default cap on a PNG file: 256 MiB.
pub const DEFAULT_MAX_FILE_BYTES: u64 = 256 << 20;
/// Default cap on the decoded size: 512 MiB (an 8192 x 8192 RGBA image and its RGB copy).
pub const DEFAULT_MAX_DECODED_BYTES: u64 = 512 << 20;

impl Default for ReadLimits {
    fn default() -> Self {
        ReadLimits {
            max_file_bytes: DEFAULT_MAX_FILE_BYTES,
            max_decoded_bytes: DEFAULT_MAX_DECODED_BYTES,
            expect_size: None,
        }
    }
}

impl ReadLimits {
    /// The default limits, with the image size the caller expects.
    pub fn expecting(width: usize, height: usize) -> ReadLimits {
        ReadLimits {
            expect_size: Some((width, height)),
            ..ReadLimits::default()
        }
    }
}

fn decode_error(path: &Path, e: png::DecodingError) -> FileError {
    match e {
        png::DecodingError::IoError(io) => FileError::new(
            path,
            format!("the PNG file is truncated or unreadable: {io}"),
        ),
        png::DecodingError::Format(f) => FileError::new(path, format!("damaged PNG file: {f}")),
        png::DecodingError::LimitsExceeded => FileError::with_kind(
            FileErrorKind::TooLarge,
            path,
            "the PNG file's metadata chunks are over the decoder's memory limit",
        ),
        other => FileError::new(path, format!("cannot decode the PNG file: {other}")),
    }
}

fn color_name(c: png::ColorType) -> &'static str {
    match c {
        png::ColorType::Grayscale => "grey",
        png::ColorType::Rgb => "RGB colour",
        png::ColorType::Indexed => "palette colour",
        png::ColorType::GrayscaleAlpha => "grey+alpha",
        png::ColorType::Rgba => "RGBA colour",
    }
}

/// The first frame of a PNG after `transform`: the file's own colour type and bit depth, the
/// output's, and packed rows of `line_size` bytes each.
struct Decoded {
    src_color: png::ColorType,
    src_depth: png::BitDepth,
    color: png::ColorType,
    depth: png::BitDepth,
    width: usize,
    height: usize,
    line_size: usize,
    buf: Vec<u8>,
}

/// Reads and checks the 8-byte PNG signature at the start of `r`.
fn read_signature<R: Read>(path: &Path, r: &mut R) -> Result<[u8; 8], FileError> {
    let mut sig = [0u8; 8];
    let mut got = 0;
    while got < 8 {
        match r.read(&mut sig[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(FileError::from_read_io(path, &e)),
        }
    }
    if got == 0 {
        return Err(FileError::new(
            path,
            "the file is empty, expected a PNG image",
        ));
    }
    if got < 8 || sig != PNG_SIGNATURE {
        return Err(FileError::new(
            path,
            "not a PNG file (it does not start with the PNG signature)",
        ));
    }
    Ok(sig)
}

/// Width and height from a PNG file's header, without decoding any pixel.
pub fn read_png_size(path: &Path, limits: &ReadLimits) -> Result<(usize, usize), FileError> {
    let mut r = open_png(path, limits)?;
    let sig = read_signature(path, &mut r)?;
    // The header is the first chunk: the decoder reads no more than it.
    let mut decoder =
        png::Decoder::new_with_limits(Cursor::new(sig).chain(r), png::Limits { bytes: 1 << 20 });
    let info = decoder
        .read_header_info()
        .map_err(|e| decode_error(path, e))?;
    Ok((info.width as usize, info.height as usize))
}

/// Decodes the first frame of the PNG stream `r`. `out_bytes_per_pixel` is what the caller
/// allocates per pixel for its own result, counted against the limit with the decoder's buffer.
fn decode<R: Read>(
    path: &Path,
    mut r: R,
    limits: &ReadLimits,
    transform: png::Transformations,
    out_bytes_per_pixel: u64,
) -> Result<Decoded, FileError> {
    let sig = read_signature(path, &mut r)?;
    // The png crate's own allocations (metadata chunks, inflate state) stay under this.
    let meta_limit = usize::try_from(limits.max_decoded_bytes.min(64 << 20)).unwrap_or(64 << 20);
    let mut decoder =
        png::Decoder::new_with_limits(Cursor::new(sig).chain(r), png::Limits { bytes: meta_limit });
    decoder.set_transformations(transform);
    let (w, h, src_color, src_depth) = {
        let info = decoder
            .read_header_info()
            .map_err(|e| decode_error(path, e))?;
        (info.width, info.height, info.color_type, info.bit_depth)
    };
    let (width, height) = (w as usize, h as usize);
    if width == 0 || height == 0 {
        return Err(FileError::new(
            path,
            "the PNG image has zero width or height",
        ));
    }
    if let Some((ew, eh)) = limits.expect_size {
        if (width, height) != (ew, eh) {
            return Err(FileError::with_kind(
                FileErrorKind::Mismatch,
                path,
                format!("the PNG header says {width}x{height} pixels, but {ew}x{eh} are expected"),
            ));
        }
    }
    // A lower bound before `read_info`: one byte a pixel of decoder output plus a filter byte a
    // row, and the caller's result; the exact figure is checked once the output layout is known.
    // u128: a 2^31 x 2^31 header times bytes per pixel overflows u64.
    let declared = |per_pixel: u64| {
        let (w, h) = (w as u128, h as u128);
        let bytes = (w * per_pixel as u128 + 1) * h + w * h * out_bytes_per_pixel as u128;
        u64::try_from(bytes).unwrap_or(u64::MAX)
    };
    let too_large = |bytes: u64| {
        FileError::with_kind(
            FileErrorKind::TooLarge,
            path,
            format!(
                "the PNG header declares {width}x{height} pixels, {} decoded, more than the limit of {}",
                bytes_in_words(bytes),
                bytes_in_words(limits.max_decoded_bytes)
            ),
        )
    };
    if declared(1) > limits.max_decoded_bytes {
        return Err(too_large(declared(1)));
    }
    let mut reader = decoder.read_info().map_err(|e| decode_error(path, e))?;
    let (color, depth) = reader.output_color_type();
    let out_size = reader.output_buffer_size();
    let total = out_size as u64 + w as u64 * h as u64 * out_bytes_per_pixel;
    if total > limits.max_decoded_bytes {
        return Err(too_large(total));
    }
    let mut buf = vec![0u8; out_size];
    let frame = reader
        .next_frame(&mut buf)
        .map_err(|e| decode_error(path, e))?;
    Ok(Decoded {
        src_color,
        src_depth,
        color,
        depth,
        width: frame.width as usize,
        height: frame.height as usize,
        line_size: frame.line_size,
        buf,
    })
}

fn open_png(path: &Path, limits: &ReadLimits) -> Result<impl Read, FileError> {
    let file = open_capped(path, limits.max_file_bytes, "PNG file")?;
    Ok(BufReader::new(file.take(limits.max_file_bytes)))
}

/// Reads a colour PNG as 8-bit RGB.
///
/// Accepts RGB, RGBA (alpha dropped), grey (replicated), grey+alpha (alpha dropped) and palette
/// images at any bit depth; 16-bit samples are reduced to 8 bits by keeping the high byte.
pub fn read_rgb_png(path: &Path) -> Result<RgbImage, FileError> {
    read_rgb_png_limited(path, &ReadLimits::default())
}

/// [`read_rgb_png`] under the given limits.
pub fn read_rgb_png_limited(path: &Path, limits: &ReadLimits) -> Result<RgbImage, FileError> {
    decode_rgb(path, open_png(path, limits)?, limits)
}

/// Decodes PNG bytes held in memory as [`read_rgb_png`] does; `path` only names them in errors.
pub fn rgb_png_from_bytes(
    path: &Path,
    bytes: &[u8],
    limits: &ReadLimits,
) -> Result<RgbImage, FileError> {
    decode_rgb(path, Cursor::new(bytes), limits)
}

fn decode_rgb<R: Read>(path: &Path, r: R, limits: &ReadLimits) -> Result<RgbImage, FileError> {
    // EXPAND: palette -> RGB(A), grey < 8 bit -> 8 bit, tRNS -> alpha. STRIP_16: keep high byte.
    let d = decode(
        path,
        r,
        limits,
        png::Transformations::EXPAND | png::Transformations::STRIP_16,
        3,
    )?;
    if d.depth != png::BitDepth::Eight {
        return Err(FileError::with_kind(
            FileErrorKind::Mismatch,
            path,
            format!(
                "unsupported PNG layout ({} at {} bits per sample); expected an 8-bit RGB, RGBA or grey image",
                color_name(d.src_color),
                d.src_depth as u8
            ),
        ));
    }
    let channels = match d.color {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => {
            return Err(FileError::new(
                path,
                "palette PNG could not be expanded to RGB",
            ));
        }
    };
    let mut data = Vec::with_capacity(d.width * d.height * 3);
    for row in 0..d.height {
        let line = &d.buf[row * d.line_size..row * d.line_size + d.width * channels];
        for px in line.chunks_exact(channels) {
            match channels {
                1 | 2 => data.extend_from_slice(&[px[0], px[0], px[0]]),
                _ => data.extend_from_slice(&px[..3]),
            }
        }
    }
    Ok(RgbImage {
        width: d.width,
        height: d.height,
        data,
    })
}

/// Reads an 8-bit single-channel grey PNG (class ids, masks): its pixels, row-major, after
/// the same header checks as the other readers. Any other colour type or depth is refused.
pub fn read_gray8_png_limited(path: &Path, limits: &ReadLimits) -> Result<Vec<u8>, FileError> {
    let d = decode(
        path,
        open_png(path, limits)?,
        limits,
        png::Transformations::IDENTITY,
        1,
    )?;
    if d.src_color != png::ColorType::Grayscale || d.src_depth != png::BitDepth::Eight {
        return Err(FileError::with_kind(
            FileErrorKind::Mismatch,
            path,
            format!(
                "this PNG is {} at {} bits per sample, expected 8-bit grey (one id per pixel)",
                color_name(d.src_color),
                d.src_depth as u8
            ),
        ));
    }
    let mut data = Vec::with_capacity(d.width * d.height);
    for row in 0..d.height {
        data.extend_from_slice(&d.buf[row * d.line_size..row * d.line_size + d.width]);
    }
    Ok(data)
}

/// Reads a depth PNG: 16-bit single-channel grey, millimetres (REP-118 `16UC1`), 0 = invalid.
///
/// PNG stores 16-bit samples big-endian; they are converted to native `u16`.
pub fn read_depth_png(path: &Path) -> Result<DepthImage, FileError> {
    read_depth_png_limited(path, &ReadLimits::default())
}

/// [`read_depth_png`] under the given limits.
pub fn read_depth_png_limited(path: &Path, limits: &ReadLimits) -> Result<DepthImage, FileError> {
    decode_depth(path, open_png(path, limits)?, limits)
}

/// Decodes PNG bytes held in memory as [`read_depth_png`] does; `path` only names them in errors.
pub fn depth_png_from_bytes(
    path: &Path,
    bytes: &[u8],
    limits: &ReadLimits,
) -> Result<DepthImage, FileError> {
    decode_depth(path, Cursor::new(bytes), limits)
}

fn decode_depth<R: Read>(path: &Path, r: R, limits: &ReadLimits) -> Result<DepthImage, FileError> {
    let d = decode(path, r, limits, png::Transformations::IDENTITY, 2)?;
    if d.src_color != png::ColorType::Grayscale || d.src_depth != png::BitDepth::Sixteen {
        return Err(FileError::with_kind(
            FileErrorKind::Mismatch,
            path,
            format!(
                "this PNG is {} at {} bits per sample, but a depth image must be a 16-bit grey \
                 (single-channel) PNG holding millimetres, 0 = no measurement (ROS 16UC1)",
                color_name(d.src_color),
                d.src_depth as u8
            ),
        ));
    }
    debug_assert_eq!(
        (d.color, d.depth),
        (png::ColorType::Grayscale, png::BitDepth::Sixteen)
    );
    let mut data = Vec::with_capacity(d.width * d.height);
    for row in 0..d.height {
        let line = &d.buf[row * d.line_size..row * d.line_size + d.width * 2];
        data.extend(
            line.chunks_exact(2)
                .map(|b| u16::from_be_bytes([b[0], b[1]])),
        );
    }
    Ok(DepthImage {
        width: d.width,
        height: d.height,
        data,
    })
}

/// Checks a writer's image size and data length; returns the PNG width and height.
pub fn check_size(
    path: &Path,
    width: usize,
    height: usize,
    got: usize,
    per_pixel: usize,
    what: &str,
) -> Result<(u32, u32), FileError> {
    if width == 0 || height == 0 {
        return Err(FileError::new(
            path,
            format!("cannot write a {width}x{height} image: width and height must be at least 1"),
        ));
    }
    let (w, h) = match (u32::try_from(width), u32::try_from(height)) {
        (Ok(w), Ok(h)) if w <= i32::MAX as u32 && h <= i32::MAX as u32 => (w, h),
        _ => {
            return Err(FileError::new(
                path,
                format!("image size {width}x{height} is too large for PNG"),
            ))
        }
    };
    let want = width
        .checked_mul(height)
        .and_then(|n| n.checked_mul(per_pixel));
    if want != Some(got) {
        return Err(FileError::new(
            path,
            format!(
                "wrong amount of pixel data for a {width}x{height} {what} image: got {got} values, expected {}",
                width as u128 * height as u128 * per_pixel as u128
            ),
        ));
    }
    Ok((w, h))
}

/// Encodes a PNG into `out`.
pub fn encode_png<W: Write>(
    path: &Path,
    out: W,
    w: u32,
    h: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    bytes: &[u8],
) -> Result<(), FileError> {
    let mut enc = png::Encoder::new(out, w, h);
    enc.set_color(color);
    enc.set_depth(depth);
    let enc_err = |e: png::EncodingError| match e {
        png::EncodingError::IoError(io) => FileError::from_write_io(path, &io),
        other => FileError::new(path, format!("cannot encode the PNG: {other}")),
    };
    let mut writer = enc.write_header().map_err(enc_err)?;
    writer.write_image_data(bytes).map_err(enc_err)?;
    writer.finish().map_err(enc_err)
}

fn write_png(
    path: &Path,
    w: u32,
    h: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    bytes: &[u8],
) -> Result<(), FileError> {
    write_atomic(path, |out| encode_png(path, out, w, h, color, depth, bytes))
}

/// Writes `data` (`width * height * 3` bytes, interleaved RGB, rows top to bottom) as an 8-bit
/// RGB PNG.
pub fn write_rgb_png(
    path: &Path,
    width: usize,
    height: usize,
    data: &[u8],
) -> Result<(), FileError> {
    let (w, h) = check_size(path, width, height, data.len(), 3, "RGB")?;
    write_png(path, w, h, png::ColorType::Rgb, png::BitDepth::Eight, data)
}

/// Writes `data` (`width * height` values, rows top to bottom) as a 16-bit grey PNG, e.g. a
/// depth image in millimetres. Samples are stored big-endian as PNG requires.
pub fn write_gray16_png(
    path: &Path,
    width: usize,
    height: usize,
    data: &[u16],
) -> Result<(), FileError> {
    let (w, h) = check_size(path, width, height, data.len(), 1, "16-bit grey")?;
    let mut bytes = Vec::with_capacity(data.len() * 2);
    for v in data {
        bytes.extend_from_slice(&v.to_be_bytes());
    }
    write_png(
        path,
        w,
        h,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &bytes,
    )
}

/// Writes `data` (`width * height` bytes, rows top to bottom) as an 8-bit grey PNG (label maps).
pub fn write_gray8_png(
    path: &Path,
    width: usize,
    height: usize,
    data: &[u8],
) -> Result<(), FileError> {
    let (w, h) = check_size(path, width, height, data.len(), 1, "8-bit grey")?;
    write_png(
        path,
        w,
        h,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        data,
    )
}
