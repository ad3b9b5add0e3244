//! The dense coarse U-Net as an ONNX graph (opset 17), batch norm folded into the convolutions,
//! named inputs and outputs, symbolic batch and spatial sizes. Written with tract's ONNX protobuf
//! types and prost.

use burn::nn::BatchNorm;
use prost::Message;
use tract_onnx::pb;

use crate::model::DenseUnet;
use crate::sparse::batch_norm_scale_shift;

/// ONNX input name.
pub const DENSE_INPUT: &str = "coarse_features";
/// ONNX output names: occupancy logits, distances, features.
pub const DENSE_OUTPUTS: [&str; 3] = ["occupancy", "sdf", "features"];

fn values<const D: usize>(t: burn::tensor::Tensor<D>) -> (Vec<usize>, Vec<f32>) {
    let dims = t.dims().to_vec();
    (dims, t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap_or_default())
}

#[derive(Default)]
struct Graph {
    nodes: Vec<pb::NodeProto>,
    init: Vec<pb::TensorProto>,
}

fn ints(name: &str, v: &[i64]) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        r#type: pb::attribute_proto::AttributeType::Ints as i32,
        ints: v.to_vec(),
        ..Default::default()
    }
}

fn int(name: &str, v: i64) -> pb::AttributeProto {
    pb::AttributeProto { name: name.into(), r#type: pb::attribute_proto::AttributeType::Int as i32, i: v, ..Default::default() }
}

impl Graph {
    fn tensor(&mut self, name: &str, dims: &[usize], data: &[f32]) {
        self.init.push(pb::TensorProto {
            name: name.into(),
            dims: dims.iter().map(|&d| d as i64).collect(),
            data_type: pb::tensor_proto::DataType::Float as i32,
            raw_data: data.iter().flat_map(|v| v.to_le_bytes()).collect(),
            ..Default::default()
        });
    }

    fn node(&mut self, op: &str, name: &str, inputs: &[&str], output: &str, attrs: Vec<pb::AttributeProto>) {
        self.nodes.push(pb::NodeProto {
            op_type: op.into(),
            name: name.into(),
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.into()],
            attribute: attrs,
            ..Default::default()
        });
    }

    fn tensor_i64(&mut self, name: &str, data: &[i64]) {
        self.init.push(pb::TensorProto {
            name: name.into(),
            dims: vec![data.len() as i64],
            data_type: pb::tensor_proto::DataType::Int64 as i32,
            raw_data: data.iter().flat_map(|v| v.to_le_bytes()).collect(),
            ..Default::default()
        });
    }

    /// A ConvTranspose with kernel 4, stride 2, padding 1 (`weight` `[ci, co, 4, 4, 4]`, row-major)
    /// written as eight stride-1 Convs with 2³ kernels, one per output parity, interleaved by a
    /// reshape and a transpose (the sub-pixel form): the same values (to float rounding), and
    /// tract runs Conv 3.5× faster than ConvTranspose at large grids
    /// (`scripts/tract_layer_repro.sh`). Output voxel `2i + a` (per axis) reads inputs `i − 1, i`
    /// with kernel taps 3, 1 for `a = 0` and inputs `i, i + 1` with taps 2, 0 for `a = 1`.
    fn transposed_as_convs(&mut self, name: &str, x: &str, dims: &[usize], w: &[f32], bias: Option<&str>, relu: bool) {
        let (ci, co) = (dims[0], dims[1]);
        const TAPS: [[usize; 2]; 2] = [[3, 1], [2, 0]];
        let mut parts = Vec::new();
        for parity in 0..8 {
            let p = [parity >> 2, (parity >> 1) & 1, parity & 1];
            // Conv weight [co, ci, 2, 2, 2] from the transposed kernel's taps.
            let mut wp = vec![0.0f32; co * ci * 8];
            for o in 0..co {
                for i in 0..ci {
                    for d in 0..8 {
                        let dd = [d >> 2, (d >> 1) & 1, d & 1];
                        let t = [0, 1, 2].map(|k| TAPS[p[k]][dd[k]]);
                        wp[(o * ci + i) * 8 + d] = w[((i * co + o) * 4 + t[0]) * 16 + t[1] * 4 + t[2]];
                    }
                }
            }
            let part = format!("{name}.parity{}{}{}", p[0], p[1], p[2]);
            self.tensor(&format!("{part}.weight"), &[co, ci, 2, 2, 2], &wp);
            let weight = format!("{part}.weight");
            let mut inputs = vec![x, weight.as_str()];
            inputs.extend(bias);
            let pads: Vec<i64> = p.iter().map(|&a| 1 - a as i64).chain(p.iter().map(|&a| a as i64)).collect();
            let attrs = vec![ints("kernel_shape", &[2; 3]), ints("strides", &[1; 3]), ints("pads", &pads), int("group", 1)];
            self.node("Conv", &part, &inputs, &part, attrs);
            parts.push(part);
        }
        let refs: Vec<&str> = parts.iter().map(String::as_str).collect();
        let n = |s: &str| format!("{name}.{s}");
        self.node("Concat", &n("parities"), &refs, &n("parities"), vec![int("axis", 1)]);
        // [N, 8·co, X, Y, Z] → [N, 2, 2, 2, co, X, Y, Z] → [N, co, X, 2, Y, 2, Z, 2] → [N, co, 2X, 2Y, 2Z].
        for (k, v) in [("i0", vec![0]), ("i1", vec![1]), ("i2", vec![2]), ("i5", vec![5]), ("split", vec![2, 2, 2, co as i64])] {
            self.tensor_i64(&n(k), &v);
        }
        self.tensor_i64(&n("co"), &[co as i64]);
        self.tensor_i64(&n("two"), &[2, 2, 2]);
        self.node("Shape", &n("shape"), &[x], &n("shape"), vec![]);
        self.node("Slice", &n("batch"), &[&n("shape"), &n("i0"), &n("i1")], &n("batch"), vec![]);
        self.node("Slice", &n("xyz"), &[&n("shape"), &n("i2"), &n("i5")], &n("xyz"), vec![]);
        self.node("Concat", &n("shape8"), &[&n("batch"), &n("split"), &n("xyz")], &n("shape8"), vec![int("axis", 0)]);
        self.node("Reshape", &n("r8"), &[&n("parities"), &n("shape8")], &n("r8"), vec![]);
        self.node("Transpose", &n("t8"), &[&n("r8")], &n("t8"), vec![ints("perm", &[0, 4, 5, 1, 6, 2, 7, 3])]);
        self.node("Mul", &n("xyz2"), &[&n("xyz"), &n("two")], &n("xyz2"), vec![]);
        self.node("Concat", &n("shape5"), &[&n("batch"), &n("co"), &n("xyz2")], &n("shape5"), vec![int("axis", 0)]);
        let out = if relu { n("pre") } else { name.to_string() };
        self.node("Reshape", &n("r5"), &[&n("t8"), &n("shape5")], &out, vec![]);
        if relu {
            self.node("Relu", &n("relu"), &[&out], name, vec![]);
        }
    }

    /// Conv or ConvTranspose with an optional batch norm folded in (scale on the output-channel
    /// axis: 0 for Conv `[co, ci, k…]`, 1 for ConvTranspose `[ci, co, k…]`), then ReLU if `relu`.
    fn conv(
        &mut self,
        name: &str,
        x: &str,
        weight: burn::tensor::Tensor<5>,
        bn: Option<&BatchNorm>,
        transpose: bool,
        relu: bool,
    ) -> String {
        let (dims, mut w) = values(weight);
        let k = dims[2];
        let co = if transpose { dims[1] } else { dims[0] };
        let mut inputs = vec![x.to_string(), format!("{name}.weight")];
        if let Some(bn) = bn {
            let (scale, shift) = batch_norm_scale_shift(bn);
            let inner: usize = dims[2..].iter().product();
            for (i, v) in w.iter_mut().enumerate() {
                let o = if transpose { (i / inner) % dims[1] } else { i / (dims[1] * inner) };
                *v *= scale[o];
            }
            self.tensor(&format!("{name}.bias"), &[co], &shift);
            inputs.push(format!("{name}.bias"));
        }
        if transpose && k == 4 {
            let bias = bn.map(|_| format!("{name}.bias"));
            self.transposed_as_convs(name, x, &dims, &w, bias.as_deref(), relu);
            return name.to_string();
        }
        self.tensor(&format!("{name}.weight"), &dims, &w);
        let (stride, pad) = if k == 4 { (2, 1) } else { (1, 0) };
        let attrs = vec![
            ints("kernel_shape", &[k as i64; 3]),
            ints("strides", &[stride; 3]),
            ints("pads", &[pad; 6]),
            ints("dilations", &[1; 3]),
            int("group", 1),
        ];
        let out = if relu { format!("{name}.pre") } else { name.to_string() };
        let refs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        self.node(if transpose { "ConvTranspose" } else { "Conv" }, name, &refs, &out, attrs);
        if relu {
            self.node("Relu", &format!("{name}.relu"), &[&out], name, vec![]);
        }
        name.to_string()
    }
}

fn value_info(name: &str, channels: usize) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{Dimension, dimension::Value};
    let dim = |v: Value| Dimension { value: Some(v), ..Default::default() };
    let shape = pb::TensorShapeProto {
        dim: vec![
            dim(Value::DimParam("batch".into())),
            dim(Value::DimValue(channels as i64)),
            dim(Value::DimParam("x".into())),
            dim(Value::DimParam("y".into())),
            dim(Value::DimParam("z".into())),
        ],
    };
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: pb::tensor_proto::DataType::Float as i32,
                shape: Some(shape),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// The ONNX model of `unet` on `c_in` input channels; feature output width `c_out`.
pub fn dense_onnx(unet: &DenseUnet, c_in: usize, c_out: usize) -> Vec<u8> {
    let mut g = Graph::default();
    let e0 = g.conv("enc0", DENSE_INPUT, unet.enc0.conv.weight.val(), Some(&unet.enc0.bn), false, true);
    let e1 = g.conv("enc1", &e0, unet.enc1.conv.weight.val(), Some(&unet.enc1.bn), false, true);
    let b = g.conv("bottleneck", &e1, unet.bottleneck.conv.weight.val(), Some(&unet.bottleneck.bn), false, true);
    g.node("Concat", "cat0", &[&b, &e1], "cat0", vec![int("axis", 1)]);
    let d0 = g.conv("dec0", "cat0", unet.dec0.conv.weight.val(), Some(&unet.dec0.bn), true, true);
    g.node("Concat", "cat1", &[&d0, &e0], "cat1", vec![int("axis", 1)]);
    let d1 = g.conv("dec1", "cat1", unet.dec1.conv.weight.val(), Some(&unet.dec1.bn), true, true);
    g.conv(DENSE_OUTPUTS[2], &d1, unet.last.conv.weight.val(), Some(&unet.last.bn), false, true);
    g.conv(DENSE_OUTPUTS[0], DENSE_OUTPUTS[2], unet.occ.weight.val(), None, false, false);
    g.conv(DENSE_OUTPUTS[1], DENSE_OUTPUTS[2], unet.sdf.weight.val(), None, false, false);
    let graph = pb::GraphProto {
        name: "sgnn_dense_coarse_unet".into(),
        node: g.nodes,
        initializer: g.init,
        input: vec![value_info(DENSE_INPUT, c_in)],
        output: vec![value_info(DENSE_OUTPUTS[0], 1), value_info(DENSE_OUTPUTS[1], 1), value_info(DENSE_OUTPUTS[2], c_out)],
        ..Default::default()
    };
    let model = pb::ModelProto {
        ir_version: 8,
        opset_import: vec![pb::OperatorSetIdProto { domain: String::new(), version: 17 }],
        producer_name: "sgnn".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        graph: Some(graph),
        ..Default::default()
    };
    model.encode_to_vec()
}
