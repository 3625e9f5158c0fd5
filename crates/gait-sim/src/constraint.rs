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
}

/// Projected Gauss–Seidel over `n` rows. `a` is the dense `n × n` matrix
/// `J M⁻¹ Jᵀ + R` (row-major, `stride` wide), `b = J a₀ − a_ref`; `f` holds the
/// warm start and receives the forces. Inactive lanes (`mask` 0) stay at 0.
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
    sweeps: usize,
) {
    let zero = T::zero();
    for i in 0..n {
        f[i] *= mask[i];
    }
    for _ in 0..sweeps {
        for i in 0..n {
            let row = &a[i * stride..i * stride + n];
            let mut res = b[i];
            for (aij, fj) in row.iter().zip(&f[..n]) {
                res += *aij * *fj;
            }
            let mut fi = f[i] - res / row[i];
            fi = match bound[i] {
                RowBound::NonNegative => fi.max(zero),
                RowBound::Box => fi.max(-limit[i]).min(limit[i]),
            };
            f[i] = fi * mask[i];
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
            50,
        );
        // f1 = 0, f0 = 1/2 solves 2 f0 − 1 = 0 with the second row's residual 0.25 + 0.3 > 0.
        assert!((f[0] - 0.5).abs() < 1e-12 && f[1] == 0.0, "{f:?}");
    }
}
