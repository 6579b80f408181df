//! The `unsafe` code of Regolith's flight builds, all of it: one module per CPU feature,
//! each a few safe functions that `regolith-core` (`forbid(unsafe_code)`) calls, each with
//! its safety argument in its module doc, and each compiled only in builds that enable its
//! feature (elsewhere the module is empty, apart from `rvv`'s argument checks):
//! - [`vnni`]: AVX-512 VNNI's `vpdpbusd` (x86-64 with `avx512vnni` + `avx512vl`), for
//!   `core/src/nn/conv_vnni.rs`;
//! - [`sdot`]: AArch64's `sdot` by element and a 16-bit interleave (`dotprod`), for
//!   `core/src/nn/conv_sdot.rs`;
//! - [`rvv`]: one block of 8 output channels of an int8 convolution in RVV 1.0 assembly
//!   (RISC-V 64 with `v`, `cfg(regolith_rvv)` from `build.rs`), for
//!   `core/src/nn/conv_rvv.rs` and the transposed convolution.
//!
//! Why `unsafe` at all: stable Rust 1.95 has no RVV intrinsics and no stable `sdot`, and a
//! `#[target_feature]` intrinsic such as `vpdpbusd` is safe to call only from a function that
//! carries the attribute, which a build-wide `-C target-cpu` does not count as; the safe SIMD
//! crates of the design card (`wide`, `safe_arch`) have none of these operations.
#![no_std]
#![deny(missing_docs, unsafe_op_in_unsafe_fn)]

pub mod rvv;
pub mod sdot;
pub mod vnni;

/// The tests' xorshift64 generator (deterministic inputs for the instruction checks).
#[cfg(test)]
#[allow(dead_code)] // used by the modules of the enabled CPU features only
pub(crate) fn xorshift() -> impl FnMut() -> u64 {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    }
}
