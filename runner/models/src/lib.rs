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

/// `files/manifest.json`.
pub const MANIFEST: &str = include_str!("../files/manifest.json");
