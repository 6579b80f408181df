//! The checked-in golden models `tests/golden/unet_tiny.rgm` and `unet_tiny_2head.rgm`
//! (used by the cross-target forward-pass check in `tests/tests/golden_unet.rs`) are the
//! blobs this file builds.
//! Re-create it after a format change with
//! `REGOLITH_GOLDEN_BLESS=1 cargo test -p regolith-verify --release --test model_golden`.

mod model_common;

use model_common::{exp_table, unet};
use regolith_core::model::layout::HeadRepr;
use regolith_core::model::HeadTask;
use regolith_quant::blob_writer::{write, LayerDesc, PlanOptions};

const PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/golden/unet_tiny.rgm");
const PATH_2HEAD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../tests/golden/unet_tiny_2head.rgm"
);

/// 3 levels, 4 features, 32x32 RGB, 4 classes; seed 11 gives a varied output.
fn golden_blob() -> Vec<u8> {
    let g = unet(3, 4, 32, 32, 4, 11);
    write(&g, PlanOptions::default()).expect("valid graph").0
}

/// The same topology with 8 logits and two heads: semantic on channels 0..4, roughness on
/// 4..8, each with its own exp table. Seed 47 gives two classes in each head on the golden
/// input (most random 8-logit nets collapse to one class per head there).
fn golden_two_head_blob() -> Vec<u8> {
    let mut g = unet(3, 4, 32, 32, 8, 47);
    g.layers.pop();
    for (task, first, scale) in [
        (HeadTask::Semantic, 0, 0.05),
        (HeadTask::Roughness, 4, 0.08),
    ] {
        g.layers.push(LayerDesc::Head {
            input: g.output,
            exp_table: exp_table(scale),
            head: HeadRepr {
                task,
                first_channel: first,
                classes: 4,
            },
        });
    }
    write(&g, PlanOptions::default()).expect("valid graph").0
}

fn check_stored(path: &str, blob: &[u8]) {
    if std::env::var_os("REGOLITH_GOLDEN_BLESS").is_some() {
        std::fs::write(path, blob).expect("write the golden model");
    }
    let stored = std::fs::read(path).expect(path);
    assert_eq!(
        stored, blob,
        "stale golden model {path}: re-bless (see the file's doc)"
    );
    assert!(regolith_core::model::ModelView::new_checked(&stored).is_ok());
}

#[test]
fn checked_in_golden_model_is_the_one_built_here() {
    check_stored(PATH, &golden_blob());
}

#[test]
fn checked_in_two_head_golden_model_is_the_one_built_here() {
    check_stored(PATH_2HEAD, &golden_two_head_blob());
    let b = std::fs::read(PATH_2HEAD).expect(PATH_2HEAD);
    assert_eq!(
        regolith_core::model::ModelView::new_checked(&b)
            .expect("loads")
            .head_count(),
        2
    );
}
