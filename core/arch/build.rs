//! Sets `cfg(regolith_rvv)` for builds that target RISC-V with the vector extension
//! (`rustflags.rs`, shared with regolith-core's build script). Nothing else is read or written.

include!("rustflags.rs");

fn main() {
    println!("cargo::rustc-check-cfg=cfg(regolith_rvv)");
    println!("cargo::rerun-if-env-changed=CARGO_ENCODED_RUSTFLAGS");
    if riscv_vector_build() {
        println!("cargo::rustc-cfg=regolith_rvv");
    }
}
