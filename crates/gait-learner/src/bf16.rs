//! Matrix products in bfloat16 with f32 accumulation: the mixed precision
//! of PyTorch's autocast, on AMX tiles (Intel Sapphire Rapids and later) or,
//! without them, on AVX512-BF16's `vdpbf16ps` (AMD Zen 4 and 5, Intel
//! Cooper Lake), chosen at run time ([`unit`]). The inputs are rounded to
//! bf16 (to nearest, ties to even) as they are packed, every product is
//! accumulated in f32, and the result is f32; weights, biases,
//! activations, gradients and Adam stay f32.
//!
//! Written by hand because no Rust crate offers AMX or AVX512-BF16 products
//! (the `gemm` crate has f32, f64 and f16 kernels only), and the AMX
//! intrinsics are not stable in Rust, so the tile instructions
//! (`ldtilecfg`, `tilezero`, `tileloadd`, `tdpbf16ps`, `tilestored`,
//! `tilerelease`) are inline assembly; AVX512-BF16's are stable intrinsics.
//!
//! Both kernels compute a 32 × 32 block of the product from the same packs:
//! the left factor 32 rows at a time, the right one `KC` of the inner
//! dimension at a time, both in AMX's pair-interleaved layout (two
//! neighbouring values of the inner dimension in one 32-bit word, which is
//! also what one lane of `vdpbf16ps` multiplies), zero-padded to whole
//! tiles. AMX takes the block as four 16 × 16 f32 tiles from two 16 × 32
//! bf16 tiles of each factor per 32 of the inner dimension; AVX512-BF16 as
//! four passes of 8 rows, each row's pair broadcast against the right
//! factor's 32 columns in two registers. The two units round their dot
//! products differently, so their results differ in the last bits.

use crate::matmul::Shared;
pub use crate::matmul::{Epilogue, View};
use std::cell::RefCell;
use std::sync::OnceLock;

/// The inner dimension packed at once: a 512 × 512 right factor is 512 KB
/// of bf16, in the L2 cache of any AMX core.
const KC: usize = 512;
/// Bytes of one tile (16 rows × 64 bytes) and its bf16 count.
const TILE_U16: usize = 512;

/// What multiplies bf16 here.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unit {
    /// AMX-BF16 tiles: 1024 flops per cycle per core.
    Amx,
    /// AVX512-BF16's `vdpbf16ps`: 32 products and sums per instruction,
    /// twice an f32 FMA's.
    Avx512Bf16,
}

/// The unit bf16 products run on: AMX where the CPU and OS have it, else
/// AVX512-BF16, else none (the learner then runs f32).
pub fn unit() -> Option<Unit> {
    static UNIT: OnceLock<Option<Unit>> = OnceLock::new();
    *UNIT.get_or_init(|| {
        if amx_available() {
            Some(Unit::Amx)
        } else if avx512_bf16_available() {
            Some(Unit::Avx512Bf16)
        } else {
            None
        }
    })
}

/// Whether bf16 products run here (on either unit).
pub fn available() -> bool {
    unit().is_some()
}

/// Whether this CPU and OS run AMX-BF16: cpuid says so and Linux grants the
/// process its tile-data state (asked once per process).
pub fn amx_available() -> bool {
    static AVAILABLE: OnceLock<bool> = OnceLock::new();
    *AVAILABLE.get_or_init(detect)
}

/// Whether this CPU runs AVX512-BF16 (and the AVX-512 it builds on).
pub fn avx512_bf16_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512bf16")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
fn detect() -> bool {
    use std::arch::x86_64::{__cpuid_count, __get_cpuid_max};
    if __get_cpuid_max(0).0 < 7 {
        return false;
    }
    let leaf7 = __cpuid_count(7, 0);
    let (amx_bf16, amx_tile) = ((leaf7.edx >> 22) & 1 == 1, (leaf7.edx >> 24) & 1 == 1);
    amx_bf16 && amx_tile && request_tile_data()
}

#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
fn detect() -> bool {
    false
}

/// `arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)`: Linux gives a
/// process the 8 KB of tile state only when asked (since 5.16).
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
fn request_tile_data() -> bool {
    const SYS_ARCH_PRCTL: i64 = 158;
    const ARCH_REQ_XCOMP_PERM: i64 = 0x1023;
    const XFEATURE_XTILEDATA: i64 = 18;
    let ret: i64;
    // SAFETY: a syscall that reads two integers and changes only the
    // process's permitted xsave features.
    unsafe {
        std::arch::asm!(
            "syscall",
            inlateout("rax") SYS_ARCH_PRCTL => ret,
            in("rdi") ARCH_REQ_XCOMP_PERM,
            in("rsi") XFEATURE_XTILEDATA,
            lateout("rcx") _,
            lateout("r11") _,
            options(nostack)
        );
    }
    ret == 0
}

/// `x` rounded to bf16, to nearest with ties to even (NaN stays NaN), in
/// the high half of the word (the low half zero). Branch-free, so that
/// loops over rows vectorise.
#[inline(always)]
fn round_high(x: f32) -> u32 {
    let u = x.to_bits();
    let rounded = u.wrapping_add(0x7fff + ((u >> 16) & 1)) & 0xffff_0000;
    let quiet = (u | 0x0040_0000) & 0xffff_0000;
    if x.is_nan() {
        quiet
    } else {
        rounded
    }
}

/// `x` rounded to bf16, to nearest with ties to even (NaN stays NaN).
#[inline(always)]
pub fn to_bf16(x: f32) -> u16 {
    (round_high(x) >> 16) as u16
}

/// The f32 value of a bf16.
#[inline(always)]
pub fn from_bf16(x: u16) -> f32 {
    f32::from_bits((x as u32) << 16)
}

// The right factor of a product that brings none packed, per thread
// (grown, never shrunk: no allocation once warm). The left factor's panels
// are packed on the stack ([`A_PACK`]), so that pool threads allocate nothing.
thread_local! {
    static PACK_B: RefCell<PackedB> = const { RefCell::new(PackedB::new()) };
}

/// bf16 numbers of one 32-row panel of the left factor over `KC` of the
/// inner dimension (32 KB).
const A_PACK: usize = KC / 32 * 2 * TILE_U16;

/// A right factor (k × n) packed for [`matmul_packed`]: every `KC` chunk
/// of the inner dimension in AMX's layout ([`pack_b`]). A network packs
/// its weights once per update and multiplies many row blocks by them.
#[derive(Clone, Debug, Default)]
pub struct PackedB {
    data: Vec<u16>,
    k: usize,
    n: usize,
}

impl PackedB {
    pub const fn new() -> Self {
        Self {
            data: Vec::new(),
            k: 0,
            n: 0,
        }
    }

    /// Packs `rhs` (k × n), reusing the buffer.
    pub fn pack(&mut self, rhs: View<'_>, k: usize, n: usize) {
        assert!(k == 0 || n == 0 || rhs.data.len() > (k - 1) * rhs.rs + (n - 1) * rhs.cs);
        (self.k, self.n) = (k, n);
        self.data.resize(Self::chunk_len(n, KC) * k.div_ceil(KC), 0);
        let mut k0 = 0;
        while k0 < k {
            let kc = KC.min(k - k0);
            let at = Self::chunk_len(n, KC) * (k0 / KC);
            pack_b(&mut self.data[at..], rhs, k0, kc, n);
            k0 += kc;
        }
    }

    /// bf16 numbers of a chunk of `kc` of the inner dimension.
    fn chunk_len(n: usize, kc: usize) -> usize {
        n.div_ceil(32) * kc.div_ceil(32) * 2 * TILE_U16
    }

    /// The chunk from inner index `k0` (a multiple of `KC`).
    fn chunk(&self, k0: usize) -> &[u16] {
        let at = Self::chunk_len(self.n, KC) * (k0 / KC);
        &self.data[at..at + Self::chunk_len(self.n, KC.min(self.k - k0))]
    }
}

/// `dst (m×n, row stride dst_rs) = [dst +] lhs (m×k) · rhs (k×n)` in bf16
/// with f32 accumulation, on `threads` threads (over 32-row panels), then
/// `epilogue` ([`Epilogue`]).
///
/// # Panics
/// If neither unit is available ([`available`]) or a view is too short.
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    dst_rs: usize,
    accumulate: bool,
    lhs: View<'_>,
    rhs: View<'_>,
    epilogue: Option<Epilogue<'_>>,
    threads: usize,
) {
    PACK_B.with_borrow_mut(|b| {
        b.pack(rhs, k, n);
        matmul_packed(m, dst, dst_rs, accumulate, lhs, b, epilogue, threads);
    });
}

/// [`matmul`] by a right factor packed before (its k × n), then `epilogue`.
#[allow(clippy::too_many_arguments)]
pub fn matmul_packed(
    m: usize,
    dst: &mut [f32],
    dst_rs: usize,
    accumulate: bool,
    lhs: View<'_>,
    rhs: &PackedB,
    epilogue: Option<Epilogue<'_>>,
    threads: usize,
) {
    let unit = unit().expect("neither AMX-BF16 nor AVX512-BF16 is available");
    let amx = unit == Unit::Amx;
    let (n, k) = (rhs.n, rhs.k);
    if m == 0 || n == 0 {
        return;
    }
    assert!(dst.len() > (m - 1) * dst_rs + n - 1);
    if k == 0 {
        for i in 0..m {
            let row = &mut dst[i * dst_rs..i * dst_rs + n];
            if !accumulate {
                row.fill(0.0);
            }
            if let Some(f) = epilogue {
                f(0, row);
            }
        }
        return;
    }
    assert!(lhs.data.len() > (m - 1) * lhs.rs + (k - 1) * lhs.cs);
    let (panels, col_blocks) = (m.div_ceil(32), n.div_ceil(32));
    let dst_view = Shared::new(dst);
    let mut k0 = 0;
    while k0 < k {
        let kc = KC.min(k - k0);
        let kb = kc.div_ceil(32);
        let (b, add) = (rhs.chunk(k0), accumulate || k0 > 0);
        let last = (k0 + kc == k).then_some(epilogue).flatten();
        // One 32-row panel of the product, for this chunk of the inner dimension.
        let panel = |p: usize, a: &mut [u16; A_PACK]| {
            pack_a(a, lhs, p * 32, m, k0, kc);
            let mut c = CBlock([0.0; 1024]);
            if amx {
                // SAFETY: AMX is available (the unit).
                unsafe { configure_tiles() };
            }
            for jb in 0..col_blocks {
                let bp = &b[jb * kb * 2 * TILE_U16..(jb + 1) * kb * 2 * TILE_U16];
                // SAFETY: both packs hold kb pairs of whole tiles; the unit
                // is available (and AMX's tiles configured above).
                unsafe {
                    if amx {
                        kernel(a.as_ptr(), bp.as_ptr(), kb, &mut c);
                    } else {
                        kernel_avx512(a.as_ptr(), bp.as_ptr(), kb, &mut c);
                    }
                }
                let (rows, cols) = ((m - p * 32).min(32), (n - jb * 32).min(32));
                for r in 0..rows {
                    let at = (p * 32 + r) * dst_rs + jb * 32;
                    // SAFETY: panels write disjoint rows, in bounds (asserted above).
                    let out = unsafe { dst_view.range(at, cols) };
                    let src = &c.0[r * 32..r * 32 + cols];
                    if add {
                        for (o, s) in out.iter_mut().zip(src) {
                            *o += s;
                        }
                    } else {
                        out.copy_from_slice(src);
                    }
                    if let Some(f) = last {
                        f(jb * 32, out);
                    }
                }
            }
            if amx {
                // SAFETY: configured above.
                unsafe { release_tiles() };
            }
        };
        // Panels in one contiguous group per thread, each with its pack on
        // the stack (the numbers do not depend on the grouping).
        let groups = threads.clamp(1, panels);
        let per = panels.div_ceil(groups);
        let group = |g: usize| {
            let mut a = [0u16; A_PACK];
            for p in g * per..((g + 1) * per).min(panels) {
                panel(p, &mut a);
            }
        };
        if groups > 1 {
            use rayon::prelude::*;
            (0..groups).into_par_iter().for_each(group);
        } else {
            group(0);
        }
        k0 += kc;
    }
}

/// A 32 × 32 f32 block of the product, tile-aligned.
#[repr(C, align(64))]
struct CBlock([f32; 1024]);

/// Rows `i0..i0 + 32` of `lhs` (of `m`), inner indices `k0..k0 + kc`, as
/// `kb` pairs of 16 × 32 bf16 tiles (rows 0–15, then 16–31), zero-padded.
fn pack_a(dst: &mut [u16], lhs: View<'_>, i0: usize, m: usize, k0: usize, kc: usize) {
    let rows = m.saturating_sub(i0).min(32);
    dst[..kc.div_ceil(32) * 2 * TILE_U16].fill(0);
    // Row r of the panel is row r % 16 of the tile pair's tile r / 16:
    // element (r, k) sits at (k / 32) · 1024 + r · 32 + k % 32.
    if lhs.cs == 1 {
        // Each source row read from start to end, as the prefetcher likes.
        for r in 0..rows {
            let start = (i0 + r) * lhs.rs + k0;
            for (t, src) in lhs.data[start..start + kc].chunks(32).enumerate() {
                let at = t * 2 * TILE_U16 + r * 32;
                for (out, x) in dst[at..at + src.len()].iter_mut().zip(src) {
                    *out = to_bf16(*x);
                }
            }
        }
    } else {
        // A transposed source: two of its rows (our columns k, k + 1) at a
        // time, read contiguously, rounded together into the 32-bit pairs a
        // tile row holds, each pair then stored to its row.
        let words = as_words(&mut dst[..kc.div_ceil(32) * 2 * TILE_U16]);
        let mut pairs = [0u32; 32];
        for pair in 0..kc.div_ceil(2) {
            let even = (k0 + 2 * pair) * lhs.cs + i0 * lhs.rs;
            let has_odd = 2 * pair + 1 < kc;
            if lhs.rs == 1 && has_odd {
                // The common case (dZᵀ of a weight gradient): contiguous, vectorised.
                let e = &lhs.data[even..even + rows];
                let o = &lhs.data[even + lhs.cs..even + lhs.cs + rows];
                for ((w, x), y) in pairs.iter_mut().zip(e).zip(o) {
                    *w = (round_high(*x) >> 16) | round_high(*y);
                }
            } else {
                for (r, w) in pairs[..rows].iter_mut().enumerate() {
                    let low = round_high(lhs.data[even + r * lhs.rs]) >> 16;
                    let high = if has_odd {
                        round_high(lhs.data[even + lhs.cs + r * lhs.rs])
                    } else {
                        0
                    };
                    *w = low | high;
                }
            }
            // Word (r, pair) of the panel: tile pair pair / 16, row r, word pair % 16.
            let at = (pair / 16) * TILE_U16 + pair % 16;
            for (r, w) in pairs[..rows].iter().enumerate() {
                words[at + r * 16] = *w;
            }
        }
    }
}

/// Inner indices `k0..k0 + kc` of `rhs` (k × n), every column, in AMX's
/// layout for the right factor: per 32 columns and per 32 of the inner
/// dimension two tiles (columns 0–15, 16–31), each row p holding the pairs
/// (k = 2p, 2p + 1) of its 16 columns side by side, one 32-bit word a pair;
/// zero-padded.
fn pack_b(dst: &mut [u16], rhs: View<'_>, k0: usize, kc: usize, n: usize) {
    let (kb, col_blocks) = (kc.div_ceil(32), n.div_ceil(32));
    let words: &mut [u32] = as_words(&mut dst[..col_blocks * kb * 2 * TILE_U16]);
    words.fill(0);
    if rhs.rs == 1 && rhs.cs != 1 {
        // A transposed source (a weight matrix W for x Wᵀ): column j of the
        // factor is row j of W, so read each such row from start to end,
        // its pairs rounded together, and store each pair to its tile row.
        let pairs = kc / 2;
        for j in 0..n {
            let (jb, half, jj) = (j / 32, (j % 32) / 16, j % 16);
            let row = &rhs.data[j * rhs.cs + k0..j * rhs.cs + k0 + kc];
            let base = (jb * kb * 2 + half) * (TILE_U16 / 2) + jj;
            for (pair, xy) in row.chunks_exact(2).enumerate() {
                let (t, p) = (pair / 16, pair % 16);
                words[base + t * TILE_U16 + p * 16] = (round_high(xy[0]) >> 16) | round_high(xy[1]);
            }
            if kc % 2 == 1 {
                let (t, p) = (pairs / 16, pairs % 16);
                words[base + t * TILE_U16 + p * 16] = round_high(row[kc - 1]) >> 16;
            }
        }
        return;
    }
    for pair in 0..kc.div_ceil(2) {
        let (t, p) = (pair / 16, pair % 16);
        let (even, odd) = (k0 + 2 * pair, k0 + 2 * pair + 1);
        let has_odd = 2 * pair + 1 < kc;
        for jb in 0..col_blocks {
            for half in 0..2 {
                let j0 = jb * 32 + half * 16;
                let cols = n.saturating_sub(j0).min(16);
                if cols == 0 {
                    continue;
                }
                let at = ((jb * kb + t) * 2 + half) * (TILE_U16 / 2) + p * 16;
                let out = &mut words[at..at + cols];
                if rhs.cs == 1 {
                    let e = &rhs.data[even * rhs.rs + j0..even * rhs.rs + j0 + cols];
                    if has_odd {
                        let o = &rhs.data[odd * rhs.rs + j0..odd * rhs.rs + j0 + cols];
                        for ((w, x), y) in out.iter_mut().zip(e).zip(o) {
                            *w = (round_high(*x) >> 16) | round_high(*y);
                        }
                    } else {
                        for (w, x) in out.iter_mut().zip(e) {
                            *w = round_high(*x) >> 16;
                        }
                    }
                } else {
                    for (jj, w) in out.iter_mut().enumerate() {
                        let j = (j0 + jj) * rhs.cs;
                        let x = round_high(rhs.data[even * rhs.rs + j]) >> 16;
                        let y = if has_odd {
                            round_high(rhs.data[odd * rhs.rs + j])
                        } else {
                            0
                        };
                        *w = x | y;
                    }
                }
            }
        }
    }
}

/// The bf16 buffer as 32-bit words (little-endian: the first bf16 of a
/// pair in the low half, as AMX reads it).
fn as_words(x: &mut [u16]) -> &mut [u32] {
    // SAFETY: any bit pattern is a u32; the asserts check the alignment.
    let (head, words, tail) = unsafe { x.align_to_mut::<u32>() };
    assert!(
        head.is_empty() && tail.is_empty(),
        "a pack is word-aligned and even"
    );
    words
}

/// Loads this thread's tile configuration: palette 1, eight tiles of 16
/// rows × 64 bytes. It costs about as much as a few 32 × 32 blocks, so it
/// is done once per panel, not per block; [`release_tiles`] ends it.
///
/// # Safety
/// AMX must be available.
#[cfg(target_arch = "x86_64")]
unsafe fn configure_tiles() {
    #[repr(C, align(64))]
    struct Config([u8; 64]);
    let mut cfg = Config([0; 64]);
    cfg.0[0] = 1;
    for t in 0..8 {
        cfg.0[16 + 2 * t] = 64;
        cfg.0[48 + t] = 16;
    }
    std::arch::asm!("ldtilecfg [{cfg}]", cfg = in(reg) cfg.0.as_ptr(), options(nostack));
}

/// # Safety
/// After [`configure_tiles`] on this thread.
#[cfg(target_arch = "x86_64")]
unsafe fn release_tiles() {
    std::arch::asm!("tilerelease", options(nostack, nomem));
}

/// `c = Σ_t A_t · B_t` over `kb` steps: A's and B's two tiles per step
/// adjacent in their packs (see [`pack_a`], [`pack_b`]).
///
/// # Safety
/// The tiles configured ([`configure_tiles`]); `a` and `b` must hold
/// `kb · 2` tiles each.
#[cfg(target_arch = "x86_64")]
unsafe fn kernel(a: *const u16, b: *const u16, kb: usize, c: &mut CBlock) {
    let base = c.0.as_mut_ptr();
    std::arch::asm!(
        "tilezero tmm0",
        "tilezero tmm1",
        "tilezero tmm2",
        "tilezero tmm3",
        // Loads interleaved with the products, so that each load waits
        // only for the product that last read its tile (tiles are not
        // renamed), while the others run.
        "2:",
        "tileloadd tmm4, [{a} + {s}*1]",
        "tileloadd tmm6, [{b} + {s}*1]",
        "tdpbf16ps tmm0, tmm4, tmm6",
        "tileloadd tmm7, [{b} + {s}*1 + 1024]",
        "tdpbf16ps tmm1, tmm4, tmm7",
        "tileloadd tmm5, [{a} + {s}*1 + 1024]",
        "tdpbf16ps tmm2, tmm5, tmm6",
        "tdpbf16ps tmm3, tmm5, tmm7",
        "add {a}, 2048",
        "add {b}, 2048",
        "dec {n}",
        "jnz 2b",
        "tilestored [{c0} + {cs}*1], tmm0",
        "tilestored [{c1} + {cs}*1], tmm1",
        "tilestored [{c2} + {cs}*1], tmm2",
        "tilestored [{c3} + {cs}*1], tmm3",
        a = inout(reg) a => _,
        b = inout(reg) b => _,
        n = inout(reg) kb => _,
        s = in(reg) 64usize,
        cs = in(reg) 128usize,
        c0 = in(reg) base,
        c1 = in(reg) base.add(16),
        c2 = in(reg) base.add(16 * 32),
        c3 = in(reg) base.add(16 * 32 + 16),
        options(nostack)
    );
}

/// [`kernel`] on AVX512-BF16: `c = Σ_t A_t · B_t` from the same packs, in
/// four passes of 8 rows. Per pair of the inner dimension, the right
/// factor's 32 columns are two registers (row p of its two tiles), each of
/// the 8 rows' pair is broadcast, and `vdpbf16ps` adds both products of
/// every lane to its accumulator: 16 accumulators, two operands and a
/// broadcast in 32 registers.
///
/// # Safety
/// AVX512-BF16 must be available; `a` and `b` must hold `kb · 2` tiles each.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bf16")]
unsafe fn kernel_avx512(a: *const u16, b: *const u16, kb: usize, c: &mut CBlock) {
    use std::arch::x86_64::*;
    // Words: a pair of bf16, the first in the low half.
    let (a, b) = (a as *const u32, b as *const u32);
    const TILE_WORDS: usize = TILE_U16 / 2;
    for g in 0..4 {
        let mut acc = [[_mm512_setzero_ps(); 2]; 8];
        for t in 0..kb {
            // Tile pair t: A's rows g·8.. (16 words a row), B's two tiles.
            let at = a.add(t * 2 * TILE_WORDS + g * 8 * 16);
            let bt = b.add(t * 2 * TILE_WORDS);
            for p in 0..16 {
                let b0: __m512bh = std::mem::transmute(_mm512_loadu_si512(bt.add(p * 16).cast()));
                let b1: __m512bh =
                    std::mem::transmute(_mm512_loadu_si512(bt.add(TILE_WORDS + p * 16).cast()));
                for (r, acc) in acc.iter_mut().enumerate() {
                    let x: __m512bh =
                        std::mem::transmute(_mm512_set1_epi32(*at.add(r * 16 + p) as i32));
                    acc[0] = _mm512_dpbf16_ps(acc[0], x, b0);
                    acc[1] = _mm512_dpbf16_ps(acc[1], x, b1);
                }
            }
        }
        for (r, acc) in acc.iter().enumerate() {
            let row = c.0.as_mut_ptr().add((g * 8 + r) * 32);
            _mm512_storeu_ps(row, acc[0]);
            _mm512_storeu_ps(row.add(16), acc[1]);
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
unsafe fn kernel_avx512(_: *const u16, _: *const u16, _: usize, _: &mut CBlock) {
    unreachable!("AVX512-BF16 is x86_64 only")
}

#[cfg(not(target_arch = "x86_64"))]
unsafe fn configure_tiles() {}
#[cfg(not(target_arch = "x86_64"))]
unsafe fn release_tiles() {}
#[cfg(not(target_arch = "x86_64"))]
unsafe fn kernel(_: *const u16, _: *const u16, _: usize, _: &mut CBlock) {
    unreachable!("AMX is x86_64 only")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(seed: &mut u64) -> f32 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        (*seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
    }

    #[test]
    fn bf16_rounds_to_nearest_even() {
        // 1 + 2⁻⁸ lies halfway between 1 and 1 + 2⁻⁷: ties go to the even 1.
        assert_eq!(to_bf16(1.0 + 1.0 / 256.0), to_bf16(1.0));
        // Just above halfway rounds up.
        assert_eq!(
            from_bf16(to_bf16(1.0 + 1.0 / 256.0 + 1e-6)),
            1.0 + 1.0 / 128.0
        );
        // 1 + 3·2⁻⁸ is halfway between 1 + 2⁻⁷ (odd) and 1 + 2⁻⁶: up to even.
        assert_eq!(from_bf16(to_bf16(1.0 + 3.0 / 256.0)), 1.0 + 2.0 / 128.0);
        assert_eq!(from_bf16(to_bf16(-2.5)), -2.5);
        assert!(from_bf16(to_bf16(f32::NAN)).is_nan());
    }

    /// Every shape class (edges of tiles, of 32-blocks, several KC chunks,
    /// transposed views, accumulation) against a product in f64 of the
    /// inputs rounded to bf16, which AMX multiplies exactly.
    #[test]
    fn products_match_f64_of_the_rounded_inputs() {
        let Some(unit) = unit() else {
            eprintln!("neither AMX-BF16 nor AVX512-BF16 here: skipped");
            return;
        };
        eprintln!("bf16 products on {unit:?}");
        let mut seed = 11u64;
        for &(m, n, k, transposed, accumulate, threads) in &[
            (1, 1, 1, false, false, 1),
            (17, 13, 5, false, false, 1),
            (32, 32, 32, false, true, 1),
            (70, 45, 100, true, false, 2),
            (40, 20, 33, true, false, 1),
            (64, 17, 1027, true, true, 1),
            (33, 300, 1100, false, true, 2),
            (256, 48, 1300, true, true, 1),
        ] {
            let a: Vec<f32> = (0..m * k).map(|_| noise(&mut seed)).collect();
            let b: Vec<f32> = (0..k * n).map(|_| noise(&mut seed)).collect();
            let init: Vec<f32> = (0..m * n).map(|_| noise(&mut seed)).collect();
            // Transposed: A stored k × m, B stored n × k.
            let (lhs, rhs) = if transposed {
                (
                    View {
                        data: &a,
                        rs: 1,
                        cs: m,
                    },
                    View {
                        data: &b,
                        rs: 1,
                        cs: k,
                    },
                )
            } else {
                (
                    View {
                        data: &a,
                        rs: k,
                        cs: 1,
                    },
                    View {
                        data: &b,
                        rs: n,
                        cs: 1,
                    },
                )
            };
            let mut dst = init.clone();
            matmul(m, n, k, &mut dst, n, accumulate, lhs, rhs, None, threads);
            let r = |x: f32| from_bf16(to_bf16(x)) as f64;
            let mut worst = 0.0f64;
            for i in 0..m {
                for j in 0..n {
                    let mut want: f64 = (0..k)
                        .map(|q| {
                            r(lhs.data[i * lhs.rs + q * lhs.cs])
                                * r(rhs.data[q * rhs.rs + j * rhs.cs])
                        })
                        .sum();
                    if accumulate {
                        want += init[i * n + j] as f64;
                    }
                    worst = worst.max((dst[i * n + j] as f64 - want).abs());
                }
            }
            // f32 accumulation of k products of size ≤ 0.25.
            let tolerance = 1e-6 * (k as f64).max(1.0);
            assert!(
                worst < tolerance,
                "{m}×{n}×{k} (transposed {transposed}): off by {worst:e}"
            );
        }
    }
}
