//! Tests for `regolith_io::npy`: the .npy writer, checked byte by byte and, where numpy is
//! installed, against numpy itself.

use regolith_io::npy::{npy_header, read_npy_header, shape_tuple, write_npy};
use std::path::PathBuf;
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("regolith-io-npy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The data part of a .npy v1.0 file.
fn body(b: &[u8]) -> &[u8] {
    let start = 10 + u16::from_le_bytes([b[8], b[9]]) as usize;
    assert_eq!(start % 64, 0);
    &b[start..]
}

fn numpy_available() -> bool {
    Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

#[test]
fn shape_tuples_as_numpy_prints_them() {
    assert_eq!(shape_tuple(&[]), "()");
    assert_eq!(shape_tuple(&[5]), "(5,)");
    assert_eq!(shape_tuple(&[3, 4]), "(3, 4)");
    assert_eq!(shape_tuple(&[2, 3, 4]), "(2, 3, 4)");
}

#[test]
fn header_layout() {
    for shape in [
        &[][..],
        &[5][..],
        &[100, 100][..],
        &[1, 2, 3, 4, 5, 6, 7, 8][..],
    ] {
        let h = npy_header("<f4", shape).unwrap();
        assert_eq!(h.len() % 64, 0);
        assert_eq!(&h[..8], b"\x93NUMPY\x01\x00");
        assert_eq!(u16::from_le_bytes([h[8], h[9]]) as usize, h.len() - 10);
        assert_eq!(*h.last().unwrap(), b'\n');
        let text = std::str::from_utf8(&h[10..]).unwrap();
        assert!(text.starts_with(&format!(
            "{{'descr': '<f4', 'fortran_order': False, 'shape': {}, }}",
            shape_tuple(shape)
        )));
        assert!(text[..text.len() - 1].trim_end().ends_with('}'));
        assert_eq!(
            read_npy_header(&h),
            Some(("<f4".to_string(), shape.to_vec()))
        );
    }
}

#[test]
fn every_element_type_writes_little_endian() {
    let p = tmp("u8.npy");
    write_npy(&p, &[3], &[1u8, 2, 255]).unwrap();
    let b = std::fs::read(&p).unwrap();
    assert_eq!(read_npy_header(&b), Some(("|u1".into(), vec![3])));
    assert_eq!(body(&b), &[1, 2, 255]);

    let p = tmp("u16.npy");
    write_npy(&p, &[2], &[0x0102u16, 0xFFFE]).unwrap();
    let b = std::fs::read(&p).unwrap();
    assert_eq!(read_npy_header(&b), Some(("<u2".into(), vec![2])));
    assert_eq!(body(&b), &[0x02, 0x01, 0xFE, 0xFF]);

    let p = tmp("i32.npy");
    write_npy(&p, &[1, 2], &[-2i32, 0x01020304]).unwrap();
    let b = std::fs::read(&p).unwrap();
    assert_eq!(read_npy_header(&b), Some(("<i4".into(), vec![1, 2])));
    assert_eq!(body(&b), &[0xFE, 0xFF, 0xFF, 0xFF, 4, 3, 2, 1]);

    let p = tmp("u32.npy");
    write_npy(&p, &[1], &[0xDEADBEEFu32]).unwrap();
    let b = std::fs::read(&p).unwrap();
    assert_eq!(read_npy_header(&b), Some(("<u4".into(), vec![1])));
    assert_eq!(body(&b), &[0xEF, 0xBE, 0xAD, 0xDE]);

    let p = tmp("f32.npy");
    write_npy(&p, &[2, 1], &[1.0f32, f32::NAN]).unwrap();
    let b = std::fs::read(&p).unwrap();
    assert_eq!(read_npy_header(&b), Some(("<f4".into(), vec![2, 1])));
    assert_eq!(&body(&b)[0..4], &1.0f32.to_le_bytes());
    assert!(f32::from_le_bytes(body(&b)[4..8].try_into().unwrap()).is_nan());

    let p = tmp("i16.npy");
    write_npy(&p, &[2], &[-2i16, 0x0102]).unwrap();
    let b = std::fs::read(&p).unwrap();
    assert_eq!(read_npy_header(&b), Some(("<i2".into(), vec![2])));
    assert_eq!(body(&b), &[0xFE, 0xFF, 2, 1]);

    let p = tmp("f64.npy");
    write_npy(&p, &[], &[-0.5f64]).unwrap();
    let b = std::fs::read(&p).unwrap();
    assert_eq!(read_npy_header(&b), Some(("<f8".into(), vec![])));
    assert_eq!(body(&b), &(-0.5f64).to_le_bytes());
}

#[test]
fn shape_must_match_data() {
    let p = tmp("bad.npy");
    let e = write_npy(&p, &[3, 4], &[0f32; 11]).unwrap_err();
    assert_eq!(e.path, p);
    assert!(
        e.what.contains("(3, 4)") && e.what.contains("12") && e.what.contains("11"),
        "{e}"
    );
    assert!(write_npy(&p, &[0, 4], &[0f32; 0]).is_ok());
    let e = write_npy(&p, &[usize::MAX, 4], &[0f32; 1]).unwrap_err();
    assert!(e.what.contains("too many"), "{e}");
}

#[test]
fn read_npy_header_rejects_junk() {
    assert_eq!(read_npy_header(b""), None);
    assert_eq!(read_npy_header(b"\x93NUMPY"), None);
    assert_eq!(read_npy_header(b"PK\x03\x04 not npy at all"), None);
    let mut h = npy_header("<u2", &[2, 2]).unwrap();
    h.truncate(40);
    assert_eq!(read_npy_header(&h), None);
}

#[test]
fn numpy_loads_what_we_write() {
    if !numpy_available() {
        println!("note: python3 with numpy is not available; skipping the numpy cross-check");
        return;
    }
    let dir = tmp("numpy");
    std::fs::create_dir_all(&dir).unwrap();
    let f32s: Vec<f32> = (0..12).map(|i| i as f32 * 0.5).collect();
    write_npy(&dir.join("a_f32.npy"), &[3, 4], &f32s).unwrap();
    write_npy(&dir.join("a_u16.npy"), &[5], &[0u16, 1, 256, 0x1234, 65535]).unwrap();
    write_npy(&dir.join("a_u8.npy"), &[2, 2], &[0u8, 1, 2, 255]).unwrap();
    write_npy(
        &dir.join("a_i32.npy"),
        &[2, 1, 2],
        &[-1i32, 2, -3, i32::MIN],
    )
    .unwrap();
    write_npy(&dir.join("a_u32.npy"), &[1], &[u32::MAX]).unwrap();
    write_npy(
        &dir.join("a_f64.npy"),
        &[2],
        &[std::f64::consts::PI, -1e300],
    )
    .unwrap();
    let script = r#"
import sys, os, io, numpy as np
d = sys.argv[1]
def check(name, expected):
    a = np.load(os.path.join(d, name))
    assert a.dtype == expected.dtype, (name, a.dtype, expected.dtype)
    assert a.shape == expected.shape, (name, a.shape, expected.shape)
    assert np.array_equal(a, expected), (name, a, expected)
    assert a.flags['C_CONTIGUOUS']
    # numpy's own header for the same array must be byte-identical to ours.
    buf = io.BytesIO(); np.save(buf, expected)
    ours = open(os.path.join(d, name), 'rb').read()
    theirs = buf.getvalue()
    assert ours == theirs, (name, ours[:128], theirs[:128])
check('a_f32.npy', (np.arange(12, dtype='<f4') * 0.5).reshape(3, 4))
check('a_u16.npy', np.array([0, 1, 256, 0x1234, 65535], dtype='<u2'))
check('a_u8.npy', np.array([[0, 1], [2, 255]], dtype='u1'))
check('a_i32.npy', np.array([-1, 2, -3, -2**31], dtype='<i4').reshape(2, 1, 2))
check('a_u32.npy', np.array([2**32 - 1], dtype='<u4'))
check('a_f64.npy', np.array([np.pi, -1e300], dtype='<f8'))
print('numpy ok', np.__version__)
"#;
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "numpy check failed:\n{stdout}\n{stderr}"
    );
    println!("{stdout}");
}
