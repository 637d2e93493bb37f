//! Small ONNX models built in the tests, with tract-onnx's own protobuf types: a graph of a
//! few nodes whose output the test can compute by hand.

use std::path::Path;

use prost::Message;
use tract_onnx::pb::{
    attribute_proto::AttributeType, tensor_proto::DataType, tensor_shape_proto, type_proto,
    AttributeProto, GraphProto, ModelProto, NodeProto, OperatorSetIdProto, StringStringEntryProto,
    TensorProto, TensorShapeProto, TypeProto, ValueInfoProto,
};

/// A graph being built.
#[derive(Default)]
pub struct Graph {
    graph: GraphProto,
    metadata: Vec<(String, String)>,
}

/// A dimension: a number, or a symbol (a dynamic axis, as exporters write the batch).
pub enum Dim {
    /// A fixed size.
    N(i64),
    /// A named symbolic size.
    Sym(&'static str),
}

fn value_info(name: &str, elem: DataType, dims: &[Dim]) -> ValueInfoProto {
    let dim = dims
        .iter()
        .map(|d| tensor_shape_proto::Dimension {
            value: Some(match d {
                Dim::N(n) => tensor_shape_proto::dimension::Value::DimValue(*n),
                Dim::Sym(s) => tensor_shape_proto::dimension::Value::DimParam(s.to_string()),
            }),
            ..Default::default()
        })
        .collect();
    ValueInfoProto {
        name: name.into(),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: elem as i32,
                shape: Some(TensorShapeProto { dim }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

impl Graph {
    /// An f32 input.
    pub fn input_f32(mut self, name: &str, dims: &[Dim]) -> Self {
        self.graph
            .input
            .push(value_info(name, DataType::Float, dims));
        self
    }

    /// An input of another element type.
    pub fn input(mut self, name: &str, elem: DataType, dims: &[Dim]) -> Self {
        self.graph.input.push(value_info(name, elem, dims));
        self
    }

    /// An f32 output.
    pub fn output(mut self, name: &str, dims: &[Dim]) -> Self {
        self.graph
            .output
            .push(value_info(name, DataType::Float, dims));
        self
    }

    /// A constant f32 tensor.
    pub fn constant(mut self, name: &str, dims: &[i64], values: &[f32]) -> Self {
        assert_eq!(dims.iter().product::<i64>() as usize, values.len());
        self.graph.initializer.push(TensorProto {
            name: name.into(),
            dims: dims.to_vec(),
            data_type: DataType::Float as i32,
            float_data: values.to_vec(),
            ..Default::default()
        });
        self
    }

    /// A constant i64 tensor.
    pub fn constant_i64(mut self, name: &str, dims: &[i64], values: &[i64]) -> Self {
        self.graph.initializer.push(TensorProto {
            name: name.into(),
            dims: dims.to_vec(),
            data_type: DataType::Int64 as i32,
            int64_data: values.to_vec(),
            ..Default::default()
        });
        self
    }

    /// A node `op(inputs) -> output`.
    pub fn node(self, op: &str, inputs: &[&str], output: &str) -> Self {
        self.node_with(op, inputs, output, Vec::new())
    }

    /// A node with integer-list attributes.
    pub fn node_ints(
        self,
        op: &str,
        inputs: &[&str],
        output: &str,
        ints: &[(&str, &[i64])],
    ) -> Self {
        let attrs = ints
            .iter()
            .map(|(name, v)| AttributeProto {
                name: name.to_string(),
                r#type: AttributeType::Ints as i32,
                ints: v.to_vec(),
                ..Default::default()
            })
            .collect();
        self.node_with(op, inputs, output, attrs)
    }

    /// A node with one integer attribute.
    pub fn node_int(self, op: &str, inputs: &[&str], output: &str, name: &str, i: i64) -> Self {
        let attr = AttributeProto {
            name: name.into(),
            r#type: AttributeType::Int as i32,
            i,
            ..Default::default()
        };
        self.node_with(op, inputs, output, vec![attr])
    }

    fn node_with(
        mut self,
        op: &str,
        inputs: &[&str],
        output: &str,
        attribute: Vec<AttributeProto>,
    ) -> Self {
        let n = self.graph.node.len();
        self.graph.node.push(NodeProto {
            name: format!("{op}_{n}"),
            op_type: op.into(),
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.into()],
            attribute,
            ..Default::default()
        });
        self
    }

    /// A `metadata_props` entry.
    pub fn metadata(mut self, key: &str, value: &str) -> Self {
        self.metadata.push((key.into(), value.into()));
        self
    }

    /// Writes the model (opset 13) to `path`.
    pub fn write(self, path: &Path) {
        let model = ModelProto {
            ir_version: 7,
            opset_import: vec![OperatorSetIdProto {
                domain: String::new(),
                version: 13,
            }],
            producer_name: "playtable tests".into(),
            graph: Some(GraphProto {
                name: "policy".into(),
                ..self.graph
            }),
            metadata_props: self
                .metadata
                .into_iter()
                .map(|(key, value)| StringStringEntryProto { key, value })
                .collect(),
            ..Default::default()
        };
        std::fs::write(path, model.encode_to_vec()).expect("write model");
    }
}

/// The weights of the linear test policy: `action = robot_obs · W + b`, W [15, 7] small enough
/// that the arm moves slowly, b with the gripper open.
pub fn linear_weights() -> (Vec<f32>, Vec<f32>) {
    let w: Vec<f32> = (0..15 * 7)
        .map(|k| ((k * 37 % 23) as f32 - 11.0) * 0.01)
        .collect();
    let b = vec![0.1, -0.05, 0.02, 0.0, 0.0, 0.03, 1.0];
    (w, b)
}

/// `action = robot_obs · W + b` with a symbolic batch axis, as exporters write it.
pub fn linear_model(path: &Path) {
    let (w, b) = linear_weights();
    Graph::default()
        .input_f32("robot_obs", &[Dim::Sym("batch"), Dim::N(15)])
        .output("action", &[Dim::Sym("batch"), Dim::N(7)])
        .constant("W", &[15, 7], &w)
        .constant("b", &[7], &b)
        .node("MatMul", &["robot_obs", "W"], "xw")
        .node("Add", &["xw", "b"], "action")
        .write(path);
}
