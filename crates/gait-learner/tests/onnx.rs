//! ONNX export: the exported policy, run by an independent runtime
//! (onnxruntime from PyPI; CI installs it and sets
//! `GAIT_REQUIRE_PYTHON_READERS`), gives gait's own actions to 1e-5.

mod common;

use common::python_reader;
use gait_learner::nn::Activation;
use gait_learner::onnx::export_policy;
use gait_learner::ppo::Rng;
use gait_learner::{ActorCritic, PpoConfig};

const RUN_ONNX: &str = r#"
import sys, json, numpy as np, onnxruntime as ort
folder = sys.argv[1]
meta = json.load(open(folder + "/shape.json"))
obs = np.fromfile(folder + "/obs.bin", dtype="<f4").reshape(meta["batch"], meta["obs"])
session = ort.InferenceSession(folder + "/policy.onnx", providers=["CPUExecutionProvider"])
inputs = [(i.name, i.shape) for i in session.get_inputs()]
outputs = [(o.name, o.shape) for o in session.get_outputs()]
(actions,) = session.run(["actions"], {"obs": obs})
actions.astype("<f4").tofile(folder + "/actions.bin")
print(json.dumps({"inputs": inputs, "outputs": outputs}))
"#;

fn policy(activation: Activation, normalise: bool, hidden: Vec<usize>) -> ActorCritic {
    let cfg = PpoConfig {
        actor_hidden: hidden,
        critic_hidden: vec![16],
        activation,
        empirical_normalization: normalise,
        ..PpoConfig::default()
    };
    let mut rng = Rng::new(11);
    let mut ac = ActorCritic::new(48, 12, &cfg, &mut rng);
    if let Some(n) = &mut ac.normalizer {
        // Statistics far from (0, 1), as a trained run's are.
        let data: Vec<f32> = (0..48 * 64)
            .map(|i| (rng.normal() * (1.0 + (i % 48) as f64 * 0.3) + (i % 7) as f64) as f32)
            .collect();
        n.update(&data, 64);
    }
    ac
}

#[test]
fn onnxruntime_runs_the_exported_policy_to_gaits_own_actions() {
    let cases = [
        (Activation::Elu, true, vec![512, 256, 128]),
        (Activation::Elu, false, vec![64, 32]),
        (Activation::Relu, true, vec![40]),
        (Activation::Tanh, true, vec![30, 20]),
    ];
    for (k, (activation, normalise, hidden)) in cases.into_iter().enumerate() {
        let ac = policy(activation, normalise, hidden.clone());
        let batch = 37;
        let mut rng = Rng::new(k as u64);
        let obs: Vec<f32> = (0..batch * 48)
            .map(|_| (2.0 * rng.normal()) as f32)
            .collect();
        let expected = ac.act_inference(&obs, batch, &mut Default::default(), 1);

        let dir = std::env::temp_dir().join(format!("gait-onnx-{}-{k}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let model = export_policy(&ac, &[("obs_dim", "48".into())]);
        std::fs::write(dir.join("policy.onnx"), model).unwrap();
        let bytes: Vec<u8> = obs.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(dir.join("obs.bin"), bytes).unwrap();
        std::fs::write(
            dir.join("shape.json"),
            format!("{{\"batch\": {batch}, \"obs\": 48}}"),
        )
        .unwrap();
        let Some(report) = python_reader(RUN_ONNX, &dir) else {
            return;
        };
        assert!(
            report.contains(r#"[["obs", ["batch", 48]]]"#)
                && report.contains(r#"[["actions", ["batch", 12]]]"#),
            "{report}"
        );
        let out = std::fs::read(dir.join("actions.bin")).unwrap();
        let actions: Vec<f32> = out
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(actions.len(), expected.len());
        let worst = actions
            .iter()
            .zip(&expected)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        let scale = expected.iter().map(|a| a.abs()).fold(0.0f32, f32::max);
        eprintln!("{activation:?} {hidden:?} normalised {normalise}: worst |Δ| {worst:e} (actions up to {scale:.2})");
        assert!(
            worst < 1e-5,
            "{activation:?} {hidden:?}: worst difference {worst:e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn gait_reads_back_the_policies_it_exports() {
    use gait_learner::onnx::OnnxPolicy;
    for (activation, normalise) in [(Activation::Elu, true), (Activation::Tanh, false)] {
        let ac = policy(activation, normalise, vec![64, 32]);
        let bytes = export_policy(&ac, &[("task", "go2".into())]);
        let imported = OnnxPolicy::from_bytes(&bytes).unwrap();
        assert_eq!((imported.num_obs, imported.num_actions), (48, 12));
        assert_eq!(imported.metadata, [("task".to_string(), "go2".to_string())]);
        let obs: Vec<f32> = (0..5 * 48)
            .map(|i| ((i * 37) % 19) as f32 * 0.3 - 2.0)
            .collect();
        let want = ac.act_inference(&obs, 5, &mut Default::default(), 1);
        let got = imported.act(&obs, 5);
        let worst = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "{activation:?}: {worst:e}");
    }
    assert!(OnnxPolicy::from_bytes(b"\x08\x01\x12").is_err());
}
