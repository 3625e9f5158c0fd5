//! An environment step allocates nothing of its own (alone in its test binary
//! so that no other test allocates while the counter is read). The one
//! allocation a run does see is rayon's: its queue of jobs injected from
//! outside a pool grows by a block every 63 jobs, about one allocation per
//! 16 steps here, freed again; the test bounds allocations below that.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use gait_env::{EnvConfig, LocomotionEnv};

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
fn an_environment_step_allocates_nothing() {
    let mut cfg = EnvConfig {
        num_envs: 256,
        threads: 2,
        ..EnvConfig::preset("seed").unwrap()
    };
    // Resets, pushes, noise and randomisation all on: every path of a step.
    cfg.randomization.pushes = true;
    cfg.randomization.push_interval_s = 0.04;
    cfg.randomization.friction.enabled = true;
    cfg.observation.noise = true;
    cfg.observation.privileged = true;
    cfg.observation.history_steps = 2;
    // The terms other robots need, the feet's forward kinematics among them.
    cfg.rewards.feet_air_time = 1.0;
    cfg.rewards.foot_slip = -0.1;
    cfg.rewards.penalised_contact = -1.0;
    cfg.rewards.joint_limit = -1.0;
    cfg.rewards.joint_acceleration = -1e-7;
    cfg.episode.length_s = 0.1;
    let mut env = LocomotionEnv::new(&gait_model::builtin::go2(), cfg).unwrap();
    let actions = vec![0.3f32; 256 * 12];
    env.step(&actions).unwrap();
    // The pools' threads finish starting up (and allocating) on their own time.
    std::thread::sleep(std::time::Duration::from_millis(100));
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut ended = 0;
    let steps = 200;
    for _ in 0..steps {
        env.step(&actions).unwrap();
        ended += env.episode_infos().len();
    }
    let allocated = ALLOCATIONS.load(Ordering::SeqCst) - before;
    assert!(ended > 0, "the run must include resets");
    // Four pool injections per step (three environment passes, one physics
    // step): 800 jobs, so at most ~13 queue blocks.
    assert!(
        allocated <= steps / 10,
        "{allocated} allocations in {steps} steps"
    );
}
