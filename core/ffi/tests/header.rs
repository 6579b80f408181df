//! `include/regolith.h` is what C users include: regenerate it from the crate with cbindgen
//! and fail if the committed file differs (so the header cannot drift from the code).
//! `REGOLITH_BLESS_HEADER=1` writes the regenerated header instead.

use std::path::Path;

#[test]
fn committed_header_matches_the_crate() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header")
        .write(&mut generated);
    let generated = String::from_utf8(generated).expect("UTF-8 header");
    let path = dir.join("include/regolith.h");
    if std::env::var_os("REGOLITH_BLESS_HEADER").is_some() {
        std::fs::write(&path, &generated).expect("write header");
        eprintln!("wrote {}", path.display());
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "{} differs from the crate: rerun with REGOLITH_BLESS_HEADER=1 and commit it",
        path.display()
    );
    // The header declares every entry point.
    for f in [
        "regolith_config_default",
        "regolith_sizes",
        "regolith_pipeline_init",
        "regolith_pipeline_release",
        "regolith_process",
        "regolith_error_message",
    ] {
        assert!(generated.contains(&format!("{f}(")), "{f} missing");
    }
}
