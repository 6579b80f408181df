//! Sets `cfg(regolith_rvv)` when the build targets RISC-V with the vector extension, so
//! the kernels can pick their vector paths at compile time (`arch/rustflags.rs`, shared with
//! `regolith-arch`, says how that is read from the flags).
//!
//! Sets `cfg(regolith_vnni)` when the build targets x86-64 with `avx512vnni` and
//! `avx512vl` (cargo's `CARGO_CFG_TARGET_FEATURE`, e.g. `-C target-cpu=native` on such a
//! CPU). Compilers before 1.89, where those features were unstable, do not report them, so
//! they keep the AVX2 tile and the core's declared rust-version stays true. Nothing else is
//! read or written.

include!("arch/rustflags.rs");

fn main() {
    println!("cargo::rustc-check-cfg=cfg(regolith_rvv)");
    println!("cargo::rustc-check-cfg=cfg(regolith_vnni)");
    println!("cargo::rerun-if-env-changed=CARGO_ENCODED_RUSTFLAGS");
    let x86_64 = std::env::var("CARGO_CFG_TARGET_ARCH").is_ok_and(|a| a == "x86_64");
    let target_features = std::env::var("CARGO_CFG_TARGET_FEATURE").unwrap_or_default();
    let has = |f: &str| target_features.split(',').any(|t| t == f);
    if x86_64 && has("avx2") && has("avx512vnni") && has("avx512vl") {
        println!("cargo::rustc-cfg=regolith_vnni");
    }
    if riscv_vector_build() {
        println!("cargo::rustc-cfg=regolith_rvv");
    }
}
