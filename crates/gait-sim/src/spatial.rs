//! Spatial algebra over [`Real`], after Featherstone and Pinocchio.
//!
//! Spatial vectors put the linear part first: a motion is (v, ω), a force is
//! (f, τ), both expressed in some body frame about its origin. A [`Xform`]
//! is the pose of a child frame in its parent, `p_parent = R p_child + p`.

use std::ops::{Add, AddAssign, Mul, Neg, Sub};

use crate::real::Real;

/// `a · b` with fused multiply-adds (two roundings fewer than `*` and `+`).
#[inline(always)]
pub fn dot3<T: Real>(a: [T; 3], b: [T; 3]) -> T {
    a[2].mul_add(b[2], a[1].mul_add(b[1], a[0] * b[0]))
}

#[derive(Clone, Copy, Debug, Default)]
pub struct V3<T>(pub [T; 3]);

impl<T: Real> V3<T> {
    #[inline(always)]
    pub fn new(x: T, y: T, z: T) -> Self {
        Self([x, y, z])
    }
    #[inline(always)]
    pub fn zero() -> Self {
        Self([T::zero(); 3])
    }
    #[inline(always)]
    pub fn splat_from(v: [f64; 3]) -> Self {
        Self(v.map(T::from_f64))
    }
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        dot3(self.0, o.0)
    }
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        let [a, b, c] = self.0;
        let [x, y, z] = o.0;
        Self([
            b.mul_add(z, -(c * y)),
            c.mul_add(x, -(a * z)),
            a.mul_add(y, -(b * x)),
        ])
    }
    #[inline(always)]
    pub fn scale(self, s: T) -> Self {
        Self(self.0.map(|v| v * s))
    }
}

impl<T: Real> Add for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }
}
impl<T: Real> Sub for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self([self.0[0] - o.0[0], self.0[1] - o.0[1], self.0[2] - o.0[2]])
    }
}
impl<T: Real> Neg for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self(self.0.map(|v| -v))
    }
}
impl<T: Real> AddAssign for V3<T> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

/// A 3×3 matrix, row-major.
#[derive(Clone, Copy, Debug, Default)]
pub struct M3<T>(pub [[T; 3]; 3]);

impl<T: Real> M3<T> {
    #[inline(always)]
    pub fn identity() -> Self {
        let (o, z) = (T::from_f64(1.0), T::zero());
        Self([[o, z, z], [z, o, z], [z, z, o]])
    }
    #[inline(always)]
    pub fn splat_from(m: [[f64; 3]; 3]) -> Self {
        Self(m.map(|r| r.map(T::from_f64)))
    }
    #[inline(always)]
    pub fn mul_vec(&self, v: V3<T>) -> V3<T> {
        let m = &self.0;
        V3([dot3(m[0], v.0), dot3(m[1], v.0), dot3(m[2], v.0)])
    }
    /// `selfᵀ v`
    #[inline(always)]
    pub fn tmul_vec(&self, v: V3<T>) -> V3<T> {
        let m = &self.0;
        let col = |j: usize| [m[0][j], m[1][j], m[2][j]];
        V3([dot3(col(0), v.0), dot3(col(1), v.0), dot3(col(2), v.0)])
    }
}

impl<T: Real> Mul for M3<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut out = [[T::zero(); 3]; 3];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = dot3(self.0[i], [o.0[0][j], o.0[1][j], o.0[2][j]]);
            }
        }
        Self(out)
    }
}

/// A symmetric 3×3 matrix: xx, yy, zz, xy, xz, yz.
#[derive(Clone, Copy, Debug, Default)]
pub struct Sym3<T>(pub [T; 6]);

impl<T: Real> Sym3<T> {
    #[inline(always)]
    pub fn mul_vec(&self, v: V3<T>) -> V3<T> {
        let [xx, yy, zz, xy, xz, yz] = self.0;

        V3([
            dot3([xx, xy, xz], v.0),
            dot3([xy, yy, yz], v.0),
            dot3([xz, yz, zz], v.0),
        ])
    }

    /// `R S Rᵀ`
    #[inline(always)]
    pub fn rotated(&self, r: &M3<T>) -> Self {
        // Columns of S Rᵀ are S times the rows of R.
        let c0 = self.mul_vec(V3(r.0[0]));
        let c1 = self.mul_vec(V3(r.0[1]));
        let c2 = self.mul_vec(V3(r.0[2]));
        let row = |i: usize| V3(r.0[i]);
        Self([
            row(0).dot(c0),
            row(1).dot(c1),
            row(2).dot(c2),
            row(0).dot(c1),
            row(0).dot(c2),
            row(1).dot(c2),
        ])
    }
}

impl<T: Real> Add for Sym3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut out = self.0;
        for (a, b) in out.iter_mut().zip(o.0) {
            *a += b;
        }
        Self(out)
    }
}

/// A spatial motion vector (linear, angular).
#[derive(Clone, Copy, Debug, Default)]
pub struct Motion<T> {
    pub lin: V3<T>,
    pub ang: V3<T>,
}

/// A spatial force (force, torque about the frame origin).
#[derive(Clone, Copy, Debug, Default)]
pub struct Force<T> {
    pub lin: V3<T>,
    pub ang: V3<T>,
}

impl<T: Real> Motion<T> {
    #[inline(always)]
    pub fn zero() -> Self {
        Self {
            lin: V3::zero(),
            ang: V3::zero(),
        }
    }
    /// `self × m` (motion cross product).
    #[inline(always)]
    pub fn cross_motion(&self, m: &Motion<T>) -> Motion<T> {
        Motion {
            lin: self.ang.cross(m.lin) + self.lin.cross(m.ang),
            ang: self.ang.cross(m.ang),
        }
    }
    /// `self ×* f` (force cross product).
    #[inline(always)]
    pub fn cross_force(&self, f: &Force<T>) -> Force<T> {
        Force {
            lin: self.ang.cross(f.lin),
            ang: self.ang.cross(f.ang) + self.lin.cross(f.lin),
        }
    }
    /// Power: `self · f`.
    #[inline(always)]
    pub fn dot(&self, f: &Force<T>) -> T {
        self.lin.dot(f.lin) + self.ang.dot(f.ang)
    }
}

impl<T: Real> Add for Motion<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }
}

impl<T: Real> Force<T> {
    #[inline(always)]
    pub fn zero() -> Self {
        Self {
            lin: V3::zero(),
            ang: V3::zero(),
        }
    }
}

impl<T: Real> Add for Force<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }
}
impl<T: Real> AddAssign for Force<T> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

/// The pose of a child frame in its parent frame.
#[derive(Clone, Copy, Debug, Default)]
pub struct Xform<T> {
    pub rot: M3<T>,
    pub pos: V3<T>,
}

impl<T: Real> Xform<T> {
    /// A motion of the parent, expressed in the child frame.
    #[inline(always)]
    pub fn motion_to_child(&self, m: &Motion<T>) -> Motion<T> {
        Motion {
            lin: self.rot.tmul_vec(m.lin - self.pos.cross(m.ang)),
            ang: self.rot.tmul_vec(m.ang),
        }
    }
    /// A force given in the child frame, expressed in the parent frame.
    #[inline(always)]
    pub fn force_to_parent(&self, f: &Force<T>) -> Force<T> {
        let lin = self.rot.mul_vec(f.lin);
        Force {
            lin,
            ang: self.rot.mul_vec(f.ang) + self.pos.cross(lin),
        }
    }
}

/// Mass properties about a frame's origin: mass `m`, first moment `h = m c`
/// and the rotational inertia `i` about the origin. Composite bodies are of
/// the same form, which is what the composite-rigid-body algorithm needs.
#[derive(Clone, Copy, Debug, Default)]
pub struct BodyInertia<T> {
    pub m: T,
    pub h: V3<T>,
    pub i: Sym3<T>,
}

impl<T: Real> BodyInertia<T> {
    /// The momentum of a body moving with `v`: `I v`.
    #[inline(always)]
    pub fn apply(&self, v: &Motion<T>) -> Force<T> {
        Force {
            lin: v.lin.scale(self.m) - self.h.cross(v.ang),
            ang: self.i.mul_vec(v.ang) + self.h.cross(v.lin),
        }
    }

    /// The same inertia, expressed in the parent frame of `x`.
    #[inline(always)]
    pub fn to_parent(&self, x: &Xform<T>) -> Self {
        let hr = x.rot.mul_vec(self.h);
        let p = x.pos;
        // I' = R I Rᵀ − ([a]×[p]× + [p]×[a]×) − m [p]×[p]× with a = R h.
        // Since [a]×[b]× = b aᵀ − (a·b) 1, the correction is the symmetric
        // −(a pᵀ + p aᵀ) − m p pᵀ + (2 a·p + m |p|²) 1.
        let m = self.m;
        let a = hr.0;
        let p3 = p.0;
        let diag = T::from_f64(2.0) * hr.dot(p) + m * p.dot(p);
        let off = |k: usize, l: usize| -(a[k] * p3[l] + p3[k] * a[l]) - m * (p3[k] * p3[l]);
        let correction = Sym3([
            off(0, 0) + diag,
            off(1, 1) + diag,
            off(2, 2) + diag,
            off(0, 1),
            off(0, 2),
            off(1, 2),
        ]);
        Self {
            m,
            h: hr + p.scale(m),
            i: self.i.rotated(&x.rot) + correction,
        }
    }
}

impl<T: Real> AddAssign for BodyInertia<T> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        self.m += o.m;
        self.h += o.h;
        self.i = self.i + o.i;
    }
}
