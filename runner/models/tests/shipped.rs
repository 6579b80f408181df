//! The embedded files are the ones the manifest describes, and each blob is a valid model
//! for the core at the working resolution.

use regolith_core::model::ModelView;
use regolith_models::{for_working_size, BY_WORKING_SIZE, DEFAULT, FLIGHT_128, MANIFEST};
use sha2::{Digest, Sha256};

fn manifest() -> serde_json::Value {
    serde_json::from_str(MANIFEST).expect("manifest.json parses")
}

fn hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[test]
fn embedded_files_match_the_manifest_digests() {
    let m = manifest();
    for s in BY_WORKING_SIZE.iter().flat_map(|(_, set)| set.iter()) {
        for (ext, bytes) in [("rgm", s.blob), ("onnx", s.onnx)] {
            let f = &m["files"][format!("{}.{ext}", s.name)];
            assert_eq!(
                f["bytes"].as_u64(),
                Some(bytes.len() as u64),
                "{}.{ext}",
                s.name
            );
            assert_eq!(
                f["sha256"].as_str(),
                Some(hex(bytes).as_str()),
                "{}.{ext}",
                s.name
            );
        }
    }
}

#[test]
fn manifest_names_each_model_with_its_heads() {
    let m = manifest();
    let models = m["models"].as_array().expect("models list");
    for s in BY_WORKING_SIZE.iter().flat_map(|(_, set)| set.iter()) {
        let e = models
            .iter()
            .find(|e| e["name"] == s.name)
            .unwrap_or_else(|| panic!("{} missing from the manifest", s.name));
        assert_eq!(e["heads"].as_str(), Some(s.heads));
    }
}

#[test]
fn blobs_validate_and_take_their_working_size() {
    for (px, s) in BY_WORKING_SIZE
        .iter()
        .flat_map(|(px, set)| set.iter().map(move |s| (*px, s)))
    {
        let v = ModelView::new_checked(s.blob).unwrap_or_else(|e| panic!("{}: {e}", s.name));
        v.verify_all().expect("CRC and parameters");
        let input = v.tensor(v.input()).expect("input tensor");
        let shape = input.shape();
        assert_eq!(
            (shape.height, shape.width, shape.channels),
            (px, px, 3),
            "{}",
            s.name
        );
        let classes: usize = s
            .heads
            .split(',')
            .map(|h| h.split(':').nth(1).unwrap().parse::<usize>().unwrap())
            .sum();
        let out = v.tensor(v.output()).expect("output tensor");
        assert_eq!(out.shape().channels, classes, "{}", s.name);
    }
}

#[test]
fn working_sizes_pick_their_sets() {
    assert_eq!(
        for_working_size(256).map(|s| s[0].name),
        Some(DEFAULT[0].name)
    );
    assert_eq!(
        for_working_size(128).map(|s| s[0].name),
        Some(FLIGHT_128[0].name)
    );
    assert!(for_working_size(64).is_none());
    // The flight set is a different network, not the default's bytes again.
    assert_ne!(DEFAULT[0].blob, FLIGHT_128[0].blob);
}
