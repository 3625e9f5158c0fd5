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

#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    #[error("not an ONNX model: {0}")]
    Decode(#[from] prost::DecodeError),
    #[error("unsupported ONNX policy: {0}")]
    Unsupported(String),
}

/// One operation of an imported feed-forward policy.
#[derive(Clone, Debug, PartialEq)]
enum Op {
    Sub(Vec<f32>),
    Div(Vec<f32>),
    /// `y = x Wᵀ + b`, W `out × in`.
    Gemm {
        w: Vec<f32>,
        b: Vec<f32>,
        inputs: usize,
    },
    Act(Activation),
}

/// A feed-forward policy read from ONNX: a chain of `Sub`/`Div` by
/// constant vectors, `Gemm` (transB = 1) and `Elu`/`Relu`/`Tanh`, as
/// [`export_policy`] writes (and as `torch.onnx.export` writes an MLP).
#[derive(Clone, Debug, PartialEq)]
pub struct OnnxPolicy {
    ops: Vec<Op>,
    pub num_obs: usize,
    pub num_actions: usize,
    /// The model's `metadata_props`.
    pub metadata: Vec<(String, String)>,
}

impl OnnxPolicy {
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, OnnxError> {
        let unsupported = |m: String| OnnxError::Unsupported(m);
        let model = ModelProto::decode(bytes)?;
        let graph = model
            .graph
            .ok_or_else(|| unsupported("the model has no graph".into()))?;
        let init: std::collections::HashMap<&str, &TensorProto> = graph
            .initializer
            .iter()
            .map(|t| (t.name.as_str(), t))
            .collect();
        let constant = |name: &str| -> Result<&TensorProto, OnnxError> {
            let t = init
                .get(name)
                .ok_or_else(|| unsupported(format!("input `{name}` is not a constant")))?;
            if t.data_type != FLOAT || t.float_data.is_empty() {
                return Err(unsupported(format!(
                    "constant `{name}` is not float_data float32"
                )));
            }
            Ok(t)
        };
        let width = |v: &ValueInfoProto| -> Option<usize> {
            let dims = &v.r#type.as_ref()?.tensor_type.as_ref()?.shape.as_ref()?.dim;
            (dims.len() == 2).then(|| dims[1].dim_value.map(|d| d as usize))?
        };
        let (Some(input), Some(output)) = (graph.input.first(), graph.output.first()) else {
            return Err(unsupported(
                "the graph needs one input and one output".into(),
            ));
        };
        let num_obs = width(input).ok_or_else(|| unsupported("input is not [batch, n]".into()))?;
        let num_actions =
            width(output).ok_or_else(|| unsupported("output is not [batch, n]".into()))?;
        let mut current = input.name.clone();
        let mut ops = Vec::new();
        let mut features = num_obs;
        for node in &graph.node {
            if node.input.first() != Some(&current) || node.output.len() != 1 {
                return Err(unsupported(format!(
                    "node `{}` ({}) does not continue a chain from `{current}`",
                    node.name, node.op_type
                )));
            }
            let op = match node.op_type.as_str() {
                "Sub" | "Div" => {
                    let c = constant(node.input.get(1).map_or("", String::as_str))?;
                    if c.float_data.len() != features {
                        return Err(unsupported(format!(
                            "`{}`: constant of the wrong size",
                            node.name
                        )));
                    }
                    if node.op_type == "Sub" {
                        Op::Sub(c.float_data.clone())
                    } else {
                        Op::Div(c.float_data.clone())
                    }
                }
                "Gemm" => {
                    let attr = |name: &str| node.attribute.iter().find(|a| a.name == name);
                    let trans_a = attr("transA").is_some_and(|a| a.i != 0);
                    let trans_b = attr("transB").is_some_and(|a| a.i != 0);
                    let scaled = ["alpha", "beta"]
                        .iter()
                        .any(|n| attr(n).is_some_and(|a| a.f != 1.0));
                    if trans_a || !trans_b || scaled {
                        return Err(unsupported(format!(
                            "`{}`: Gemm must be x Wᵀ + b",
                            node.name
                        )));
                    }
                    let w = constant(node.input.get(1).map_or("", String::as_str))?;
                    let b = constant(node.input.get(2).map_or("", String::as_str))?;
                    let (out, inputs) = match w.dims[..] {
                        [o, i] => (o as usize, i as usize),
                        _ => {
                            return Err(unsupported(format!("`{}`: weight is not 2-D", node.name)))
                        }
                    };
                    if inputs != features || b.float_data.len() != out {
                        return Err(unsupported(format!("`{}`: shapes do not chain", node.name)));
                    }
                    features = out;
                    Op::Gemm {
                        w: w.float_data.clone(),
                        b: b.float_data.clone(),
                        inputs,
                    }
                }
                "Elu" => {
                    let alpha = node
                        .attribute
                        .iter()
                        .find(|a| a.name == "alpha")
                        .map_or(1.0, |a| a.f);
                    if alpha != 1.0 {
                        return Err(unsupported(format!(
                            "`{}`: Elu alpha {alpha} (only 1)",
                            node.name
                        )));
                    }
                    Op::Act(Activation::Elu)
                }
                "Relu" => Op::Act(Activation::Relu),
                "Tanh" => Op::Act(Activation::Tanh),
                other => {
                    return Err(unsupported(format!(
                        "operator {other} (node `{}`)",
                        node.name
                    )))
                }
            };
            ops.push(op);
            current = node.output[0].clone();
        }
        if current != output.name || features != num_actions {
            return Err(unsupported(format!(
                "the chain ends at `{current}` with {features} values, the output is `{}` with {num_actions}",
                output.name
            )));
        }
        let metadata = model
            .metadata_props
            .into_iter()
            .map(|e| (e.key, e.value))
            .collect();
        Ok(Self {
            ops,
            num_obs,
            num_actions,
            metadata,
        })
    }

    /// Actions for `batch` observations (row-major). For the small batches
    /// of live play; training uses [`ActorCritic`].
    pub fn act(&self, obs: &[f32], batch: usize) -> Vec<f32> {
        let mut x = obs.to_vec();
        let mut width = self.num_obs;
        for op in &self.ops {
            match op {
                Op::Sub(c) => x
                    .chunks_mut(width)
                    .for_each(|r| r.iter_mut().zip(c).for_each(|(v, c)| *v -= c)),
                Op::Div(c) => x
                    .chunks_mut(width)
                    .for_each(|r| r.iter_mut().zip(c).for_each(|(v, c)| *v /= c)),
                Op::Gemm { w, b, inputs } => {
                    let out = b.len();
                    let mut y = vec![0.0f32; batch * out];
                    for r in 0..batch {
                        let xr = &x[r * inputs..(r + 1) * inputs];
                        for o in 0..out {
                            let wr = &w[o * inputs..(o + 1) * inputs];
                            y[r * out + o] =
                                b[o] + xr.iter().zip(wr).map(|(a, b)| a * b).sum::<f32>();
                        }
                    }
                    x = y;
                    width = out;
                }
                Op::Act(a) => {
                    for v in x.iter_mut() {
                        *v = match a {
                            Activation::Elu => {
                                if *v > 0.0 {
                                    *v
                                } else {
                                    v.exp() - 1.0
                                }
                            }
                            Activation::Relu => v.max(0.0),
                            Activation::Tanh => v.tanh(),
                        };
                    }
                }
            }
        }
        x
    }
}
