//! Tests for `regolith_io::png_io`: PNG reading/writing and its error messages.

use regolith_io::png_io::{
    read_depth_png, read_gray8_png_limited, read_png_size, read_rgb_png, write_gray16_png,
    write_rgb_png, ReadLimits, RgbImage,
};
use regolith_io::FileError;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("regolith-io-image-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Writes a PNG with the png crate directly, bypassing the module under test.
fn raw_png(
    path: &Path,
    w: u32,
    h: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
    palette: Option<&[u8]>,
) {
    let file = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(color);
    enc.set_depth(depth);
    if let Some(p) = palette {
        enc.set_palette(p.to_vec());
    }
    let mut wr = enc.write_header().unwrap();
    wr.write_image_data(data).unwrap();
    wr.finish().unwrap();
}

#[test]
fn rgb_round_trip() {
    let p = tmp("rgb.png");
    let data: Vec<u8> = (0..5 * 3 * 3).map(|i| (i * 7 % 256) as u8).collect();
    write_rgb_png(&p, 5, 3, &data).unwrap();
    let img = read_rgb_png(&p).unwrap();
    assert_eq!((img.width, img.height), (5, 3));
    assert_eq!(img.data, data);
    assert_eq!(img.get(1, 0), [data[3], data[4], data[5]]);
}

#[test]
fn rgba_gray_palette_and_16bit_colour_become_rgb8() {
    // RGBA: alpha dropped.
    let p = tmp("rgba.png");
    raw_png(
        &p,
        2,
        1,
        png::ColorType::Rgba,
        png::BitDepth::Eight,
        &[1, 2, 3, 0, 4, 5, 6, 255],
        None,
    );
    assert_eq!(read_rgb_png(&p).unwrap().data, vec![1, 2, 3, 4, 5, 6]);

    // Grey: replicated.
    let p = tmp("gray8.png");
    raw_png(
        &p,
        3,
        1,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &[0, 100, 255],
        None,
    );
    assert_eq!(
        read_rgb_png(&p).unwrap().data,
        vec![0, 0, 0, 100, 100, 100, 255, 255, 255]
    );

    // Grey+alpha.
    let p = tmp("graya.png");
    raw_png(
        &p,
        2,
        1,
        png::ColorType::GrayscaleAlpha,
        png::BitDepth::Eight,
        &[7, 0, 9, 255],
        None,
    );
    assert_eq!(read_rgb_png(&p).unwrap().data, vec![7, 7, 7, 9, 9, 9]);

    // Palette, 8-bit indices.
    let p = tmp("palette.png");
    raw_png(
        &p,
        3,
        1,
        png::ColorType::Indexed,
        png::BitDepth::Eight,
        &[1, 0, 1],
        Some(&[10, 20, 30, 40, 50, 60]),
    );
    assert_eq!(
        read_rgb_png(&p).unwrap().data,
        vec![40, 50, 60, 10, 20, 30, 40, 50, 60]
    );

    // 16-bit RGB: high byte kept.
    let p = tmp("rgb16.png");
    let px: [u16; 3] = [0x1234, 0xABCD, 0x00FF];
    let bytes: Vec<u8> = px.iter().flat_map(|v| v.to_be_bytes()).collect();
    raw_png(
        &p,
        1,
        1,
        png::ColorType::Rgb,
        png::BitDepth::Sixteen,
        &bytes,
        None,
    );
    assert_eq!(read_rgb_png(&p).unwrap().data, vec![0x12, 0xAB, 0x00]);

    // 1-bit grey: expanded to 0 / 255.
    let p = tmp("gray1.png");
    raw_png(
        &p,
        8,
        1,
        png::ColorType::Grayscale,
        png::BitDepth::One,
        &[0b1010_0000],
        None,
    );
    let img = read_rgb_png(&p).unwrap();
    assert_eq!(img.get(0, 0), [255, 255, 255]);
    assert_eq!(img.get(1, 0), [0, 0, 0]);
    assert_eq!(img.get(2, 0), [255, 255, 255]);
}

#[test]
fn depth_round_trip_and_big_endian() {
    let p = tmp("depth.png");
    let data: Vec<u16> = vec![0, 1, 255, 256, 0x1234, 65535];
    write_gray16_png(&p, 3, 2, &data).unwrap();
    let d = read_depth_png(&p).unwrap();
    assert_eq!((d.width, d.height), (3, 2));
    assert_eq!(d.data, data);

    // Written independently: PNG samples are big-endian.
    let p = tmp("depth_raw.png");
    raw_png(
        &p,
        2,
        1,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &[0x03, 0xE8, 0x12, 0x34],
        None,
    );
    assert_eq!(read_depth_png(&p).unwrap().data, vec![1000, 0x1234]);

    // And what we write decodes to big-endian bytes with the png crate.
    let p = tmp("depth_be.png");
    write_gray16_png(&p, 1, 1, &[0x0102]).unwrap();
    let dec = png::Decoder::new(std::fs::File::open(&p).unwrap());
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    r.next_frame(&mut buf).unwrap();
    assert_eq!(&buf[..2], &[0x01, 0x02]);
}

#[test]
fn depth_must_be_16_bit_grey() {
    let p = tmp("depth8.png");
    raw_png(
        &p,
        1,
        1,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &[5],
        None,
    );
    let e = read_depth_png(&p).unwrap_err();
    assert!(
        e.what.contains("16-bit grey")
            && e.what.contains("millimetres")
            && e.what.contains("8 bits"),
        "{e}"
    );

    let p = tmp("depth_rgb16.png");
    raw_png(
        &p,
        1,
        1,
        png::ColorType::Rgb,
        png::BitDepth::Sixteen,
        &[0; 6],
        None,
    );
    let e = read_depth_png(&p).unwrap_err();
    assert!(
        e.what.contains("RGB colour") && e.what.contains("16-bit grey"),
        "{e}"
    );

    let p = tmp("depth_rgb8.png");
    write_rgb_png(&p, 1, 1, &[1, 2, 3]).unwrap();
    assert!(read_depth_png(&p).unwrap_err().what.contains("16-bit grey"));
}

#[test]
fn errors_name_the_file_and_say_what_is_wrong() {
    let missing = tmp("does-not-exist.png");
    let e = read_rgb_png(&missing).unwrap_err();
    assert_eq!(e.path, missing);
    assert!(e.what.contains("not found"), "{e}");
    assert_eq!(e.to_string(), format!("{}: {}", missing.display(), e.what));
    assert!(read_depth_png(&missing)
        .unwrap_err()
        .what
        .contains("not found"));

    let text = tmp("not-a-png.png");
    std::fs::write(&text, "hello, I am text").unwrap();
    assert!(read_rgb_png(&text).unwrap_err().what.contains("not a PNG"));

    let empty = tmp("empty.png");
    std::fs::write(&empty, "").unwrap();
    assert!(read_depth_png(&empty).unwrap_err().what.contains("empty"));

    let good = tmp("to-truncate.png");
    write_rgb_png(&good, 16, 16, &vec![77; 16 * 16 * 3]).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let cut = tmp("truncated.png");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = read_rgb_png(&cut).unwrap_err();
    assert_eq!(e.path, cut);
    assert!(!e.what.is_empty());

    let e = write_rgb_png(&tmp("short.png"), 4, 4, &[0; 10]).unwrap_err();
    assert!(
        e.what.contains("4x4") && e.what.contains("got 10") && e.what.contains("expected 48"),
        "{e}"
    );
    let e = write_gray16_png(&tmp("zero.png"), 0, 4, &[]).unwrap_err();
    assert!(e.what.contains("at least 1"), "{e}");

    let e = write_rgb_png(
        Path::new("/nonexistent-dir-regolith/x.png"),
        1,
        1,
        &[0, 0, 0],
    )
    .unwrap_err();
    assert!(e.what.contains("not found"), "{e}");

    // FileError is a std error.
    let _: &dyn std::error::Error = &e;
    let _ = FileError::new(Path::new("a"), "b");
}

#[test]
fn rgb_image_helpers() {
    let mut img = RgbImage::new(4, 2, [1, 2, 3]);
    img.put(3, 1, [9, 8, 7]);
    img.put(10, 10, [0, 0, 0]); // clipped, no panic
    assert_eq!(img.get(3, 1), [9, 8, 7]);
    assert_eq!(img.get(0, 0), [1, 2, 3]);
    let p = tmp("helper.png");
    img.save_png(&p).unwrap();
    assert_eq!(read_rgb_png(&p).unwrap(), img);
}

#[test]
fn gray8_labels_read_back_and_other_layouts_are_refused() {
    // Written by the png crate directly: 3x2 ids, row-major.
    let p = tmp("labels.png");
    let ids = [0u8, 1, 2, 3, 255, 7];
    raw_png(
        &p,
        3,
        2,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &ids,
        None,
    );
    assert_eq!(read_png_size(&p, &ReadLimits::default()).unwrap(), (3, 2));
    assert_eq!(
        read_gray8_png_limited(&p, &ReadLimits::expecting(3, 2)).unwrap(),
        ids
    );
    let e = read_gray8_png_limited(&p, &ReadLimits::expecting(4, 2)).unwrap_err();
    assert!(e.to_string().contains("4x2 are expected"), "{e}");
    let rgb = tmp("labels_rgb.png");
    raw_png(
        &rgb,
        1,
        1,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &[1, 2, 3],
        None,
    );
    let e = read_gray8_png_limited(&rgb, &ReadLimits::default()).unwrap_err();
    assert!(e.to_string().contains("expected 8-bit grey"), "{e}");
}
