//! The shipped appearance models: the int8 flight blobs that the core runs and the float ONNX
//! files they were quantized from, embedded with `include_bytes!` so that `regolith` works
//! with no model file at hand. How they were trained, quantized and measured:
//! `files/manifest.json` (dataset command and seed, recipe, metrics, SHA-256 of every file)
//! and this crate's README.

/// One shipped network.
#[derive(Debug, Clone, Copy)]
pub struct ShippedModel {
    /// File stem under `files/` (`NAME.rgm`, `NAME.onnx`).
    pub name: &'static str,
    /// The heads in channel order, as the ONNX `regolith.heads` metadata says
    /// (`task:classes[,task:classes]`).
    pub heads: &'static str,
    /// The int8 model blob (regolith-quant output).
    pub blob: &'static [u8],
    /// The float ONNX it was quantized from.
    pub onnx: &'static [u8],
}

/// The default appearance models: together they give the semantic and the roughness maps.
pub const DEFAULT: &[ShippedModel] = &[ShippedModel {
    name: "appearance_mt8",
    heads: "semantic:4,roughness:4",
    blob: include_bytes!("../files/appearance_mt8.rgm"),
    onnx: include_bytes!("../files/appearance_mt8.onnx"),
}];

/// The flight-size model: the same network fine-tuned and quantized for a 128x128 working
/// frame (a quarter of the default's MACs; the RAD750 budget of the README's "Flight CPUs").
pub const FLIGHT_128: &[ShippedModel] = &[ShippedModel {
    name: "appearance_mt8_128",
    heads: "semantic:4,roughness:4",
    blob: include_bytes!("../files/appearance_mt8_128.rgm"),
    onnx: include_bytes!("../files/appearance_mt8_128.onnx"),
}];

/// Every shipped set with its working size (the blobs' square input, pixels).
pub const BY_WORKING_SIZE: &[(usize, &[ShippedModel])] = &[(256, DEFAULT), (128, FLIGHT_128)];

/// The shipped set for a square working frame of `px` pixels, if there is one.
pub fn for_working_size(px: usize) -> Option<&'static [ShippedModel]> {
    BY_WORKING_SIZE
        .iter()
        .find(|(n, _)| *n == px)
        .map(|(_, set)| *set)
}

/// `files/manifest.json`.
pub const MANIFEST: &str = include_str!("../files/manifest.json");
