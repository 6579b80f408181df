//! The float model run by tract (the independent float implementation): calibration ranges
//! come from it, and the int8 network is compared against it.
//!
//! tract runs the ONNX file itself (not [`crate::onnx_import::FloatNet`]), so the fused
//! layers, BatchNorm folding and weight transposes of the import are checked against an
//! implementation that does none of them.

use std::path::Path;
use std::sync::Arc;
use tract_onnx::prelude::*;

/// An HWC f32 tensor with its `[height, width, channels]`.
pub type HwcTensor = (Vec<f32>, [usize; 3]);

/// A float model specialised to one input size, returning the named ONNX values.
pub struct FloatRunner {
    plan: Arc<TypedRunnableModel>,
    height: usize,
    width: usize,
    channels: usize,
    /// The ONNX value names returned by [`FloatRunner::run`], in order.
    pub outputs: Vec<String>,
}

impl FloatRunner {
    /// Loads `onnx` for a `1 x channels x height x width` input and selects `outputs`.
    pub fn new(
        onnx: &Path,
        height: usize,
        width: usize,
        channels: usize,
        outputs: &[String],
    ) -> Result<FloatRunner, String> {
        let err = |e: TractError| format!("tract: {e:?}");
        let model = tract_onnx::onnx().model_for_path(onnx).map_err(err)?;
        Self::specialise(model, height, width, channels, outputs)
    }

    /// [`FloatRunner::new`] for an ONNX model held in memory (an embedded default model).
    pub fn from_bytes(
        onnx: &[u8],
        height: usize,
        width: usize,
        channels: usize,
        outputs: &[String],
    ) -> Result<FloatRunner, String> {
        let model = tract_onnx::onnx()
            .model_for_read(&mut &onnx[..])
            .map_err(|e| format!("tract: {e:?}"))?;
        Self::specialise(model, height, width, channels, outputs)
    }

    fn specialise(
        mut model: InferenceModel,
        height: usize,
        width: usize,
        channels: usize,
        outputs: &[String],
    ) -> Result<FloatRunner, String> {
        let err = |e: TractError| format!("tract: {e:?}");
        model
            .set_input_fact(0, f32::fact([1, channels, height, width]).into())
            .map_err(err)?;
        model.select_outputs_by_name(outputs).map_err(err)?;
        let plan = model
            .into_optimized()
            .map_err(err)?
            .into_runnable()
            .map_err(err)?;
        Ok(FloatRunner {
            plan,
            height,
            width,
            channels,
            outputs: outputs.to_vec(),
        })
    }

    /// Runs on one image, HWC u8 (scaled by 1/255 as the network expects). Each output is
    /// returned as HWC f32 (from tract's NCHW), with its `[h, w, c]`.
    pub fn run(&self, hwc: &[u8]) -> Result<Vec<HwcTensor>, String> {
        let (h, w, c) = (self.height, self.width, self.channels);
        if hwc.len() != h * w * c {
            return Err(format!(
                "image has {} bytes, the model takes {h}x{w}x{c}",
                hwc.len()
            ));
        }
        let mut nchw = vec![0f32; h * w * c];
        for y in 0..h {
            for x in 0..w {
                for ch in 0..c {
                    nchw[(ch * h + y) * w + x] = hwc[(y * w + x) * c + ch] as f32 / 255.0;
                }
            }
        }
        let input =
            Tensor::from_shape(&[1, c, h, w], &nchw).map_err(|e| format!("tract: {e:?}"))?;
        let out = self
            .plan
            .run(tvec!(input.into()))
            .map_err(|e| format!("tract: {e:?}"))?;
        out.iter()
            .map(|t| {
                let shape = t.shape().to_vec();
                if shape.len() != 4 || shape[0] != 1 {
                    return Err(format!("tract output of shape {shape:?}"));
                }
                let (oc, oh, ow) = (shape[1], shape[2], shape[3]);
                let a = t
                    .to_plain_array_view::<f32>()
                    .map_err(|e| format!("tract: {e:?}"))?;
                let v: Vec<f32> = a.iter().copied().collect();
                let mut hwc = vec![0f32; v.len()];
                for ch in 0..oc {
                    for y in 0..oh {
                        for x in 0..ow {
                            hwc[(y * ow + x) * oc + ch] = v[(ch * oh + y) * ow + x];
                        }
                    }
                }
                Ok((hwc, [oh, ow, oc]))
            })
            .collect()
    }
}
