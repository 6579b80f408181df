//! Cross-target forward pass: the checked-in int8 UNet `tests/golden/unet_tiny.rgm` (built
//! by `verify/tests/model_golden.rs`) run by the core's engine on an input made with
//! integer arithmetic only. The digests are regression and cross-target fingerprints (the
//! engine's correctness against direct kernel calls is `verify/tests/model_engine.rs`);
//! `scripts/cross_check.sh` compares the printed `GOLDEN` line across x86_64, PowerPC and
//! AArch64.

use regolith_core::checksum::Fnv1a;
use regolith_core::model::engine::{run, Input};
use regolith_core::model::ModelView;

static MODEL: &[u8] = include_bytes!("../golden/unet_tiny.rgm");

/// Checked-in digest line (x86_64). Update it only after an intended change of the engine,
/// kernels or golden model: the test prints the new line.
const EXPECTED: &str =
    "GOLDEN unet_tiny classes=89c042fc3e049484 confidence=22818886a52dccdb arena_len=16640 distinct_classes=2";

fn input_rgb(h: usize, w: usize) -> Vec<u8> {
    // Smooth gradients plus a splitmix64 texture: varied, and the same bytes everywhere.
    let mut out = Vec::with_capacity(h * w * 3);
    let mut s = 0x1234_5678_9ABC_DEF0u64;
    for y in 0..h {
        for x in 0..w {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            out.push(((x * 8) as u64 + (z & 31)) as u8);
            out.push(((y * 8) as u64 + ((z >> 8) & 31)) as u8);
            out.push((((x + y) * 4) as u64 + ((z >> 16) & 63)) as u8);
        }
    }
    out
}

#[test]
fn golden_unet_forward_pass() {
    let view = ModelView::new_checked(MODEL).expect("golden model loads");
    view.verify_crc().expect("CRC holds");
    let t = view.tensor(view.input()).expect("input tensor");
    let (h, w) = (t.shape().height, t.shape().width);
    let mut arena = vec![0i8; view.arena_len()];
    let mut classes = vec![0u8; h * w];
    let mut confidence = vec![0u16; h * w];
    run(
        &view,
        Input::Rgb(&input_rgb(h, w)),
        &mut arena,
        &mut classes,
        &mut confidence,
    )
    .expect("runs");
    let mut hc = Fnv1a::new();
    hc.bytes(&classes);
    let mut hq = Fnv1a::new();
    for &c in &confidence {
        hq.u16(c);
    }
    let distinct_classes = {
        let mut seen = [false; 256];
        classes.iter().for_each(|&c| seen[c as usize] = true);
        seen.iter().filter(|&&s| s).count()
    };
    let line = format!(
        "GOLDEN unet_tiny classes={:016x} confidence={:016x} arena_len={} distinct_classes={}",
        hc.finish(),
        hq.finish(),
        view.arena_len(),
        distinct_classes
    );
    eprintln!("{line}");
    // Not vacuous: the network must not collapse to one class, and confidences are valid.
    assert!(distinct_classes >= 2, "{line}");
    assert!(confidence.iter().all(|&c| c > 0 && c <= 32768));
    assert_eq!(line, EXPECTED, "forward-pass digest changed");
}
