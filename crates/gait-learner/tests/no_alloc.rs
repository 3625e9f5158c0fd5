//! Acting allocates nothing of gait's own: the rollout's per-step calls
//! (`act_asymmetric`, `process_step`) reuse their buffers once the first
//! rollout has sized them (the matrix products' packing buffers among
//! them). In a test binary of its own, so that no other test allocates
//! while the counter is read.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use gait_learner::nn::Precision;
use gait_learner::{Ppo, PpoConfig};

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
    // bf16 where AMX or AVX512-BF16 is (its 32 → 16 layer multiplies in
    // bf16, from packs kept per thread).
    let mut precisions = vec![Precision::F32];
    if gait_learner::bf16::available() {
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
        assert_eq!(
            during, 0,
            "8 rollout steps, {threads} threads, {precision:?}: {during} allocations"
        );
    }
}
