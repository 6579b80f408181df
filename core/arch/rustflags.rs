// Shared by the build scripts of `regolith-core` and `regolith-arch` (`include!`), so both
// agree on when a build targets RISC-V with the vector extension. Stable rustc does not
// expose `cfg(target_feature = "v")` (an unstable target feature), so the flags cargo
// passes to rustc are read: `-C target-feature=...+v...` or a `-C target-cpu` with vectors
// (`sifive-x280`, the PIC64-HPSC core).

/// Whether this build targets RISC-V with the vector extension (`CARGO_ENCODED_RUSTFLAGS`).
fn riscv_vector_build() -> bool {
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
    riscv && (v_on || cpu_v)
}
