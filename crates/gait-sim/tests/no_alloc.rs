//! A forward-dynamics call and a simulation step allocate nothing. In a test
//! binary of their own, taking turns, so that no other test allocates while
//! the counter is read.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use gait_sim::{Batch, F32x8, Real, Scalar};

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

/// The tests of this binary take turns: another test's allocations would
/// be counted otherwise.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Distinct states per world: joint angles and velocities offset by the world index.
fn fill<T: Real>(batch: &mut Batch<T>, nq: usize, nv: usize) {
    let of = <T::Scalar as Scalar>::of;
    for w in 0..batch.worlds() {
        let x = w as f64 * 0.01;
        let mut q = vec![0.1, -0.2, 0.35, 0.0, 0.0, (x * 0.5).sin(), (x * 0.5).cos()];
        q.extend((7..nq).map(|k| 0.3 * ((k as f64) + x).sin()));
        let v: Vec<_> = (0..nv)
            .map(|k| of(0.5 * ((k as f64) * 1.3 + x).cos()))
            .collect();
        batch.set_q(w, &q.into_iter().map(of).collect::<Vec<_>>());
        batch.set_v(w, &v);
        batch.set_tau(w, &vec![of(1.0); nv]);
    }
}

#[test]
fn forward_dynamics_allocates_nothing() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let go2 = gait_model::builtin::go2();
    for threads in [1, 2] {
        let mut batch = Batch::<F32x8>::new(&go2, 4096, threads).unwrap();
        fill(&mut batch, go2.nq(), go2.nv());
        batch.forward_dynamics(); // warm the pool
        std::thread::sleep(std::time::Duration::from_millis(100));
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for _ in 0..10 {
            batch.forward_dynamics();
        }
        let allocated = ALLOCATIONS.load(Ordering::SeqCst) - before;
        assert_eq!(
            allocated, 0,
            "{threads} threads: {allocated} allocations in 10 steps"
        );
    }
}

#[test]
fn a_simulation_step_allocates_nothing() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    use gait_sim::{Sim, SimConfig};
    let go2 = gait_model::builtin::go2();
    let stand = gait_model::builtin::go2_default_pose(&go2);
    for threads in [1, 2] {
        let mut sim = Sim::<F32x8>::new(&go2, SimConfig::default(), 256, threads).unwrap();
        let mut q: Vec<f32> = vec![0.0, 0.0, 0.42, 0.0, 0.0, 0.0, 1.0];
        q.extend(stand.iter().map(|&x| x as f32));
        let targets: Vec<f32> = (0..256)
            .flat_map(|_| stand.iter().map(|&x| x as f32))
            .collect();
        for w in 0..256 {
            sim.set_state(w, &q, &[0.0; 18]);
        }
        let (mut qs, mut vs, mut taus) = (
            vec![0.0; 256 * 19],
            vec![0.0; 256 * 18],
            vec![0.0; 256 * 12],
        );
        // The pool's threads finish starting up (and allocating) on their own time.
        sim.step();
        std::thread::sleep(std::time::Duration::from_millis(100));
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for _ in 0..20 {
            sim.set_all_targets(&targets);
            sim.step();
            sim.export_state(&mut qs, &mut vs, &mut taus);
        }
        let allocated = ALLOCATIONS.load(Ordering::SeqCst) - before;
        assert_eq!(
            allocated, 0,
            "{threads} threads: {allocated} allocations in 20 steps"
        );
    }
}
