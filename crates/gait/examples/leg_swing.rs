//! How fast a Go2 leg answers a step in its PD target, with and without
//! Menagerie's joint damping and friction loss: the base welded in the air,
//! the front-left leg's target stepped from the default pose, 5 ms substeps
//! (the task's). Prints each joint's time to 63 % and 90 % of the step and
//! its peak speed, and the foot's rise, for each actuator (a diagnosis, not
//! a test).
//! `cargo run --release -p gait --example leg_swing -- [KP KD [THIGH_STEP CALF_STEP]]`
use gait_model::{Pose, RootJoint};
use gait_sim::collision::Terrain;
use gait_sim::{Sim, SimConfig};

/// The task's physics substep (s).
const SUBSTEP_S: f64 = 0.005;

fn main() -> anyhow::Result<()> {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|s| s.parse())
        .collect::<Result<_, _>>()?;
    let arg = |i: usize, default: f64| args.get(i).copied().unwrap_or(default);
    // The rough preset's gains; a step of one action (0.5 rad at its scale)
    // that folds the leg: the thigh forward, the calf in.
    let (kp, kd) = (arg(0, 35.0), arg(1, 0.5));
    let (thigh_step, calf_step) = (arg(2, -0.5), arg(3, -0.5));
    let mut model = gait_model::builtin::go2();
    model.root_joint = RootJoint::Fixed;
    let joint = |name: &str| {
        model
            .joint_index(name)
            .ok_or_else(|| anyhow::anyhow!("no joint {name}"))
    };
    let (thigh, calf) = (joint("FL_thigh_joint")?, joint("FL_calf_joint")?);
    let foot = model
        .frame_index("FL_foot")
        .ok_or_else(|| anyhow::anyhow!("no frame FL_foot"))?;
    let nj = model.joints().count();
    let default = gait_model::builtin::go2_default_pose(&model);
    let mut target = default.clone();
    target[thigh] += thigh_step;
    target[calf] += calf_step;
    let foot_at = |q: &[f64]| {
        let poses = model.body_poses(&Pose::IDENTITY, q);
        model.frame_pose(&poses, foot).translation
    };
    let foot0 = foot_at(&default);
    println!(
        "Kp {kp}, Kd {kd}; FL thigh {thigh_step:+} rad, calf {calf_step:+} rad from the default pose"
    );
    println!(
        "{:>8} {:>6} | {:>22} | {:>22} | foot rise (m) at 50 / 100 / 150 / 250 ms",
        "damping", "floss", "thigh t63 t90 ms, peak", "calf t63 t90 ms, peak"
    );
    for (damping, frictionloss) in [(0.0, 0.0), (2.0, 0.0), (0.0, 0.2), (2.0, 0.2)] {
        let config = SimConfig {
            dt: SUBSTEP_S,
            substeps: 1,
            kp,
            kd,
            damping: Some(damping),
            frictionloss: Some(frictionloss),
            armature: Some(0.01),
            // Nothing to touch: the leg swings in the air.
            terrain: Terrain::Plane { height: -10.0 },
            ..SimConfig::default()
        };
        let mut sim = Sim::<f64>::new(&model, config, 1, 1)?;
        sim.set_state(0, &default, &vec![0.0; nj]);
        sim.set_targets(0, &target);
        let mut trace = vec![(0.0, default.clone(), vec![0.0; nj])];
        for k in 1..=100 {
            sim.step();
            trace.push((k as f64 * SUBSTEP_S * 1e3, sim.q(0), sim.v(0)));
        }
        let answer = |j: usize| {
            let step = target[j] - default[j];
            let time_to = |fraction: f64| {
                trace
                    .iter()
                    .find(|(_, q, _)| (q[j] - default[j]) / step >= fraction)
                    .map_or(f64::NAN, |(t, _, _)| *t)
            };
            let peak = trace.iter().map(|(_, _, v)| v[j].abs()).fold(0.0, f64::max);
            format!(
                "{:5.0} {:5.0} {:6.1} rad/s",
                time_to(0.63),
                time_to(0.9),
                peak
            )
        };
        let rise: Vec<String> = [10, 20, 30, 50]
            .iter()
            .map(|&k| format!("{:+.3}", foot_at(&trace[k].1).z - foot0.z))
            .collect();
        println!(
            "{damping:8.1} {frictionloss:6.1} | {} | {} | {}",
            answer(thigh),
            answer(calf),
            rise.join(" / ")
        );
    }
    Ok(())
}
