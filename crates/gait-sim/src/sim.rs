//! Time stepping of N worlds on the ground: PD actuation, contacts and joint
//! limits as MuJoCo soft constraints, and semi-implicit Euler integration
//! with damping treated implicitly (MuJoCo's `implicitfast`).
//!
//! One policy step is `substeps` substeps of `dt / substeps`; in each, per
//! pack of worlds (the stages of MuJoCo's `mj_step`):
//!
//! 1. kinematics and dynamics: `M`, `nle` (see [`crate::dynamics`]);
//! 2. actuation: `τ = clamp(Kp (q* − q) − Kd q̇, ±effort)`, passive damping,
//!    external wrenches; `a₀ = M⁻¹ (τ + passive + external − nle)`;
//! 3. collision: contact candidates of every geom against the terrain;
//! 4. constraints: rows for contacts (pyramidal cone, 4 edges), joint limits
//!    and friction loss; the dual solved by PGS ([`crate::constraint`]);
//! 5. integration: `(M + h (damping + Kd)) q̈ = f + Jᵀλ`, `v += h q̈`,
//!    `q ← q ⊕ h v` (quaternion by the body-frame angular velocity).

use std::sync::Mutex;

use gait_model::{JointKind, Model, RootJoint};
use rayon::prelude::*;

use crate::collision::{self, Candidate, Geom, Terrain};
use crate::constraint::{pgs, Cone, Impedance, RowBound, SoftParams};
use crate::dynamics::{self, Workspace};
use crate::real::{Real, Scalar};
use crate::spatial::V3;
use crate::tree::{JointMotion, Tree};

/// Settings of the simulator. Defaults: SPEC §3 and MuJoCo's defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Policy step (s).
    pub dt: f64,
    /// Physics substeps per policy step.
    pub substeps: usize,
    /// PD gains (N·m/rad, N·m·s/rad) of every joint, unless `gains` is set.
    pub kp: f64,
    pub kd: f64,
    /// Per-joint (Kp, Kd) in model order, over `kp` and `kd`.
    pub gains: Option<Vec<[f64; 2]>>,
    /// Torque limit per joint in model order; `None`: the URDF's efforts.
    pub effort: Option<Vec<f64>>,
    /// Coulomb friction of contacts.
    pub friction: f64,
    /// Friction cone: pyramidal (MuJoCo's default) or elliptic.
    pub cone: Cone,
    /// MuJoCo's `impratio` (friction-to-normal impedance ratio).
    pub impratio: f64,
    pub contact: SoftParams,
    pub joint_limit: SoftParams,
    pub friction_loss: SoftParams,
    /// Joint armature, damping and friction loss for every joint;
    /// `None` keeps the model's.
    pub armature: Option<f64>,
    pub damping: Option<f64>,
    pub frictionloss: Option<f64>,
    /// Per joint in model order, the share of `damping` and `frictionloss`
    /// (and of a world's own, [`WorldParams`]) that the joint takes, for a
    /// robot whose joints differ (Menagerie's A1: its hips have half the
    /// damping of its thighs and knees); `None`: every joint all of it.
    pub passive_shares: Option<Vec<[f64; 2]>>,
    /// Gauss–Seidel sweeps per substep.
    pub solver_sweeps: usize,
    /// Contacts solved per pack of worlds at most; beyond it, the first found
    /// (in geom order) are kept and the rest counted by [`Sim::dropped_contacts`].
    pub max_contacts: usize,
    pub terrain: Terrain,
    pub gravity: [f64; 3],
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            dt: 0.02,
            substeps: 4,
            kp: 20.0,
            kd: 0.5,
            gains: None,
            effort: None,
            friction: 1.0,
            cone: Cone::Pyramidal,
            impratio: 1.0,
            contact: SoftParams::default(),
            joint_limit: SoftParams::default(),
            friction_loss: SoftParams::default(),
            armature: None,
            damping: None,
            frictionloss: None,
            passive_shares: None,
            solver_sweeps: 10,
            max_contacts: 48,
            terrain: Terrain::default(),
            gravity: [0.0, 0.0, -9.81],
        }
    }
}

impl SimConfig {
    pub fn timestep(&self) -> f64 {
        self.dt / self.substeps as f64
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("a simulation needs at least one world")]
    NoWorlds,
    #[error("substeps must be at least 1")]
    NoSubsteps,
    #[error("dt must be positive and finite, got {0}")]
    BadDt(f64),
    #[error("effort has {got} values, the robot has {joints} joints")]
    EffortLength { got: usize, joints: usize },
    #[error("gains has {got} values, the robot has {joints} joints")]
    GainsLength { got: usize, joints: usize },
    #[error("passive_shares has {got} values, the robot has {joints} joints")]
    PassiveSharesLength { got: usize, joints: usize },
    #[error("cannot start a pool of {threads} threads: {reason}")]
    ThreadPool { threads: usize, reason: String },
}

/// Physical parameters that may differ between worlds (domain randomisation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldParams {
    /// Coulomb friction of this world's contacts.
    pub friction: f64,
    /// Scales of every joint's PD gains (1: the configured ones).
    pub kp_scale: f64,
    pub kd_scale: f64,
    /// Scales the actuator torque and its limits (1: nominal motors).
    pub motor_strength: f64,
    /// Mass added to the base (kg), at the base's centre of mass.
    pub added_base_mass: f64,
    /// Shift of the base's centre of mass (m, base frame).
    pub base_com_offset: [f64; 3],
    /// Joint damping (N·m·s/rad), friction loss (N·m) and armature (kg·m²)
    /// of every joint of this world (damping and friction loss in each
    /// joint's share, [`SimConfig::passive_shares`]); `None` keeps the
    /// configured per-joint values. What differs most between simulators and robots: a policy
    /// trained on one actuator stands still on another.
    pub damping: Option<f64>,
    pub frictionloss: Option<f64>,
    pub armature: Option<f64>,
}

/// Everything that is the same for every world, in the simulator's scalar.
/// Per-lane parameters stored per pack: friction, motor strength.
const PARAMS: usize = 2;

struct Consts<S: Scalar> {
    tree: Tree<S>,
    geoms: Vec<Geom>,
    /// How far any geom reaches from the root ([`collision::reach_from_root`]).
    geom_reach: f64,
    slots: usize,
    h: f64,
    effort: Vec<f64>,
    /// The configured per-joint gains (the worlds' scaled ones are in their packs).
    kp: Vec<f64>,
    kd: Vec<f64>,
    /// The configured per-joint values (the worlds' own are in their packs).
    damping: Vec<f64>,
    frictionloss: Vec<f64>,
    armature: Vec<f64>,
    /// [`SimConfig::passive_shares`], for the worlds' own values.
    passive_shares: Vec<[f64; 2]>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// MuJoCo's `body_invweight0` (translation) and `dof_invweight0`.
    body_invweight: Vec<f64>,
    dof_invweight: Vec<f64>,
    cone: Cone,
    impratio: f64,
    contact: Impedance,
    limit: Impedance,
    floss: Impedance,
    sweeps: usize,
    max_contacts: usize,
    terrain: Terrain,
    base_dofs: usize,
    /// Warm-start slots: 4 per contact slot, 2 per joint (limits), 1 per joint (friction loss).
    warm_len: usize,
}

impl<S: Scalar> Consts<S> {
    /// Constraint rows a substep holds at most: 4 per solved contact, and
    /// per joint 2 limits and 1 friction loss.
    fn row_cap(&self) -> usize {
        self.max_contacts * 4 + 3 * self.effort.len()
    }
}

/// Scratch space of one thread.
struct Scratch<T: Real> {
    dynamics: Workspace<T>,
    m: Vec<T>,
    factor: Vec<T>,
    inv_d: Vec<T>,
    nle: Vec<T>,
    f_smooth: Vec<T>,
    a0: Vec<T>,
    qacc: Vec<T>,
    kv_eff: Vec<T>,
    jn: Vec<T>,
    jt: [Vec<T>; 2],
    chain: Vec<usize>,
    candidates: Vec<Candidate<T>>,
    active: Vec<(usize, usize)>,
    /// Contact slots active in some lane but beyond `max_contacts`.
    dropped: usize,
    /// World-frame axis and origin of every dof.
    dof_axis: Vec<V3<T>>,
    dof_origin: Vec<V3<T>>,
    dof_rotational: Vec<bool>,
    rows: Rows<T>,
}

/// The constraint rows of one pack.
struct Rows<T: Real> {
    n: usize,
    cap: usize,
    j: Vec<T>,
    /// Y = L⁻ᵀ Jᵀ and D⁻¹ Y per row, compressed to the row's root path.
    y: Vec<T>,
    z: Vec<T>,
    /// The deepest dof of each row's support: its root path's end.
    path_end: Vec<usize>,
    aref: Vec<T>,
    r: Vec<T>,
    bound: Vec<RowBound>,
    limit: Vec<T>,
    mask: Vec<T>,
    warm: Vec<usize>,
    /// The dofs where each row's Jacobian can be non-zero (`nv` slots per row).
    support: Vec<usize>,
    support_len: Vec<usize>,
    a: Vec<T>,
    b: Vec<T>,
    f: Vec<T>,
    /// The solver's residuals and inverse diagonal.
    pgs_work: Vec<T>,
}

impl<T: Real> Rows<T> {
    fn new(cap: usize, nv: usize) -> Self {
        Self {
            n: 0,
            cap,
            j: vec![T::zero(); cap * nv],
            y: vec![T::zero(); cap * nv],
            z: vec![T::zero(); cap * nv],
            path_end: vec![0; cap],
            aref: vec![T::zero(); cap],
            r: vec![T::zero(); cap],
            bound: vec![RowBound::NonNegative; cap],
            limit: vec![T::zero(); cap],
            mask: vec![T::zero(); cap],
            warm: vec![0; cap],
            support: vec![0; cap * nv],
            support_len: vec![0; cap],
            a: vec![T::zero(); cap * cap],
            b: vec![T::zero(); cap],
            f: vec![T::zero(); cap],
            pgs_work: vec![T::zero(); 2 * cap],
        }
    }
}

/// The state of one pack of `LANES` worlds.
#[derive(Clone)]
struct Pack<T: Real> {
    q: Vec<T>,
    v: Vec<T>,
    /// PD targets before substep `switch` of the step, and from it on: a
    /// new target takes effect part-way through a step (actuator latency).
    target: Vec<T>,
    next_target: Vec<T>,
    switch: T,
    torque: Vec<T>,
    /// Per body: force (3) and torque (3), world frame, at the body's centre of mass.
    external: Vec<T>,
    any_external: bool,
    /// Warm start of the constraint forces, by row identity.
    warm: Vec<T>,
    /// The entries of `warm` the last substep wrote, the first
    /// `warm_written` of them (every other entry is zero): clearing only
    /// those costs a row each, where clearing all of `warm` (four per
    /// contact slot, three per joint) was a seventh of a substep.
    warm_rows: Vec<usize>,
    warm_written: usize,
    /// Active contacts per lane in the last substep.
    contacts: T,
    /// Per body: 1 where it touched the ground during the last step.
    body_contact: Vec<T>,
    /// Friction and motor strength per lane.
    params: [T; PARAMS],
    /// Per joint and lane: the PD gains.
    kp: Vec<T>,
    kd: Vec<T>,
    /// Per joint and lane: damping, friction loss, and armature above the
    /// configured one (added to the mass matrix's diagonal).
    damping: Vec<T>,
    frictionloss: Vec<T>,
    armature_delta: Vec<T>,
    /// The base's mass properties per lane.
    base_inertia: crate::spatial::BodyInertia<T>,
    /// Contact slots left out by the `max_contacts` cap, summed over substeps.
    dropped: usize,
    /// On a height field, the ground under each world's robot, and a bound
    /// of it under each geom.
    ground: collision::GroundCache<T>,
    geom_tops: Vec<collision::GeomTop<T>>,
}

/// N worlds of one robot on the ground.
pub struct Sim<T: Real> {
    consts: Consts<T::Scalar>,
    /// The model's base mass properties (for per-world payloads).
    base_model: gait_model::Inertia,
    config: SimConfig,
    worlds: usize,
    packs: Vec<Pack<T>>,
    nonfinite: Vec<bool>,
    scratch: Vec<Mutex<Scratch<T>>>,
    pool: rayon::ThreadPool,
}

fn inverse_weights(model: &Model, tree: &Tree<f64>) -> (Vec<f64>, Vec<f64>) {
    // MuJoCo's set0: at the neutral pose, A = J M⁻¹ Jᵀ of each body's
    // centre-of-mass Jacobian (translation part, mean of the diagonal), and
    // (M⁻¹)_kk for each dof.
    let nv = tree.nv;
    let mut single = crate::batch::Single::new(tree.clone());
    let mut q = vec![0.0; tree.nq];
    if tree.floating {
        q[6] = 1.0;
    }
    single.forward_dynamics(&q, &vec![0.0; nv], &vec![0.0; nv]);
    let m = single.mass.clone();
    let solve = |rhs: &[f64]| -> Vec<f64> {
        let mut l = m.clone();
        let mut inv_d = vec![0.0; nv];
        dynamics::factor(tree, &mut l, &mut inv_d);
        let mut x = rhs.to_vec();
        dynamics::solve(tree, &l, &inv_d, &mut x);
        x
    };
    let poses = model.body_poses(&gait_model::Pose::IDENTITY, &vec![0.0; model.joint_count()]);
    let mut body_w = vec![0.0; tree.body_count()];
    for (b, weight) in body_w.iter_mut().enumerate() {
        if b == 0 && !tree.floating {
            continue; // welded to the world: static
        }
        let com = poses[b].transform_point(model.bodies[b].inertia.com);
        let mut sum = 0.0;
        for axis in 0..3 {
            // Row of the translational Jacobian along world axis `axis`.
            let mut row = vec![0.0; nv];
            for k in body_dofs(tree, b) {
                let (dir, origin, rotational) = dof_axis_f64(model, tree, &poses, k);
                row[k] = if rotational {
                    dir.cross(com - origin)[axis]
                } else {
                    dir[axis]
                };
            }
            let x = solve(&row);
            sum += row.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>();
        }
        *weight = sum / 3.0;
    }
    let dof_w = (0..nv)
        .map(|k| {
            let mut e = vec![0.0; nv];
            e[k] = 1.0;
            solve(&e)[k]
        })
        .collect();
    (body_w, dof_w)
}

fn dof_axis_f64(
    model: &Model,
    tree: &Tree<f64>,
    poses: &[gait_model::Pose],
    k: usize,
) -> (glam::DVec3, glam::DVec3, bool) {
    let base = if tree.floating { 6 } else { 0 };
    if k < base {
        let r = poses[0].rotation;
        return (r.col(k % 3), poses[0].translation, k >= 3);
    }
    let body = k - base + 1;
    let joint = model.bodies[body].joint.as_ref().expect("joint body");
    let dir = poses[body].rotation * joint.axis;
    (
        dir,
        poses[body].translation,
        joint.kind != JointKind::Prismatic,
    )
}

impl<T: Real> Sim<T> {
    pub fn new(
        model: &Model,
        config: SimConfig,
        worlds: usize,
        threads: usize,
    ) -> Result<Self, SimError> {
        if worlds == 0 {
            return Err(SimError::NoWorlds);
        }
        if config.substeps == 0 {
            return Err(SimError::NoSubsteps);
        }
        if !(config.dt > 0.0 && config.dt.is_finite()) {
            return Err(SimError::BadDt(config.dt));
        }
        let nj = model.joint_count();
        if let Some(shares) = config.passive_shares.as_ref().filter(|s| s.len() != nj) {
            return Err(SimError::PassiveSharesLength {
                got: shares.len(),
                joints: nj,
            });
        }
        let model = with_joint_overrides(model, &config);
        let consts = compile_consts::<T>(&model, &config)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| SimError::ThreadPool {
                threads,
                reason: e.to_string(),
            })?;
        let packs = worlds.div_ceil(T::LANES);
        let scratch = (0..pool.current_num_threads())
            .map(|_| Mutex::new(Scratch::new(&consts)))
            .collect();
        let pack = Pack::empty(&consts);
        let mut sim = Self {
            packs: (0..packs).map(|_| pack.clone()).collect(),
            nonfinite: vec![false; worlds],
            base_model: model.bodies[0].inertia,
            consts,
            config,
            worlds,
            scratch,
            pool,
        };
        if sim.consts.tree.floating {
            for p in &mut sim.packs {
                p.q[6] = T::from_f64(1.0);
            }
        }
        let nominal = sim.nominal_params();
        for w in 0..worlds {
            sim.set_world_params(w, &nominal);
        }
        Ok(sim)
    }

    pub fn worlds(&self) -> usize {
        self.worlds
    }
    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    pub fn nq(&self) -> usize {
        self.consts.tree.nq
    }
    pub fn nv(&self) -> usize {
        self.consts.tree.nv
    }
    pub fn joint_count(&self) -> usize {
        self.consts.effort.len()
    }
    pub fn body_count(&self) -> usize {
        self.consts.tree.body_count()
    }

    fn locate(world: usize) -> (usize, usize) {
        (world / T::LANES, world % T::LANES)
    }

    fn put(buf: &mut [T], lane: usize, values: &[T::Scalar]) {
        assert_eq!(values.len(), buf.len(), "expected {} values", buf.len());
        for (cell, &x) in buf.iter_mut().zip(values) {
            cell.set_lane(lane, x);
        }
    }

    fn get(buf: &[T], lane: usize) -> Vec<T::Scalar> {
        buf.iter().map(|x| x.lane(lane)).collect()
    }

    /// The parameters every world starts with (from the configuration).
    pub fn nominal_params(&self) -> WorldParams {
        WorldParams {
            friction: self.config.friction,
            kp_scale: 1.0,
            kd_scale: 1.0,
            motor_strength: 1.0,
            added_base_mass: 0.0,
            base_com_offset: [0.0; 3],
            damping: None,
            frictionloss: None,
            armature: None,
        }
    }

    /// Gives one world its own friction, gains, motors and base mass.
    pub fn set_world_params(&mut self, world: usize, p: &WorldParams) {
        let (pack, lane) = Self::locate(world);
        let pk = &mut self.packs[pack];
        for (cell, x) in pk.params.iter_mut().zip([p.friction, p.motor_strength]) {
            cell.set_lane(lane, T::Scalar::of(x));
        }
        let c = &self.consts;
        for j in 0..c.effort.len() {
            pk.kp[j].set_lane(lane, T::Scalar::of(c.kp[j] * p.kp_scale));
            pk.kd[j].set_lane(lane, T::Scalar::of(c.kd[j] * p.kd_scale));
            let [ds, fs] = c.passive_shares[j];
            let d = p.damping.map_or(c.damping[j], |d| d * ds);
            let f = p.frictionloss.map_or(c.frictionloss[j], |f| f * fs);
            let a = p.armature.map_or(0.0, |a| a - c.armature[j]);
            pk.damping[j].set_lane(lane, T::Scalar::of(d));
            pk.frictionloss[j].set_lane(lane, T::Scalar::of(f));
            pk.armature_delta[j].set_lane(lane, T::Scalar::of(a));
        }
        // The base's mass properties with the payload and the shifted centre
        // of mass, in the (m, m c, I about the origin) form of the dynamics.
        let base = &self.base_model;
        let m = base.mass + p.added_base_mass;
        let com = base.com + glam::DVec3::from_array(p.base_com_offset);
        let about_origin = gait_model::Inertia {
            mass: m,
            com,
            inertia_com: base.inertia_com,
        }
        .inertia_about_origin();
        let h = com * m;
        let b = &mut pk.base_inertia;
        b.m.set_lane(lane, T::Scalar::of(m));
        for k in 0..3 {
            b.h.0[k].set_lane(lane, T::Scalar::of(h[k]));
        }
        let i = about_origin;
        let sym = [
            i.x_axis.x, i.y_axis.y, i.z_axis.z, i.y_axis.x, i.z_axis.x, i.z_axis.y,
        ];
        for (k, x) in sym.into_iter().enumerate() {
            b.i.0[k].set_lane(lane, T::Scalar::of(x));
        }
    }

    /// Sets a world's state (gait's coordinates, see the crate docs).
    pub fn set_state(&mut self, world: usize, q: &[T::Scalar], v: &[T::Scalar]) {
        let (pack, lane) = Self::locate(world);
        Self::put(&mut self.packs[pack].q, lane, q);
        Self::put(&mut self.packs[pack].v, lane, v);
    }
    pub fn q(&self, world: usize) -> Vec<T::Scalar> {
        let (pack, lane) = Self::locate(world);
        Self::get(&self.packs[pack].q, lane)
    }
    pub fn v(&self, world: usize) -> Vec<T::Scalar> {
        let (pack, lane) = Self::locate(world);
        Self::get(&self.packs[pack].v, lane)
    }
    /// PD position targets of a world, one per joint in model order.
    pub fn set_targets(&mut self, world: usize, targets: &[T::Scalar]) {
        let (pack, lane) = Self::locate(world);
        let pk = &mut self.packs[pack];
        Self::put(&mut pk.target, lane, targets);
        Self::put(&mut pk.next_target, lane, targets);
        pk.switch.set_lane(lane, T::Scalar::ZERO);
    }

    /// PD targets of every world at once: `worlds × joints` values, world by
    /// world (the environment's batched action).
    pub fn set_all_targets(&mut self, targets: &[T::Scalar]) {
        let nj = self.joint_count();
        assert_eq!(
            targets.len(),
            self.worlds * nj,
            "expected worlds × joints targets"
        );
        for (w, t) in targets.chunks(nj.max(1)).enumerate() {
            let (pack, lane) = Self::locate(w);
            let pk = &mut self.packs[pack];
            for k in 0..nj {
                pk.target[k].set_lane(lane, t[k]);
                pk.next_target[k].set_lane(lane, t[k]);
            }
            pk.switch.set_lane(lane, T::Scalar::ZERO);
        }
    }

    /// PD targets that change part-way through the next step: world `w`
    /// holds `before` for its first `switch[w]` substeps and `after` from
    /// then on (`switch[w] ≥ substeps`: `before` all step). Actuator
    /// latency below one policy step, and its jitter.
    pub fn set_all_targets_switching(
        &mut self,
        before: &[T::Scalar],
        after: &[T::Scalar],
        switch: &[u32],
    ) {
        let nj = self.joint_count();
        assert!(
            before.len() == self.worlds * nj
                && after.len() == self.worlds * nj
                && switch.len() == self.worlds,
            "expected worlds × joints targets and one switch per world"
        );
        for w in 0..self.worlds {
            let (pack, lane) = Self::locate(w);
            let pk = &mut self.packs[pack];
            for k in 0..nj {
                pk.target[k].set_lane(lane, before[w * nj + k]);
                pk.next_target[k].set_lane(lane, after[w * nj + k]);
            }
            pk.switch.set_lane(lane, T::Scalar::of(switch[w] as f64));
        }
    }

    /// Every world's q, v and applied joint torques into flat buffers
    /// (`worlds × nq`, `worlds × nv`, `worlds × joints`), without allocating.
    pub fn export_state(&self, q: &mut [T::Scalar], v: &mut [T::Scalar], torque: &mut [T::Scalar]) {
        let (nq, nv, nj) = (self.nq(), self.nv(), self.joint_count());
        assert!(
            q.len() == self.worlds * nq
                && v.len() == self.worlds * nv
                && torque.len() == self.worlds * nj
        );
        for w in 0..self.worlds {
            let (pack, lane) = Self::locate(w);
            let pk = &self.packs[pack];
            for k in 0..nq {
                q[w * nq + k] = pk.q[k].lane(lane);
            }
            for k in 0..nv {
                v[w * nv + k] = pk.v[k].lane(lane);
            }
            for k in 0..nj {
                torque[w * nj + k] = pk.torque[k].lane(lane);
            }
        }
    }

    /// Whether each body of each world touched the ground during the last
    /// step (`worlds × bodies`).
    pub fn export_body_contacts(&self, out: &mut [bool]) {
        let nb = self.body_count();
        assert_eq!(out.len(), self.worlds * nb);
        for w in 0..self.worlds {
            let (pack, lane) = Self::locate(w);
            for b in 0..nb {
                out[w * nb + b] = self.packs[pack].body_contact[b].lane(lane).to_f64() > 0.0;
            }
        }
    }

    /// Bytes of state and scratch per world (the packs' buffers plus the
    /// per-thread scratch, divided by the worlds).
    pub fn memory_per_world(&self) -> usize {
        let t = std::mem::size_of::<T>();
        let pack = self.packs.first().map_or(0, |p| {
            (p.q.len()
                + p.v.len()
                + p.target.len()
                + p.next_target.len()
                + p.damping.len()
                + p.frictionloss.len()
                + p.armature_delta.len()
                + p.kp.len()
                + p.kd.len()
                + 1
                + p.torque.len()
                + p.external.len()
                + p.warm.len()
                + p.body_contact.len()
                + PARAMS
                + 11)
                * t
        });
        let rows = self.scratch.first().map_or(0, |s| {
            let s = s.lock().expect("scratch lock");
            s.rows.j.len() * 2 + s.rows.a.len() + s.m.len() * 2 + s.candidates.len() * 5
        });
        (pack * self.packs.len() + rows * t * self.scratch.len()) / self.worlds
    }

    /// The joint torques applied in the last substep.
    pub fn torques(&self, world: usize) -> Vec<T::Scalar> {
        let (pack, lane) = Self::locate(world);
        Self::get(&self.packs[pack].torque, lane)
    }

    /// Contact slots (summed over packs and substeps since the start) that
    /// were active but not solved because a pack had more than
    /// `max_contacts`: zero unless the cap is too small.
    pub fn dropped_contacts(&self) -> usize {
        self.packs.iter().map(|p| p.dropped).sum()
    }

    /// Number of active contacts of a world in the last substep.
    pub fn contact_count(&self, world: usize) -> usize {
        let (pack, lane) = Self::locate(world);
        self.packs[pack].contacts.lane(lane).to_f64() as usize
    }

    /// A force and torque (world frame, at the centre of mass of `body`) held
    /// on a world until [`Sim::clear_external`]: a push.
    pub fn set_external_wrench(
        &mut self,
        world: usize,
        body: usize,
        force: [f64; 3],
        torque: [f64; 3],
    ) {
        let (pack, lane) = Self::locate(world);
        let pk = &mut self.packs[pack];
        for (k, x) in force.into_iter().chain(torque).enumerate() {
            pk.external[body * 6 + k].set_lane(lane, T::Scalar::of(x));
        }
        pk.any_external = true;
    }
    pub fn clear_external(&mut self) {
        for p in &mut self.packs {
            p.external.iter_mut().for_each(|x| *x = T::zero());
            p.any_external = false;
        }
    }
    /// Adds `dv` to a world's velocity (an impulse).
    pub fn add_velocity(&mut self, world: usize, dv: &[f64]) {
        let (pack, lane) = Self::locate(world);
        for (cell, &x) in self.packs[pack].v.iter_mut().zip(dv) {
            let old = cell.lane(lane).to_f64();
            cell.set_lane(lane, T::Scalar::of(old + x));
        }
    }
    /// Puts the given worlds in the given state, clears their solver warm
    /// start, torques, contacts and non-finite flags.
    pub fn reset(&mut self, worlds: &[usize], q: &[T::Scalar], v: &[T::Scalar]) {
        for &w in worlds {
            self.set_state(w, q, v);
            let (pack, lane) = Self::locate(w);
            let pk = &mut self.packs[pack];
            for cell in pk
                .warm
                .iter_mut()
                .chain(pk.torque.iter_mut())
                .chain(pk.body_contact.iter_mut())
            {
                cell.set_lane(lane, T::Scalar::ZERO);
            }
            self.nonfinite[w] = false;
        }
    }
    /// Worlds whose state stopped being finite (their neighbours are
    /// unaffected); the caller resets them.
    pub fn nonfinite_worlds(&self) -> Vec<usize> {
        (0..self.worlds).filter(|&w| self.nonfinite[w]).collect()
    }
    pub fn is_nonfinite(&self, world: usize) -> bool {
        self.nonfinite[world]
    }

    /// Advances every world by one policy step (`substeps` substeps).
    /// Parallel over packs; allocates nothing.
    pub fn step(&mut self) {
        let c = &self.consts;
        let scratch = &self.scratch;
        let substeps = self.config.substeps;
        let work = |pack: &mut Pack<T>| {
            let thread = rayon::current_thread_index().unwrap_or(0);
            let mut s = scratch[thread].lock().expect("scratch lock");
            pack.body_contact.iter_mut().for_each(|x| *x = T::zero());
            for i in 0..substeps {
                substep(c, &mut s, pack, i, &mut NoClock);
            }
        };
        if self.pool.current_num_threads() == 1 || self.packs.len() <= 2 {
            self.packs.iter_mut().for_each(work);
        } else {
            let packs = &mut self.packs;
            self.pool
                .install(|| packs.par_iter_mut().with_min_len(2).for_each(work));
        }
        self.flag_nonfinite();
    }

    /// [`Sim::step`] on the calling thread alone, timing each stage of the
    /// substep ([`STAGES`]): seconds per stage, summed over every pack and
    /// substep. The same arithmetic as `step` (the results are identical);
    /// for `gait bench sim`, which reports where a substep's time goes.
    pub fn step_timed(&mut self) -> [f64; STAGES.len()] {
        let mut clock = Laps::default();
        let substeps = self.config.substeps;
        let mut s = self.scratch[0].lock().expect("scratch lock");
        for pack in self.packs.iter_mut() {
            pack.body_contact.iter_mut().for_each(|x| *x = T::zero());
            for i in 0..substeps {
                clock.start();
                substep(&self.consts, &mut s, pack, i, &mut clock);
            }
        }
        drop(s);
        self.flag_nonfinite();
        clock.seconds
    }

    /// Flags worlds whose state is no longer finite.
    fn flag_nonfinite(&mut self) {
        for w in 0..self.worlds {
            let (pack, lane) = Self::locate(w);
            let pk = &self.packs[pack];
            let bad =
                pk.q.iter()
                    .chain(&pk.v)
                    .any(|x| !x.lane(lane).to_f64().is_finite());
            self.nonfinite[w] |= bad;
        }
    }
}

/// The model with the config's joint armature, damping and friction loss
/// (where set, the latter two in each joint's share) in place of its own.
fn with_joint_overrides(model: &Model, config: &SimConfig) -> Model {
    let mut model = model.clone();
    let joints = model.bodies.iter_mut().filter_map(|b| b.joint.as_mut());
    for (k, j) in joints.enumerate() {
        let [ds, fs] = config.passive_shares.as_ref().map_or([1.0; 2], |s| s[k]);
        if let Some(a) = config.armature {
            j.dynamics.armature = a;
        }
        if let Some(d) = config.damping {
            j.dynamics.damping = d * ds;
        }
        if let Some(f) = config.frictionloss {
            j.dynamics.friction = f * fs;
        }
    }
    model
}

/// A joint's limit, or `open` for a continuous joint (which has none).
fn limit_or(j: &gait_model::Joint, limit: f64, open: f64) -> f64 {
    if j.kind == JointKind::Continuous {
        open
    } else {
        limit
    }
}

/// What every world shares: the tree, geoms, per-joint limits and
/// dynamics, impedances and solver settings.
fn compile_consts<T: Real>(
    model: &Model,
    config: &SimConfig,
) -> Result<Consts<T::Scalar>, SimError> {
    let nj = model.joint_count();
    let effort: Vec<f64> = match &config.effort {
        Some(e) if e.len() != nj => {
            return Err(SimError::EffortLength {
                got: e.len(),
                joints: nj,
            })
        }
        Some(e) => e.clone(),
        None => model.joints().map(|j| j.limits.effort).collect(),
    };
    let (kp, kd): (Vec<f64>, Vec<f64>) = match &config.gains {
        Some(g) if g.len() != nj => {
            return Err(SimError::GainsLength {
                got: g.len(),
                joints: nj,
            })
        }
        Some(g) => g.iter().map(|&[p, d]| (p, d)).unzip(),
        None => (vec![config.kp; nj], vec![config.kd; nj]),
    };
    let mut tree = Tree::<T::Scalar>::new(model);
    // The configured gravity (it was ignored: the tree's default held).
    tree.gravity = config.gravity.map(T::Scalar::of);
    let tree64 = Tree::<f64>::new(model);
    let (body_invweight, dof_invweight) = inverse_weights(model, &tree64);
    let (geoms, slots) = collision::compile_geoms(model);
    let h = config.timestep();
    let base_dofs = if model.root_joint == RootJoint::Floating {
        6
    } else {
        0
    };
    let joints: Vec<_> = model.joints().cloned().collect();
    let consts = Consts {
        geom_reach: collision::reach_from_root(model, &geoms),
        geoms,
        slots,
        h,
        effort,
        kp,
        kd,
        damping: joints.iter().map(|j| j.dynamics.damping).collect(),
        frictionloss: joints.iter().map(|j| j.dynamics.friction).collect(),
        armature: joints.iter().map(|j| j.dynamics.armature).collect(),
        passive_shares: config
            .passive_shares
            .clone()
            .unwrap_or_else(|| vec![[1.0; 2]; nj]),
        lower: joints
            .iter()
            .map(|j| limit_or(j, j.limits.lower, f64::NEG_INFINITY))
            .collect(),
        upper: joints
            .iter()
            .map(|j| limit_or(j, j.limits.upper, f64::INFINITY))
            .collect(),
        body_invweight,
        dof_invweight,
        cone: config.cone,
        impratio: config.impratio.max(1e-15),
        contact: Impedance::new(&config.contact, h),
        limit: Impedance::new(&config.joint_limit, h),
        floss: Impedance::new(&config.friction_loss, h),
        sweeps: config.solver_sweeps,
        max_contacts: config.max_contacts,
        terrain: config.terrain.clone(),
        base_dofs,
        warm_len: slots * 4 + 3 * nj,
        tree,
    };
    Ok(consts)
}

impl<T: Real> Scratch<T> {
    /// One thread's scratch for packs of this model.
    fn new(consts: &Consts<T::Scalar>) -> Self {
        let (nv, slots) = (consts.tree.nv, consts.slots);
        let row_cap = consts.row_cap();
        Scratch {
            dynamics: Workspace::for_tree(&consts.tree),
            m: vec![T::zero(); nv * nv],
            factor: vec![T::zero(); nv * nv],
            inv_d: vec![T::zero(); nv],
            nle: vec![T::zero(); nv],
            f_smooth: vec![T::zero(); nv],
            a0: vec![T::zero(); nv],
            qacc: vec![T::zero(); nv],
            kv_eff: vec![T::zero(); nv],
            jn: vec![T::zero(); nv],
            chain: vec![0; nv],
            jt: [vec![T::zero(); nv], vec![T::zero(); nv]],
            candidates: vec![Candidate::default(); slots],
            active: Vec::with_capacity(slots),
            dropped: 0,
            dof_axis: vec![V3::zero(); nv],
            dof_origin: vec![V3::zero(); nv],
            dof_rotational: vec![false; nv],
            rows: Rows::new(row_cap, nv),
        }
    }
}

impl<T: Real> Pack<T> {
    /// A pack of worlds at rest at the origin, before any parameters.
    fn empty(consts: &Consts<T::Scalar>) -> Self {
        let (nq, nv, nb, nj) = (
            consts.tree.nq,
            consts.tree.nv,
            consts.tree.body_count(),
            consts.effort.len(),
        );
        Pack {
            q: vec![T::zero(); nq],
            v: vec![T::zero(); nv],
            target: vec![T::zero(); nj],
            next_target: vec![T::zero(); nj],
            switch: T::zero(),
            torque: vec![T::zero(); nj],
            external: vec![T::zero(); nb * 6],
            any_external: false,
            warm: vec![T::zero(); consts.warm_len],
            warm_rows: vec![0; consts.row_cap()],
            warm_written: 0,
            contacts: T::zero(),
            body_contact: vec![T::zero(); nb],
            params: [T::zero(); PARAMS],
            kp: vec![T::zero(); nj],
            kd: vec![T::zero(); nj],
            damping: vec![T::zero(); nj],
            frictionloss: vec![T::zero(); nj],
            armature_delta: vec![T::zero(); nj],
            base_inertia: dynamics::body_inertia(&consts.tree, 0),
            dropped: 0,
            ground: Default::default(),
            geom_tops: vec![Default::default(); consts.geoms.len()],
        }
    }
}

/// One substep of one pack, in MuJoCo's order (`mj_step`): what depends on
/// position, then on velocity, the actuators' and passive forces, collision,
/// the constraint rows and their solve, then the semi-implicit integration.
/// The stages of a substep, in order, as [`Sim::step_timed`] reports them.
pub const STAGES: [&str; 8] = [
    "kinematics and mass matrix",
    "bias forces",
    "actuation and passive forces",
    "unconstrained acceleration",
    "collision",
    "constraint rows",
    "constraint solve",
    "integration",
];

/// What a substep tells about its stages' ends: nothing in `step`.
trait StageClock {
    /// Stage `k` of [`STAGES`] has just ended.
    fn lap(&mut self, k: usize);
}

struct NoClock;

impl StageClock for NoClock {
    #[inline(always)]
    fn lap(&mut self, _: usize) {}
}

/// Seconds per stage, accumulated.
#[derive(Default)]
struct Laps {
    last: Option<std::time::Instant>,
    seconds: [f64; STAGES.len()],
}

impl Laps {
    fn start(&mut self) {
        self.last = Some(std::time::Instant::now());
    }
}

impl StageClock for Laps {
    fn lap(&mut self, k: usize) {
        let now = std::time::Instant::now();
        if let Some(last) = self.last {
            self.seconds[k] += (now - last).as_secs_f64();
        }
        self.last = Some(now);
    }
}

fn substep<T: Real>(
    c: &Consts<T::Scalar>,
    s: &mut Scratch<T>,
    pack: &mut Pack<T>,
    index: usize,
    clock: &mut impl StageClock,
) {
    let Pack {
        q,
        v,
        target,
        next_target,
        switch,
        torque,
        external,
        any_external,
        warm,
        warm_rows,
        warm_written,
        contacts,
        body_contact,
        params,
        kp,
        kd,
        damping,
        frictionloss,
        armature_delta,
        base_inertia,
        dropped,
        ground,
        geom_tops,
    } = pack;
    // Lanes whose new target has taken effect by this substep.
    let switched = (*switch - T::from_f64(index as f64 + 0.5)).negative_mask();
    let [mu, strength] = *params;
    s.dynamics.base_inertia = *base_inertia;
    let actuators = Actuators {
        target,
        next_target,
        switched,
        kp,
        kd,
        strength,
        damping,
    };

    fwd_position(c, s, q, armature_delta);
    clock.lap(0);
    fwd_velocity(c, s, v);
    clock.lap(1);
    fwd_actuation(c, s, q, v, &actuators, torque);
    if *any_external {
        apply_external_wrenches(c, s, external);
    }
    clock.lap(2);
    smooth_acceleration(c, s);
    clock.lap(3);
    find_contacts(c, s, ground, geom_tops);
    clock.lap(4);
    s.rows.n = 0;
    *contacts = contact_rows(c, s, v, mu, body_contact);
    joint_rows(c, s, q, v, frictionloss);
    clock.lap(5);
    solve_constraints(c, s, v, (warm, warm_rows, warm_written));
    clock.lap(6);
    integrate(c, s, q, v, damping);
    *dropped += s.dropped;
    clock.lap(7);
}

/// What the actuation stage reads of a pack: the PD targets before and after
/// this step's switch, the lanes past it, the gains and the joint damping.
struct Actuators<'a, T> {
    target: &'a [T],
    next_target: &'a [T],
    switched: T,
    kp: &'a [T],
    kd: &'a [T],
    strength: T,
    damping: &'a [T],
}

/// Kinematics, the mass matrix (with the per-lane armature) and every dof's
/// world-frame axis and origin, for the Jacobians.
fn fwd_position<T: Real>(c: &Consts<T::Scalar>, s: &mut Scratch<T>, q: &[T], armature_delta: &[T]) {
    let tree = &c.tree;
    let (nv, nb, base) = (tree.nv, tree.body_count(), c.base_dofs);
    dynamics::joint_transforms(tree, q, &mut s.dynamics);
    dynamics::world_poses(tree, &mut s.dynamics);
    dynamics::mass_matrix(tree, &mut s.dynamics, &mut s.m);
    for (j, &da) in armature_delta.iter().enumerate() {
        let k = base + j;
        s.m[k * nv + k] += da;
    }
    for b in 0..nb {
        let w = s.dynamics.world[b];
        if b == 0 {
            for k in 0..base {
                s.dof_axis[k] = V3([w.rot.0[0][k % 3], w.rot.0[1][k % 3], w.rot.0[2][k % 3]]);
                s.dof_origin[k] = w.pos;
                s.dof_rotational[k] = k >= 3;
            }
            continue;
        }
        let k = tree.dof[b];
        s.dof_axis[k] = w.rot.mul_vec(V3(tree.axis[b].map(T::splat)));
        s.dof_origin[k] = w.pos;
        s.dof_rotational[k] = tree.motion[b] != JointMotion::Prismatic;
    }
}

/// The bias forces (Coriolis, centrifugal, gravity) by recursive Newton–Euler.
fn fwd_velocity<T: Real>(c: &Consts<T::Scalar>, s: &mut Scratch<T>, v: &[T]) {
    dynamics::bias_forces(&c.tree, v, &mut s.dynamics, &mut s.nle);
}

/// The smooth force: clipped PD torques, joint damping, minus the bias
/// forces; and each actuator's velocity gain for the implicit integration.
fn fwd_actuation<T: Real>(
    c: &Consts<T::Scalar>,
    s: &mut Scratch<T>,
    q: &[T],
    v: &[T],
    a: &Actuators<'_, T>,
    torque: &mut [T],
) {
    let tree = &c.tree;
    let base = c.base_dofs;
    for j in 0..c.effort.len() {
        let k = base + j;
        let qj = q[tree.q_index[j + 1]];
        // Motor strength scales the torque and its limit alike.
        let goal = T::select(a.switched, a.next_target[j], a.target[j]);
        let raw = a.strength * (a.kp[j] * (goal - qj) - a.kd[j] * v[k]);
        let e = T::from_f64(c.effort[j]) * a.strength;
        let tau = raw.max(-e).min(e);
        torque[j] = tau;
        // The damping of a saturated actuator is not treated implicitly
        // (MuJoCo 4's implicitfast skips clamped actuators).
        let unsaturated = (raw.abs() - e).negative_mask();
        s.kv_eff[k] = a.strength * a.kd[j] * unsaturated;
        s.f_smooth[k] = tau - a.damping[j] * v[k] - s.nle[k];
    }
    for k in 0..base {
        s.f_smooth[k] = -s.nle[k];
    }
}

/// Adds external wrenches (force and torque at each body's centre of mass,
/// world frame) to the smooth force.
fn apply_external_wrenches<T: Real>(c: &Consts<T::Scalar>, s: &mut Scratch<T>, ext: &[T]) {
    let tree = &c.tree;
    let nb = tree.body_count();
    for b in 0..nb {
        let e = &ext[b * 6..b * 6 + 6];
        let force = V3([e[0], e[1], e[2]]);
        let tq = V3([e[3], e[4], e[5]]);
        let w = s.dynamics.world[b];
        let com_local = tree.first_moment[b].map(T::splat);
        let inv_m = if tree.mass[b].to_f64() > 0.0 {
            1.0 / tree.mass[b].to_f64()
        } else {
            0.0
        };
        let com = w.rot.mul_vec(V3(com_local).scale(T::from_f64(inv_m))) + w.pos;
        for k in body_dofs(tree, b) {
            let col = point_column_ref(&s.dof_axis, &s.dof_origin, &s.dof_rotational, k, com);
            let mut g = col.dot(force);
            if s.dof_rotational[k] {
                g += s.dof_axis[k].dot(tq);
            }
            s.f_smooth[k] += g;
        }
    }
}

/// The unconstrained acceleration a₀ = M⁻¹ f_smooth, and M's factor, which
/// the constraint stage reuses.
fn smooth_acceleration<T: Real>(c: &Consts<T::Scalar>, s: &mut Scratch<T>) {
    let tree = &c.tree;
    dynamics::copy_pattern(tree, &s.m, &mut s.factor);
    dynamics::factor(tree, &mut s.factor, &mut s.inv_d);
    s.a0.copy_from_slice(&s.f_smooth);
    dynamics::solve(tree, &s.factor, &s.inv_d, &mut s.a0);
}

/// Every geom's contact candidates against the ground, and the slots active
/// in some lane (up to `max_contacts`; the rest are counted as dropped).
fn find_contacts<T: Real>(
    c: &Consts<T::Scalar>,
    s: &mut Scratch<T>,
    ground: &mut collision::GroundCache<T>,
    geom_tops: &mut [collision::GeomTop<T>],
) {
    // On a height field, bounds of the ground under each whole robot
    // first (kept while it stays near where they were found): most geoms
    // are above them, and then clear with one comparison; and where it is
    // level or planar, so is it under every geom.
    let none;
    let robot = match &c.terrain {
        Terrain::HeightField(field) => ground.bounds(field, &s.dynamics.world[0], c.geom_reach),
        Terrain::Plane { .. } => {
            none = collision::RobotBounds::none();
            &none
        }
    };
    for (g, kept) in c.geoms.iter().zip(geom_tops.iter_mut()) {
        let body = &s.dynamics.world[g.body];
        let n = collision::slots_of(&g.shape);
        let out = &mut s.candidates[g.first_slot..g.first_slot + n];
        match &c.terrain {
            Terrain::HeightField(field) => {
                let lanes = collision::lanes_near_field(g, body, field, robot, Some(kept));
                if lanes.near == 0 {
                    out.iter_mut().for_each(|slot| slot.active = T::zero());
                    continue;
                }
                let pose = collision::geom_pose(g, body);
                collision::field_candidates(g, &pose, field, &lanes, robot, out);
            }
            Terrain::Plane { .. } => {
                if collision::clear_of_ground(g, body, &c.terrain) {
                    out.iter_mut().for_each(|slot| slot.active = T::zero());
                    continue;
                }
                let pose = collision::geom_pose(g, body);
                collision::candidates(g, &pose, &c.terrain, out);
            }
        }
    }
    s.active.clear();
    s.dropped = 0;
    for g in &c.geoms {
        for slot in g.first_slot..g.first_slot + collision::slots_of(&g.shape) {
            if s.candidates[slot].active.any_positive() {
                if s.active.len() < c.max_contacts {
                    s.active.push((slot, g.body));
                } else {
                    s.dropped += 1;
                }
            }
        }
    }
}

/// The contact rows (normal and friction, by the cone) of every active
/// slot; marks the bodies in contact. Returns the active contacts per lane.
fn contact_rows<T: Real>(
    c: &Consts<T::Scalar>,
    s: &mut Scratch<T>,
    v: &[T],
    mu: T,
    body_contact: &mut [T],
) -> T {
    let tree = &c.tree;
    let nv = tree.nv;
    let zero = T::zero();
    let one = T::from_f64(1.0);
    let mut contact_count = zero;
    let rows = &mut s.rows;
    let plane_frame = [
        V3::<T>::splat_from([0.0, 0.0, 1.0]),
        V3::<T>::splat_from([0.0, 1.0, 0.0]),
        V3::<T>::splat_from([-1.0, 0.0, 0.0]),
    ];
    let on_field = matches!(c.terrain, Terrain::HeightField(_));
    let kb = |imp: &Impedance| (T::from_f64(imp.k), T::from_f64(imp.b));
    for &(slot, body) in s.active.iter() {
        if rows.n + 4 > rows.cap {
            break;
        }
        let cand = s.candidates[slot];
        let [normal, t1, t2] = if on_field {
            contact_frame(cand.normal)
        } else {
            plane_frame
        };
        let tangents = [t1, t2];
        contact_count += cand.active;
        body_contact[body] = body_contact[body].max(cand.active);
        let mut chain_len = 0;
        for k in body_dofs(tree, body) {
            s.chain[chain_len] = k;
            chain_len += 1;
        }
        let chain = &s.chain[..chain_len];
        // Jacobian rows along the normal and the two tangents.
        let (jn, jt) = (&mut s.jn, &mut s.jt);
        jn.iter_mut().for_each(|x| *x = zero);
        jt.iter_mut().flatten().for_each(|x| *x = zero);
        for &k in chain {
            let col = point_column_ref(&s.dof_axis, &s.dof_origin, &s.dof_rotational, k, cand.pos);
            jn[k] = col.dot(normal);
            jt[0][k] = col.dot(tangents[0]);
            jt[1][k] = col.dot(tangents[1]);
        }
        let d = c.contact.impedance(cand.dist);
        let (k_imp, b_imp) = kb(&c.contact);
        let spring = k_imp * d * cand.dist;
        let row_of = RowSpec {
            nv,
            v,
            support: chain,
            b_imp,
            mask: cand.active,
        };
        match c.cone {
            Cone::Pyramidal => {
                // R of the first edge, then every edge 2 μ² of it (MuJoCo's pyramid).
                let tran = T::from_f64(c.body_invweight[body]) * (one + mu * mu);
                let r_first = ((one - d) / d * tran).max(T::from_f64(1e-15));
                let r_edge = T::from_f64(2.0 / c.impratio) * mu * mu * r_first;
                for (t, jt_dir) in jt.iter().enumerate() {
                    for (e, sign) in [1.0, -1.0].into_iter().enumerate() {
                        let sm = T::from_f64(sign) * mu;
                        let build = |k: usize| jn[k] + sm * jt_dir[k];
                        row_of.push(
                            rows,
                            build,
                            spring,
                            r_edge,
                            RowBound::NonNegative,
                            zero,
                            slot * 4 + t * 2 + e,
                        );
                    }
                }
            }
            Cone::Elliptic => {
                // Normal and friction rows; friction R = R_n / impratio; no spring on friction.
                let tran = c.body_invweight[body];
                let r_n = ((one - d) / d * T::from_f64(tran)).max(T::from_f64(1e-15));
                let r_t = r_n * T::from_f64(1.0 / c.impratio);
                row_of.push(
                    rows,
                    |k| jn[k],
                    spring,
                    r_n,
                    RowBound::EllipticNormal,
                    mu,
                    slot * 4,
                );
                for (t, jt_dir) in jt.iter().enumerate() {
                    row_of.push(
                        rows,
                        |k| jt_dir[k],
                        zero,
                        r_t,
                        RowBound::EllipticFriction,
                        zero,
                        slot * 4 + 1 + t,
                    );
                }
            }
        }
    }
    contact_count
}

/// A contact's frame from its normal, as MuJoCo's `mju_makeFrame`: the
/// first tangent is world y made orthogonal to the normal (world z where
/// the normal is near y), the second normal × first. For +z it gives the
/// plane's frame, (0, 1, 0) and (−1, 0, 0).
fn contact_frame<T: Real>(normal: V3<T>) -> [V3<T>; 3] {
    let ny = normal.0[1];
    // Lanes where |n_y| ≥ 0.5 take world z.
    let near_y = (ny.abs() - T::from_f64(0.5)).negative_mask();
    let one = T::from_f64(1.0);
    let helper = V3([T::zero(), near_y, one - near_y]);
    let t = helper - normal.scale(helper.dot(normal));
    let t1 = t.scale(one / t.dot(t).sqrt());
    [normal, t1, normal.cross(t1)]
}

/// Joint-limit rows (where a limit is violated in some lane) and friction-loss
/// rows (where some lane has friction loss).
fn joint_rows<T: Real>(
    c: &Consts<T::Scalar>,
    s: &mut Scratch<T>,
    q: &[T],
    v: &[T],
    frictionloss: &[T],
) {
    let tree = &c.tree;
    let (nv, base) = (tree.nv, c.base_dofs);
    let zero = T::zero();
    let one = T::from_f64(1.0);
    let rows = &mut s.rows;
    let kb = |imp: &Impedance| (T::from_f64(imp.k), T::from_f64(imp.b));
    let slots4 = c.slots * 4;
    let nj = c.effort.len();
    for j in 0..nj {
        let k = base + j;
        let qj = q[tree.q_index[j + 1]];
        for (side, limit) in [(0usize, c.lower[j]), (1, c.upper[j])] {
            if !limit.is_finite() {
                continue;
            }
            // dist = q − lower or upper − q; J = +1 or −1 at the dof.
            let sign = if side == 0 { 1.0 } else { -1.0 };
            let dist = T::from_f64(sign) * (qj - T::from_f64(limit));
            let active = dist.negative_mask();
            if !active.any_positive() || rows.n >= rows.cap {
                continue;
            }
            let i = rows.n;
            let row = &mut rows.j[i * nv..(i + 1) * nv];
            row.iter_mut().for_each(|x| *x = zero);
            row[k] = T::from_f64(sign);
            rows.support[i * nv] = k;
            rows.support_len[i] = 1;
            let d = c.limit.impedance(dist);
            let (k_imp, b_imp) = kb(&c.limit);
            rows.aref[i] = -b_imp * (T::from_f64(sign) * v[k]) - k_imp * d * dist;
            rows.r[i] = ((one - d) / d * T::from_f64(c.dof_invweight[k])).max(T::from_f64(1e-15));
            rows.bound[i] = RowBound::NonNegative;
            rows.mask[i] = active;
            rows.warm[i] = slots4 + 2 * j + side;
            rows.n += 1;
        }
        let floss = frictionloss[j];
        if floss.any_positive() && rows.n < rows.cap {
            let i = rows.n;
            let row = &mut rows.j[i * nv..(i + 1) * nv];
            row.iter_mut().for_each(|x| *x = zero);
            row[k] = one;
            rows.support[i * nv] = k;
            rows.support_len[i] = 1;
            // Friction loss has no spring (K = 0) and the impedance of zero violation.
            let d = c.floss.impedance(zero);
            let (_, b_imp) = kb(&c.floss);
            rows.aref[i] = -b_imp * v[k];
            rows.r[i] = ((one - d) / d * T::from_f64(c.dof_invweight[k])).max(T::from_f64(1e-15));
            rows.bound[i] = RowBound::Box;
            rows.limit[i] = floss;
            // Lanes without friction loss keep the row inert.
            rows.mask[i] = (-floss).negative_mask();
            rows.warm[i] = slots4 + 2 * nj + j;
            rows.n += 1;
        }
    }
}

/// The constraint forces: the Delassus matrix J M⁻¹ Jᵀ + R and
/// b = J a₀ − a_ref, solved by projected Gauss–Seidel from last substep's
/// forces, which are kept for the next.
fn solve_constraints<T: Real>(
    c: &Consts<T::Scalar>,
    s: &mut Scratch<T>,
    v: &[T],
    (warm, warm_rows, warm_written): (&mut [T], &mut [usize], &mut usize),
) {
    let rows = &mut s.rows;
    let n = rows.n;
    delassus_half_solve(&c.tree, &s.factor, &s.inv_d, rows);
    delassus_matrix(&c.tree, rows);
    let nv = c.tree.nv;
    if c.tree.floating {
        // The base's velocity is stepped in the world frame ([`integrate`]):
        // its body-frame coordinates change by ω × v more than v̇ says, and
        // the rows must see that change (else a rolling ball's contact
        // looks like it lifts off, and the ball sinks).
        let turn = V3([v[3], v[4], v[5]]).cross(V3([v[0], v[1], v[2]]));
        for k in 0..3 {
            s.a0[k] += turn.0[k];
        }
    }
    for i in 0..n {
        // Row i's Jacobian is non-zero only on its support.
        let ji = &rows.j[i * nv..(i + 1) * nv];
        let support = &rows.support[i * nv..i * nv + rows.support_len[i]];
        let mut ja0 = T::zero();
        for &k in support {
            ja0 = ji[k].mul_add(s.a0[k], ja0);
        }
        rows.b[i] = ja0 - rows.aref[i];
        rows.f[i] = warm[rows.warm[i]];
    }
    pgs(
        n,
        rows.cap,
        &rows.a,
        &rows.b,
        &rows.bound,
        &rows.limit,
        &rows.mask,
        &mut rows.f,
        &mut rows.pgs_work,
        c.sweeps,
    );
    // The forces kept for the next substep: this one's rows', zero elsewhere.
    for &k in &warm_rows[..*warm_written] {
        warm[k] = T::zero();
    }
    for i in 0..n {
        warm[rows.warm[i]] = rows.f[i];
        warm_rows[i] = rows.warm[i];
    }
    *warm_written = n;
}

/// The first half of the Delassus matrix J M⁻¹ Jᵀ: with M = Lᵀ D L it is
/// Yᵀ D⁻¹ Y for Y = L⁻ᵀ Jᵀ (MuJoCo's half solve, `mj_solveM2`). A row's
/// Jacobian lies on one root path of the tree (a leg and the base), and L⁻ᵀ
/// keeps it there, so each row is solved along its path only and kept
/// compressed to it, root first: `y` and `z = D⁻¹ y`.
fn delassus_half_solve<T: Real>(
    tree: &Tree<T::Scalar>,
    factor: &[T],
    inv_d: &[T],
    rows: &mut Rows<T>,
) {
    let nv = tree.nv;
    for i in 0..rows.n {
        let support = &rows.support[i * nv..i * nv + rows.support_len[i]];
        let deepest = support.iter().copied().max().unwrap_or(0);
        rows.path_end[i] = deepest;
        let path = &tree.root_path[deepest];
        let j = &rows.j[i * nv..(i + 1) * nv];
        let y = &mut rows.y[i * nv..i * nv + path.len()];
        for (ym, &k) in y.iter_mut().zip(path) {
            *ym = j[k];
        }
        // Lᵀ y = j, leaves first; the ancestors of path[m] are path[..m].
        for m in (1..path.len()).rev() {
            let (above, rest) = y.split_at_mut(m);
            let ym = rest[0];
            let l = &factor[path[m] * nv..(path[m] + 1) * nv];
            for (ya, &a) in above.iter_mut().zip(path) {
                *ya = (-l[a]).mul_add(ym, *ya);
            }
        }
        let z = &mut rows.z[i * nv..i * nv + path.len()];
        for ((zm, ym), &k) in z.iter_mut().zip(&*y).zip(path) {
            *zm = *ym * inv_d[k];
        }
    }
}

/// A = Yᵀ D⁻¹ Y + R from [`delassus_half_solve`]'s compressed rows: two
/// rows' entry sums over the dofs their paths share, a common prefix (the
/// base alone for two legs).
fn delassus_matrix<T: Real>(tree: &Tree<T::Scalar>, rows: &mut Rows<T>) {
    let (nv, n, cap) = (tree.nv, rows.n, rows.cap);
    for i in 0..n {
        let zi = &rows.z[i * nv..(i + 1) * nv];
        let shared = &tree.shared_path[rows.path_end[i] * nv..(rows.path_end[i] + 1) * nv];
        for jdx in i..n {
            let len = shared[rows.path_end[jdx]];
            let yj = &rows.y[jdx * nv..jdx * nv + len];
            let mut acc = T::zero();
            for (z, y) in zi.iter().zip(yj) {
                acc = z.mul_add(*y, acc);
            }
            rows.a[i * cap + jdx] = acc;
            rows.a[jdx * cap + i] = acc;
        }
        rows.a[i * cap + i] += rows.r[i];
    }
}

/// Semi-implicit Euler with the joint damping and the actuators' velocity
/// gains implicit: (M + h (damping + Kd)) q̈ = f_smooth + Jᵀ f, then v and q.
fn integrate<T: Real>(
    c: &Consts<T::Scalar>,
    s: &mut Scratch<T>,
    q: &mut [T],
    v: &mut [T],
    damping: &[T],
) {
    let tree = &c.tree;
    let (nv, nb, base) = (tree.nv, tree.body_count(), c.base_dofs);
    let nj = c.effort.len();
    let h = T::from_f64(c.h);
    let rows = &s.rows;
    let n = rows.n;
    s.qacc.copy_from_slice(&s.f_smooth);
    for i in 0..n {
        let fi = rows.f[i];
        let ji = &rows.j[i * nv..(i + 1) * nv];
        for &k in &rows.support[i * nv..i * nv + rows.support_len[i]] {
            s.qacc[k] += ji[k] * fi;
        }
    }
    for j in 0..nj {
        let k = base + j;
        s.m[k * nv + k] += h * (damping[j] + s.kv_eff[k]);
    }
    dynamics::copy_pattern(tree, &s.m, &mut s.factor);
    dynamics::factor(tree, &mut s.factor, &mut s.inv_d);
    dynamics::solve(tree, &s.factor, &s.inv_d, &mut s.qacc);
    // The base's linear velocity is kept in its own frame but stepped in the
    // world's, as MuJoCo's free joint is: Euler on the body-frame
    // coordinates would turn the velocity explicitly with the base (ω × v)
    // and gain energy by (ω h)²/2 a substep: a spinning ball speeds up.
    let base_velocity = tree.floating.then(|| {
        let (lin, ang) = (V3([v[0], v[1], v[2]]), V3([v[3], v[4], v[5]]));
        // The origin's acceleration: v̇ (body frame) + ω × v.
        let acc = V3([s.qacc[0], s.qacc[1], s.qacc[2]]) + ang.cross(lin);
        s.dynamics.world[0].rot.mul_vec(lin + acc.scale(h))
    });
    for k in 0..nv {
        v[k] += h * s.qacc[k];
    }
    for b in 1..nb {
        q[tree.q_index[b]] += h * v[tree.dof[b]];
    }
    if let Some(world_velocity) = base_velocity {
        for k in 0..3 {
            q[k] += h * world_velocity.0[k];
        }
        integrate_quaternion(q, [v[3], v[4], v[5]], h);
        let turned = dynamics::quat_to_rot(q[3], q[4], q[5], q[6]);
        v[..3].copy_from_slice(&turned.tmul_vec(world_velocity).0);
    }
}

/// The dofs that move body `b`: its own, its ancestors', the base's.
fn body_dofs<S: Scalar>(tree: &Tree<S>, b: usize) -> ChainIter<'_> {
    if b == 0 {
        ChainIter {
            own: None,
            rest: &[],
            base: if tree.floating { 6 } else { 0 },
            next_base: 0,
        }
    } else {
        let d = tree.dof[b];
        ChainIter {
            own: Some(d),
            rest: &tree.ancestors[d],
            base: 0,
            next_base: 0,
        }
    }
}

/// The dofs that move a body, without allocating.
struct ChainIter<'a> {
    own: Option<usize>,
    rest: &'a [usize],
    base: usize,
    next_base: usize,
}

impl Iterator for ChainIter<'_> {
    type Item = usize;
    fn next(&mut self) -> Option<usize> {
        if let Some(d) = self.own.take() {
            return Some(d);
        }
        if let Some((&d, rest)) = self.rest.split_first() {
            self.rest = rest;
            return Some(d);
        }
        if self.next_base < self.base {
            self.next_base += 1;
            return Some(self.next_base - 1);
        }
        None
    }
}

/// What the contact rows of one contact share.
struct RowSpec<'a, T> {
    nv: usize,
    v: &'a [T],
    /// The dofs that move the contact's body: where its rows can be non-zero.
    support: &'a [usize],
    b_imp: T,
    mask: T,
}

impl<T: Real> RowSpec<'_, T> {
    /// Appends a row `J = build(k)` with `a_ref = −B J v − spring`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn push(
        &self,
        rows: &mut Rows<T>,
        build: impl Fn(usize) -> T,
        spring: T,
        r: T,
        bound: RowBound,
        limit: T,
        warm: usize,
    ) {
        let i = rows.n;
        if i >= rows.cap {
            return;
        }
        let nv = self.nv;
        let row = &mut rows.j[i * nv..(i + 1) * nv];
        row.iter_mut().for_each(|x| *x = T::zero());
        let mut vel = T::zero();
        for (n, &k) in self.support.iter().enumerate() {
            row[k] = build(k);
            vel += row[k] * self.v[k];
            rows.support[i * nv + n] = k;
        }
        rows.support_len[i] = self.support.len();
        rows.aref[i] = -self.b_imp * vel - spring;
        rows.r[i] = r;
        rows.bound[i] = bound;
        rows.limit[i] = limit;
        rows.mask[i] = self.mask;
        rows.warm[i] = warm;
        rows.n += 1;
    }
}

/// World-frame linear velocity Jacobian column of dof `k` at point `p`.
#[inline(always)]
fn point_column_ref<T: Real>(
    axis: &[V3<T>],
    origin: &[V3<T>],
    rotational: &[bool],
    k: usize,
    p: V3<T>,
) -> V3<T> {
    if rotational[k] {
        axis[k].cross(p - origin[k])
    } else {
        axis[k]
    }
}

/// `quat ← normalise(quat ⊗ exp(h ω / 2))` with ω in the body frame (q[3..7] = x, y, z, w).
fn integrate_quaternion<T: Real>(q: &mut [T], w: [T; 3], h: T) {
    let [wx, wy, wz] = w;
    let half = T::from_f64(0.5);
    let angle = (wx * wx + wy * wy + wz * wz).sqrt() * h;
    let (s, c) = (angle * half).sin_cos();
    // sin(θ/2)/|ω| without dividing by zero: sinc-like via s/(angle) * h.
    let tiny = (angle - T::from_f64(1e-12)).negative_mask();
    let scale = T::select(tiny, half * h, s * h / (angle + tiny));
    let (rx, ry, rz, rw) = (wx * scale, wy * scale, wz * scale, c);
    let (x, y, z, qw) = (q[3], q[4], q[5], q[6]);
    // Hamilton product quat ⊗ r.
    let nx = qw * rx + x * rw + y * rz - z * ry;
    let ny = qw * ry - x * rz + y * rw + z * rx;
    let nz = qw * rz + x * ry - y * rx + z * rw;
    let nw = qw * rw - x * rx - y * ry - z * rz;
    let norm = (nx * nx + ny * ny + nz * nz + nw * nw).sqrt();
    let inv = T::from_f64(1.0) / norm;
    q[3] = nx * inv;
    q[4] = ny * inv;
    q[5] = nz * inv;
    q[6] = nw * inv;
}
