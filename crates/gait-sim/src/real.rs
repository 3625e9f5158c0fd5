//! The number types the simulator computes with.
//!
//! Every algorithm is written once, generic over [`Real`]: a plain `f64` or
//! `f32` (one world), or a lane pack such as [`F32x8`] (eight worlds side by
//! side, one per SIMD lane). A pack's arithmetic is element-wise, written as
//! loops over fixed-size arrays that the compiler turns into vector
//! instructions, so the same source runs one world or eight per instruction.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// The most worlds a pack holds.
pub const MAX_LANES: usize = 16;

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
    fn is_finite_lanes(self) -> [bool; MAX_LANES];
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
            fn is_finite_lanes(self) -> [bool; MAX_LANES] {
                let mut out = [true; MAX_LANES];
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

/// The element-wise arithmetic of a pack as loops over its lanes, which the
/// compiler vectorises (at most 256 bits wide on this project's targets:
/// LLVM prefers 256-bit vectors on AVX-512 parts), with the fused
/// multiply-add `$fma`.
macro_rules! lanewise_ops {
    ($ops:ident, $name:ident, $s:ty, $lanes:literal, $fma:path) => {
        mod $ops {
            use super::*;
            #[inline(always)]
            fn map2(a: $name, b: $name, f: impl Fn($s, $s) -> $s) -> $name {
                let mut out = [0.0; $lanes];
                for i in 0..$lanes {
                    out[i] = f(a.0[i], b.0[i]);
                }
                $name(out)
            }
            #[inline(always)]
            fn map(a: $name, f: impl Fn($s) -> $s) -> $name {
                let mut out = a.0;
                for v in &mut out {
                    *v = f(*v);
                }
                $name(out)
            }
            #[inline(always)]
            pub fn add(a: $name, b: $name) -> $name {
                map2(a, b, |a, b| a + b)
            }
            #[inline(always)]
            pub fn sub(a: $name, b: $name) -> $name {
                map2(a, b, |a, b| a - b)
            }
            #[inline(always)]
            pub fn mul(a: $name, b: $name) -> $name {
                map2(a, b, |a, b| a * b)
            }
            #[inline(always)]
            pub fn div(a: $name, b: $name) -> $name {
                map2(a, b, |a, b| a / b)
            }
            #[inline(always)]
            pub fn max(a: $name, b: $name) -> $name {
                map2(a, b, |a, b| if a > b { a } else { b })
            }
            #[inline(always)]
            pub fn min(a: $name, b: $name) -> $name {
                map2(a, b, |a, b| if a < b { a } else { b })
            }
            #[inline(always)]
            pub fn neg(a: $name) -> $name {
                map(a, |v| -v)
            }
            #[inline(always)]
            pub fn abs(a: $name) -> $name {
                map(a, |v| v.abs())
            }
            #[inline(always)]
            pub fn sqrt(a: $name) -> $name {
                map(a, |v| v.sqrt())
            }
            #[inline(always)]
            pub fn negative_mask(a: $name) -> $name {
                map(a, |v| if v < 0.0 { 1.0 } else { 0.0 })
            }
            #[inline(always)]
            pub fn any_positive(a: $name) -> bool {
                a.0.iter().any(|&v| v > 0.0)
            }
            #[inline(always)]
            pub fn fma(x: $name, a: $name, b: $name) -> $name {
                $fma(x, a, b)
            }
        }
    };
}

macro_rules! pack {
    ($(#[$doc:meta])* $name:ident, $s:ty, $lanes:literal, $align:literal, $sin_cos:path, $ops:ident) => {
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

        impl Add for $name {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                $ops::add(self, o)
            }
        }
        impl Sub for $name {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                $ops::sub(self, o)
            }
        }
        impl Mul for $name {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                $ops::mul(self, o)
            }
        }
        impl Div for $name {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                $ops::div(self, o)
            }
        }
        impl Neg for $name {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                $ops::neg(self)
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
                $ops::sqrt(self)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                $ops::fma(self, a, b)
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
            fn is_finite_lanes(self) -> [bool; MAX_LANES] {
                let mut out = [true; MAX_LANES];
                for i in 0..$lanes {
                    out[i] = self.0[i].is_finite();
                }
                out
            }
            #[inline(always)]
            fn negative_mask(self) -> Self {
                $ops::negative_mask(self)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                $ops::max(self, o)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                $ops::min(self, o)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                $ops::abs(self)
            }
            #[inline(always)]
            fn any_positive(self) -> bool {
                $ops::any_positive(self)
            }
        }
    };
}

pack!(
    /// Eight `f32` worlds, one per lane of a 256-bit vector.
    F32x8, f32, 8, 32, sin_cos_f32, f32x8_ops
);
lanewise_ops!(f32x8_ops, F32x8, f32, 8, fma_f32x8);
pack!(
    /// Sixteen `f32` worlds, one per lane of a 512-bit vector (AVX-512:
    /// one instruction per operation where the build targets it).
    F32x16, f32, 16, 64, sin_cos_f32, f32x16_ops
);
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
lanewise_ops!(f32x16_ops, F32x16, f32, 16, fma_f32x16);
pack!(
    /// Four `f64` worlds, one per lane of a 256-bit vector.
    F64x4, f64, 4, 32, f64::sin_cos, f64x4_ops
);
lanewise_ops!(f64x4_ops, F64x4, f64, 4, fma_f64x4);

/// F32x16's arithmetic in AVX-512 instructions: LLVM splits a 16-lane loop
/// into two 256-bit halves on these parts (it prefers 256-bit vectors), so
/// the pack would be no wider than [`F32x8`]. Each operation gives the same
/// bits as the lane loop: IEEE add, sub, mul, div and sqrt; `vmaxps` and
/// `vminps` return the second operand unless the first compares greater
/// (less), as `if a > b { a } else { b }` does.
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
mod f32x16_ops {
    use super::F32x16;
    use std::arch::x86_64::*;

    // SAFETY (every function here): the build targets AVX-512F (the cfg
    // above), and the loads and stores are unaligned ones on 16-float arrays.
    #[inline(always)]
    fn load(a: F32x16) -> __m512 {
        unsafe { _mm512_loadu_ps(a.0.as_ptr()) }
    }
    #[inline(always)]
    fn store(v: __m512) -> F32x16 {
        let mut out = [0.0f32; 16];
        unsafe { _mm512_storeu_ps(out.as_mut_ptr(), v) };
        F32x16(out)
    }
    #[inline(always)]
    pub fn add(a: F32x16, b: F32x16) -> F32x16 {
        store(unsafe { _mm512_add_ps(load(a), load(b)) })
    }
    #[inline(always)]
    pub fn sub(a: F32x16, b: F32x16) -> F32x16 {
        store(unsafe { _mm512_sub_ps(load(a), load(b)) })
    }
    #[inline(always)]
    pub fn mul(a: F32x16, b: F32x16) -> F32x16 {
        store(unsafe { _mm512_mul_ps(load(a), load(b)) })
    }
    #[inline(always)]
    pub fn div(a: F32x16, b: F32x16) -> F32x16 {
        store(unsafe { _mm512_div_ps(load(a), load(b)) })
    }
    #[inline(always)]
    pub fn max(a: F32x16, b: F32x16) -> F32x16 {
        store(unsafe { _mm512_max_ps(load(a), load(b)) })
    }
    #[inline(always)]
    pub fn min(a: F32x16, b: F32x16) -> F32x16 {
        store(unsafe { _mm512_min_ps(load(a), load(b)) })
    }
    #[inline(always)]
    pub fn neg(a: F32x16) -> F32x16 {
        // Flips the sign bit, as `-x` does (also of zeros and NaNs).
        store(unsafe {
            _mm512_castsi512_ps(_mm512_xor_si512(
                _mm512_castps_si512(load(a)),
                _mm512_set1_epi32(i32::MIN),
            ))
        })
    }
    #[inline(always)]
    pub fn abs(a: F32x16) -> F32x16 {
        store(unsafe { _mm512_abs_ps(load(a)) })
    }
    #[inline(always)]
    pub fn sqrt(a: F32x16) -> F32x16 {
        store(unsafe { _mm512_sqrt_ps(load(a)) })
    }
    #[inline(always)]
    pub fn negative_mask(a: F32x16) -> F32x16 {
        store(unsafe {
            let below = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(load(a), _mm512_setzero_ps());
            _mm512_maskz_mov_ps(below, _mm512_set1_ps(1.0))
        })
    }
    #[inline(always)]
    pub fn any_positive(a: F32x16) -> bool {
        unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(load(a), _mm512_setzero_ps()) != 0 }
    }
    #[inline(always)]
    pub fn fma(x: F32x16, a: F32x16, b: F32x16) -> F32x16 {
        store(unsafe { _mm512_fmadd_ps(load(x), load(a), load(b)) })
    }
}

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

#[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
#[inline(always)]
fn fma_f32x16(x: F32x16, a: F32x16, b: F32x16) -> F32x16 {
    F32x16(std::array::from_fn(|i| x.0[i].mul_add(a.0[i], b.0[i])))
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

    /// F32x16's operations (AVX-512 instructions where the build targets
    /// them) give, lane by lane, the bits of the scalar code F32x8's loops
    /// run, including at zeros and infinities (and NaN where the scalar
    /// code gives NaN).
    #[test]
    fn sixteen_lanes_give_the_scalar_bits() {
        let specials = [
            0.0f32,
            -0.0,
            1.0,
            -2.5,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            1e-39,
            -3.7e8,
            0.1,
            7.0,
            -1e-30,
            2.0,
            -0.0,
            5.5,
            f32::MIN_POSITIVE,
        ];
        let a = F32x16(specials);
        let b = F32x16(std::array::from_fn(|i| specials[(i * 7 + 3) % 16]));
        let c = F32x16(std::array::from_fn(|i| specials[(i * 5 + 1) % 16]));
        let same = |got: F32x16, want: &dyn Fn(usize) -> f32, what: &str| {
            for i in 0..16 {
                // A NaN's payload is not compared: the compiler's constant
                // folding of the scalar side makes other NaNs than the CPU.
                if got.0[i].is_nan() && want(i).is_nan() {
                    continue;
                }
                assert_eq!(
                    got.0[i].to_bits(),
                    want(i).to_bits(),
                    "{what} lane {i}: {} vs {}",
                    got.0[i],
                    want(i)
                );
            }
        };
        let (x, y, z) = (a.0, b.0, c.0);
        same(a + b, &|i| x[i] + y[i], "add");
        same(a - b, &|i| x[i] - y[i], "sub");
        same(a * b, &|i| x[i] * y[i], "mul");
        same(a / b, &|i| x[i] / y[i], "div");
        same(-a, &|i| -x[i], "neg");
        same(a.abs(), &|i| x[i].abs(), "abs");
        same(a.sqrt(), &|i| x[i].sqrt(), "sqrt");
        same(a.mul_add(b, c), &|i| x[i].mul_add(y[i], z[i]), "fma");
        same(a.max(b), &|i| if x[i] > y[i] { x[i] } else { y[i] }, "max");
        same(a.min(b), &|i| if x[i] < y[i] { x[i] } else { y[i] }, "min");
        let mask = |v: f32| if v < 0.0 { 1.0 } else { 0.0 };
        same(a.negative_mask(), &|i| mask(x[i]), "negative_mask");
        assert!(a.any_positive());
        assert!(!F32x16([-1.0; 16]).any_positive());
        let mut one = F32x16([f32::NAN; 16]);
        one.0[15] = 1e-20;
        assert!(one.any_positive(), "the last lane counts");
    }
}
