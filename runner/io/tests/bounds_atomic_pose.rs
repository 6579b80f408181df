//! Capped reads, the atomic writer and the host camera pose.

use regolith_io::atomic::{write_atomic, write_bytes_atomic, TEMP_PREFIX};
use regolith_io::bounded::read_capped;
use regolith_io::camera_file::read_camera_file;
use regolith_io::png_io::{read_rgb_png, write_rgb_png};
use regolith_io::pose::{quaternion_to_matrix, HostCamera, RigidTransform};
use regolith_io::{FileError, FileErrorKind};
use std::path::{Path, PathBuf};

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regolith-io-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(TEMP_PREFIX))
        .collect()
}

#[test]
fn dev_zero_is_refused_as_an_endless_file_not_read_to_the_end() {
    let zero = Path::new("/dev/zero");
    if !zero.exists() {
        return;
    }
    let e = read_capped(zero, 4096, "camera JSON").unwrap_err();
    assert_eq!(e.kind, FileErrorKind::TooLarge);
    assert_eq!(
        e.to_string(),
        "/dev/zero: the camera JSON does not end within the limit of 4096 bytes"
    );
    // As --rgb and --camera: one-line errors, quickly (the PNG signature or the cap stops them).
    let e = read_rgb_png(zero).unwrap_err();
    assert!(e.to_string().contains("not a PNG file"), "{e}");
    let e = read_camera_file(zero).unwrap_err();
    assert_eq!(e.kind, FileErrorKind::TooLarge, "{e}");
    assert!(!e.to_string().contains('\n'));
}

#[test]
fn a_regular_file_over_the_cap_is_refused_with_its_size() {
    let d = tmp_dir("cap");
    let p = d.join("big.json");
    std::fs::write(&p, vec![b' '; 5000]).unwrap();
    let e = read_capped(&p, 4096, "JSON file").unwrap_err();
    assert_eq!(e.kind, FileErrorKind::TooLarge);
    assert!(
        e.to_string()
            .contains("is 5000 bytes, more than the limit of 4096 bytes"),
        "{e}"
    );
    assert_eq!(read_capped(&p, 5000, "JSON file").unwrap().len(), 5000);
}

#[test]
fn atomic_write_replaces_the_file_and_leaves_no_temporary() {
    let d = tmp_dir("atomic");
    let p = d.join("out.bin");
    write_bytes_atomic(&p, b"first").unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"first");
    write_bytes_atomic(&p, b"second, longer").unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"second, longer");
    assert!(leftovers(&d).is_empty(), "{:?}", leftovers(&d));
}

#[test]
fn a_failed_atomic_write_keeps_the_old_file_and_removes_the_temporary() {
    let d = tmp_dir("atomic-fail");
    let p = d.join("out.png");
    write_bytes_atomic(&p, b"old content").unwrap();
    let e = write_atomic(&p, |out| {
        use std::io::Write;
        out.write_all(&[7u8; 100_000]).unwrap();
        Err(FileError::new(&p, "stopped half way"))
    })
    .unwrap_err();
    assert_eq!(e.what, "stopped half way");
    assert_eq!(std::fs::read(&p).unwrap(), b"old content");
    assert!(leftovers(&d).is_empty(), "{:?}", leftovers(&d));
    // A writer refused for its arguments never touches the target either.
    let e = write_rgb_png(&p, 2, 2, &[0u8; 11]).unwrap_err();
    assert!(e.to_string().contains("expected 12"), "{e}");
    assert_eq!(std::fs::read(&p).unwrap(), b"old content");
}

#[test]
fn atomic_write_into_a_missing_folder_is_a_write_error_naming_the_target() {
    let d = tmp_dir("atomic-missing");
    let p = d.join("no/such/folder/out.json");
    let e = write_bytes_atomic(&p, b"{}").unwrap_err();
    assert_eq!(e.kind, FileErrorKind::Write);
    assert_eq!(e.path, p);
}

fn close(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> bool {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .all(|(x, y)| (x - y).abs() < 1e-12)
}

#[test]
fn quaternion_xyzw_gives_the_known_rotations() {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    // +90 degrees about z: x -> y, y -> -x.
    let rz = quaternion_to_matrix([0.0, 0.0, h, h]).unwrap();
    assert!(
        close(&rz, &[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
        "{rz:?}"
    );
    // +90 degrees about x: y -> z, z -> -y.
    let rx = quaternion_to_matrix([h, 0.0, 0.0, h]).unwrap();
    assert!(
        close(&rx, &[[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
        "{rx:?}"
    );
    // 180 degrees about y, unnormalised input.
    let ry = quaternion_to_matrix([0.0, 3.0, 0.0, 0.0]).unwrap();
    assert!(
        close(&ry, &[[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]),
        "{ry:?}"
    );
    // Identity is w = 1 (scalar last): reading it as wxyz would give a 180-degree turn about x.
    let id = quaternion_to_matrix([0.0, 0.0, 0.0, 1.0]).unwrap();
    assert!(close(
        &id,
        &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    ));
    assert!(quaternion_to_matrix([0.0; 4]).is_none());
    assert!(quaternion_to_matrix([f64::NAN, 0.0, 0.0, 1.0]).is_none());
}

#[test]
fn host_camera_converts_to_the_core_fixed_point_camera() {
    let cam = HostCamera {
        width: 640,
        height: 480,
        fx: 500.0,
        fy: 500.5,
        cx: 319.5,
        cy: 239.25,
        camera_to_base_link: RigidTransform {
            rotation: [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]],
            translation_m: [0.25, -0.125, 1.5],
        },
    };
    let core = cam.to_core().unwrap();
    let i = &core.intrinsics;
    assert_eq!((i.width, i.height), (640, 480));
    assert_eq!(
        (i.fx_q16, i.fy_q16, i.cx_q16, i.cy_q16),
        (
            500 << 16,
            (500 << 16) + (1 << 15),
            (319 << 16) + (1 << 15),
            (239 << 16) + (1 << 14)
        )
    );
    let one = 1 << 30;
    assert_eq!(
        core.extrinsics.rotation_q30,
        [[0, 0, one], [-one, 0, 0], [0, -one, 0]]
    );
    assert_eq!(core.extrinsics.translation_mm, [250, -125, 1500]);
    // Downscaling by 2: f / 2, c' = (c - 0.5) / 2.
    let half = cam.downscaled(2);
    assert_eq!(
        (half.width, half.height, half.fx, half.cx, half.cy),
        (320, 240, 250.0, 159.5, 119.375)
    );

    let too_wide = HostCamera {
        width: 70_000,
        ..cam
    };
    let e = too_wide.to_core().unwrap_err();
    assert!(e.to_string().contains("70000x480"), "{e}");
}
