//! A forward-dynamics step allocates nothing. Alone in its test binary, so
//! that no other test allocates while the counter is read.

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
    let go2 = gait_model::builtin::go2();
    for threads in [1, 2] {
        let mut batch = Batch::<F32x8>::new(&go2, 4096, threads).unwrap();
        fill(&mut batch, go2.nq(), go2.nv());
        batch.forward_dynamics(); // warm the pool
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
