//! The C test program `tests/c/pipeline_test.c` on the host: compiled with the system C
//! compiler (`CC`, default `gcc`) against the committed header and this build's static
//! library, then run on both golden cases (32x32 with the tiny model, 256x256 with the
//! shipped one); it checks the golden digest lines of the Rust test and the error paths (see
//! the program's header comment). `scripts/ffi_check.sh` does the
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
        .args([
            "-std=c99",
            "-O2",
            "-Wall",
            "-Wextra",
            "-Wpedantic",
            "-Werror",
            "-I",
        ])
        .arg(dir.join("include"))
        .arg(dir.join("tests/c/pipeline_test.c"))
        .arg(static_lib())
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&exe)
        .status()
        .unwrap_or_else(|e| panic!("cannot run {cc}: {e}"));
    assert!(status.success(), "{cc} failed");
    let cases = [
        (
            "small",
            "../../tests/golden/unet_tiny_2head.rgm",
            regolith_tests::pipeline::EXPECTED,
        ),
        (
            "full",
            "../../runner/models/files/appearance_mt8.rgm",
            regolith_tests::pipeline::EXPECTED_FULL,
        ),
    ];
    let mut failed = Vec::new();
    for (mode, model, expected) in cases {
        let run = Command::new(&exe)
            .arg(dir.join(model))
            .arg(expected)
            .arg(mode)
            .output()
            .expect("run the C program");
        let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
        let stderr = String::from_utf8_lossy(&run.stderr);
        if !run.status.success() || !stdout.lines().any(|l| l == expected) {
            failed.push(format!("{mode}: {}\n{stdout}\n{stderr}", run.status));
        }
    }
    std::fs::remove_dir_all(&out).ok();
    assert!(
        failed.is_empty(),
        "C program failed:\n{}",
        failed.join("\n")
    );
}
