//! Acting allocates nothing of gait's own: the rollout's per-step calls
//! (`act_asymmetric`, `process_step`) reuse their buffers once the first
//! rollout has sized them. The one exception is the `gemm` crate, which
//! allocates a packing buffer and a flag vector of a few KB in some
//! matrix products (gemm 0.19, `gemm_basic_generic`): a rollout step may
//! allocate exactly what the actor's and the critic's forward passes on
//! their own allocate, nothing more. In a test binary of its own, so that
//! no other test allocates while the counter is read.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use gait_learner::nn::{Activation, Mlp, Precision, Tape};
use gait_learner::{Ppo, PpoConfig};

/// Allocations of `f` after one warm-up call.
fn allocations(mut f: impl FnMut()) -> usize {
    f();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    f();
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

struct CountingAllocator;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn a_rollout_step_allocates_nothing() {
    // Start rayon's pool and every one of its threads now: a thread still
    // starting up (allocating its own state) during a counted window would
    // be counted against the rollout.
    rayon::broadcast(|_| ());
    let (obs, actions, envs, extra) = (10, 3, 64, 4);
    // bf16 where AMX is (its 32 → 16 layer multiplies on tiles, from packs
    // kept per thread).
    let mut precisions = vec![Precision::F32];
    if gait_learner::bf16::amx_available() {
        precisions.push(Precision::Bf16);
    }
    for (threads, precision) in [1, 2]
        .into_iter()
        .flat_map(|t| precisions.iter().map(move |&p| (t, p)))
    {
        let cfg = PpoConfig {
            actor_hidden: vec![32, 16],
            critic_hidden: vec![32, 16],
            steps_per_env: 8,
            threads,
            precision,
            ..PpoConfig::preset("rsl").unwrap()
        };
        let mut ppo = Ppo::asymmetric(obs, extra, actions, envs, cfg);
        let o: Vec<f32> = (0..envs * obs).map(|k| (k as f32 * 0.37).sin()).collect();
        let p: Vec<f32> = (0..envs * extra).map(|k| (k as f32 * 0.11).cos()).collect();
        let (r, d, t) = (vec![0.5f32; envs], vec![false; envs], vec![false; envs]);
        // The first rollout and update size every buffer.
        for _ in 0..8 {
            ppo.act_asymmetric(&o, &p);
            ppo.process_step(&r, &d, &t);
        }
        ppo.update_asymmetric(&o, &p);
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for _ in 0..8 {
            ppo.act_asymmetric(&o, &p);
            ppo.process_step(&r, &d, &t);
        }
        let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
        // The same two networks' forward passes alone: gemm's share.
        let mut gemm_share = 0;
        for (sizes, input) in [
            (vec![obs, 32, 16, actions], obs),
            (vec![obs + extra, 32, 16, 1], obs + extra),
        ] {
            let mlp = Mlp::new(sizes, Activation::Elu);
            let params = vec![0.01f32; mlp.parameter_count()];
            let x = vec![0.3f32; envs * input];
            let mut tape = Tape::with_precision(precision);
            gemm_share += allocations(|| mlp.forward(&params, &x, envs, &mut tape, threads));
        }
        assert_eq!(
            during,
            8 * gemm_share,
            "8 rollout steps, {threads} threads, {precision:?}: {during} allocations, gemm's share {gemm_share} per step"
        );
    }
}
