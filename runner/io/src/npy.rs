//! Writing NumPy `.npy` files (format version 1.0), so that grids and maps the `regolith`
//! command produces load with `numpy.load(path)`.
//!
//! Files are little-endian, C (row-major) order, with the header padded by spaces and ended by
//! `'\n'` so that the array data starts at a multiple of 64 bytes, as NumPy itself writes them.
//! Elements are serialised with `to_le_bytes`, so the output is the same on any host.

use crate::atomic::write_atomic;
use crate::bounded::read_capped;
use crate::error::{FileError, FileErrorKind};
use std::io::Write;
use std::path::Path;

/// An element type that can be stored in a `.npy` file.
pub trait NpyElement: Copy {
    /// The NumPy `descr` string, e.g. `'<f4'`.
    const DESCR: &'static str;
    /// Appends the little-endian bytes of `self` to `out`.
    fn put_le(self, out: &mut Vec<u8>);
}

macro_rules! npy_element {
    ($t:ty, $d:expr) => {
        impl NpyElement for $t {
            const DESCR: &'static str = $d;
            fn put_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
}

npy_element!(u8, "|u1");
npy_element!(u16, "<u2");
npy_element!(i16, "<i2");
npy_element!(i32, "<i4");
npy_element!(u32, "<u4");
npy_element!(f32, "<f4");
npy_element!(f64, "<f8");
npy_element!(i64, "<i8");
npy_element!(u64, "<u8");

const MAGIC: &[u8; 6] = b"\x93NUMPY";
const ALIGN: usize = 64;

/// The shape tuple as NumPy prints it: `()`, `(5,)`, `(3, 4)`.
pub fn shape_tuple(shape: &[usize]) -> String {
    match shape {
        [] => "()".to_string(),
        [n] => format!("({n},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(|n| n.to_string()).collect();
            format!("({})", parts.join(", "))
        }
    }
}

/// The complete header (magic, version, length, dict, padding) for an array, or `None` if the
/// dict does not fit the 16-bit header length of format 1.0.
pub fn npy_header(descr: &str, shape: &[usize]) -> Option<Vec<u8>> {
    let dict = format!(
        "{{'descr': '{descr}', 'fortran_order': False, 'shape': {}, }}",
        shape_tuple(shape)
    );
    // 6 magic + 2 version + 2 length, then dict, spaces, '\n'.
    let unpadded = 10 + dict.len() + 1;
    let total = unpadded.div_ceil(ALIGN) * ALIGN;
    let header_len = total - 10;
    let header_len16 = u16::try_from(header_len).ok()?;
    let mut h = Vec::with_capacity(total);
    h.extend_from_slice(MAGIC);
    h.extend_from_slice(&[1, 0]);
    h.extend_from_slice(&header_len16.to_le_bytes());
    h.extend_from_slice(dict.as_bytes());
    h.resize(total - 1, b' ');
    h.push(b'\n');
    debug_assert_eq!(h.len() % ALIGN, 0);
    Some(h)
}

/// Writes `data` with the given `shape` (C order: the last index varies fastest) to `path`.
///
/// The product of `shape` must equal `data.len()` (an empty shape means one scalar).
pub fn write_npy<T: NpyElement>(path: &Path, shape: &[usize], data: &[T]) -> Result<(), FileError> {
    let count = shape.iter().try_fold(1usize, |acc, &n| acc.checked_mul(n));
    if count != Some(data.len()) {
        return Err(FileError::new(
            path,
            format!(
                "cannot write array: shape {} holds {} values but {} were given",
                shape_tuple(shape),
                count.map_or_else(|| "too many".to_string(), |c| c.to_string()),
                data.len()
            ),
        ));
    }
    let header = npy_header(T::DESCR, shape).ok_or_else(|| {
        FileError::new(
            path,
            format!(
                "cannot write array: shape {} is too long for a .npy header",
                shape_tuple(shape)
            ),
        )
    })?;
    write_atomic(path, |out| {
        let io = |e: std::io::Error| FileError::from_write_io(path, &e);
        out.write_all(&header).map_err(io)?;
        let mut chunk = Vec::with_capacity(64 * 1024);
        for block in data.chunks(8192) {
            chunk.clear();
            for &v in block {
                v.put_le(&mut chunk);
            }
            out.write_all(&chunk).map_err(io)?;
        }
        Ok(())
    })
}

/// Parses the header of a `.npy` file (format 1.x, 2.x or 3.x): returns the `descr` string and
/// the shape, or `None` if `bytes` does not start with a well-formed C-order `.npy` header.
pub fn read_npy_header(bytes: &[u8]) -> Option<(String, Vec<usize>)> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return None;
    }
    let (len, start): (usize, usize) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return None;
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        _ => return None,
    };
    let dict = std::str::from_utf8(bytes.get(start..start.checked_add(len)?)?).ok()?;
    if !dict.ends_with('\n') {
        return None;
    }
    let dict = dict.trim();
    if !dict.starts_with('{') || !dict.ends_with('}') {
        return None;
    }
    if !dict.contains("'fortran_order': False") {
        return None;
    }
    let descr = {
        let rest = &dict[dict.find("'descr':")? + "'descr':".len()..];
        let rest = rest.trim_start();
        let quote = rest.chars().next()?;
        if quote != '\'' && quote != '"' {
            return None;
        }
        let rest = &rest[1..];
        rest[..rest.find(quote)?].to_string()
    };
    let shape = {
        let rest = &dict[dict.find("'shape':")? + "'shape':".len()..];
        let rest = rest.trim_start().strip_prefix('(')?;
        let inner = &rest[..rest.find(')')?];
        let mut dims = Vec::new();
        for part in inner.split(',') {
            let part = part.trim();
            if part.is_empty() {
                continue;
            }
            dims.push(part.trim_end_matches('L').parse::<usize>().ok()?);
        }
        dims
    };
    Some((descr, shape))
}

/// Size in bytes of one element of a `descr` this module writes, or `None` for any other.
pub fn descr_item_size(descr: &str) -> Option<usize> {
    match descr {
        "|u1" | "<u1" | "|i1" | "<i1" => Some(1),
        "<u2" | "<i2" => Some(2),
        "<u4" | "<i4" | "<f4" => Some(4),
        "<u8" | "<i8" | "<f8" => Some(8),
        _ => None,
    }
}

/// A `.npy` array as read: element type, shape and the raw little-endian element bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NpyArray {
    pub descr: String,
    pub shape: Vec<usize>,
    /// `product(shape) * item size` bytes, C order.
    pub data: Vec<u8>,
}

/// Largest `.npy` file read by default: 1 GiB.
pub const DEFAULT_NPY_LIMIT_BYTES: u64 = 1 << 30;

/// Parses a whole `.npy` file held in memory; the header's shape must account for exactly the
/// bytes that follow it (checked without wrapping before anything is copied).
pub fn parse_npy(bytes: &[u8]) -> Result<NpyArray, String> {
    let (descr, shape) = read_npy_header(bytes)
        .ok_or("not a .npy file with a well-formed C-order header (format 1.0 to 3.0)")?;
    let item = descr_item_size(&descr).ok_or_else(|| {
        format!("unsupported element type {descr:?} (expected a little-endian integer or float)")
    })?;
    let header_len = match bytes[6] {
        1 => 10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize,
        _ => 12 + u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
    };
    let payload = &bytes[header_len..];
    let want = shape.iter().try_fold(item, |acc, &n| acc.checked_mul(n));
    match want {
        Some(n) if n == payload.len() => Ok(NpyArray {
            descr,
            shape: shape.clone(),
            data: payload.to_vec(),
        }),
        Some(n) => Err(format!(
            "the header's shape {} of {descr:?} needs {n} data bytes, but the file holds {}",
            shape_tuple(&shape),
            payload.len()
        )),
        None => Err(format!(
            "the header's shape {} overflows: it cannot describe a file",
            shape_tuple(&shape)
        )),
    }
}

/// Reads a `.npy` file of at most `limit` bytes (see [`parse_npy`]).
pub fn read_npy(path: &Path, limit: u64) -> Result<NpyArray, FileError> {
    let bytes = read_capped(path, limit, ".npy file")?;
    parse_npy(&bytes).map_err(|what| FileError::with_kind(FileErrorKind::Malformed, path, what))
}
