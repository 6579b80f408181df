//! Sets `cfg(regolith_rvv)` when the build targets RISC-V with the vector extension, so
//! the kernels can pick their auto-vectorised shape at compile time. Stable rustc does not
//! expose `cfg(target_feature = "v")` (an unstable target feature), so the flags cargo
//! passes to rustc are read instead: `-C target-feature=...+v...` or a `-C target-cpu`
//! with vectors (`sifive-x280`, the PIC64-HPSC core).
//!
//! Sets `cfg(regolith_vnni)` when the build targets x86-64 with `avx512vnni` and
//! `avx512vl` (cargo's `CARGO_CFG_TARGET_FEATURE`, e.g. `-C target-cpu=native` on such a
//! CPU). Compilers before 1.89, where those features were unstable, do not report them, so
//! they keep the AVX2 tile and the core's declared rust-version stays true. Nothing else is
//! read or written.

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
    let riscv = std::env::var("CARGO_CFG_TARGET_ARCH").is_ok_and(|a| a.starts_with("riscv"));
    let flags = std::env::var("CARGO_ENCODED_RUSTFLAGS").unwrap_or_default();
    let flags: Vec<&str> = flags.split('\x1f').collect();
    // `-C x=y`, `-Cx=y` or `--codegen x=y`: the values of codegen option `name`.
    let values = |name: &str| -> Vec<String> {
        let mut out = Vec::new();
        let mut it = flags.iter().peekable();
        while let Some(f) = it.next() {
            let opt = match *f {
                "-C" | "--codegen" => it.next().map(|s| s.to_string()),
                f => f.strip_prefix("-C").map(str::to_string),
            };
            if let Some(v) = opt.as_deref().and_then(|o| o.strip_prefix(name)) {
                if let Some(v) = v.strip_prefix('=') {
                    out.push(v.to_string());
                }
            }
        }
        out
    };
    let features = values("target-feature");
    let v_on = features
        .iter()
        .flat_map(|f| f.split(','))
        .fold(false, |on, f| match f {
            "+v" => true,
            "-v" => false,
            _ => on,
        });
    let cpu_v = values("target-cpu").iter().any(|c| c == "sifive-x280");
    if riscv && (v_on || cpu_v) {
        println!("cargo::rustc-cfg=regolith_rvv");
    }
}
