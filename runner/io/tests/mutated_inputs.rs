//! Property tests of the host readers over mutated files: valid RGB PNG, 16-bit depth PNG, camera
//! JSON and `.npy` files with bytes flipped, truncated, spliced, and PNG headers set to huge sizes
//! (with a correct CRC, as an attacker would write them). Every case must give a typed error or a
//! valid result, never a panic, and the reader's peak heap use (measured by the counting global
//! allocator of this test binary) must stay under a bound set by the limits, not by the header.
//!
//! Case count: `REGOLITH_FUZZ_CASES` (total over the four readers; default 110,000).

use regolith_io::camera_file::{camera_json, parse_camera_bytes, CameraFile};
use regolith_io::npy::{npy_header, parse_npy};
use regolith_io::png_io::{depth_png_from_bytes, encode_png, rgb_png_from_bytes, ReadLimits};
use regolith_io::pose::{HostCamera, RigidTransform};
use regolith_io::FileErrorKind;
use regolith_sim::rng::SplitMix64;
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Counts live heap bytes and their peak since the last [`reset_peak`].
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                let now = LIVE.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size
                    - layout.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Tests in this binary measure a global counter, so they run one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

/// Peak heap bytes allocated on top of what was live when `f` started.
fn peak_during<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = LIVE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let out = f();
    (out, PEAK.load(Ordering::Relaxed).saturating_sub(base))
}

fn total_cases() -> usize {
    std::env::var("REGOLITH_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(110_000)
}

/// The workspace's SplitMix64 with a range helper.
struct Rng(SplitMix64);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(SplitMix64::new(seed))
    }
    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Sets the IHDR width and height of a PNG (bytes 16..24) and fixes the chunk's CRC.
fn set_png_dims(png: &mut [u8], w: u32, h: u32) {
    png[16..20].copy_from_slice(&w.to_be_bytes());
    png[20..24].copy_from_slice(&h.to_be_bytes());
    let crc = crc32(&png[12..29]);
    png[29..33].copy_from_slice(&crc.to_be_bytes());
}

/// Recomputes the CRC of every complete chunk, so mutations reach the decoder's parsing instead
/// of stopping at the checksum.
fn fix_crcs(png: &mut [u8]) {
    let mut at = 8;
    while at + 12 <= png.len() {
        let len = u32::from_be_bytes([png[at], png[at + 1], png[at + 2], png[at + 3]]) as usize;
        let Some(end) = (at + 8).checked_add(len).filter(|&e| e + 4 <= png.len()) else {
            break;
        };
        let crc = crc32(&png[at + 4..end]);
        png[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        at = end + 4;
    }
}

fn png_bytes(w: u32, h: u32, color: png::ColorType, depth: png::BitDepth, data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    encode_png(Path::new("base.png"), &mut out, w, h, color, depth, data).unwrap();
    out
}

fn base_rgb() -> Vec<u8> {
    let (w, h) = (37u32, 23u32);
    let data: Vec<u8> = (0..w * h * 3).map(|i| (i * 7 % 251) as u8).collect();
    png_bytes(w, h, png::ColorType::Rgb, png::BitDepth::Eight, &data)
}

fn base_depth() -> Vec<u8> {
    let (w, h) = (41u32, 19u32);
    let data: Vec<u8> = (0..w * h)
        .flat_map(|i| ((i * 37 % 9000 + 500) as u16).to_be_bytes())
        .collect();
    png_bytes(
        w,
        h,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &data,
    )
}

fn base_camera() -> Vec<u8> {
    let cam = CameraFile {
        camera: HostCamera {
            width: 64,
            height: 48,
            fx: 55.5,
            fy: 55.25,
            cx: 31.5,
            cy: 23.5,
            camera_to_base_link: RigidTransform {
                rotation: regolith_io::pose::mast_tilt_rotation(25.0),
                translation_m: [0.5, 0.0, 1.8],
            },
        },
        depth_scale_mm: 1.0,
    };
    camera_json(&cam).into_bytes()
}

fn base_npy() -> Vec<u8> {
    let mut b = npy_header("<f4", &[7, 5]).unwrap();
    for i in 0..35 {
        b.extend_from_slice(&(i as f32 * 0.5).to_le_bytes());
    }
    b
}

/// One random mutation of `base`: bit flips, truncation, splice (a copied run moved elsewhere),
/// random insertion, deletion, or (for PNG) huge header dimensions with a valid CRC.
fn mutate(rng: &mut Rng, base: &[u8], is_png: bool) -> Vec<u8> {
    let mut b = base.to_vec();
    let kinds = if is_png { 7 } else { 6 };
    for _ in 0..1 + rng.below(3) {
        if b.is_empty() {
            break;
        }
        match rng.below(kinds) {
            0 => {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
            1 => {
                let i = rng.below(b.len());
                b[i] = rng.next() as u8;
            }
            2 => b.truncate(rng.below(b.len())),
            3 => {
                let from = rng.below(b.len());
                let len = rng.below((b.len() - from).min(64)) + 1;
                let run = b[from..from + len].to_vec();
                let at = rng.below(b.len());
                b.splice(at..at, run);
            }
            4 => {
                let at = rng.below(b.len());
                let n = rng.below(16) + 1;
                let junk: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                b.splice(at..at, junk);
            }
            5 => {
                let from = rng.below(b.len());
                let len = rng.below((b.len() - from).min(32)) + 1;
                b.drain(from..from + len);
            }
            _ => {
                if b.len() >= 33 {
                    let big = [1u32 << 16, 100_000, 1 << 30, u32::MAX >> 1, 2_000_000_000];
                    let w = big[rng.below(big.len())];
                    let h = if rng.below(2) == 0 {
                        big[rng.below(big.len())]
                    } else {
                        1 + rng.below(64) as u32
                    };
                    set_png_dims(&mut b, w, h);
                }
            }
        }
    }
    if is_png && rng.below(2) == 0 {
        fix_crcs(&mut b);
    }
    b
}

/// Decoded-size limit of the PNG cases, and the peak-allocation bound it implies: the checked
/// pixel buffers plus the decoder's own bounded state (metadata limit and inflate window).
const FUZZ_DECODE_LIMIT: u64 = 1 << 20;
const FUZZ_PEAK_BOUND: usize = 3 << 20;

fn fuzz_limits(rng: &mut Rng, w: usize, h: usize) -> ReadLimits {
    ReadLimits {
        max_file_bytes: 1 << 20,
        max_decoded_bytes: FUZZ_DECODE_LIMIT,
        expect_size: if rng.below(2) == 0 {
            Some((w, h))
        } else {
            None
        },
    }
}

#[test]
fn mutated_rgb_pngs_give_a_typed_error_or_a_valid_image_within_bounded_memory() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let base = base_rgb();
    let mut rng = Rng::new(0x5EED_0001);
    let n = total_cases() * 4 / 11;
    let (mut ok, mut too_large) = (0, 0);
    let mut worst = 0;
    for case in 0..n {
        let bytes = mutate(&mut rng, &base, true);
        let limits = fuzz_limits(&mut rng, 37, 23);
        let (r, peak) = peak_during(|| rgb_png_from_bytes(Path::new("m.png"), &bytes, &limits));
        worst = worst.max(peak);
        assert!(
            peak <= FUZZ_PEAK_BOUND,
            "case {case}: {peak} bytes allocated"
        );
        match r {
            Ok(img) => {
                ok += 1;
                assert!(img.width >= 1 && img.height >= 1);
                assert_eq!(img.data.len(), img.width * img.height * 3, "case {case}");
                assert!((img.width * img.height * 3) as u64 <= FUZZ_DECODE_LIMIT);
                if let Some(s) = limits.expect_size {
                    assert_eq!((img.width, img.height), s, "case {case}");
                }
            }
            Err(e) => {
                assert!(e.to_string().starts_with("m.png: "), "{e}");
                too_large += (e.kind == FileErrorKind::TooLarge) as usize;
            }
        }
    }
    // The mutations reach both outcomes, and the huge-header ones reach the size check.
    assert!(ok > 0 && ok < n, "{ok} of {n} decoded");
    assert!(too_large > 0 || n < 1000, "no case reached the size limit");
    eprintln!("rgb: {n} cases, {ok} decoded, {too_large} over the limit, peak {worst} bytes");
}

#[test]
fn mutated_depth_pngs_give_a_typed_error_or_a_valid_image_within_bounded_memory() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let base = base_depth();
    let mut rng = Rng::new(0x5EED_0002);
    let n = total_cases() * 4 / 11;
    let (mut ok, mut too_large) = (0, 0);
    let mut worst = 0;
    for case in 0..n {
        let bytes = mutate(&mut rng, &base, true);
        let limits = fuzz_limits(&mut rng, 41, 19);
        let (r, peak) = peak_during(|| depth_png_from_bytes(Path::new("d.png"), &bytes, &limits));
        worst = worst.max(peak);
        assert!(
            peak <= FUZZ_PEAK_BOUND,
            "case {case}: {peak} bytes allocated"
        );
        match r {
            Ok(img) => {
                ok += 1;
                assert_eq!(img.data.len(), img.width * img.height, "case {case}");
                assert!((img.width * img.height * 2) as u64 <= FUZZ_DECODE_LIMIT);
            }
            Err(e) => too_large += (e.kind == FileErrorKind::TooLarge) as usize,
        }
    }
    assert!(ok > 0 && ok < n, "{ok} of {n} decoded");
    assert!(too_large > 0 || n < 1000, "no case reached the size limit");
    eprintln!("depth: {n} cases, {ok} decoded, {too_large} over the limit, peak {worst} bytes");
}

#[test]
fn mutated_camera_files_give_a_typed_error_or_a_valid_camera() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let base = base_camera();
    let mut rng = Rng::new(0x5EED_0003);
    let n = total_cases() * 3 / 22;
    let mut ok = 0;
    for case in 0..n {
        let bytes = mutate(&mut rng, &base, false);
        let (r, peak) = peak_during(|| parse_camera_bytes(Path::new("c.json"), &bytes));
        // Parsing allocates a small multiple of the text (the JSON tree and number table).
        assert!(
            peak <= 64 * bytes.len() + 64 * 1024,
            "case {case}: {peak} bytes"
        );
        match r {
            Ok(cam) => {
                ok += 1;
                assert!(cam.width >= 1 && cam.height >= 1);
                assert!(cam.fx > 0.0 && cam.fy > 0.0 && cam.cx.is_finite() && cam.cy.is_finite());
                assert!(cam.depth_scale_mm > 0.0 && cam.depth_scale_mm.is_finite());
                assert!(cam.validate().is_ok());
            }
            Err(e) => assert!(!e.what.is_empty()),
        }
    }
    assert!(ok > 0 && ok < n, "{ok} of {n} parsed");
}

#[test]
fn mutated_npy_files_give_a_typed_error_or_a_consistent_array() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let base = base_npy();
    let mut rng = Rng::new(0x5EED_0004);
    let n = total_cases() * 3 / 22;
    let mut ok = 0;
    for case in 0..n {
        let mut bytes = mutate(&mut rng, &base, false);
        if rng.below(8) == 0 {
            // A huge declared shape over the same small payload.
            let dims = format!("({}, {})", u64::MAX >> rng.below(40), 1 + rng.below(9));
            let h = String::from_utf8_lossy(&bytes[..bytes.len().min(64)]).replace("(7, 5)", &dims);
            let mut b = h.into_bytes();
            b.extend_from_slice(bytes.get(64..).unwrap_or(&[]));
            bytes = b;
        }
        let (r, peak) = peak_during(|| parse_npy(&bytes));
        assert!(peak <= bytes.len() + 16 * 1024, "case {case}: {peak} bytes");
        if let Ok(a) = r {
            ok += 1;
            let count: usize = a.shape.iter().product();
            let item = regolith_io::npy::descr_item_size(&a.descr).unwrap();
            assert_eq!(a.data.len(), count * item, "case {case}");
        }
    }
    assert!(ok > 0 && ok < n, "{ok} of {n} parsed");
}

#[test]
fn a_huge_declared_png_is_refused_before_allocating() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // A 100000 x 100000 RGB header over a tiny image: would be 30 GB decoded.
    let mut rgb = base_rgb();
    set_png_dims(&mut rgb, 100_000, 100_000);
    let (r, peak) =
        peak_during(|| rgb_png_from_bytes(Path::new("huge.png"), &rgb, &ReadLimits::default()));
    let e = r.unwrap_err();
    assert_eq!(e.kind, FileErrorKind::TooLarge, "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("huge.png") && msg.contains("100000x100000") && msg.contains("limit"),
        "{msg}"
    );
    assert!(peak < 1 << 20, "{peak} bytes allocated");
    // The largest header PNG allows: the size arithmetic must not wrap to a small number.
    let max = (1u32 << 31) - 1;
    set_png_dims(&mut rgb, max, max);
    let e = rgb_png_from_bytes(Path::new("huge.png"), &rgb, &ReadLimits::default()).unwrap_err();
    assert_eq!(e.kind, FileErrorKind::TooLarge, "{e}");
    let mut depth = base_depth();
    set_png_dims(&mut depth, max, max);
    let e =
        depth_png_from_bytes(Path::new("huge.png"), &depth, &ReadLimits::default()).unwrap_err();
    assert_eq!(e.kind, FileErrorKind::TooLarge, "{e}");
}

#[test]
fn a_zlib_bomb_depth_png_is_refused_by_its_declared_size() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // 4000 x 4000 zeros at 16 bit: 32 MB of pixels in a file of a few tens of kB.
    let (w, h) = (4000u32, 4000u32);
    let bomb = {
        let zeros = vec![0u8; (w * h * 2) as usize];
        png_bytes(
            w,
            h,
            png::ColorType::Grayscale,
            png::BitDepth::Sixteen,
            &zeros,
        )
    };
    assert!(bomb.len() < 1 << 20, "bomb is {} bytes", bomb.len());
    // Against the camera's size.
    let (r, peak) = peak_during(|| {
        depth_png_from_bytes(
            Path::new("bomb.png"),
            &bomb,
            &ReadLimits::expecting(1024, 1024),
        )
    });
    let e = r.unwrap_err();
    assert_eq!(e.kind, FileErrorKind::Mismatch, "{e}");
    assert!(
        e.to_string().contains("4000x4000") && e.to_string().contains("1024x1024"),
        "{e}"
    );
    assert!(peak < 1 << 20, "{peak} bytes allocated");
    // Against the decoded-size limit.
    let limits = ReadLimits {
        max_decoded_bytes: 16 << 20,
        ..ReadLimits::default()
    };
    let (r, peak) = peak_during(|| depth_png_from_bytes(Path::new("bomb.png"), &bomb, &limits));
    assert_eq!(r.unwrap_err().kind, FileErrorKind::TooLarge);
    assert!(peak < 1 << 20, "{peak} bytes allocated");
}
