//! N worlds of one robot in structure-of-arrays buffers, advanced together.

use std::sync::Mutex;

use gait_model::Model;
use rayon::prelude::*;

use crate::dynamics::{self, Workspace};
use crate::real::Real;
use crate::soa;
use crate::tree::Tree;

/// Batches of at most this many packs are not worth waking the pool for.
const SEQUENTIAL_PACKS: usize = 4;

/// Errors from setting up a batch.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error("a batch needs at least one world")]
    NoWorlds,
    #[error("cannot start a pool of {threads} threads: {reason}")]
    ThreadPool { threads: usize, reason: String },
}

/// The state and dynamics of `worlds` copies of one robot.
///
/// Buffers are grouped in packs of `T::LANES` worlds: element `k` of world
/// `w` is lane `w % LANES` of `buf[(w / LANES) * len + k]`, so every inner
/// loop runs over all lanes of a pack at once. The last pack is padded with
/// copies of the neutral state.
pub struct Batch<T: Real> {
    tree: Tree<T::Scalar>,
    worlds: usize,
    packs: usize,
    pub(crate) q: Vec<T>,
    pub(crate) v: Vec<T>,
    pub(crate) tau: Vec<T>,
    mass: Vec<T>,
    bias: Vec<T>,
    factor: Vec<T>,
    inv_d: Vec<T>,
    qdd: Vec<T>,
    workspaces: Vec<Mutex<Workspace<T>>>,
    pool: rayon::ThreadPool,
}

impl<T: Real> Batch<T> {
    /// `threads` = 0 uses every core.
    pub fn new(model: &Model, worlds: usize, threads: usize) -> Result<Self, BatchError> {
        Self::from_tree(Tree::new(model), worlds, threads)
    }

    pub fn from_tree(
        tree: Tree<T::Scalar>,
        worlds: usize,
        threads: usize,
    ) -> Result<Self, BatchError> {
        if worlds == 0 {
            return Err(BatchError::NoWorlds);
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| BatchError::ThreadPool {
                threads,
                reason: e.to_string(),
            })?;
        let packs = worlds.div_ceil(T::LANES);
        let (nq, nv) = (tree.nq, tree.nv);
        let mut q = vec![T::zero(); packs * nq];
        if tree.floating {
            // The neutral state: identity orientation.
            for p in 0..packs {
                q[p * nq + 6] = T::from_f64(1.0);
            }
        }
        let workspaces = (0..pool.current_num_threads())
            .map(|_| Mutex::new(Workspace::for_tree(&tree)))
            .collect();
        Ok(Self {
            worlds,
            packs,
            q,
            v: vec![T::zero(); packs * nv],
            tau: vec![T::zero(); packs * nv],
            mass: vec![T::zero(); packs * nv * nv],
            bias: vec![T::zero(); packs * nv],
            factor: vec![T::zero(); packs * nv * nv],
            inv_d: vec![T::zero(); packs * nv],
            qdd: vec![T::zero(); packs * nv],
            workspaces,
            pool,
            tree,
        })
    }

    pub fn tree(&self) -> &Tree<T::Scalar> {
        &self.tree
    }
    pub fn worlds(&self) -> usize {
        self.worlds
    }
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    fn put(buf: &mut [T], len: usize, world: usize, values: &[T::Scalar]) {
        assert_eq!(values.len(), len, "expected {len} values");
        soa::put(buf, len, world, values);
    }

    fn get(buf: &[T], len: usize, world: usize) -> Vec<T::Scalar> {
        soa::get(buf, len, len, world)
    }

    pub fn set_q(&mut self, world: usize, q: &[T::Scalar]) {
        Self::put(&mut self.q, self.tree.nq, world, q);
    }
    pub fn set_v(&mut self, world: usize, v: &[T::Scalar]) {
        Self::put(&mut self.v, self.tree.nv, world, v);
    }
    pub fn set_tau(&mut self, world: usize, tau: &[T::Scalar]) {
        Self::put(&mut self.tau, self.tree.nv, world, tau);
    }
    pub fn q(&self, world: usize) -> Vec<T::Scalar> {
        Self::get(&self.q, self.tree.nq, world)
    }
    /// The mass matrix of a world, row-major (after [`Batch::forward_dynamics`]).
    pub fn mass_matrix(&self, world: usize) -> Vec<T::Scalar> {
        Self::get(&self.mass, self.tree.nv * self.tree.nv, world)
    }
    /// `C(q, v) v + g(q)` of a world.
    pub fn bias(&self, world: usize) -> Vec<T::Scalar> {
        Self::get(&self.bias, self.tree.nv, world)
    }
    /// `q̈ = M⁻¹ (τ − nle)` of a world.
    pub fn qdd(&self, world: usize) -> Vec<T::Scalar> {
        Self::get(&self.qdd, self.tree.nv, world)
    }

    /// Mass matrix, bias forces and free accelerations of every world, from
    /// the current q, v and τ. Parallel over packs; allocates nothing.
    pub fn forward_dynamics(&mut self) {
        let tree = &self.tree;
        let (nq, nv) = (tree.nq, tree.nv);
        let workspaces = &self.workspaces;
        let q = &self.q;
        let v = &self.v;
        let tau = &self.tau;
        let mass = &mut self.mass;
        let bias = &mut self.bias;
        let factor = &mut self.factor;
        let inv_d = &mut self.inv_d;
        let qdd = &mut self.qdd;
        let run =
            |p: usize, m: &mut [T], l: &mut [T], nle: &mut [T], inv_d: &mut [T], qdd: &mut [T]| {
                let thread = rayon::current_thread_index().unwrap_or(0);
                let mut ws = workspaces[thread].lock().expect("workspace lock");
                dynamics::forward_dynamics(
                    tree,
                    &mut ws,
                    &q[p * nq..(p + 1) * nq],
                    &v[p * nv..(p + 1) * nv],
                    &tau[p * nv..(p + 1) * nv],
                    m,
                    nle,
                    l,
                    inv_d,
                    qdd,
                );
            };
        // Waking a pool costs tens of microseconds: small batches and
        // one-thread batches run on the caller's thread.
        if self.pool.current_num_threads() == 1 || self.packs <= SEQUENTIAL_PACKS {
            for (p, ((((m, l), nle), inv_d), qdd)) in mass
                .chunks_mut(nv * nv)
                .zip(factor.chunks_mut(nv * nv))
                .zip(bias.chunks_mut(nv))
                .zip(inv_d.chunks_mut(nv))
                .zip(qdd.chunks_mut(nv))
                .enumerate()
            {
                run(p, m, l, nle, inv_d, qdd);
            }
            return;
        }
        self.pool.install(|| {
            mass.par_chunks_mut(nv * nv)
                .zip(factor.par_chunks_mut(nv * nv))
                .zip(bias.par_chunks_mut(nv))
                .zip(inv_d.par_chunks_mut(nv))
                .zip(qdd.par_chunks_mut(nv))
                .enumerate()
                .with_min_len(4)
                .for_each(|(p, ((((m, l), nle), inv_d), qdd))| run(p, m, l, nle, inv_d, qdd));
        });
    }

    /// Number of packs (for benchmarks: work per call).
    pub fn packs(&self) -> usize {
        self.packs
    }
}

/// One world in `f64`: the validation path (`gait dynamics`, the tests).
pub struct Single {
    tree: Tree<f64>,
    ws: Workspace<f64>,
    pub mass: Vec<f64>,
    pub bias: Vec<f64>,
    pub qdd: Vec<f64>,
    factor: Vec<f64>,
    inv_d: Vec<f64>,
}

impl Single {
    pub fn new(tree: Tree<f64>) -> Self {
        let nv = tree.nv;
        Self {
            ws: Workspace::for_tree(&tree),
            mass: vec![0.0; nv * nv],
            bias: vec![0.0; nv],
            qdd: vec![0.0; nv],
            factor: vec![0.0; nv * nv],
            inv_d: vec![0.0; nv],
            tree,
        }
    }

    pub fn tree(&self) -> &Tree<f64> {
        &self.tree
    }

    pub fn forward_dynamics(&mut self, q: &[f64], v: &[f64], tau: &[f64]) {
        assert_eq!(q.len(), self.tree.nq, "q length");
        assert_eq!(v.len(), self.tree.nv, "v length");
        assert_eq!(tau.len(), self.tree.nv, "tau length");
        dynamics::forward_dynamics(
            &self.tree,
            &mut self.ws,
            q,
            v,
            tau,
            &mut self.mass,
            &mut self.bias,
            &mut self.factor,
            &mut self.inv_d,
            &mut self.qdd,
        );
    }
}
