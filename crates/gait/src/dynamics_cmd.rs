//! `gait dynamics`: M, nle and free accelerations of given states, in
//! Pinocchio's conventions, so a user can check gait on their own robot.

use std::path::Path;

use anyhow::{bail, Context, Result};
use gait_model::Model;
use gait_sim::{conventions, Single, Tree};
use serde::{Deserialize, Serialize};

#[derive(Deserialize)]
struct StatesFile {
    states: Vec<StateIn>,
}

#[derive(Deserialize)]
struct StateIn {
    q: Vec<f64>,
    v: Vec<f64>,
    #[serde(default)]
    tau: Option<Vec<f64>>,
}

#[derive(Serialize)]
struct StateOut {
    #[serde(rename = "M")]
    m: Vec<Vec<f64>>,
    nle: Vec<f64>,
    ddq_aba: Vec<f64>,
}

#[derive(Serialize)]
struct Output {
    robot: String,
    nq: usize,
    nv: usize,
    joint_order: Vec<String>,
    states: Vec<StateOut>,
}

pub fn run(model: &Model, states_path: &Path, armature: f64) -> Result<String> {
    let text = std::fs::read_to_string(states_path)
        .with_context(|| format!("cannot read {}", states_path.display()))?;
    let file: StatesFile = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: expected {{\"states\": [{{\"q\": [..], \"v\": [..], \"tau\": [..]}}, ..]}}",
            states_path.display()
        )
    })?;
    let massless = model.massless_subtrees();
    if !massless.is_empty() && armature == 0.0 {
        tracing::warn!(
            joints = ?massless,
            "these joints move nothing with mass or inertia: the mass matrix is singular and ddq_aba is not finite; give them armature (--armature)"
        );
    }
    let mut tree = Tree::new(model);
    tree.set_armature(armature);
    let (nq_pin, nv) = (conventions::pinocchio_nq(model), model.nv());
    let mut single = Single::new(tree);
    let mut out = Vec::with_capacity(file.states.len());
    for (n, s) in file.states.iter().enumerate() {
        let at = |field: &str| format!("{}: states[{n}].{field}", states_path.display());
        if s.q.len() != nq_pin {
            bail!(
                "{}: has {} values, the robot needs {nq_pin} (Pinocchio's nq)",
                at("q"),
                s.q.len()
            );
        }
        if s.v.len() != nv {
            bail!(
                "{}: has {} values, the robot needs {nv}",
                at("v"),
                s.v.len()
            );
        }
        let tau = s.tau.clone().unwrap_or_else(|| vec![0.0; nv]);
        if tau.len() != nv {
            bail!(
                "{}: has {} values, the robot needs {nv}",
                at("tau"),
                tau.len()
            );
        }
        for (field, values) in [("q", &s.q), ("v", &s.v), ("tau", &tau)] {
            if let Some(k) = values.iter().position(|x| !x.is_finite()) {
                bail!("{}[{k}] is not finite", at(field));
            }
        }
        let mut q = conventions::q_from_pinocchio(model, &s.q).with_context(|| at("q"))?;
        if model.root_joint == gait_model::RootJoint::Floating {
            let norm = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > 1e-6 {
                bail!(
                    "{}[3..7]: the quaternion has norm {norm}, expected 1",
                    at("q")
                );
            }
            q[3..7].iter_mut().for_each(|x| *x /= norm);
        }
        single.forward_dynamics(&q, &s.v, &tau);
        out.push(StateOut {
            m: single.mass.chunks(nv).map(<[f64]>::to_vec).collect(),
            nle: single.bias.clone(),
            ddq_aba: single.qdd.clone(),
        });
    }
    let output = Output {
        robot: model.name.clone(),
        nq: nq_pin,
        nv,
        joint_order: model.joints().map(|j| j.name.clone()).collect(),
        states: out,
    };
    Ok(serde_json::to_string(&output)?)
}
