//! CRC-32 (IEEE 802.3 / zlib: reflected polynomial 0xEDB88320, initial value and final XOR
//! 0xFFFFFFFF), for integrity checks of byte blobs such as a flight model held in flash.
//!
//! Table-driven, one byte per step; the 1 KiB table is built at compile time, so nothing is
//! computed at start-up. Check value: `crc32(b"123456789") == 0xCBF43926`.

/// The 256-entry table, computed by the compiler.
const TABLE: [u32; 256] = build_table();

const fn build_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

/// Incremental CRC-32: feed bytes with [`Crc32::update`], read with [`Crc32::finish`].
#[derive(Debug, Clone, Copy)]
pub struct Crc32(u32);

impl Default for Crc32 {
    fn default() -> Self {
        Crc32::new()
    }
}

impl Crc32 {
    /// Fresh state.
    pub const fn new() -> Self {
        Crc32(0xFFFF_FFFF)
    }

    /// Feeds bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        let mut c = self.0;
        for &b in bytes {
            c = TABLE[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
        }
        self.0 = c;
    }

    /// The CRC of everything fed so far.
    pub fn finish(&self) -> u32 {
        self.0 ^ 0xFFFF_FFFF
    }
}

/// CRC-32 of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = Crc32::new();
    c.update(bytes);
    c.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_check_values() {
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(
            crc32(b"The quick brown fox jumps over the lazy dog"),
            0x414F_A339
        );
    }

    #[test]
    fn incremental_equals_one_shot_and_every_bit_flip_changes_it() {
        let data: [u8; 64] = core::array::from_fn(|i| (i * 37 + 11) as u8);
        let mut c = Crc32::new();
        c.update(&data[..17]);
        c.update(&data[17..]);
        assert_eq!(c.finish(), crc32(&data));
        let base = crc32(&data);
        let mut d = data;
        for i in 0..data.len() * 8 {
            d[i / 8] ^= 1 << (i % 8);
            assert_ne!(crc32(&d), base, "bit {i}");
            d[i / 8] ^= 1 << (i % 8);
        }
    }
}
