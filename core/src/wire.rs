//! Checked little-endian views over byte buffers (the smoltcp way: every read is
//! bounds-checked and returns `None` instead of panicking), for parsing blobs such as a
//! flight model from `include_bytes!` or a flash address, on any host endianness.

/// A read cursor over a byte slice. Reads advance the cursor only when they succeed.
#[derive(Debug, Clone, Copy)]
pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// A cursor at the start of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, pos: 0 }
    }

    /// Bytes consumed so far.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.pos
    }

    /// The next `n` bytes, or `None` if fewer are left.
    pub fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.pos.checked_add(n)?;
        let s = self.bytes.get(self.pos..end)?;
        self.pos = end;
        Some(s)
    }

    /// The next `N` bytes as an array.
    pub fn array<const N: usize>(&mut self) -> Option<[u8; N]> {
        let s = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Some(a)
    }

    /// A byte.
    pub fn u8(&mut self) -> Option<u8> {
        self.array::<1>().map(|a| a[0])
    }

    /// A little-endian `u16`.
    pub fn u16_le(&mut self) -> Option<u16> {
        self.array().map(u16::from_le_bytes)
    }

    /// A little-endian `u32`.
    pub fn u32_le(&mut self) -> Option<u32> {
        self.array().map(u32::from_le_bytes)
    }

    /// A little-endian `i32`.
    pub fn i32_le(&mut self) -> Option<i32> {
        self.array().map(i32::from_le_bytes)
    }
}

/// `bytes[offset..offset + len]`, or `None` if it is not inside `bytes` (no overflow).
pub fn range(bytes: &[u8], offset: usize, len: usize) -> Option<&[u8]> {
    bytes.get(offset..offset.checked_add(len)?)
}

/// The little-endian `i32` at index `i` of a byte slice holding packed `i32`s, or `None`.
pub fn i32_at(bytes: &[u8], i: usize) -> Option<i32> {
    let s = range(bytes, i.checked_mul(4)?, 4)?;
    Some(i32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_little_endian_and_stops_at_the_end() {
        let b = [0x01, 0x02, 0x03, 0x04, 0xFF, 0xFF, 0xFF, 0x7F, 0x09];
        let mut r = Reader::new(&b);
        assert_eq!(r.u16_le(), Some(0x0201));
        assert_eq!(r.u16_le(), Some(0x0403));
        assert_eq!(r.i32_le(), Some(i32::MAX));
        assert_eq!(r.u32_le(), None);
        assert_eq!(r.position(), 8);
        assert_eq!(r.u8(), Some(9));
        assert_eq!(r.u8(), None);
        assert_eq!(r.remaining(), 0);
        assert_eq!(range(&b, usize::MAX, 2), None);
        assert_eq!(range(&b, 7, 2), Some(&b[7..9]));
        assert_eq!(i32_at(&b, 1), Some(i32::MAX));
        assert_eq!(i32_at(&b, 2), None);
        assert_eq!(i32_at(&b, usize::MAX / 2), None);
    }
}
