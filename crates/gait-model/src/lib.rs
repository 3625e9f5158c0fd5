//! Robot models for gait: URDF loading, kinematic trees, mass properties,
//! collision and visual geometry, forward kinematics, and the built-in Go2.
//!
//! # Layout
//!
//! A [`Model`] keeps its bodies in one flat array in topological order, each
//! with its parent's index; body `i > 0` hangs from its parent by moving joint
//! `i - 1`. Fixed joints are gone after loading: their links are merged into
//! the body above (mass, centre of mass and inertia combined exactly) and stay
//! reachable as named [`Frame`]s. This is the layout of Featherstone's
//! algorithms and of MuJoCo, and what the batched simulator compiles from.
//!
//! Joint order is Pinocchio's: depth first from the root, the children of a
//! link taken in byte order of their joint names. For the Go2 that is FL, FR,
//! RL, RR, each hip, thigh, calf.
//!
//! # Numbers: f64 model, f32 or f64 batched state
//!
//! The model is f64 throughout: it is read once, checked against Pinocchio to
//! 1e-12, and is never on a hot path. The simulator compiles it into flat
//! per-scalar parameter arrays and keeps the state of thousands of worlds in
//! structure-of-arrays buffers of either f32 (training) or f64 (validation),
//! through a scalar type parameter on the simulator, not on the model. So
//! there is one source of truth for the robot and the precision is chosen
//! where the arithmetic happens.

pub mod builtin;
mod error;
mod kinematics;
mod model;
pub mod spatial;
pub mod urdf;

pub use error::{UrdfError, UrdfErrorKind};
pub use model::{
    Body, Collision, FileRef, Frame, Joint, JointDynamics, JointKind, JointLimits, Material,
    MeshRef, Model, RootJoint, Shape, Visual, VisualGeometry,
};
pub use spatial::{Inertia, Pose};
pub use urdf::{load_file, parse_str, LoadOptions, RootChoice};
