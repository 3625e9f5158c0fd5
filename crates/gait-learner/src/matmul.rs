//! f32 matrix products whose every result is one fixed sum, on any CPU.
//!
//! `dst[i][j] = [dst[i][j] +] Σ_k lhs[i][k] · rhs[k][j]` is computed as one
//! chain of fused multiply-adds in ascending `k`, from `dst[i][j]` (or 0):
//! `acc ← fma(lhs[i][k], rhs[k][j], acc)`. However the product is split
//! (tiles of rows and columns, blocks of `k` whose partial chains are kept
//! in `dst` and resumed exactly, rows shared between threads) and however
//! wide the vector unit (AVX2's 8 lanes, AVX-512's 16), each element sees
//! the same operations in the same order, so a training run gives the same
//! numbers bit for bit on every machine and at every thread count of a
//! product.
//!
//! Written by hand because a general GEMM (the `gemm` crate, which gait
//! used before) chooses its micro-tiles and its blocks of `k` from the
//! CPU's vector width and cache sizes and adds each block's partial sum
//! into the output: the same run then differed in the ninth digit between
//! an AVX-512 machine and an AVX2 one, and diverged from there.
//!
//! The kernel: tiles of `MR` rows × `NR` columns, their accumulators in
//! registers for a block of `KC` values of `k`, the right factor read in
//! panels of `NR` columns (in place where its rows are contiguous, else
//! packed once per product into a buffer each thread keeps).

use std::cell::RefCell;

/// Rows of a tile (6 × 16 accumulators: 12 AVX2 registers).
const MR: usize = 6;
/// Columns of a tile: one AVX-512 register, two AVX2 ones.
const NR: usize = 16;
/// Values of `k` per block: a block's rows of both factors stay in L2.
const KC: usize = 256;
/// Rows of the left factor per pass over the panels.
const MC: usize = 16 * MR;
/// The fewest rows a thread takes of a product shared between threads
/// (as the learner's row blocks: below it, one thread does it all and
/// rayon is not asked, which would allocate from outside its pool).
const MIN_TASK_ROWS: usize = 256;

/// A matrix view: element (r, c) at `data[r * rs + c * cs]`.
#[derive(Clone, Copy)]
pub struct View<'a> {
    pub data: &'a [f32],
    pub rs: usize,
    pub cs: usize,
}

thread_local! {
    /// The right factor's packed panels (grows to the largest product a
    /// thread has made, then is reused: no allocation per product).
    static PANELS: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// `dst (m×n, row stride dst_rs) = [dst +] lhs (m×k) · rhs (k×n)`, each
/// element one fused multiply-add chain in ascending `k` (the module's
/// note); rows shared between up to `threads` threads.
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
    threads: usize,
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(dst.len() >= (m - 1) * dst_rs + n, "dst too short");
    assert!(
        k == 0 || lhs.data.len() > (m - 1) * lhs.rs + (k - 1) * lhs.cs,
        "lhs too short"
    );
    assert!(
        k == 0 || rhs.data.len() > (k - 1) * rhs.rs + (n - 1) * rhs.cs,
        "rhs too short"
    );
    if !accumulate {
        for row in dst.chunks_mut(dst_rs).take(m) {
            row[..n].fill(0.0);
        }
    }
    if k == 0 {
        return;
    }
    // The right factor in panels of NR columns, k rows each: in place when
    // a panel's rows are contiguous, else packed (zero-padded to NR).
    let direct = rhs.cs == 1;
    let packed_len = if direct {
        // Only a last, partial panel is packed.
        if n.is_multiple_of(NR) {
            0
        } else {
            k * NR
        }
    } else {
        n.div_ceil(NR) * k * NR
    };
    PANELS.with(|cell| {
        let mut panels = cell.borrow_mut();
        if panels.len() < packed_len {
            panels.resize(packed_len, 0.0);
        }
        pack_rhs(&mut panels[..packed_len], rhs, k, n, direct);
        let panels = &panels[..packed_len];
        let b = Panels {
            rhs,
            packed: panels,
            k,
            n,
            direct,
        };
        let tasks = threads.min(m / MIN_TASK_ROWS).max(1);
        if tasks > 1 {
            use rayon::prelude::*;
            let per = m.div_ceil(tasks);
            let out = SharedRows(dst.as_mut_ptr(), dst.len());
            (0..tasks).into_par_iter().for_each(|t| {
                let i0 = t * per;
                let rows = per.min(m - i0);
                // SAFETY: tasks write disjoint rows.
                let dst = unsafe { out.rows(i0 * dst_rs, (rows - 1) * dst_rs + n) };
                multiply_rows(i0, rows, dst, dst_rs, lhs, &b);
            });
        } else {
            multiply_rows(0, m, dst, dst_rs, lhs, &b);
        }
    });
}

/// The right factor as panels of `NR` columns.
struct Panels<'a> {
    rhs: View<'a>,
    /// The packed panels (all of them, or the last partial one when direct).
    packed: &'a [f32],
    k: usize,
    n: usize,
    direct: bool,
}

impl Panels<'_> {
    /// Panel `p` as its first row and the stride between its rows: `NR`
    /// values of columns `p·NR..` in each.
    #[inline(always)]
    fn panel(&self, p: usize) -> (&[f32], usize) {
        let j0 = p * NR;
        if self.direct && j0 + NR <= self.n {
            (&self.rhs.data[j0..], self.rhs.rs)
        } else {
            let q = if self.direct { 0 } else { p };
            (&self.packed[q * self.k * NR..(q + 1) * self.k * NR], NR)
        }
    }
}

/// Copies the right factor's panels that are not read in place.
fn pack_rhs(out: &mut [f32], rhs: View<'_>, k: usize, n: usize, direct: bool) {
    let first = if direct { n / NR } else { 0 };
    for (q, p) in (first..n.div_ceil(NR)).enumerate() {
        let j0 = p * NR;
        let width = NR.min(n - j0);
        for kk in 0..k {
            let row = &mut out[(q * k + kk) * NR..][..NR];
            for c in 0..width {
                row[c] = rhs.data[kk * rhs.rs + (j0 + c) * rhs.cs];
            }
            row[width..].fill(0.0);
        }
    }
}

/// Rows `i0..i0 + rows` of the product into `dst` (their rows only).
fn multiply_rows(
    i0: usize,
    rows: usize,
    dst: &mut [f32],
    dst_rs: usize,
    lhs: View<'_>,
    b: &Panels<'_>,
) {
    let panels = b.n.div_ceil(NR);
    for k0 in (0..b.k).step_by(KC) {
        let k1 = (k0 + KC).min(b.k);
        // MC rows at a time, so that their block of the left factor stays
        // in L2 while every panel passes over it.
        for c0 in (0..rows).step_by(MC) {
            let c1 = (c0 + MC).min(rows);
            for p in 0..panels {
                let j0 = p * NR;
                let width = NR.min(b.n - j0);
                let mut r = c0;
                while r < c1 {
                    let t = &mut Tile {
                        dst: &mut *dst,
                        dst_rs,
                        r,
                        j0,
                        width,
                        lhs,
                        li: i0 + r,
                        b,
                        p,
                        ks: k0..k1,
                    };
                    r += match c1 - r {
                        1 => t.run::<1>(),
                        2 => t.run::<2>(),
                        3 => t.run::<3>(),
                        4 => t.run::<4>(),
                        5 => t.run::<5>(),
                        _ => t.run::<MR>(),
                    };
                }
            }
        }
    }
}

/// One tile's rows and columns over one block of `k`.
struct Tile<'a, 'b> {
    dst: &'a mut [f32],
    dst_rs: usize,
    /// The tile's first row in `dst`, and in `lhs`.
    r: usize,
    li: usize,
    j0: usize,
    width: usize,
    lhs: View<'a>,
    b: &'a Panels<'b>,
    p: usize,
    ks: std::ops::Range<usize>,
}

impl Tile<'_, '_> {
    /// Resumes `R` rows' chains from `dst`, runs them through the block and
    /// stores them back; returns `R`.
    #[inline(always)]
    fn run<const R: usize>(&mut self) -> usize {
        let mut acc = [[0.0f32; NR]; R];
        for (i, a) in acc.iter_mut().enumerate() {
            let at = (self.r + i) * self.dst_rs + self.j0;
            a[..self.width].copy_from_slice(&self.dst[at..at + self.width]);
        }
        let (l, rs, cs) = (self.lhs.data, self.lhs.rs, self.lhs.cs);
        let (panel, stride) = self.b.panel(self.p);
        let (k0, k1) = (self.ks.start, self.ks.end);
        // Every index below is in bounds: the panel holds rows k0..k1 of NR
        // values at `stride`, and lhs rows li..li + R at columns k0..k1
        // (checked once here, not per multiply-add).
        assert!(k1 > k0 && panel.len() >= (k1 - 1) * stride + NR);
        assert!(l.len() > (self.li + R - 1) * rs + (k1 - 1) * cs);
        let (bp, lp) = (panel.as_ptr(), l.as_ptr());
        for kk in k0..k1 {
            // SAFETY: the asserts above.
            let b: [f32; NR] = unsafe { std::ptr::read_unaligned(bp.add(kk * stride).cast()) };
            for (i, a) in acc.iter_mut().enumerate() {
                let x = unsafe { *lp.add((self.li + i) * rs + kk * cs) };
                for c in 0..NR {
                    a[c] = x.mul_add(b[c], a[c]);
                }
            }
        }
        for (i, a) in acc.iter().enumerate() {
            let at = (self.r + i) * self.dst_rs + self.j0;
            self.dst[at..at + self.width].copy_from_slice(&a[..self.width]);
        }
        R
    }
}

/// A raw view of `dst` that tasks write disjoint rows of.
#[derive(Clone, Copy)]
struct SharedRows(*mut f32, usize);
unsafe impl Send for SharedRows {}
unsafe impl Sync for SharedRows {}
impl SharedRows {
    /// SAFETY: callers take disjoint ranges at any one time.
    #[allow(clippy::mut_from_ref)]
    unsafe fn rows(&self, start: usize, len: usize) -> &mut [f32] {
        assert!(start + len <= self.1);
        std::slice::from_raw_parts_mut(self.0.add(start), len)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(len: usize, seed: u64) -> Vec<f32> {
        let mut s = seed;
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 40) as f32 / (1u64 << 23) as f32 - 1.0
            })
            .collect()
    }

    /// The definition, element by element.
    #[allow(clippy::too_many_arguments)]
    fn chain(
        m: usize,
        n: usize,
        k: usize,
        dst: &mut [f32],
        dst_rs: usize,
        accumulate: bool,
        l: View<'_>,
        r: View<'_>,
    ) {
        for i in 0..m {
            for j in 0..n {
                let mut acc = if accumulate { dst[i * dst_rs + j] } else { 0.0 };
                for kk in 0..k {
                    acc = l.data[i * l.rs + kk * l.cs].mul_add(r.data[kk * r.rs + j * r.cs], acc);
                }
                dst[i * dst_rs + j] = acc;
            }
        }
    }

    /// Every layout the learner multiplies in (row-major, and either factor
    /// transposed), at sizes with partial tiles, panels and blocks of k,
    /// at 1 and 3 threads: bit for bit the one chain per element, and
    /// within f32's rounding of the f64 product.
    #[test]
    fn every_element_is_one_fma_chain_whatever_the_split() {
        for &(m, n, k) in &[
            (1, 1, 1),
            (7, 12, 90),
            (13, 17, 5),
            (64, 128, 90),
            (130, 33, 600),
            (600, 20, 40),
            (12, 90, 1000),
            (5, 3, 0),
        ] {
            for (l_t, r_t) in [(false, false), (true, false), (false, true)] {
                let l = values(m * k.max(1), 1 + m as u64);
                let r = values(k.max(1) * n, 2 + n as u64);
                let lv = if l_t {
                    View {
                        data: &l,
                        rs: 1,
                        cs: m,
                    }
                } else {
                    View {
                        data: &l,
                        rs: k,
                        cs: 1,
                    }
                };
                let rv = if r_t {
                    View {
                        data: &r,
                        rs: 1,
                        cs: k,
                    }
                } else {
                    View {
                        data: &r,
                        rs: n,
                        cs: 1,
                    }
                };
                for accumulate in [false, true] {
                    let start = values(m * (n + 3), 9);
                    let mut want = start.clone();
                    chain(m, n, k, &mut want, n + 3, accumulate, lv, rv);
                    for threads in [1, 3] {
                        let mut got = start.clone();
                        matmul(m, n, k, &mut got, n + 3, accumulate, lv, rv, threads);
                        // Bit for bit, the padding between rows included
                        // (untouched).
                        assert!(
                            got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()),
                            "{m}×{n}×{k} transposed {l_t}/{r_t} accumulate {accumulate} threads {threads}"
                        );
                    }
                    // Against f64: the error of a k-term f32 sum.
                    for i in 0..m {
                        for j in 0..n {
                            let mut exact = if accumulate {
                                start[i * (n + 3) + j] as f64
                            } else {
                                0.0
                            };
                            for kk in 0..k {
                                exact += lv.data[i * lv.rs + kk * lv.cs] as f64
                                    * rv.data[kk * rv.rs + j * rv.cs] as f64;
                            }
                            let e = (want[i * (n + 3) + j] as f64 - exact).abs();
                            assert!(
                                e <= 1e-6 * (k as f64 + 1.0),
                                "{e} at {i},{j} of {m}×{n}×{k}"
                            );
                        }
                    }
                }
            }
        }
    }
}
