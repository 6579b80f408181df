//! AVX-512 VNNI's `vpdpbusd` (ymm) as a safe function, for `regolith-core`'s VNNI
//! convolution tile (`core/src/nn/conv_vnni.rs`).
//!
//! Why it is needed: `core::arch::x86_64::_mm256_dpbusd_epi32` is a `#[target_feature]`
//! function, safe to call only from functions that carry the same attribute. A build-wide
//! `-C target-cpu` or `-C target-feature` enables the instruction for every function but
//! does not count for that rule (rustc 1.95), and the safe SIMD crates of the design card
//! (`wide` 0.7, `safe_arch` 1.2) have no VNNI operation.
//!
//! Safety argument: `dpbusd` exists only when this crate is compiled with `avx512vnni`
//! and `avx512vl` enabled (the `cfg` below, evaluated for this crate's own compilation, and
//! cargo passes the same target flags to every crate of a build), so the instruction is
//! part of the target the whole program is built for, exactly as for any code the compiler
//! emits under those flags. The intrinsic's only precondition is that target feature: it
//! takes and returns registers, reads and writes no memory, and has no undefined input
//! values. On compilers before 1.89 the features are not exposed to `cfg` and the module is
//! empty.

#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx512vnni",
    target_feature = "avx512vl"
))]
pub use imp::dpbusd;

#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx512vnni",
    target_feature = "avx512vl"
))]
// Compiled only where the compiler reports these features to `cfg`, i.e. rustc 1.89 or
// newer, where the intrinsic is stable: the crate's rust-version 1.85 builds it empty.
#[clippy::msrv = "1.89"]
mod imp {
    use core::arch::x86_64::{__m256i, _mm256_dpbusd_epi32};

    /// `vpdpbusd` ymm: for each of the 8 `i32` lanes, `acc + sum over j < 4 of u[4 lane + j]
    /// (unsigned byte) * s[4 lane + j] (signed byte)`, the four products exact in 16 bits and
    /// the sum added with wrap-around (not saturating).
    #[inline(always)]
    pub fn dpbusd(acc: __m256i, u: __m256i, s: __m256i) -> __m256i {
        // SAFETY: compiled only with avx512vnni and avx512vl enabled for the whole build
        // (the module's cfg), the intrinsic's one precondition; see the module doc.
        unsafe { _mm256_dpbusd_epi32(acc, u, s) }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        /// Against the definition, lane by lane, over edge and mixed bytes.
        #[test]
        fn dpbusd_is_the_exact_four_tap_sum() {
            let mut next = crate::xorshift();
            for case in 0..200 {
                let acc: [i32; 8] = core::array::from_fn(|_| next() as i32);
                let u: [u8; 32] = core::array::from_fn(|i| match case % 3 {
                    0 => 255,
                    1 => (i * 37) as u8,
                    _ => next() as u8,
                });
                let s: [i8; 32] = core::array::from_fn(|i| match case % 3 {
                    0 => -128,
                    1 => (i as i8).wrapping_mul(29),
                    _ => next() as i8,
                });
                let got: [i32; 8] = cast(dpbusd(cast(acc), cast(u), cast(s)));
                for l in 0..8 {
                    let dot: i32 = (0..4)
                        .map(|j| u[4 * l + j] as i32 * s[4 * l + j] as i32)
                        .sum();
                    assert_eq!(got[l], acc[l].wrapping_add(dot), "case {case} lane {l}");
                }
            }
        }

        fn cast<A: bytemuck::Pod, B: bytemuck::Pod>(a: A) -> B {
            bytemuck::cast(a)
        }
    }
}
