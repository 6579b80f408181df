//! The checked-in golden model `tests/golden/unet_tiny.rgm` (used by the cross-target
//! forward-pass check in `tests/tests/golden_unet.rs`) is the blob this file builds.
//! Re-create it after a format change with
//! `REGOLITH_GOLDEN_BLESS=1 cargo test -p regolith-verify --release --test model_golden`.

mod model_common;

use model_common::unet;
use regolith_quant::blob_writer::{write, PlanOptions};

const PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/golden/unet_tiny.rgm");

/// 3 levels, 4 features, 32x32 RGB, 4 classes; seed 11 gives a varied output.
fn golden_blob() -> Vec<u8> {
    let g = unet(3, 4, 32, 32, 4, 11);
    write(&g, PlanOptions::default()).expect("valid graph").0
}

#[test]
fn checked_in_golden_model_is_the_one_built_here() {
    let blob = golden_blob();
    if std::env::var_os("REGOLITH_GOLDEN_BLESS").is_some() {
        std::fs::write(PATH, &blob).expect("write the golden model");
    }
    let stored = std::fs::read(PATH).expect("tests/golden/unet_tiny.rgm");
    assert_eq!(
        stored, blob,
        "stale golden model: re-bless (see the file's doc)"
    );
    assert!(regolith_core::model::ModelView::new_checked(&stored).is_ok());
}
