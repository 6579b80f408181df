//! The C test program `tests/c/pipeline_test.c` on the host: compiled with the system C
//! compiler (`CC`, default `gcc`) against the committed header and this build's static
//! library, then run on the golden model; it checks the golden digest line of the Rust test
//! and the error paths (see the program's header comment). `scripts/ffi_check.sh` does the
//! same on big-endian PowerPC under qemu.

use std::path::{Path, PathBuf};
use std::process::Command;

/// `libregolith_ffi.a` of the profile this test was built in (`target/<profile>/`).
fn static_lib() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps");
    let lib = profile_dir.join("libregolith_ffi.a");
    assert!(lib.is_file(), "{} not built", lib.display());
    lib
}

#[test]
fn c_program_gives_the_rust_golden_digest() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("regolith-ffi-c-{}", std::process::id()));
    std::fs::create_dir_all(&out).expect("temp dir");
    let exe = out.join("pipeline_test");
    let cc = std::env::var("CC").unwrap_or_else(|_| "gcc".into());
    let status = Command::new(&cc)
        .args(["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-I"])
        .arg(dir.join("include"))
        .arg(dir.join("tests/c/pipeline_test.c"))
        .arg(static_lib())
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&exe)
        .status()
        .unwrap_or_else(|e| panic!("cannot run {cc}: {e}"));
    assert!(status.success(), "{cc} failed");
    let model = dir.join("../../tests/golden/unet_tiny_2head.rgm");
    let expected = regolith_tests::pipeline::EXPECTED;
    let run = Command::new(&exe)
        .arg(&model)
        .arg(expected)
        .output()
        .expect("run the C program");
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    std::fs::remove_dir_all(&out).ok();
    assert!(run.status.success(), "C program failed:\n{stdout}\n{stderr}");
    assert!(
        stdout.lines().any(|l| l == expected),
        "the C program did not print the golden line:\n{stdout}"
    );
}
