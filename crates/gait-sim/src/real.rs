//! The number types the simulator computes with.
//!
//! Every algorithm is written once, generic over [`Real`]: a plain `f64` or
//! `f32` (one world), or a lane pack such as [`F32x8`] (eight worlds side by
//! side, one per SIMD lane). A pack's arithmetic is element-wise, written as
//! loops over fixed-size arrays that the compiler turns into vector
//! instructions, so the same source runs one world or eight per instruction.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A number, or a pack of numbers from several worlds.
pub trait Real:
    Copy
    + Send
    + Sync
    + Debug
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + 'static
{
    /// The element type: `f32` or `f64`.
    type Scalar: Scalar;
    /// Worlds per value.
    const LANES: usize;

    fn splat(s: Self::Scalar) -> Self;
    fn lane(&self, i: usize) -> Self::Scalar;
    fn set_lane(&mut self, i: usize, v: Self::Scalar);
    fn sqrt(self) -> Self;
    /// `self · a + b` with one rounding (a fused multiply-add: one
    /// instruction where the CPU has FMA, and the same result where not).
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// Sine and cosine, lane by lane.
    fn sin_cos(self) -> (Self, Self);
    /// True in every lane where the value is finite.
    fn is_finite_lanes(self) -> [bool; 16];
    /// 1 in every lane where the value is below zero, else 0.
    fn negative_mask(self) -> Self;
    fn max(self, other: Self) -> Self;
    fn min(self, other: Self) -> Self;
    fn abs(self) -> Self;
    /// True if any lane is above zero (for skipping work no world needs).
    fn any_positive(self) -> bool;

    /// `a` where `mask` is 1, `b` where it is 0.
    #[inline(always)]
    fn select(mask: Self, a: Self, b: Self) -> Self {
        b + mask * (a - b)
    }

    #[inline(always)]
    fn zero() -> Self {
        Self::splat(Self::Scalar::ZERO)
    }
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        Self::splat(Self::Scalar::of(x))
    }
}

/// `f32` or `f64`: the element type of the state buffers.
pub trait Scalar: Real<Scalar = Self> + PartialOrd {
    const ZERO: Self;
    /// The lane pack used to batch worlds of this scalar type.
    type Pack: Real<Scalar = Self>;
    fn of(x: f64) -> Self;
    fn to_f64(self) -> f64;
    fn name() -> &'static str;
}

macro_rules! impl_scalar {
    ($t:ty, $pack:ty, $name:literal) => {
        impl Real for $t {
            type Scalar = $t;
            const LANES: usize = 1;
            #[inline(always)]
            fn splat(s: $t) -> Self {
                s
            }
            #[inline(always)]
            fn lane(&self, _: usize) -> $t {
                *self
            }
            #[inline(always)]
            fn set_lane(&mut self, _: usize, v: $t) {
                *self = v;
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                <$t>::mul_add(self, a, b)
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                <$t>::sin_cos(self)
            }
            fn is_finite_lanes(self) -> [bool; 16] {
                let mut out = [true; 16];
                out[0] = self.is_finite();
                out
            }
            #[inline(always)]
            fn negative_mask(self) -> Self {
                if self < 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                if self > o {
                    self
                } else {
                    o
                }
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                if self < o {
                    self
                } else {
                    o
                }
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn any_positive(self) -> bool {
                self > 0.0
            }
        }
        impl Scalar for $t {
            const ZERO: Self = 0.0;
            type Pack = $pack;
            #[inline(always)]
            fn of(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            fn name() -> &'static str {
                $name
            }
        }
    };
}

impl_scalar!(f32, F32x8, "f32");
impl_scalar!(f64, F64x4, "f64");

macro_rules! pack {
    ($(#[$doc:meta])* $name:ident, $s:ty, $lanes:literal, $align:literal, $sin_cos:path, $fma:path) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        #[repr(C, align($align))]
        pub struct $name(pub [$s; $lanes]);

        impl Default for $name {
            #[inline(always)]
            fn default() -> Self {
                Self([0.0; $lanes])
            }
        }

        impl $name {
            #[inline(always)]
            fn map2(self, o: Self, f: impl Fn($s, $s) -> $s) -> Self {
                let mut out = [0.0; $lanes];
                for i in 0..$lanes {
                    out[i] = f(self.0[i], o.0[i]);
                }
                Self(out)
            }
        }

        impl Add for $name {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                self.map2(o, |a, b| a + b)
            }
        }
        impl Sub for $name {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                self.map2(o, |a, b| a - b)
            }
        }
        impl Mul for $name {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                self.map2(o, |a, b| a * b)
            }
        }
        impl Div for $name {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                self.map2(o, |a, b| a / b)
            }
        }
        impl Neg for $name {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                let mut out = self.0;
                for v in &mut out {
                    *v = -*v;
                }
                Self(out)
            }
        }
        impl AddAssign for $name {
            #[inline(always)]
            fn add_assign(&mut self, o: Self) {
                *self = *self + o;
            }
        }
        impl SubAssign for $name {
            #[inline(always)]
            fn sub_assign(&mut self, o: Self) {
                *self = *self - o;
            }
        }
        impl MulAssign for $name {
            #[inline(always)]
            fn mul_assign(&mut self, o: Self) {
                *self = *self * o;
            }
        }

        impl Real for $name {
            type Scalar = $s;
            const LANES: usize = $lanes;
            #[inline(always)]
            fn splat(s: $s) -> Self {
                Self([s; $lanes])
            }
            #[inline(always)]
            fn lane(&self, i: usize) -> $s {
                self.0[i]
            }
            #[inline(always)]
            fn set_lane(&mut self, i: usize, v: $s) {
                self.0[i] = v;
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                let mut out = self.0;
                for v in &mut out {
                    *v = v.sqrt();
                }
                Self(out)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                $fma(self, a, b)
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                let mut s = [0.0; $lanes];
                let mut c = [0.0; $lanes];
                for i in 0..$lanes {
                    (s[i], c[i]) = $sin_cos(self.0[i]);
                }
                (Self(s), Self(c))
            }
            fn is_finite_lanes(self) -> [bool; 16] {
                let mut out = [true; 16];
                for i in 0..$lanes {
                    out[i] = self.0[i].is_finite();
                }
                out
            }
            #[inline(always)]
            fn negative_mask(self) -> Self {
                let mut out = [0.0; $lanes];
                for i in 0..$lanes {
                    out[i] = if self.0[i] < 0.0 { 1.0 } else { 0.0 };
                }
                Self(out)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                self.map2(o, |a, b| if a > b { a } else { b })
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                self.map2(o, |a, b| if a < b { a } else { b })
            }
            #[inline(always)]
            fn abs(self) -> Self {
                let mut out = self.0;
                for v in &mut out {
                    *v = v.abs();
                }
                Self(out)
            }
            #[inline(always)]
            fn any_positive(self) -> bool {
                self.0.iter().any(|&v| v > 0.0)
            }
        }
    };
}

pack!(
    /// Eight `f32` worlds, one per lane of a 256-bit vector.
    F32x8, f32, 8, 32, sin_cos_f32, fma_f32x8
);
pack!(
    /// Four `f64` worlds, one per lane of a 256-bit vector.
    F64x4, f64, 4, 32, f64::sin_cos, fma_f64x4
);

/// The packs' fused multiply-add: one `vfmadd` where the build targets FMA
/// (a plain loop over the lanes lets the auto-vectoriser regroup lanes of
/// neighbouring packs, with shuffles), else the lanes' own `mul_add`.
#[inline(always)]
fn fma_f32x8(x: F32x8, a: F32x8, b: F32x8) -> F32x8 {
    #[cfg(all(target_arch = "x86_64", target_feature = "fma"))]
    // SAFETY: the build's target has FMA (and with it AVX); the arrays are
    // 32-byte aligned, and the unaligned load and store need no alignment anyway.
    unsafe {
        use std::arch::x86_64::*;
        let r = _mm256_fmadd_ps(
            _mm256_loadu_ps(x.0.as_ptr()),
            _mm256_loadu_ps(a.0.as_ptr()),
            _mm256_loadu_ps(b.0.as_ptr()),
        );
        let mut out = [0.0; 8];
        _mm256_storeu_ps(out.as_mut_ptr(), r);
        F32x8(out)
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "fma")))]
    F32x8(std::array::from_fn(|i| x.0[i].mul_add(a.0[i], b.0[i])))
}

#[inline(always)]
fn fma_f64x4(x: F64x4, a: F64x4, b: F64x4) -> F64x4 {
    #[cfg(all(target_arch = "x86_64", target_feature = "fma"))]
    // SAFETY: as in `fma_f32x8`.
    unsafe {
        use std::arch::x86_64::*;
        let r = _mm256_fmadd_pd(
            _mm256_loadu_pd(x.0.as_ptr()),
            _mm256_loadu_pd(a.0.as_ptr()),
            _mm256_loadu_pd(b.0.as_ptr()),
        );
        let mut out = [0.0; 4];
        _mm256_storeu_pd(out.as_mut_ptr(), r);
        F64x4(out)
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "fma")))]
    F64x4(std::array::from_fn(|i| x.0[i].mul_add(a.0[i], b.0[i])))
}

/// Branch-free single-precision sine and cosine, so that a loop over lanes
/// vectorises (the C library's `sinf` does not). Cody–Waite reduction by π/2,
/// then Cephes' minimax polynomials on [−π/4, π/4]; error about 1 ulp for
/// |x| < 10⁴ rad, which covers any joint angle.
#[inline(always)]
pub fn sin_cos_f32(x: f32) -> (f32, f32) {
    const TWO_OVER_PI: f32 = std::f32::consts::FRAC_2_PI;
    // π/2 split into three parts, the first two exact in few bits.
    const C1: f32 = 1.570_312_5;
    const C2: f32 = 4.837_513e-4;
    const C3: f32 = 7.549_79e-8;
    let j = (x * TWO_OVER_PI).round();
    let r = ((x - j * C1) - j * C2) - j * C3;
    let r2 = r * r;
    let s = r + r * r2 * (-1.666_665_5e-1 + r2 * (8.332_161e-3 + r2 * -1.951_529_6e-4));
    let c =
        1.0 - 0.5 * r2 + r2 * r2 * (4.166_664_6e-2 + r2 * (-1.388_731_6e-3 + r2 * 2.443_315_7e-5));
    // Quadrant j mod 4, as a float so that the selects vectorise.
    let quadrant = j - 4.0 * (j * 0.25).floor();
    let swap = quadrant == 1.0 || quadrant == 3.0;
    let (sin, cos) = if swap { (c, s) } else { (s, c) };
    let sin_sign = if quadrant >= 2.0 { -1.0 } else { 1.0 };
    let cos_sign = if quadrant == 1.0 || quadrant == 2.0 {
        -1.0
    } else {
        1.0
    };
    (sin * sin_sign, cos * cos_sign)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_f32_is_accurate_over_a_wide_range() {
        let mut worst = 0.0_f64;
        let mut x = -1000.0_f64;
        while x < 1000.0 {
            let (s, c) = sin_cos_f32(x as f32);
            // Compare with the f64 functions at the same f32 argument.
            let xf = x as f32 as f64;
            worst = worst
                .max((s as f64 - xf.sin()).abs())
                .max((c as f64 - xf.cos()).abs());
            x += 0.0137;
        }
        assert!(worst < 3e-7, "worst error {worst:e}");
        let (s, c) = sin_cos_f32(0.0);
        assert_eq!((s, c), (0.0, 1.0));
    }

    #[test]
    fn packs_are_elementwise() {
        let a = F32x8([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
        let b = F32x8::splat(2.0);
        assert_eq!((a * b - a).0, a.0);
        assert_eq!((a / b).lane(3), 2.0);
        // Fused: (1 + 2⁻²³)² is 1 + 2⁻²² + 2⁻⁴⁶; minus 1 + 2⁻²² leaves
        // 2⁻⁴⁶ only without the intermediate rounding.
        let x = F32x8::splat(1.0 + f32::EPSILON);
        let c = F32x8::splat(-(1.0 + 2.0 * f32::EPSILON));
        assert_eq!(x.mul_add(x, c).lane(5), 2f32.powi(-46));
        assert_eq!((x * x + c).lane(5), 0.0);
        let (s, c) = F64x4([0.0, 1.0, 2.0, 3.0]).sin_cos();
        assert_eq!(s.lane(2), 2.0_f64.sin());
        assert_eq!(c.lane(3), 3.0_f64.cos());
    }
}
