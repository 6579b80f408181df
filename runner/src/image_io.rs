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

use std::fmt;
use std::fs::File;
use std::io::{BufWriter, Cursor, Write};
use std::path::{Path, PathBuf};

/// An error about one file: which file, and what is wrong with it in plain words.
///
/// Displayed as `"<path>: <what>"`. Shared by the `image_io`, `npy`, `camera_file` modules.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileError {
    pub path: PathBuf,
    pub what: String,
}

impl FileError {
    pub fn new(path: &Path, what: impl Into<String>) -> FileError {
        FileError {
            path: path.to_path_buf(),
            what: what.into(),
        }
    }

    /// An error from opening/reading a file, phrased for a person ("file not found", ...).
    pub fn from_read_io(path: &Path, e: &std::io::Error) -> FileError {
        FileError::new(path, describe_io_error(e, "cannot read the file"))
    }

    /// An error from creating/writing a file.
    pub fn from_write_io(path: &Path, e: &std::io::Error) -> FileError {
        FileError::new(path, describe_io_error(e, "cannot write the file"))
    }
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.what)
    }
}

impl std::error::Error for FileError {}

fn describe_io_error(e: &std::io::Error, fallback: &str) -> String {
    use std::io::ErrorKind;
    match e.kind() {
        ErrorKind::NotFound => "file not found (or its folder does not exist)".to_string(),
        ErrorKind::PermissionDenied => "permission denied".to_string(),
        ErrorKind::IsADirectory => "is a folder, not a file".to_string(),
        _ => format!("{fallback}: {e}"),
    }
}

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

/// Largest decoded image we agree to hold in memory (bytes).
const DECODE_LIMIT_BYTES: usize = 1 << 30;

fn read_png_bytes(path: &Path) -> Result<Vec<u8>, FileError> {
    let bytes = std::fs::read(path).map_err(|e| FileError::from_read_io(path, &e))?;
    if bytes.is_empty() {
        return Err(FileError::new(
            path,
            "the file is empty, expected a PNG image",
        ));
    }
    if bytes.len() < 8 || bytes[..8] != PNG_SIGNATURE {
        return Err(FileError::new(
            path,
            "not a PNG file (it does not start with the PNG signature)",
        ));
    }
    Ok(bytes)
}

fn decode_error(path: &Path, e: png::DecodingError) -> FileError {
    match e {
        png::DecodingError::IoError(io) => FileError::new(
            path,
            format!("the PNG file is truncated or unreadable: {io}"),
        ),
        png::DecodingError::Format(f) => FileError::new(path, format!("damaged PNG file: {f}")),
        png::DecodingError::LimitsExceeded => FileError::new(
            path,
            format!(
                "the PNG image is too large to load (more than {} MiB decoded)",
                DECODE_LIMIT_BYTES >> 20
            ),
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

fn decode(
    path: &Path,
    bytes: &[u8],
    transform: png::Transformations,
) -> Result<Decoded, FileError> {
    let mut decoder = png::Decoder::new_with_limits(
        Cursor::new(bytes),
        png::Limits {
            bytes: DECODE_LIMIT_BYTES,
        },
    );
    decoder.set_transformations(transform);
    let mut reader = decoder.read_info().map_err(|e| decode_error(path, e))?;
    let (src_color, src_depth) = {
        let info = reader.info();
        (info.color_type, info.bit_depth)
    };
    let (color, depth) = reader.output_color_type();
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let frame = reader
        .next_frame(&mut buf)
        .map_err(|e| decode_error(path, e))?;
    if frame.width == 0 || frame.height == 0 {
        return Err(FileError::new(
            path,
            "the PNG image has zero width or height",
        ));
    }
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

/// Reads a colour PNG as 8-bit RGB.
///
/// Accepts RGB, RGBA (alpha dropped), grey (replicated), grey+alpha (alpha dropped) and palette
/// images at any bit depth; 16-bit samples are reduced to 8 bits by keeping the high byte.
pub fn read_rgb_png(path: &Path) -> Result<RgbImage, FileError> {
    let bytes = read_png_bytes(path)?;
    // EXPAND: palette -> RGB(A), grey < 8 bit -> 8 bit, tRNS -> alpha. STRIP_16: keep high byte.
    let d = decode(
        path,
        &bytes,
        png::Transformations::EXPAND | png::Transformations::STRIP_16,
    )?;
    if d.depth != png::BitDepth::Eight {
        return Err(FileError::new(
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

/// Reads a depth PNG: 16-bit single-channel grey, millimetres (REP-118 `16UC1`), 0 = invalid.
///
/// PNG stores 16-bit samples big-endian; they are converted to native `u16`.
pub fn read_depth_png(path: &Path) -> Result<DepthImage, FileError> {
    let bytes = read_png_bytes(path)?;
    let d = decode(path, &bytes, png::Transformations::IDENTITY)?;
    if d.src_color != png::ColorType::Grayscale || d.src_depth != png::BitDepth::Sixteen {
        return Err(FileError::new(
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

fn check_size(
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

fn write_png(
    path: &Path,
    w: u32,
    h: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    bytes: &[u8],
) -> Result<(), FileError> {
    let file = File::create(path).map_err(|e| FileError::from_write_io(path, &e))?;
    let mut out = BufWriter::new(file);
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(color);
        enc.set_depth(depth);
        let enc_err = |e: png::EncodingError| match e {
            png::EncodingError::IoError(io) => FileError::from_write_io(path, &io),
            other => FileError::new(path, format!("cannot encode the PNG: {other}")),
        };
        let mut writer = enc.write_header().map_err(enc_err)?;
        writer.write_image_data(bytes).map_err(enc_err)?;
        writer.finish().map_err(enc_err)?;
    }
    out.flush()
        .map_err(|e| FileError::from_write_io(path, &e))?;
    Ok(())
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
