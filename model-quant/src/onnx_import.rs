//! Reads a float ONNX UNet (as PyTorch exports it) into [`FloatNet`]: a list of fused float
//! layers the quantizer maps one to one onto the core's int8 ops.
//!
//! Accepted ops, and only in the forms the core runs (anything else is refused with the
//! op's name and the node's name):
//! - `Conv`: square odd kernel `k <= 7`, padding `(k - 1) / 2` on every side, stride 1,
//!   dilation 1, one group, weights (and bias) as initializers;
//! - `ConvTranspose`: kernel 2, stride 2, no padding, no output padding, one group;
//! - `BatchNormalization` (inference form) directly after a `Conv`/`ConvTranspose` whose
//!   only consumer it is: folded into that layer's weights and bias (BatchNorm folding);
//! - `Relu` directly after such a layer (or its BatchNorm), its only consumer: fused as
//!   the layer's clamp;
//! - `MaxPool`: kernel 2, stride 2, no padding, floor mode;
//! - `Concat` of two tensors along channels (axis 1);
//! - `Softmax` over channels (opset >= 13 semantics), only as the last node: the head.
//!
//! Layouts: ONNX is NCHW with OIHW (`Conv`) and IOHW (`ConvTranspose`) weights; the core is
//! HWC with OHWI weights, so weights are transposed here.
//!
//! BatchNorm folding, per output channel `c`, with `g = gamma / sqrt(var + eps)`:
//! `w'[c] = g w[c]`, `b'[c] = g (b[c] - mean) + beta` (computed in f64, stored as f32).

use crate::heads::{self, HeadSpec, METADATA_KEY};
use std::collections::{HashMap, HashSet};
use tract_onnx::pb;

/// What a fused float layer computes.
#[derive(Debug, Clone, PartialEq)]
pub enum FloatOp {
    /// `k x k` convolution, stride 1, same padding.
    Conv {
        /// Kernel side.
        k: usize,
        /// Output channels.
        cout: usize,
        /// Input channels.
        cin: usize,
        /// OHWI weights, BatchNorm folded.
        weights: Vec<f32>,
        /// Bias, BatchNorm folded.
        bias: Vec<f32>,
        /// ReLU fused.
        relu: bool,
    },
    /// 2x2 stride-2 transposed convolution.
    TransposeConv2x2 {
        /// Output channels.
        cout: usize,
        /// Input channels.
        cin: usize,
        /// OHWI weights (`[out][ky][kx][in]`), BatchNorm folded.
        weights: Vec<f32>,
        /// Bias, BatchNorm folded.
        bias: Vec<f32>,
        /// ReLU fused.
        relu: bool,
    },
    /// 2x2 max-pool, stride 2.
    MaxPool2x2,
    /// Channel concatenation of the two inputs, in order.
    Concat,
}

/// One fused layer.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatLayer {
    /// The computation.
    pub op: FloatOp,
    /// ONNX value names read (one, or two for Concat).
    pub inputs: Vec<String>,
    /// ONNX value name of the result (after any fused BatchNorm and Relu).
    pub output: String,
    /// Names of the ONNX nodes fused into this layer.
    pub nodes: Vec<String>,
}

/// A whole float network.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatNet {
    /// ONNX name of the graph input (NCHW float, `x / 255`).
    pub input: String,
    /// Input channels.
    pub input_channels: usize,
    /// Layers in execution order; the last one produces the logits.
    pub layers: Vec<FloatLayer>,
    /// Whether a Softmax over channels follows the logits (the graph output is then the
    /// probabilities; either way the core's head gives argmax and softmax confidence).
    pub softmax: bool,
    /// ONNX name of the graph output.
    pub output: String,
    /// Default-domain opset.
    pub opset: i64,
    /// The heads the model declares in its `regolith.heads` metadata, in channel order
    /// (empty: one head over all channels, task unspecified).
    pub heads: Vec<HeadSpec>,
}

/// Most channels of a tensor (the blob stores channel counts as u16).
pub const MAX_CHANNELS: usize = u16::MAX as usize;
/// Most values in one initializer (2^28 floats, 1 GiB): far above any flight model, and
/// low enough that every size product below fits in `usize` with room to spare.
pub const MAX_INIT_VALUES: usize = 1 << 28;

/// A float tensor: dims and values (row-major).
struct Init {
    dims: Vec<usize>,
    data: Vec<f32>,
}

fn node_label(n: &pb::NodeProto, i: usize) -> String {
    if n.name.is_empty() {
        format!("#{i}")
    } else {
        n.name.clone()
    }
}

fn attr<'a>(n: &'a pb::NodeProto, name: &str) -> Option<&'a pb::AttributeProto> {
    n.attribute.iter().find(|a| a.name == name)
}

fn attr_ints(n: &pb::NodeProto, name: &str) -> Option<Vec<i64>> {
    attr(n, name).map(|a| a.ints.clone())
}

fn attr_int(n: &pb::NodeProto, name: &str) -> Option<i64> {
    attr(n, name).map(|a| a.i)
}

/// The product of `dims`, refused above [`MAX_INIT_VALUES`] (checked, never wrapping).
fn element_count(name: &str, dims: &[usize]) -> Result<usize, String> {
    dims.iter()
        .try_fold(1usize, |n, &d| {
            n.checked_mul(d).filter(|&n| n <= MAX_INIT_VALUES)
        })
        .ok_or_else(|| {
            format!("initializer '{name}': dims {dims:?} hold more than {MAX_INIT_VALUES} values")
        })
}

fn load_init(t: &pb::TensorProto) -> Result<Init, String> {
    const FLOAT: i32 = 1;
    if t.data_type != FLOAT {
        return Err(format!(
            "initializer '{}' has ONNX data type {} (only float32 is supported)",
            t.name, t.data_type
        ));
    }
    if !t.external_data.is_empty() {
        return Err(format!(
            "initializer '{}' uses external data (weights must be inside the .onnx file)",
            t.name
        ));
    }
    let dims: Vec<usize> = t
        .dims
        .iter()
        .map(|&d| usize::try_from(d).map_err(|_| format!("initializer '{}': dim {d}", t.name)))
        .collect::<Result<_, _>>()?;
    let n = element_count(&t.name, &dims)?;
    let data: Vec<f32> = if !t.raw_data.is_empty() {
        if t.raw_data.len() != 4 * n {
            return Err(format!(
                "initializer '{}': {} bytes of raw data for dims {dims:?} ({} expected)",
                t.name,
                t.raw_data.len(),
                4 * n
            ));
        }
        t.raw_data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    } else {
        t.float_data.clone()
    };
    if data.len() != n {
        return Err(format!(
            "initializer '{}': {} values for dims {:?}",
            t.name,
            data.len(),
            dims
        ));
    }
    if data.iter().any(|v| !v.is_finite()) {
        return Err(format!("initializer '{}' holds a non-finite value", t.name));
    }
    Ok(Init { dims, data })
}

/// Reads and checks the ONNX file at `path`.
pub fn load(path: &std::path::Path) -> Result<FloatNet, String> {
    use tract_onnx::prelude::Framework;
    // Read through a cap first: tract would read any file (`/dev/zero`) to the end.
    let bytes = regolith_io::bounded::read_capped(path, MAX_ONNX_BYTES, "ONNX model")
        .map_err(|e| e.to_string())?;
    let proto = tract_onnx::onnx()
        .proto_model_for_read(&mut bytes.as_slice())
        .map_err(|e| format!("{}: not a readable ONNX model: {e}", path.display()))?;
    from_proto(&proto)
}

/// Checks an ONNX model held in memory (`what` names it in messages).
pub fn load_bytes(bytes: &[u8], what: &str) -> Result<FloatNet, String> {
    use tract_onnx::prelude::Framework;
    let proto = tract_onnx::onnx()
        .proto_model_for_read(&mut &bytes[..])
        .map_err(|e| format!("{what}: not a readable ONNX model: {e}"))?;
    from_proto(&proto).map_err(|e| format!("{what}: {e}"))
}

/// Largest ONNX file read: protobuf itself stops at 2 GiB, and a model the core can hold
/// (u16 channels, a u32 blob length) is far smaller.
pub const MAX_ONNX_BYTES: u64 = 1 << 30;

/// The default-domain opset (0 when none is declared).
fn default_opset(proto: &pb::ModelProto) -> i64 {
    proto
        .opset_import
        .iter()
        .find(|o| o.domain.is_empty() || o.domain == "ai.onnx")
        .map(|o| o.version)
        .unwrap_or(0)
}

/// Every initializer, loaded and checked.
fn load_inits(g: &pb::GraphProto) -> Result<HashMap<&str, Init>, String> {
    let mut inits = HashMap::new();
    for t in &g.initializer {
        inits.insert(t.name.as_str(), load_init(t)?);
    }
    Ok(inits)
}

/// The graph's one data input (with its channel count) and its one output.
fn graph_io(
    g: &pb::GraphProto,
    inits: &HashMap<&str, Init>,
) -> Result<(String, usize, String), String> {
    let inputs: Vec<&pb::ValueInfoProto> = g
        .input
        .iter()
        .filter(|v| !inits.contains_key(v.name.as_str()))
        .collect();
    if inputs.len() != 1 {
        return Err(format!(
            "the graph has {} data inputs; exactly one is supported",
            inputs.len()
        ));
    }
    if g.output.len() != 1 {
        return Err(format!(
            "the graph has {} outputs; exactly one is supported",
            g.output.len()
        ));
    }
    Ok((
        inputs[0].name.clone(),
        input_channel_count(inputs[0])?,
        g.output[0].name.clone(),
    ))
}

/// The walk over the graph's nodes, turning them into fused float layers.
struct Importer<'g> {
    g: &'g pb::GraphProto,
    inits: HashMap<&'g str, Init>,
    /// Who reads each value (node indices; the graph output counts as a reader).
    readers: HashMap<&'g str, Vec<usize>>,
    /// Values computed so far (the input and every layer output).
    known: HashSet<String>,
    /// Nodes already fused into an earlier layer.
    fused: Vec<bool>,
    layers: Vec<FloatLayer>,
    softmax: bool,
    output: String,
    opset: i64,
}

/// One node being imported: the node, its label and a context for messages.
struct NodeCtx<'g> {
    n: &'g pb::NodeProto,
    label: String,
}

impl NodeCtx<'_> {
    fn err(&self, msg: &str) -> String {
        format!("node '{}' ({}): {msg}", self.label, self.n.op_type)
    }
}

impl<'g> Importer<'g> {
    fn only_reader(&self, v: &str) -> Option<usize> {
        match self.readers.get(v).map(|r| r.as_slice()) {
            Some([one]) if *one != usize::MAX => Some(*one),
            _ => None,
        }
    }

    /// Data input `k` of the node, which an earlier node must have computed.
    fn data_in(&self, c: &NodeCtx<'_>, k: usize) -> Result<String, String> {
        let x = c.n.input.get(k).ok_or_else(|| c.err("missing input"))?;
        if !self.known.contains(x) {
            return Err(c.err(&format!("input '{x}' is not computed by an earlier node")));
        }
        Ok(x.clone())
    }

    fn push(&mut self, op: FloatOp, inputs: Vec<String>, output: String, nodes: Vec<String>) {
        self.known.insert(output.clone());
        self.layers.push(FloatLayer {
            op,
            inputs,
            output,
            nodes,
        });
    }

    fn node(&mut self, i: usize, n: &'g pb::NodeProto) -> Result<(), String> {
        let c = NodeCtx {
            n,
            label: node_label(n, i),
        };
        if self.softmax {
            return Err(c.err("only the graph output may follow the Softmax"));
        }
        match n.op_type.as_str() {
            "Conv" | "ConvTranspose" => self.conv(&c),
            "MaxPool" => self.max_pool(&c),
            "Concat" => self.concat(&c),
            "Softmax" => self.softmax(&c),
            "BatchNormalization" | "Relu" => Err(c.err(
                "only supported directly after a Conv or ConvTranspose whose only consumer it is",
            )),
            other => Err(format!("unsupported op '{other}' at node '{}'", c.label)),
        }
    }

    fn conv(&mut self, c: &NodeCtx<'g>) -> Result<(), String> {
        let n = c.n;
        let transpose = n.op_type == "ConvTranspose";
        let x = self.data_in(c, 0)?;
        let w = n
            .input
            .get(1)
            .and_then(|w| self.inits.get(w.as_str()))
            .ok_or_else(|| c.err("weights must be an initializer"))?;
        if w.dims.len() != 4 || w.dims[2] != w.dims[3] {
            return Err(c.err(&format!(
                "weights of shape {:?}: need a square 2-D kernel",
                w.dims
            )));
        }
        let k = w.dims[2];
        check_conv_attrs(n, k, transpose).map_err(|m| c.err(&m))?;
        let (cout, cin) = if transpose {
            (w.dims[1], w.dims[0])
        } else {
            (w.dims[0], w.dims[1])
        };
        for (what, v) in [("output channels", cout), ("input channels", cin)] {
            if v == 0 || v > MAX_CHANNELS {
                return Err(c.err(&format!("{what} {v}: need 1..={MAX_CHANNELS}")));
            }
        }
        // k <= 7 and the element count was checked at load, so these do not overflow.
        let mut weights = ohwi_weights(&w.data, cout, cin, k, transpose);
        let mut bias = self.conv_bias(c, cout)?;
        let mut out = n.output.first().ok_or_else(|| c.err("no output"))?.clone();
        let mut nodes = vec![c.label.clone()];
        let bn = self
            .only_reader(&out)
            .filter(|&j| self.g.node[j].op_type == "BatchNormalization");
        if let Some(j) = bn {
            let bn = &self.g.node[j];
            fold_batch_norm(bn, &self.inits, cout, k * k * cin, &mut weights, &mut bias)
                .map_err(|m| format!("node '{}' (BatchNormalization): {m}", node_label(bn, j)))?;
            self.fused[j] = true;
            nodes.push(node_label(bn, j));
            out = bn.output.first().cloned().unwrap_or_default();
        }
        let mut relu = false;
        if let Some(j) = self
            .only_reader(&out)
            .filter(|&j| self.g.node[j].op_type == "Relu")
        {
            self.fused[j] = true;
            relu = true;
            nodes.push(node_label(&self.g.node[j], j));
            out = self.g.node[j].output.first().cloned().unwrap_or_default();
        }
        let op = if transpose {
            FloatOp::TransposeConv2x2 {
                cout,
                cin,
                weights,
                bias,
                relu,
            }
        } else {
            FloatOp::Conv {
                k,
                cout,
                cin,
                weights,
                bias,
                relu,
            }
        };
        self.push(op, vec![x], out, nodes);
        Ok(())
    }

    /// The convolution's bias (an initializer of `cout` values), or zeros.
    fn conv_bias(&self, c: &NodeCtx<'_>, cout: usize) -> Result<Vec<f32>, String> {
        match c.n.input.get(2).filter(|b| !b.is_empty()) {
            Some(b) => {
                let b = self
                    .inits
                    .get(b.as_str())
                    .ok_or_else(|| c.err("bias must be an initializer"))?;
                if b.data.len() != cout {
                    return Err(c.err("bias length differs from the output channels"));
                }
                Ok(b.data.clone())
            }
            None => Ok(vec![0.0; cout]),
        }
    }

    fn max_pool(&mut self, c: &NodeCtx<'_>) -> Result<(), String> {
        let n = c.n;
        let x = self.data_in(c, 0)?;
        let ok = attr_ints(n, "kernel_shape") == Some(vec![2, 2])
            && attr_ints(n, "strides") == Some(vec![2, 2])
            && attr_ints(n, "pads").is_none_or(|p| p.iter().all(|&v| v == 0))
            && attr_ints(n, "dilations").is_none_or(|d| d.iter().all(|&v| v == 1))
            && attr_int(n, "ceil_mode").unwrap_or(0) == 0
            && auto_pad_unset(n)
            && n.output.len() == 1;
        if !ok {
            return Err(
                c.err("only kernel 2, stride 2, no padding, floor mode, one output is supported")
            );
        }
        self.push(
            FloatOp::MaxPool2x2,
            vec![x],
            n.output[0].clone(),
            vec![c.label.clone()],
        );
        Ok(())
    }

    fn concat(&mut self, c: &NodeCtx<'_>) -> Result<(), String> {
        let n = c.n;
        let axis = attr_int(n, "axis").ok_or_else(|| c.err("no axis"))?;
        if axis != 1 && axis != -3 {
            return Err(c.err(&format!(
                "axis {axis}: only channel concatenation (axis 1) is supported"
            )));
        }
        if n.input.len() != 2 {
            return Err(c.err(&format!(
                "{} inputs: exactly two are supported",
                n.input.len()
            )));
        }
        let (a, b) = (self.data_in(c, 0)?, self.data_in(c, 1)?);
        let out = n.output.first().ok_or_else(|| c.err("no output"))?.clone();
        self.push(FloatOp::Concat, vec![a, b], out, vec![c.label.clone()]);
        Ok(())
    }

    fn softmax(&mut self, c: &NodeCtx<'_>) -> Result<(), String> {
        let n = c.n;
        let x = self.data_in(c, 0)?;
        let opset = self.opset;
        let axis = attr_int(n, "axis").unwrap_or(if opset >= 13 { -1 } else { 1 });
        if opset < 13 {
            return Err(
                c.err("Softmax before opset 13 normalises over C*H*W; export with opset >= 13")
            );
        }
        if axis != 1 && axis != -3 {
            return Err(c.err(&format!(
                "axis {axis}: only softmax over channels (axis 1) is supported"
            )));
        }
        let last = self
            .layers
            .last()
            .ok_or_else(|| c.err("Softmax without logits"))?;
        if last.output != x || n.output.first() != Some(&self.output) {
            return Err(c.err("Softmax must read the last layer's logits and be the graph output"));
        }
        self.softmax = true;
        Ok(())
    }

    /// The last layer must produce the graph output (or the Softmax's logits) from a Conv
    /// without ReLU.
    fn check_logits(&self) -> Result<(), String> {
        let last = self.layers.last().ok_or("the graph has no layers")?;
        if !self.softmax && last.output != self.output {
            return Err(format!(
                "the graph output '{}' is not the last layer's result",
                self.output
            ));
        }
        match last.op {
            FloatOp::Conv { relu: false, .. } => Ok(()),
            _ => Err("the logits must come from a Conv without ReLU (the 1x1 head)".into()),
        }
    }
}

/// Conv (OIHW) or ConvTranspose (IOHW) weights as OHWI.
fn ohwi_weights(src: &[f32], cout: usize, cin: usize, k: usize, transpose: bool) -> Vec<f32> {
    let mut weights = vec![0f32; cout * k * k * cin];
    for o in 0..cout {
        for ci in 0..cin {
            for ky in 0..k {
                for kx in 0..k {
                    let from = if transpose {
                        ((ci * cout + o) * k + ky) * k + kx
                    } else {
                        ((o * cin + ci) * k + ky) * k + kx
                    };
                    weights[((o * k + ky) * k + kx) * cin + ci] = src[from];
                }
            }
        }
    }
    weights
}

/// Converts a parsed ONNX model.
pub fn from_proto(proto: &pb::ModelProto) -> Result<FloatNet, String> {
    let g = proto.graph.as_ref().ok_or("the ONNX model has no graph")?;
    let heads = match proto.metadata_props.iter().find(|p| p.key == METADATA_KEY) {
        Some(p) => heads::parse(&p.value)
            .map_err(|e| format!("ONNX metadata_props {METADATA_KEY}: {e}"))?,
        None => Vec::new(),
    };
    let inits = load_inits(g)?;
    let (input, input_channels, output) = graph_io(g, &inits)?;
    let mut readers: HashMap<&str, Vec<usize>> = HashMap::new();
    for (i, n) in g.node.iter().enumerate() {
        for x in &n.input {
            readers.entry(x.as_str()).or_default().push(i);
        }
    }
    // graph_io checked there is exactly one output.
    let out_name = g
        .output
        .first()
        .map(|o| o.name.as_str())
        .unwrap_or_default();
    readers.entry(out_name).or_default().push(usize::MAX);
    let mut im = Importer {
        g,
        inits,
        readers,
        known: [input.clone()].into_iter().collect(),
        fused: vec![false; g.node.len()],
        layers: Vec::new(),
        softmax: false,
        output,
        opset: default_opset(proto),
    };
    for (i, n) in g.node.iter().enumerate() {
        if !im.fused[i] {
            im.node(i, n)?;
        }
    }
    im.check_logits()?;
    Ok(FloatNet {
        input,
        input_channels,
        layers: im.layers,
        softmax: im.softmax,
        output: im.output,
        opset: im.opset,
        heads,
    })
}

fn auto_pad_unset(n: &pb::NodeProto) -> bool {
    match attr(n, "auto_pad") {
        None => true,
        Some(a) => a.s.is_empty() || a.s == b"NOTSET",
    }
}

fn check_conv_attrs(n: &pb::NodeProto, k: usize, transpose: bool) -> Result<(), String> {
    let ones = |name: &str| attr_ints(n, name).is_none_or(|v| v.iter().all(|&x| x == 1));
    let zeros = |name: &str| attr_ints(n, name).is_none_or(|v| v.iter().all(|&x| x == 0));
    if attr_int(n, "group").unwrap_or(1) != 1 {
        return Err("grouped convolution is not supported".into());
    }
    if !ones("dilations") || !auto_pad_unset(n) {
        return Err("dilation and auto_pad are not supported".into());
    }
    if let Some(ks) = attr_ints(n, "kernel_shape") {
        if ks != [k as i64, k as i64] {
            return Err(format!("kernel_shape {ks:?} differs from the weights"));
        }
    }
    if transpose {
        let strides_ok = attr_ints(n, "strides") == Some(vec![2, 2]);
        if k != 2
            || !strides_ok
            || !zeros("pads")
            || !zeros("output_padding")
            || attr(n, "output_shape").is_some()
        {
            return Err("only kernel 2, stride 2, no padding ConvTranspose is supported".into());
        }
    } else {
        let p = ((k - 1) / 2) as i64;
        let pads_ok = attr_ints(n, "pads").unwrap_or_else(|| vec![0; 4]) == vec![p; 4];
        if k.is_multiple_of(2)
            || k > regolith_core::nn::conv::MAX_KERNEL_SIZE
            || !ones("strides")
            || !pads_ok
        {
            return Err(format!(
                "kernel {k}: only odd kernels up to {}, stride 1, padding (k - 1) / 2 are supported",
                regolith_core::nn::conv::MAX_KERNEL_SIZE
            ));
        }
    }
    Ok(())
}

fn fold_batch_norm(
    bn: &pb::NodeProto,
    inits: &HashMap<&str, Init>,
    cout: usize,
    per_out: usize,
    weights: &mut [f32],
    bias: &mut [f32],
) -> Result<(), String> {
    if bn.input.len() != 5 || bn.output.len() != 1 {
        return Err("need the inference form (5 inputs, 1 output)".into());
    }
    if attr_int(bn, "training_mode").unwrap_or(0) != 0 {
        return Err("training mode is not supported".into());
    }
    let eps = attr(bn, "epsilon").map(|a| a.f as f64).unwrap_or(1e-5);
    let get = |k: usize| -> Result<&Init, String> {
        let t = inits
            .get(bn.input[k].as_str())
            .ok_or("parameters must be initializers")?;
        if t.data.len() != cout {
            return Err(format!(
                "parameter {k} has {} values for {cout} channels",
                t.data.len()
            ));
        }
        Ok(t)
    };
    let (gamma, beta, mean, var) = (get(1)?, get(2)?, get(3)?, get(4)?);
    for c in 0..cout {
        let v = var.data[c] as f64 + eps;
        if v <= 0.0 {
            return Err(format!("variance + epsilon <= 0 for channel {c}"));
        }
        let g = gamma.data[c] as f64 / v.sqrt();
        for w in &mut weights[c * per_out..(c + 1) * per_out] {
            *w = (*w as f64 * g) as f32;
        }
        bias[c] = ((bias[c] as f64 - mean.data[c] as f64) * g + beta.data[c] as f64) as f32;
    }
    Ok(())
}

fn input_channel_count(v: &pb::ValueInfoProto) -> Result<usize, String> {
    use pb::tensor_shape_proto::dimension::Value;
    use pb::type_proto::Value as T;
    let bad = || {
        format!(
            "graph input '{}': need a float NCHW tensor with a fixed channel count",
            v.name
        )
    };
    let t = match v.r#type.as_ref().and_then(|t| t.value.as_ref()) {
        Some(T::TensorType(t)) => t,
        _ => return Err(bad()),
    };
    if t.elem_type != 1 {
        return Err(bad());
    }
    let dims = &t.shape.as_ref().ok_or_else(bad)?.dim;
    if dims.len() != 4 {
        return Err(bad());
    }
    match (&dims[0].value, &dims[1].value) {
        (Some(Value::DimValue(1)) | Some(Value::DimParam(_)) | None, Some(Value::DimValue(c)))
            if (1..=MAX_CHANNELS as i64).contains(c) =>
        {
            Ok(*c as usize)
        }
        _ => Err(bad()),
    }
}
