//! Properties of the batch: thread count does not change the numbers, and
//! worlds do not disturb each other.

use gait_sim::{Batch, F32x8, F64x4, Real, Scalar};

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

fn results<T: Real>(batch: &Batch<T>) -> Vec<Vec<T::Scalar>> {
    (0..batch.worlds())
        .map(|w| [batch.mass_matrix(w), batch.bias(w), batch.qdd(w)].concat())
        .collect()
}

fn same_numbers_for_any_thread_count<T: Real>() {
    let go2 = gait_model::builtin::go2();
    let worlds = 1000; // not a multiple of the lane count
    let mut one = Batch::<T>::new(&go2, worlds, 1).unwrap();
    let mut two = Batch::<T>::new(&go2, worlds, 2).unwrap();
    fill(&mut one, go2.nq(), go2.nv());
    fill(&mut two, go2.nq(), go2.nv());
    one.forward_dynamics();
    two.forward_dynamics();
    let (a, b) = (results(&one), results(&two));
    assert_eq!(a, b, "1 and 2 threads must give identical numbers");
    // Worlds differ (the states differ), so the comparison is not vacuous.
    assert_ne!(a[0], a[1]);
}

#[test]
fn thread_count_does_not_change_the_numbers() {
    same_numbers_for_any_thread_count::<F32x8>();
    same_numbers_for_any_thread_count::<F64x4>();
}

#[test]
fn a_world_is_not_disturbed_by_its_neighbours() {
    let go2 = gait_model::builtin::go2();
    let mut batch = Batch::<F32x8>::new(&go2, 16, 1).unwrap();
    fill(&mut batch, go2.nq(), go2.nv());
    batch.forward_dynamics();
    let before = results(&batch)[3].clone();
    // Wreck the neighbours in the same pack and the next one.
    for w in [2, 4, 5, 9] {
        batch.set_v(w, &vec![f32::NAN; go2.nv()]);
    }
    batch.forward_dynamics();
    let after = results(&batch);
    assert_eq!(after[3], before);
    assert!(after[2].iter().any(|x| x.is_nan()));
}
