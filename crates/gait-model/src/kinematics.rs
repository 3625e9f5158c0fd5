//! Forward kinematics: from the root's pose and the joint positions to the
//! world pose of every body and frame.

use crate::model::Model;
use crate::spatial::Pose;

impl Model {
    /// World poses of all bodies. `root` is the root body's pose (the base
    /// pose of a floating robot; where a fixed robot is bolted down), `q` the
    /// joint positions in joint order.
    pub fn body_poses(&self, root: &Pose, q: &[f64]) -> Vec<Pose> {
        let mut out = vec![Pose::IDENTITY; self.bodies.len()];
        self.body_poses_into(root, q, &mut out);
        out
    }

    /// [`Model::body_poses`] into a buffer the caller owns (no allocation).
    ///
    /// # Panics
    /// When `q` does not hold one value per joint or `out` one pose per body.
    pub fn body_poses_into(&self, root: &Pose, q: &[f64], out: &mut [Pose]) {
        assert_eq!(q.len(), self.joint_count(), "one position per joint");
        assert_eq!(out.len(), self.bodies.len(), "one pose per body");
        out[0] = *root;
        // Topological order: a parent's pose is known before its children's.
        for (i, body) in self.bodies.iter().enumerate().skip(1) {
            let (Some(parent), Some(joint)) = (body.parent, &body.joint) else {
                unreachable!("every body but the root has a parent joint")
            };
            out[i] = out[parent]
                .compose(&joint.placement)
                .compose(&joint.motion(q[i - 1]));
        }
    }

    /// World pose of frame `frame`, given the body poses.
    pub fn frame_pose(&self, body_poses: &[Pose], frame: usize) -> Pose {
        let f = &self.frames[frame];
        body_poses[f.body].compose(&f.placement)
    }
}
