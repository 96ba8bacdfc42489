//! Small ONNX models written in code (the ONNX protobuf through tract's own message types): a builder for
//! graphs of standard operators, and [`colour_model`], a fixed-weight YOLOv8-layout detector that scores each
//! `stride x stride` cell by how closely its best pixel matches a colour. No weights come from anywhere: the
//! tests build their models with it, `bench perception` times the `onnx:` path with it, and a user can check the
//! `onnx:` pipeline end to end with `swarmtwin dataset --reference-onnx`.

use prost::Message;
use tract_onnx::pb;

const FLOAT: i32 = pb::tensor_proto::DataType::Float as i32;
const INT64: i32 = pb::tensor_proto::DataType::Int64 as i32;

/// An ONNX graph under construction (opset 13).
#[derive(Default)]
pub struct Builder {
    graph: pb::GraphProto,
    /// The model's `metadata_props` (key, value).
    metadata: Vec<(String, String)>,
}

pub enum Attr {
    Int(i64),
    Ints(Vec<i64>),
    Str(&'static str),
}

fn value_info(name: &str, shape: &[i64]) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{Dimension, dimension::Value};
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: FLOAT,
                shape: Some(pb::TensorShapeProto {
                    dim: shape
                        .iter()
                        .map(|&d| Dimension {
                            value: Some(if d >= 0 {
                                Value::DimValue(d)
                            } else {
                                Value::DimParam("N".into())
                            }),
                            ..Default::default()
                        })
                        .collect(),
                }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

impl Builder {
    /// A float input; a negative dimension is open (named `N`).
    pub fn input(&mut self, name: &str, shape: &[i64]) -> &mut Self {
        self.graph.input.push(value_info(name, shape));
        self
    }

    /// A float output; a negative dimension is open.
    pub fn output(&mut self, name: &str, shape: &[i64]) -> &mut Self {
        self.graph.output.push(value_info(name, shape));
        self
    }

    /// A constant float tensor.
    pub fn constant(&mut self, name: &str, dims: &[i64], values: Vec<f32>) -> &mut Self {
        self.graph.initializer.push(pb::TensorProto {
            name: name.into(),
            dims: dims.to_vec(),
            data_type: FLOAT,
            float_data: values,
            ..Default::default()
        });
        self
    }

    /// A constant int64 tensor (shapes for Reshape).
    pub fn constant_i64(&mut self, name: &str, values: Vec<i64>) -> &mut Self {
        self.graph.initializer.push(pb::TensorProto {
            name: name.into(),
            dims: vec![values.len() as i64],
            data_type: INT64,
            int64_data: values,
            ..Default::default()
        });
        self
    }

    pub fn node(
        &mut self,
        op: &str,
        inputs: &[&str],
        output: &str,
        attrs: Vec<(&str, Attr)>,
    ) -> &mut Self {
        use pb::attribute_proto::AttributeType;
        let attribute = attrs
            .into_iter()
            .map(|(name, a)| match a {
                Attr::Int(i) => pb::AttributeProto {
                    name: name.into(),
                    r#type: AttributeType::Int as i32,
                    i,
                    ..Default::default()
                },
                Attr::Ints(ints) => pb::AttributeProto {
                    name: name.into(),
                    r#type: AttributeType::Ints as i32,
                    ints,
                    ..Default::default()
                },
                Attr::Str(text) => pb::AttributeProto {
                    name: name.into(),
                    r#type: AttributeType::String as i32,
                    s: text.as_bytes().to_vec(),
                    ..Default::default()
                },
            })
            .collect();
        let n = self.graph.node.len();
        self.graph.node.push(pb::NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.into()],
            name: format!("{op}_{n}"),
            op_type: op.into(),
            attribute,
            ..Default::default()
        });
        self
    }

    /// A `metadata_props` entry of the model.
    pub fn metadata(&mut self, key: &str, value: &str) -> &mut Self {
        self.metadata.push((key.into(), value.into()));
        self
    }

    /// The model's bytes (an `.onnx` file).
    pub fn encode(&self) -> Vec<u8> {
        pb::ModelProto {
            ir_version: 7,
            opset_import: vec![pb::OperatorSetIdProto {
                domain: String::new(),
                version: 13,
            }],
            producer_name: "swarmtwin".into(),
            metadata_props: self
                .metadata
                .iter()
                .map(|(key, value)| pb::StringStringEntryProto {
                    key: key.clone(),
                    value: value.clone(),
                })
                .collect(),
            graph: Some(pb::GraphProto {
                name: "swarmtwin".into(),
                ..self.graph.clone()
            }),
            ..Default::default()
        }
        .encode_to_vec()
    }
}

/// A fixed-weight detector in the YOLOv8 layout: input `[1, 3, height, width]` (RGB 0..1); per cell of
/// `stride x stride` pixels the score `max(0, 1 − d / tolerance)` with `d` the smallest largest-channel distance
/// of a pixel of the cell to `colour`; output `[1, 5, cells]`: the cell's centre, a box of `box_px` square, the
/// score as its only class. `width` and `height` must be multiples of `stride`.
pub fn colour_model(
    width: u32,
    height: u32,
    stride: u32,
    colour: [f32; 3],
    tolerance: f32,
    box_px: f32,
) -> Vec<u8> {
    assert!(
        stride > 0 && width.is_multiple_of(stride) && height.is_multiple_of(stride),
        "{width}x{height} is not a multiple of the stride {stride}"
    );
    let (gw, gh) = (width / stride, height / stride);
    let cells = (gw * gh) as usize;
    let s = stride as f32;
    let mut boxes = vec![0.0f32; 4 * cells];
    for gy in 0..gh {
        for gx in 0..gw {
            let n = (gy * gw + gx) as usize;
            boxes[n] = (gx as f32 + 0.5) * s;
            boxes[cells + n] = (gy as f32 + 0.5) * s;
            boxes[2 * cells + n] = box_px;
            boxes[3 * cells + n] = box_px;
        }
    }
    let mut b = Builder::default();
    b.input("images", &[1, 3, height as i64, width as i64])
        .output("output0", &[1, 5, cells as i64])
        .constant("colour", &[1, 3, 1, 1], colour.to_vec())
        .constant("tolerance", &[1], vec![tolerance])
        .constant("inv_tolerance", &[1], vec![1.0 / tolerance])
        .constant("boxes", &[1, 4, cells as i64], boxes)
        .constant_i64("flat", vec![1, 1, -1])
        .node("Sub", &["images", "colour"], "diff", vec![])
        .node("Abs", &["diff"], "absdiff", vec![])
        .node(
            "ReduceMax",
            &["absdiff"],
            "distance",
            vec![("axes", Attr::Ints(vec![1])), ("keepdims", Attr::Int(1))],
        )
        .node("Sub", &["tolerance", "distance"], "margin", vec![])
        .node("Relu", &["margin"], "match", vec![])
        .node(
            "MaxPool",
            &["match"],
            "best",
            vec![
                ("kernel_shape", Attr::Ints(vec![stride as i64; 2])),
                ("strides", Attr::Ints(vec![stride as i64; 2])),
            ],
        )
        .node("Mul", &["best", "inv_tolerance"], "score_grid", vec![])
        .node("Reshape", &["score_grid", "flat"], "score", vec![])
        .node(
            "Concat",
            &["boxes", "score"],
            "output0",
            vec![("axis", Attr::Int(1))],
        );
    b.encode()
}
