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
