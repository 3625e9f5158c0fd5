//! MuJoCo's soft constraints: impedance, reference acceleration,
//! regularisation, and a projected Gauss–Seidel solve of the dual problem
//!
//! ```text
//!   minimise ½ fᵀ (J M⁻¹ Jᵀ + R) f + fᵀ (J a₀ − a_ref)
//!   subject to f ≥ 0 (contact pyramid edges, joint limits),
//!              |f| ≤ friction loss (dof friction rows)
//! ```
//!
//! with, per row, `a_ref = −B (J v) − K d(r) r`, `R = (1 − d)/d · w`,
//! `d(r)` from `solimp`, `K, B` from `solref`, and `w` MuJoCo's diagonal
//! approximation of `J M⁻¹ Jᵀ` (from the inverse weights at the neutral
//! pose). The solver runs a fixed number of sweeps, warm-started from the
//! previous substep's forces, so that packs of worlds stay in lock-step.

use crate::real::{Real, Scalar};

/// `solref` and `solimp` of a constraint (MuJoCo's defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftParams {
    /// (time constant, damping ratio); both negative: (−stiffness, −damping).
    pub solref: [f64; 2],
    /// (d_min, d_max, width, midpoint, power).
    pub solimp: [f64; 5],
}

impl Default for SoftParams {
    fn default() -> Self {
        Self {
            solref: [0.02, 1.0],
            solimp: [0.9, 0.95, 0.001, 0.5, 2.0],
        }
    }
}

/// The constants of one kind of constraint at one timestep.
#[derive(Clone, Copy, Debug)]
pub struct Impedance {
    pub k: f64,
    pub b: f64,
    dmin: f64,
    dmax: f64,
    width: f64,
    mid: f64,
    power: f64,
}

impl Impedance {
    /// As MuJoCo's `getsolparam` + `mj_makeImpedance`: parameters clamped,
    /// the time constant kept at least two timesteps ("refsafe").
    pub fn new(p: &SoftParams, timestep: f64) -> Self {
        let clamp = |x: f64| x.clamp(1e-4, 0.9999);
        let [dmin, dmax, width, mid, power] = p.solimp;
        let (dmin, dmax, mid) = (clamp(dmin), clamp(dmax), clamp(mid));
        let (width, power) = (width.max(0.0), power.max(1.0));
        let [mut tc, dr] = p.solref;
        let (k, b) = if tc > 0.0 && dr > 0.0 {
            tc = tc.max(2.0 * timestep);
            (
                1.0 / (dmax * dmax * tc * tc * dr * dr).max(1e-15),
                2.0 / (dmax * tc).max(1e-15),
            )
        } else {
            (-tc / (dmax * dmax).max(1e-15), -dr / dmax.max(1e-15))
        };
        Self {
            k,
            b,
            dmin,
            dmax,
            width,
            mid,
            power,
        }
    }

    /// d(r) for a violation `r` (lane by lane).
    #[inline(always)]
    pub fn impedance<T: Real>(&self, r: T) -> T {
        if self.dmin == self.dmax || self.width <= 1e-15 {
            return T::from_f64(0.5 * (self.dmin + self.dmax));
        }
        let one = T::from_f64(1.0);
        let x = (r.abs() * T::from_f64(1.0 / self.width)).min(one);
        let y = if self.power == 1.0 {
            x
        } else {
            let p = self.power;
            let pow = |v: T| -> T {
                if p == 2.0 {
                    v * v
                } else {
                    let mut out = v;
                    for i in 0..T::LANES {
                        let s = v.lane(i).to_f64().powf(p);
                        out.set_lane(i, <T::Scalar as crate::real::Scalar>::of(s));
                    }
                    out
                }
            };
            let a = T::from_f64(1.0 / self.mid.powf(p - 1.0));
            let b = T::from_f64(1.0 / (1.0 - self.mid).powf(p - 1.0));
            let low = a * pow(x);
            let high = one - b * pow(one - x);
            let below = (x - T::from_f64(self.mid)).negative_mask();
            // x == mid belongs to the lower branch; the two agree there.
            T::select(below, low, high)
        };
        T::from_f64(self.dmin) + y * T::from_f64(self.dmax - self.dmin)
    }
}

/// How a row's force is bounded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RowBound {
    /// f ≥ 0: a contact pyramid edge or a joint limit.
    NonNegative,
    /// |f| ≤ the row's bound: dof friction loss.
    Box,
    /// The normal row of an elliptic-cone contact; the next two rows are its
    /// friction rows, and the row's `limit` is μ: ‖f_t‖ ≤ μ f_n, f_n ≥ 0.
    EllipticNormal,
    /// A friction row of an elliptic contact (updated with its normal row).
    EllipticFriction,
}

/// The friction cone of contacts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Cone {
    /// Four edges J_n ± μ J_t per contact, each f ≥ 0 (MuJoCo's default).
    #[default]
    Pyramidal,
    /// One normal and two friction rows per contact, ‖f_t‖ ≤ μ f_n.
    Elliptic,
}

/// Minimises `½ xᵀ A x + cᵀ x` over the disk `‖x‖ ≤ radius` (A 2×2
/// symmetric positive definite), by Newton's method on the multiplier of
/// the disk constraint, a fixed number of iterations so that lanes agree.
#[inline(always)]
pub fn disk_qp<T: Real>(a: [T; 3], c: [T; 2], radius: T) -> [T; 2] {
    let [a00, a01, a11] = a;
    let zero = T::zero();
    let solve = |lambda: T| {
        let (m00, m11) = (a00 + lambda, a11 + lambda);
        let det = m00 * m11 - a01 * a01;
        let inv = T::from_f64(1.0) / det;
        [
            -(m11 * c[0] - a01 * c[1]) * inv,
            -(m00 * c[1] - a01 * c[0]) * inv,
        ]
    };
    let free = solve(zero);
    let r2 = radius * radius;
    let outside = (r2 - (free[0] * free[0] + free[1] * free[1])).negative_mask();
    if !outside.any_positive() {
        return free;
    }
    // φ(λ) = 1/‖x(λ)‖ − 1/r is concave-ish and monotone: Newton from λ = 0.
    let mut lambda = zero;
    for _ in 0..12 {
        let x = solve(lambda);
        let (m00, m11) = (a00 + lambda, a11 + lambda);
        let det = m00 * m11 - a01 * a01;
        let inv = T::from_f64(1.0) / det;
        // dx/dλ = −(A + λ)⁻¹ x
        let dx = [
            -(m11 * x[0] - a01 * x[1]) * inv,
            -(m00 * x[1] - a01 * x[0]) * inv,
        ];
        let norm2 = x[0] * x[0] + x[1] * x[1];
        let norm = norm2.sqrt();
        let dnorm = (x[0] * dx[0] + x[1] * dx[1]) / norm;
        // Newton on 1/‖x‖ − 1/r (well behaved): step = (1/‖x‖ − 1/r) / (−dnorm/‖x‖²)
        let phi = T::from_f64(1.0) / norm - T::from_f64(1.0) / radius;
        let dphi = -dnorm / norm2;
        lambda = (lambda - phi / dphi).max(zero);
    }
    let x = solve(lambda);
    // Land exactly on the disk where the constraint binds.
    let norm = (x[0] * x[0] + x[1] * x[1]).sqrt();
    let scale = T::select(outside, radius / norm, T::from_f64(1.0));
    let scaled = [x[0] * scale, x[1] * scale];
    [
        T::select(outside, scaled[0], free[0]),
        T::select(outside, scaled[1], free[1]),
    ]
}

/// Projected Gauss–Seidel over `n` rows. `a` is the dense `n × n` matrix
/// `J M⁻¹ Jᵀ + R` (row-major, `stride` wide), `b = J a₀ − a_ref`; `f` holds the
/// warm start and receives the forces. Inactive lanes (`mask` 0) stay at 0.
/// `work` (at least `2 n` long) keeps the residuals `A f + b`, updated by a
/// column after each row's change (as each row's own dot product would need a
/// chain of `n` dependent additions), and the diagonal's inverse.
#[allow(clippy::too_many_arguments)]
pub fn pgs<T: Real>(
    n: usize,
    stride: usize,
    a: &[T],
    b: &[T],
    bound: &[RowBound],
    limit: &[T],
    mask: &[T],
    f: &mut [T],
    work: &mut [T],
    sweeps: usize,
) {
    let zero = T::zero();
    let (res, inv_diag) = work[..2 * n].split_at_mut(n);
    let row = |i: usize| &a[i * stride..i * stride + n];
    for i in 0..n {
        f[i] *= mask[i];
        inv_diag[i] = T::from_f64(1.0) / a[i * stride + i];
    }
    for i in 0..n {
        res[i] = row(i)
            .iter()
            .zip(&f[..n])
            .fold(b[i], |acc, (aij, fj)| aij.mul_add(*fj, acc));
    }
    // f_i changes by `delta`: every residual moves by A's column i (= row i).
    let moved = |res: &mut [T], i: usize, delta: T| {
        for (r, aij) in res.iter_mut().zip(row(i)) {
            *r = aij.mul_add(delta, *r);
        }
    };
    for _ in 0..sweeps {
        let mut i = 0;
        while i < n {
            match bound[i] {
                RowBound::EllipticNormal => {
                    // Normal with the friction held, then the friction on
                    // the disk ‖f_t‖ ≤ μ f_n with the normal held (MuJoCo's
                    // PGS does the same split).
                    let old = f[i];
                    let fnorm = (-res[i]).mul_add(inv_diag[i], old).max(zero) * mask[i];
                    f[i] = fnorm;
                    moved(res, i, fnorm - old);
                    let (t1, t2) = (i + 1, i + 2);
                    let a11 = a[t1 * stride + t1];
                    let a12 = a[t1 * stride + t2];
                    let a22 = a[t2 * stride + t2];
                    let (f1, f2) = (f[t1], f[t2]);
                    // Residual without the block's own friction.
                    let c1 = res[t1] - a11 * f1 - a12 * f2;
                    let c2 = res[t2] - a12 * f1 - a22 * f2;
                    let x = disk_qp(
                        [a11, a12, a22],
                        [c1, c2],
                        limit[i] * fnorm + T::from_f64(1e-30),
                    );
                    f[t1] = x[0] * mask[i];
                    f[t2] = x[1] * mask[i];
                    moved(res, t1, f[t1] - f1);
                    moved(res, t2, f[t2] - f2);
                    i += 3;
                }
                RowBound::EllipticFriction => i += 1,
                kind => {
                    let old = f[i];
                    let mut fi = (-res[i]).mul_add(inv_diag[i], old);
                    fi = match kind {
                        RowBound::Box => fi.max(-limit[i]).min(limit[i]),
                        _ => fi.max(zero),
                    };
                    f[i] = fi * mask[i];
                    moved(res, i, f[i] - old);
                    i += 1;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_give_mujocos_stiffness_and_damping() {
        let imp = Impedance::new(&SoftParams::default(), 0.002);
        assert!((imp.k - 1.0 / (0.95f64.powi(2) * 0.02f64.powi(2))).abs() < 1e-9);
        assert!((imp.k - 2770.083).abs() < 1e-3);
        assert!((imp.b - 2.0 / (0.95 * 0.02)).abs() < 1e-12);
        // refsafe: a time constant below two timesteps is raised.
        let fast = SoftParams {
            solref: [0.001, 1.0],
            ..Default::default()
        };
        let imp = Impedance::new(&fast, 0.005);
        assert!((imp.b - 2.0 / (0.95 * 0.01)).abs() < 1e-9);
    }

    #[test]
    fn impedance_follows_the_polynomial_sigmoid() {
        let imp = Impedance::new(&SoftParams::default(), 0.002);
        // Hand-derived: x = |r|/0.001; y = 2x² below 0.5, 1 − 2(1−x)² above.
        for (r, y) in [
            (0.0, 0.0),
            (-0.00025, 2.0 * 0.25 * 0.25),
            (-0.0005, 0.5),
            (-0.00075, 1.0 - 2.0 * 0.0625),
            (-0.002, 1.0),
        ] {
            let d: f64 = imp.impedance(r);
            assert!((d - (0.9 + 0.05 * y)).abs() < 1e-12, "r {r}: {d}");
        }
    }

    #[test]
    fn disk_qp_matches_the_projected_solution_of_an_isotropic_problem() {
        // A = 2·1: the solution is the unconstrained one (−c/2) clipped to the disk.
        let x: [f64; 2] = disk_qp([2.0, 0.0, 2.0], [-4.0, -3.0], 1.0);
        assert!(
            (x[0] - 0.8).abs() < 1e-9 && (x[1] - 0.6).abs() < 1e-9,
            "{x:?}"
        );
        // Inside the disk: untouched.
        let x: [f64; 2] = disk_qp([2.0, 0.5, 1.0], [-0.2, 0.1], 10.0);
        let det = 2.0 * 1.0 - 0.25;
        assert!((x[0] - (0.2 * 1.0 + 0.5 * 0.1) / det).abs() < 1e-12);
        // Anisotropic and binding: the KKT condition (A x + c) ∥ −x holds.
        let (a, c) = ([3.0, 1.0, 1.0], [-5.0, 1.0]);
        let x: [f64; 2] = disk_qp(a, c, 0.5);
        let g = [
            a[0] * x[0] + a[1] * x[1] + c[0],
            a[1] * x[0] + a[2] * x[1] + c[1],
        ];
        assert!(((x[0] * x[0] + x[1] * x[1]).sqrt() - 0.5).abs() < 1e-9);
        assert!(
            (g[0] * x[1] - g[1] * x[0]).abs() < 1e-7,
            "gradient not normal to the disk: {g:?} at {x:?}"
        );
        assert!(g[0] * x[0] + g[1] * x[1] < 0.0);
    }

    #[test]
    fn pgs_solves_a_small_complementarity_problem() {
        // Two rows: the first wants a positive force, the second a negative one (clamped to 0).
        let a = [2.0, 0.5, 0.5, 1.0];
        let b = [-1.0, 0.3];
        let mut f = [0.0, 0.0];
        pgs(
            2,
            2,
            &a,
            &b,
            &[RowBound::NonNegative; 2],
            &[0.0; 2],
            &[1.0; 2],
            &mut f,
            &mut [0.0; 4],
            50,
        );
        // f1 = 0, f0 = 1/2 solves 2 f0 − 1 = 0 with the second row's residual 0.25 + 0.3 > 0.
        assert!((f[0] - 0.5).abs() < 1e-12 && f[1] == 0.0, "{f:?}");
    }
}
