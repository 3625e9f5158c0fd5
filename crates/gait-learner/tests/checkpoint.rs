//! Checkpoints: a run stopped and resumed from its checkpoint computes the
//! same numbers, bit for bit, as the run that never stopped; bad files are
//! refused with the file and the entry named.

mod common;

use std::collections::BTreeMap;

use common::{iterate, PointMasses};
use gait_learner::{ActorCritic, CheckpointError, Ppo, PpoConfig};

fn config() -> PpoConfig {
    PpoConfig {
        actor_hidden: vec![32, 16],
        critic_hidden: vec![24],
        steps_per_env: 40,
        num_learning_epochs: 2,
        num_mini_batches: 4,
        empirical_normalization: true,
        threads: 1,
        ..PpoConfig::preset("rsl").unwrap()
    }
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("gait-ckpt-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn resuming_from_a_checkpoint_equals_the_uninterrupted_run() {
    let n = 128;
    // Uninterrupted: 6 iterations.
    let mut ppo = Ppo::new(4, 2, n, config());
    let mut env = PointMasses::new(n);
    let returns: Vec<f64> = (0..6).map(|_| iterate(&mut ppo, &mut env).0).collect();

    // Interrupted after 3, written to disk, and resumed in a fresh learner.
    let dir = scratch("resume");
    let path = dir.join("model_3.safetensors");
    {
        let mut ppo = Ppo::new(4, 2, n, config());
        let mut env = PointMasses::new(n);
        for _ in 0..3 {
            iterate(&mut ppo, &mut env);
        }
        // Episodes are as long as a rollout, so between iterations every
        // mass has just been reset: the task's state is its random stream.
        let state: Vec<String> = env.state.iter().map(|x| x.to_bits().to_string()).collect();
        let extra = BTreeMap::from([
            ("task_seed".to_string(), env.seed.to_string()),
            ("task_state".to_string(), state.join(",")),
        ]);
        ppo.save_checkpoint(&path, 3, &extra).unwrap();
    }
    let (mut resumed, info) = Ppo::load_checkpoint(&path, n).unwrap();
    assert_eq!(info.iteration, 3);
    let mut env = PointMasses::new(n);
    env.seed = info.extra["task_seed"].parse().unwrap();
    env.state = info.extra["task_state"]
        .split(',')
        .map(|b| f32::from_bits(b.parse().unwrap()))
        .collect();
    let resumed_returns: Vec<f64> = (0..3).map(|_| iterate(&mut resumed, &mut env).0).collect();
    assert_eq!(
        resumed_returns,
        returns[3..],
        "episode returns after resuming"
    );
    assert_eq!(resumed.ac.params, ppo.ac.params, "weights after resuming");
    assert_eq!(resumed.adam, ppo.adam, "optimiser after resuming");
    assert_eq!(resumed.learning_rate, ppo.learning_rate);
    assert_eq!(resumed.ac.normalizer, ppo.ac.normalizer);
    // Nothing but the checkpoint is left in the folder (no temporary file).
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["model_3.safetensors"]);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_policy_loads_with_rsl_rl_names_and_acts_as_saved() {
    let dir = scratch("policy");
    let path = dir.join("policy.safetensors");
    let mut ppo = Ppo::new(4, 2, 16, config());
    let mut env = PointMasses::new(16);
    iterate(&mut ppo, &mut env);
    ppo.save_checkpoint(&path, 1, &BTreeMap::new()).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&bytes[8..8 + header_len]).unwrap();
    for name in [
        "actor.0.weight",
        "actor.2.bias",
        "actor.4.weight",
        "critic.2.weight",
        "\"std\"",
    ] {
        assert!(header.contains(name), "{name} missing from {header}");
    }
    let (ac, info) = ActorCritic::load(&path).unwrap();
    assert_eq!(info.iteration, 1);
    let obs: Vec<f32> = (0..12).map(|i| i as f32 * 0.1 - 0.5).collect();
    let mut tape = Default::default();
    let saved = ppo.ac.act_inference(&obs, 3, &mut tape, 1);
    assert_eq!(ac.act_inference(&obs, 3, &mut tape, 1), saved);
    std::fs::remove_dir_all(dir).unwrap();
}

/// A rollout of fixed observations and privileged numbers for `n`
/// environments, then an update; returns the two.
fn one_rollout_and_update(
    ppo: &mut Ppo,
    n: usize,
    no: usize,
    extra: usize,
) -> (Vec<f32>, Vec<f32>) {
    let obs: Vec<f32> = (0..n * no).map(|i| (i as f32 * 0.37).sin()).collect();
    let privileged: Vec<f32> = (0..n * extra).map(|i| (i as f32 * 0.11).cos()).collect();
    for _ in 0..config().steps_per_env {
        ppo.act_asymmetric(&obs, &privileged);
        ppo.process_step(&vec![1.0; n], &vec![false; n], &vec![false; n]);
    }
    ppo.update_asymmetric(&obs, &privileged);
    (obs, privileged)
}

/// An asymmetric learner (its critic reads privileged numbers) comes back
/// from its checkpoint with the same shapes, weights and values.
#[test]
fn an_asymmetric_critic_survives_its_checkpoint() {
    let dir = scratch("asymmetric");
    let path = dir.join("asymmetric.safetensors");
    let (n, extra) = (16, 3);
    let mut ppo = Ppo::asymmetric(4, extra, 2, n, config());
    let (obs, privileged) = one_rollout_and_update(&mut ppo, n, 4, extra);
    ppo.save_checkpoint(&path, 1, &BTreeMap::new()).unwrap();
    let (mut resumed, _) = Ppo::load_checkpoint(&path, n).unwrap();
    assert_eq!(resumed.ac.critic_extra(), extra);
    assert_eq!(resumed.ac.critic.sizes[0], 4 + extra);
    assert_eq!(resumed.ac.params, ppo.ac.params);
    let (ac, _) = ActorCritic::load(&path).unwrap();
    assert_eq!(ac.critic_extra(), extra);
    // The same next step: equal actions from equal streams, equal values stored.
    let a = ppo.act_asymmetric(&obs, &privileged).to_vec();
    assert_eq!(resumed.act_asymmetric(&obs, &privileged), &a[..]);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_checkpoints_are_refused_with_the_file_and_entry_named() {
    let dir = scratch("bad");
    let missing = dir.join("nothing.safetensors");
    let err = Ppo::load_checkpoint(&missing, 4).err().unwrap();
    assert!(matches!(err, CheckpointError::Io { .. }));
    assert!(err.to_string().contains("nothing.safetensors"), "{err}");

    let garbage = dir.join("garbage.safetensors");
    std::fs::write(&garbage, b"this is not a checkpoint").unwrap();
    let err = Ppo::load_checkpoint(&garbage, 4).err().unwrap().to_string();
    assert!(
        err.contains("garbage.safetensors") && err.contains("safetensors"),
        "{err}"
    );

    // A real checkpoint of another shape: the config says 32-16, a tensor says otherwise.
    let good = dir.join("good.safetensors");
    Ppo::new(4, 2, 4, config())
        .save_checkpoint(&good, 0, &BTreeMap::new())
        .unwrap();
    let mut bytes = std::fs::read(&good).unwrap();
    // Rename one tensor in the header, keeping its length.
    let name = b"\"actor.2.bias\"";
    let at = bytes.windows(name.len()).position(|w| w == name).unwrap();
    bytes[at + 9..at + 13].copy_from_slice(b"bixs");
    std::fs::write(dir.join("tampered.safetensors"), &bytes).unwrap();
    let err = Ppo::load_checkpoint(&dir.join("tampered.safetensors"), 4)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("tampered.safetensors") && err.contains("actor.2.bias"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// A critic that reads only the observation's first numbers (then the
/// privileged ones) keeps that shape through its checkpoint.
#[test]
fn a_critic_on_part_of_the_observation_survives_its_checkpoint() {
    use gait_learner::CriticInputs;
    let dir = scratch("critic-prefix");
    let path = dir.join("prefix.safetensors");
    let (n, no, extra) = (8, 5, 3);
    let critic = CriticInputs { obs: 2, extra };
    let mut ppo = Ppo::with_critic(no, critic, 2, n, config());
    assert_eq!(ppo.ac.critic.sizes[0], 2 + extra);
    one_rollout_and_update(&mut ppo, n, no, extra);
    ppo.save_checkpoint(&path, 1, &BTreeMap::new()).unwrap();
    let (resumed, _) = Ppo::load_checkpoint(&path, n).unwrap();
    assert_eq!(resumed.ac.critic_inputs(), critic);
    assert_eq!(resumed.ac.params, ppo.ac.params);
    let (ac, _) = ActorCritic::load(&path).unwrap();
    assert_eq!((ac.critic_obs(), ac.critic_extra()), (2, extra));

    std::fs::remove_dir_all(dir).unwrap();
}
