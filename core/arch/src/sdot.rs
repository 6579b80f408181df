//! AArch64's `sdot` (by element, from the dot-product extension `FEAT_DotProd`) and a
//! 16-bit interleave as safe functions, for `regolith-core`'s dot-product convolution tile
//! (`core/src/nn/conv_sdot.rs`).
//!
//! Why it is needed: the `vdotq_laneq_s32` intrinsic is unstable in rustc 1.95
//! (`stdarch_neon_dotprod`), and the safe SIMD crates of the design card (`wide` 0.7) have
//! no dot product. The instruction is written as inline assembly on registers.
//!
//! Safety argument: `sdot_lane` and `zip_pairs` exist only when this crate is compiled for AArch64 with
//! `dotprod` enabled (`cfg(target_feature = "dotprod")`, e.g. `-C target-feature=+dotprod`
//! or a `-C target-cpu` that has it; cargo passes the same target flags to every crate of a
//! build), so the instruction is part of the target the whole program is built for, as for
//! any code the compiler emits under those flags (`zip_pairs` is base NEON). The assembly reads its three vector
//! operands and writes the accumulator's register only: no memory, no stack, no flags
//! (`pure, nomem, nostack`); every input bit pattern is a valid value. The lane index is a
//! constant checked at compile time to be 0..=3.

#[cfg(all(target_arch = "aarch64", target_feature = "dotprod"))]
pub use imp::{sdot_lane, zip_pairs};

#[cfg(all(target_arch = "aarch64", target_feature = "dotprod"))]
mod imp {
    use core::arch::aarch64::{int16x8_t, int32x4_t, int8x16_t, vzip1q_s16, vzip2q_s16};

    /// The 16-bit units of `a` and `b` interleaved (`zip1` and `zip2` `.8h`): units
    /// `[a0 b0 a1 b1 a2 b2 a3 b3]` and `[a4 b4 a5 b5 a6 b6 a7 b7]`, unit `i` being bytes
    /// `2 i, 2 i + 1`. The tile's weight regrouping: LLVM builds this shuffle from plain
    /// arrays with lane-by-lane loads (about 110 instructions instead of 2).
    #[inline(always)]
    pub fn zip_pairs(a: [i8; 16], b: [i8; 16]) -> [[i8; 16]; 2] {
        // SAFETY: same-size plain data, every bit pattern valid; `vzip1q_s16` and
        // `vzip2q_s16` are NEON (every AArch64 target has it) on registers only.
        unsafe {
            let a = core::mem::transmute::<[i8; 16], int16x8_t>(a);
            let b = core::mem::transmute::<[i8; 16], int16x8_t>(b);
            [
                core::mem::transmute::<int16x8_t, [i8; 16]>(vzip1q_s16(a, b)),
                core::mem::transmute::<int16x8_t, [i8; 16]>(vzip2q_s16(a, b)),
            ]
        }
    }

    /// `sdot acc.4s, w.16b, x.4b[L]`: for each of the 4 `i32` lanes `i`, `acc[i] + sum
    /// over j < 4 of w[4 i + j] * x[4 L + j]` (signed bytes), added with wrap-around.
    #[inline(always)]
    pub fn sdot_lane<const L: i32>(acc: [i32; 4], w: [i8; 16], x: [i8; 16]) -> [i32; 4] {
        const { assert!(L >= 0 && L < 4, "sdot lane index is 0..=3") };
        // SAFETY: arrays and NEON vectors of the same size, every bit pattern valid.
        let (mut a, w, x): (int32x4_t, int8x16_t, int8x16_t) = unsafe {
            (
                core::mem::transmute::<[i32; 4], int32x4_t>(acc),
                core::mem::transmute::<[i8; 16], int8x16_t>(w),
                core::mem::transmute::<[i8; 16], int8x16_t>(x),
            )
        };
        // SAFETY: compiled only with `dotprod` enabled for the whole build (the module's
        // cfg); registers only (see the module doc).
        unsafe {
            core::arch::asm!(
                "sdot {a:v}.4s, {w:v}.16b, {x:v}.4b[{l}]",
                a = inout(vreg) a,
                w = in(vreg) w,
                x = in(vreg) x,
                l = const L,
                options(pure, nomem, nostack),
            );
        }
        // SAFETY: as above.
        unsafe { core::mem::transmute::<int32x4_t, [i32; 4]>(a) }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn zip_pairs_interleaves_16_bit_units() {
            let a: [i8; 16] = core::array::from_fn(|i| i as i8);
            let b: [i8; 16] = core::array::from_fn(|i| 100 + i as i8);
            let [lo, hi] = zip_pairs(a, b);
            for u in 0..8 {
                let (src, i) = (if u % 2 == 0 { &a } else { &b }, u / 2);
                assert_eq!(lo[2 * u..2 * u + 2], src[2 * i..2 * i + 2]);
                assert_eq!(hi[2 * u..2 * u + 2], src[8 + 2 * i..8 + 2 * i + 2]);
            }
        }

        /// Against the definition, lane by lane, for every index, over edge and mixed bytes.
        #[test]
        fn sdot_lane_is_the_exact_four_tap_sum() {
            let mut next = crate::xorshift();
            for case in 0..200 {
                let acc: [i32; 4] = core::array::from_fn(|_| next() as i32);
                let w: [i8; 16] = core::array::from_fn(|i| match case % 3 {
                    0 => -128,
                    1 => (i as i8).wrapping_mul(29),
                    _ => next() as i8,
                });
                let x: [i8; 16] = core::array::from_fn(|i| match case % 3 {
                    0 => -128,
                    1 => (i as i8).wrapping_mul(-37),
                    _ => next() as i8,
                });
                let got = [
                    sdot_lane::<0>(acc, w, x),
                    sdot_lane::<1>(acc, w, x),
                    sdot_lane::<2>(acc, w, x),
                    sdot_lane::<3>(acc, w, x),
                ];
                for (l, got) in got.iter().enumerate() {
                    for i in 0..4 {
                        let dot: i32 = (0..4)
                            .map(|j| w[4 * i + j] as i32 * x[4 * l + j] as i32)
                            .sum();
                        assert_eq!(got[i], acc[i].wrapping_add(dot), "case {case} lane {l} {i}");
                    }
                }
            }
        }
    }
}
