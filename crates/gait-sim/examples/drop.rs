//! Drops the Go2 from 0.42 m with PD holding the default pose; prints the base height.
use gait_sim::{Sim, SimConfig};

fn main() {
    let go2 = gait_model::builtin::go2();
    let stand: Vec<f64> = go2
        .joints()
        .map(|j| {
            if j.name.contains("hip") {
                0.0
            } else if j.name.contains("thigh") {
                if j.name.starts_with('F') {
                    0.8
                } else {
                    1.0
                }
            } else {
                -1.5
            }
        })
        .collect();
    let mut q = vec![0.0, 0.0, 0.42, 0.0, 0.0, 0.0, 1.0];
    q.extend(&stand);
    let mut sim = Sim::<f64>::new(&go2, SimConfig::default(), 1, 1).unwrap();
    sim.set_state(0, &q, &vec![0.0; 18]);
    sim.set_targets(0, &stand);
    for step in 0..100 {
        sim.step();
        if step % 5 == 0 {
            let q = sim.q(0);
            println!(
                "t {:.2} z {:.4} contacts {} quat {:.3?}",
                (step + 1) as f64 * 0.02,
                q[2],
                sim.contact_count(0),
                &q[3..7]
            );
        }
    }
}
