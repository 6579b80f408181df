//! `regolith-quant`: will turn a float ONNX UNet into an int8 Regolith flight model.
//!
//! Not implemented yet: the quantized-inference issue fills this tool. Until then it says
//! so and exits with a non-zero status instead of pretending to produce a model.

fn main() {
    eprintln!(
        "regolith-quant: ONNX -> int8 quantization is not implemented yet \
         (see the README, 'Not supported yet')"
    );
    std::process::exit(2);
}
