//! Rigid transforms and rigid-body inertias, in f64.
//!
//! A [`Pose`] maps coordinates of a child frame into its parent frame:
//! `p_parent = rotation * p_child + translation`. Rotations are kept as
//! matrices (not quaternions) so that composing URDF origins is exact up to
//! rounding and never needs renormalising.

use glam::{DMat3, DQuat, DVec3};

/// A rigid transform: the pose of a frame expressed in another frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub rotation: DMat3,
    pub translation: DVec3,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        rotation: DMat3::IDENTITY,
        translation: DVec3::ZERO,
    };

    pub fn new(rotation: DMat3, translation: DVec3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// The pose given by a URDF `<origin xyz=".." rpy=".."/>`.
    pub fn from_xyz_rpy(xyz: DVec3, rpy: DVec3) -> Self {
        Self::new(rpy_to_matrix(rpy), xyz)
    }

    /// A pose from a position and a unit quaternion.
    pub fn from_translation_quat(translation: DVec3, rotation: DQuat) -> Self {
        Self::new(DMat3::from_quat(rotation), translation)
    }

    /// `self * other`: the pose of `other`'s frame in `self`'s parent frame.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    pub fn inverse(&self) -> Pose {
        let rt = self.rotation.transpose();
        Pose {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Maps a point given in the child frame into the parent frame.
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    pub fn rpy(&self) -> DVec3 {
        matrix_to_rpy(&self.rotation)
    }

    pub fn quaternion(&self) -> DQuat {
        DQuat::from_mat3(&self.rotation)
    }
}

/// URDF roll-pitch-yaw: fixed-axis rotations about x, then y, then z,
/// i.e. `R = Rz(yaw) * Ry(pitch) * Rx(roll)`.
pub fn rpy_to_matrix(rpy: DVec3) -> DMat3 {
    let (sr, cr) = rpy.x.sin_cos();
    let (sp, cp) = rpy.y.sin_cos();
    let (sy, cy) = rpy.z.sin_cos();
    // Columns of Rz*Ry*Rx written out, so that rpy = 0 gives the exact identity.
    DMat3::from_cols(
        DVec3::new(cy * cp, sy * cp, -sp),
        DVec3::new(cy * sp * sr - sy * cr, sy * sp * sr + cy * cr, cp * sr),
        DVec3::new(cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr),
    )
}

/// Inverse of [`rpy_to_matrix`] (pitch in [-π/2, π/2]).
pub fn matrix_to_rpy(r: &DMat3) -> DVec3 {
    // r.col(c)[row]
    let r20 = r.x_axis.z;
    let pitch = (-r20).clamp(-1.0, 1.0).asin();
    if r20.abs() < 1.0 - 1e-12 {
        let roll = r.y_axis.z.atan2(r.z_axis.z);
        let yaw = r.x_axis.y.atan2(r.x_axis.x);
        DVec3::new(roll, pitch, yaw)
    } else {
        // Gimbal lock: put all of the remaining rotation into yaw.
        let yaw = (-r.y_axis.x).atan2(r.y_axis.y);
        DVec3::new(0.0, pitch, yaw)
    }
}

/// Rotation by `angle` about the unit vector `axis`.
pub fn axis_angle(axis: DVec3, angle: f64) -> DMat3 {
    DMat3::from_axis_angle(axis, angle)
}

/// Mass properties of a rigid body: mass, centre of mass and the rotational
/// inertia about the centre of mass, both expressed in the body's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    pub mass: f64,
    pub com: DVec3,
    /// Symmetric 3×3 inertia tensor about `com`, axes of the body frame.
    pub inertia_com: DMat3,
}

impl Inertia {
    pub const ZERO: Inertia = Inertia {
        mass: 0.0,
        com: DVec3::ZERO,
        inertia_com: DMat3::ZERO,
    };

    /// The inertia of a body given in a frame `pose` (relative to the frame we
    /// want it in): the centre of mass is moved and the tensor rotated,
    /// `I' = R I Rᵀ`.
    pub fn transformed(&self, pose: &Pose) -> Inertia {
        let r = pose.rotation;
        Inertia {
            mass: self.mass,
            com: pose.transform_point(self.com),
            inertia_com: symmetrise(r * self.inertia_com * r.transpose()),
        }
    }

    /// The combined mass properties of two bodies rigidly attached, both
    /// expressed in the same frame. Exact: parallel-axis theorem about the
    /// combined centre of mass.
    pub fn combined(&self, other: &Inertia) -> Inertia {
        let mass = self.mass + other.mass;
        if mass == 0.0 {
            return Inertia {
                mass: 0.0,
                com: DVec3::ZERO,
                inertia_com: self.inertia_com + other.inertia_com,
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let inertia_com = self.inertia_com
            + parallel_axis(self.mass, self.com - com)
            + other.inertia_com
            + parallel_axis(other.mass, other.com - com);
        Inertia {
            mass,
            com,
            inertia_com: symmetrise(inertia_com),
        }
    }

    /// Rotational inertia about the frame's origin (not the centre of mass).
    pub fn inertia_about_origin(&self) -> DMat3 {
        self.inertia_com + parallel_axis(self.mass, self.com)
    }
}

/// The inertia a point mass `m` at offset `d` adds: `m (|d|² I − d dᵀ)`.
pub fn parallel_axis(m: f64, d: DVec3) -> DMat3 {
    let dd = d.dot(d);
    let outer = DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    (DMat3::from_diagonal(DVec3::splat(dd)) - outer) * m
}

/// The symmetric tensor from URDF's six inertia components.
pub fn inertia_tensor(ixx: f64, ixy: f64, ixz: f64, iyy: f64, iyz: f64, izz: f64) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(ixx, ixy, ixz),
        DVec3::new(ixy, iyy, iyz),
        DVec3::new(ixz, iyz, izz),
    )
}

fn symmetrise(m: DMat3) -> DMat3 {
    (m + m.transpose()) * 0.5
}

/// True when the symmetric matrix is positive semi-definite: every principal
/// minor is non-negative, up to rounding relative to the matrix's scale.
/// Semi-definite tensors are physical limits that real URDFs use (a point
/// mass, a thin rod), so they are accepted; a negative principal moment is not.
pub fn is_positive_semidefinite(m: &DMat3) -> bool {
    let a = m.to_cols_array_2d();
    // Tolerance on a principal moment: relative to the tensor's size, plus an
    // absolute 1e-15 kg·m² so that rounding residue exported into real files
    // (a moment of -5e-20 on a massless link) passes.
    let tol = 1e-10 * (a[0][0] + a[1][1] + a[2][2]).abs() + 1e-15;
    let size = a[0][0].abs().max(a[1][1].abs()).max(a[2][2].abs()) + tol;
    let minor = |i: usize, j: usize| a[i][i] * a[j][j] - a[i][j] * a[j][i];
    (0..3).all(|i| a[i][i] >= -tol)
        && [(0, 1), (0, 2), (1, 2)]
            .iter()
            .all(|&(i, j)| minor(i, j) >= -tol * size)
        && m.determinant() >= -tol * size * size
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_round_trip_and_known_rotation() {
        let rpy = DVec3::new(0.3, -0.7, 2.1);
        let back = matrix_to_rpy(&rpy_to_matrix(rpy));
        assert!((back - rpy).length() < 1e-12);
        // A quarter turn in yaw maps x onto y.
        let r = rpy_to_matrix(DVec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        assert!((r * DVec3::X - DVec3::Y).length() < 1e-15);
        // Pitch of +90° maps z onto x (right-handed about y).
        let r = rpy_to_matrix(DVec3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0));
        assert!((r * DVec3::Z - DVec3::X).length() < 1e-15);
    }

    #[test]
    fn semi_definite_tensors_are_accepted_indefinite_ones_not() {
        assert!(is_positive_semidefinite(&DMat3::ZERO));
        // A thin rod along z: no moment about its axis.
        assert!(is_positive_semidefinite(&inertia_tensor(
            1.0, 0.0, 0.0, 1.0, 0.0, 0.0
        )));
        // All six components equal: rank one, semi-definite.
        assert!(is_positive_semidefinite(&inertia_tensor(
            1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6
        )));
        // Rounding residue on a zero tensor.
        assert!(is_positive_semidefinite(&inertia_tensor(
            0.0, 0.0, 2.4e-35, 0.0, 0.0, 0.0
        )));
        // Positive diagonal but indefinite.
        assert!(!is_positive_semidefinite(&inertia_tensor(
            1.0, 2.0, 0.0, 1.0, 0.0, 1.0
        )));
        assert!(!is_positive_semidefinite(&inertia_tensor(
            -1.0, 0.0, 0.0, 1.0, 0.0, 1.0
        )));
    }

    #[test]
    fn combining_two_point_masses_gives_the_dumbbell_inertia() {
        let a = Inertia {
            mass: 1.0,
            com: DVec3::new(-1.0, 0.0, 0.0),
            inertia_com: DMat3::ZERO,
        };
        let b = Inertia {
            mass: 3.0,
            com: DVec3::new(1.0, 0.0, 0.0),
            inertia_com: DMat3::ZERO,
        };
        let c = a.combined(&b);
        assert_eq!(c.mass, 4.0);
        assert!((c.com - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-15);
        // Reduced mass m1 m2 / (m1 + m2) times squared distance 4: 3/4 * 4 = 3.
        assert!((c.inertia_com.y_axis.y - 3.0).abs() < 1e-14);
        assert!((c.inertia_com.z_axis.z - 3.0).abs() < 1e-14);
        assert!(c.inertia_com.x_axis.x.abs() < 1e-15);
    }
}
