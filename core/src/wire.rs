//! Little-endian fields of byte buffers, the one place the core decodes and encodes them.
//!
//! A field is a byte range (`Field`, as in smoltcp's `field` modules). Every read is
//! bounds-checked and returns `None` instead of panicking, and every write returns `None`
//! when the range is not inside the buffer, so blobs from `include_bytes!` or a flash
//! address parse the same way on any host endianness.

use core::ops::Range;

/// A field's byte range within its table entry or header.
pub type Field = Range<usize>;

/// `bytes[offset..offset + len]`, or `None` if it is not inside `bytes` (no overflow).
pub fn range(bytes: &[u8], offset: usize, len: usize) -> Option<&[u8]> {
    bytes.get(offset..offset.checked_add(len)?)
}

fn array<const N: usize>(bytes: &[u8], field: Field) -> Option<[u8; N]> {
    let s = bytes.get(field)?;
    let mut a = [0u8; N];
    if s.len() != N {
        return None;
    }
    a.copy_from_slice(s);
    Some(a)
}

/// The byte of a one-byte `field`.
pub fn u8_at(bytes: &[u8], field: Field) -> Option<u8> {
    array::<1>(bytes, field).map(|a| a[0])
}

/// The little-endian `u16` of a two-byte `field`.
pub fn u16_at(bytes: &[u8], field: Field) -> Option<u16> {
    array(bytes, field).map(u16::from_le_bytes)
}

/// The little-endian `i16` of a two-byte `field`.
pub fn i16_at(bytes: &[u8], field: Field) -> Option<i16> {
    array(bytes, field).map(i16::from_le_bytes)
}

/// The little-endian `u32` of a four-byte `field`.
pub fn u32_at(bytes: &[u8], field: Field) -> Option<u32> {
    array(bytes, field).map(u32::from_le_bytes)
}

/// The little-endian `i32` at index `i` of a byte slice holding packed `i32`s, or `None`.
#[inline]
pub fn i32_at(bytes: &[u8], i: usize) -> Option<i32> {
    let start = i.checked_mul(4)?;
    array(bytes, start..start.checked_add(4)?).map(i32::from_le_bytes)
}

fn put<const N: usize>(bytes: &mut [u8], field: Field, v: [u8; N]) -> Option<()> {
    let s = bytes.get_mut(field)?;
    if s.len() != N {
        return None;
    }
    s.copy_from_slice(&v);
    Some(())
}

/// Writes the byte of a one-byte `field`.
pub fn put_u8(bytes: &mut [u8], field: Field, v: u8) -> Option<()> {
    put(bytes, field, [v])
}

/// Writes `v` little-endian into a two-byte `field`.
pub fn put_u16(bytes: &mut [u8], field: Field, v: u16) -> Option<()> {
    put(bytes, field, v.to_le_bytes())
}

/// Writes `v` little-endian into a two-byte `field`.
pub fn put_i16(bytes: &mut [u8], field: Field, v: i16) -> Option<()> {
    put(bytes, field, v.to_le_bytes())
}

/// Writes `v` little-endian into a four-byte `field`.
pub fn put_u32(bytes: &mut [u8], field: Field, v: u32) -> Option<()> {
    put(bytes, field, v.to_le_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_and_writes_little_endian_inside_the_buffer_only() {
        let mut b = [0x01, 0x02, 0x03, 0x04, 0xFF, 0xFF, 0xFF, 0x7F, 0x09];
        assert_eq!(u16_at(&b, 0..2), Some(0x0201));
        assert_eq!(u16_at(&b, 2..4), Some(0x0403));
        assert_eq!(i16_at(&b, 4..6), Some(-1));
        assert_eq!(u32_at(&b, 4..8), Some(0x7FFF_FFFF));
        assert_eq!(u32_at(&b, 6..10), None);
        assert_eq!(u8_at(&b, 8..9), Some(9));
        assert_eq!(
            u16_at(&b, 0..3),
            None,
            "a field of the wrong width is refused"
        );
        assert_eq!(range(&b, usize::MAX, 2), None);
        assert_eq!(range(&b, 7, 2), Some(&b[7..9]));
        assert_eq!(i32_at(&b, 1), Some(i32::MAX));
        assert_eq!(i32_at(&b, 2), None);
        assert_eq!(i32_at(&b, usize::MAX / 2), None);
        assert_eq!(put_u16(&mut b, 0..2, 0xBEEF), Some(()));
        assert_eq!(b[..2], [0xEF, 0xBE]);
        assert_eq!(put_i16(&mut b, 2..4, -2), Some(()));
        assert_eq!(b[2..4], [0xFE, 0xFF]);
        assert_eq!(put_u32(&mut b, 6..10, 1), None);
        assert_eq!(
            b[6..9],
            [0xFF, 0x7F, 0x09],
            "a refused write changes nothing"
        );
        assert_eq!(put_u8(&mut b, 8..9, 3), Some(()));
        assert_eq!(b[8], 3);
    }
}
