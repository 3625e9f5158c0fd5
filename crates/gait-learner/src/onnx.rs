//! ONNX export of the deterministic policy: `obs` [batch, obs_dim] →
//! `actions` [batch, action_dim], the mean action, with the observation
//! normaliser built in (`Sub`, `Div`), then one `Gemm` per layer and the
//! activation between them. The protobuf messages are the subset of
//! `onnx.proto3` the graph needs, encoded with `prost`.

use prost::Message;

use crate::nn::Activation;
use crate::ppo::ActorCritic;

/// The ONNX IR version and operator set written: understood by
/// onnxruntime ≥ 1.14 and by tract.
const IR_VERSION: i64 = 8;
const OPSET: i64 = 17;
const FLOAT: i32 = 1;

#[derive(Clone, PartialEq, Message)]
struct ModelProto {
    #[prost(int64, tag = "1")]
    ir_version: i64,
    #[prost(string, tag = "2")]
    producer_name: String,
    #[prost(string, tag = "3")]
    producer_version: String,
    #[prost(string, tag = "6")]
    doc_string: String,
    #[prost(message, optional, tag = "7")]
    graph: Option<GraphProto>,
    #[prost(message, repeated, tag = "8")]
    opset_import: Vec<OperatorSetIdProto>,
    #[prost(message, repeated, tag = "14")]
    metadata_props: Vec<StringStringEntryProto>,
}

#[derive(Clone, PartialEq, Message)]
struct OperatorSetIdProto {
    #[prost(string, tag = "1")]
    domain: String,
    #[prost(int64, tag = "2")]
    version: i64,
}

#[derive(Clone, PartialEq, Message)]
struct StringStringEntryProto {
    #[prost(string, tag = "1")]
    key: String,
    #[prost(string, tag = "2")]
    value: String,
}

#[derive(Clone, PartialEq, Message)]
struct GraphProto {
    #[prost(message, repeated, tag = "1")]
    node: Vec<NodeProto>,
    #[prost(string, tag = "2")]
    name: String,
    #[prost(message, repeated, tag = "5")]
    initializer: Vec<TensorProto>,
    #[prost(message, repeated, tag = "11")]
    input: Vec<ValueInfoProto>,
    #[prost(message, repeated, tag = "12")]
    output: Vec<ValueInfoProto>,
}

#[derive(Clone, PartialEq, Message)]
struct NodeProto {
    #[prost(string, repeated, tag = "1")]
    input: Vec<String>,
    #[prost(string, repeated, tag = "2")]
    output: Vec<String>,
    #[prost(string, tag = "3")]
    name: String,
    #[prost(string, tag = "4")]
    op_type: String,
    #[prost(message, repeated, tag = "5")]
    attribute: Vec<AttributeProto>,
}

#[derive(Clone, PartialEq, Message)]
struct AttributeProto {
    #[prost(string, tag = "1")]
    name: String,
    #[prost(float, tag = "2")]
    f: f32,
    #[prost(int64, tag = "3")]
    i: i64,
    /// AttributeType: FLOAT = 1, INT = 2.
    #[prost(int32, tag = "20")]
    r#type: i32,
}

#[derive(Clone, PartialEq, Message)]
struct TensorProto {
    #[prost(int64, repeated, tag = "1")]
    dims: Vec<i64>,
    #[prost(int32, tag = "2")]
    data_type: i32,
    #[prost(float, repeated, tag = "4")]
    float_data: Vec<f32>,
    #[prost(string, tag = "8")]
    name: String,
}

#[derive(Clone, PartialEq, Message)]
struct ValueInfoProto {
    #[prost(string, tag = "1")]
    name: String,
    #[prost(message, optional, tag = "2")]
    r#type: Option<TypeProto>,
}

#[derive(Clone, PartialEq, Message)]
struct TypeProto {
    #[prost(message, optional, tag = "1")]
    tensor_type: Option<TensorTypeProto>,
}

#[derive(Clone, PartialEq, Message)]
struct TensorTypeProto {
    #[prost(int32, tag = "1")]
    elem_type: i32,
    #[prost(message, optional, tag = "2")]
    shape: Option<TensorShapeProto>,
}

#[derive(Clone, PartialEq, Message)]
struct TensorShapeProto {
    #[prost(message, repeated, tag = "1")]
    dim: Vec<Dimension>,
}

#[derive(Clone, PartialEq, Message)]
struct Dimension {
    #[prost(int64, optional, tag = "1")]
    dim_value: Option<i64>,
    #[prost(string, optional, tag = "2")]
    dim_param: Option<String>,
}

fn batch_of(name: &str, width: usize) -> ValueInfoProto {
    ValueInfoProto {
        name: name.into(),
        r#type: Some(TypeProto {
            tensor_type: Some(TensorTypeProto {
                elem_type: FLOAT,
                shape: Some(TensorShapeProto {
                    dim: vec![
                        Dimension {
                            dim_value: None,
                            dim_param: Some("batch".into()),
                        },
                        Dimension {
                            dim_value: Some(width as i64),
                            dim_param: None,
                        },
                    ],
                }),
            }),
        }),
    }
}

fn tensor(name: &str, dims: &[usize], data: Vec<f32>) -> TensorProto {
    TensorProto {
        dims: dims.iter().map(|&d| d as i64).collect(),
        data_type: FLOAT,
        float_data: data,
        name: name.into(),
    }
}

fn node(op: &str, name: &str, inputs: &[&str], output: &str) -> NodeProto {
    NodeProto {
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        name: name.into(),
        op_type: op.into(),
        attribute: Vec::new(),
    }
}

/// The policy of `ac` as an ONNX model; `metadata` lands in the model's
/// `metadata_props` (the trainer records the observation and action layout).
pub fn export_policy(ac: &ActorCritic, metadata: &[(&str, String)]) -> Vec<u8> {
    let (no, na) = (ac.num_obs(), ac.num_actions());
    let mut nodes = Vec::new();
    let mut init = Vec::new();
    let mut x = "obs".to_string();
    if let Some(n) = &ac.normalizer {
        let mean = n.mean.iter().map(|&m| m as f32).collect();
        let scale = n.var.iter().map(|&v| (v.sqrt() + n.eps) as f32).collect();
        init.push(tensor("normalizer.mean", &[no], mean));
        init.push(tensor("normalizer.denominator", &[no], scale));
        nodes.push(node(
            "Sub",
            "normalize_center",
            &["obs", "normalizer.mean"],
            "obs_centered",
        ));
        nodes.push(node(
            "Div",
            "normalize_scale",
            &["obs_centered", "normalizer.denominator"],
            "obs_normalized",
        ));
        x = "obs_normalized".into();
    }
    let mlp = &ac.actor;
    let params = ac.actor_params();
    for l in 0..mlp.layers() {
        let (n_in, n_out) = (mlp.sizes[l], mlp.sizes[l + 1]);
        let (w, b) = mlp.layout(l);
        let (wn, bn) = (
            format!("actor.{}.weight", 2 * l),
            format!("actor.{}.bias", 2 * l),
        );
        init.push(tensor(&wn, &[n_out, n_in], params[w..b].to_vec()));
        init.push(tensor(&bn, &[n_out], params[b..b + n_out].to_vec()));
        let last = l + 1 == mlp.layers();
        let z = if last {
            "actions".to_string()
        } else {
            format!("z{l}")
        };
        let mut gemm = node("Gemm", &format!("linear{l}"), &[&x, &wn, &bn], &z);
        gemm.attribute.push(AttributeProto {
            name: "transB".into(),
            f: 0.0,
            i: 1,
            r#type: 2,
        });
        nodes.push(gemm);
        if !last {
            let a = format!("a{l}");
            let mut act = match mlp.activation {
                Activation::Elu => node("Elu", &format!("elu{l}"), &[&z], &a),
                Activation::Relu => node("Relu", &format!("relu{l}"), &[&z], &a),
                Activation::Tanh => node("Tanh", &format!("tanh{l}"), &[&z], &a),
            };
            if mlp.activation == Activation::Elu {
                act.attribute.push(AttributeProto {
                    name: "alpha".into(),
                    f: 1.0,
                    i: 0,
                    r#type: 1,
                });
            }
            nodes.push(act);
            x = a;
        }
    }
    let model = ModelProto {
        ir_version: IR_VERSION,
        producer_name: "gait".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: "Deterministic policy (the mean action), observation normaliser included"
            .into(),
        graph: Some(GraphProto {
            node: nodes,
            name: "policy".into(),
            initializer: init,
            input: vec![batch_of("obs", no)],
            output: vec![batch_of("actions", na)],
        }),
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: OPSET,
        }],
        metadata_props: metadata
            .iter()
            .map(|(k, v)| StringStringEntryProto {
                key: k.to_string(),
                value: v.clone(),
            })
            .collect(),
    };
    model.encode_to_vec()
}
