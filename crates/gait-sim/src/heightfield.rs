//! A height field: ground as a regular grid of heights, shared by every
//! world, in MuJoCo's conventions so that a field exported to MJCF is the
//! same surface (`mjc_ConvexHField`, `mj_rayHfield`, the renderer):
//!
//! - columns run along x, rows along y, stored row-major: sample (r, c)
//!   is `heights[r * cols + c]`, at `(x0 + c·s, y0 + r·s)`;
//! - each cell is split into two triangles along its diagonal from
//!   (c, r) to (c + 1, r + 1), and the surface is flat on each triangle.
//!
//! Queries outside the grid see the edge extended outwards.

use std::ops::RangeInclusive;
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum HeightFieldError {
    #[error("a height field needs at least 2 × 2 samples, got {rows} × {cols}")]
    TooSmall { rows: usize, cols: usize },
    #[error("{rows} × {cols} samples need {expected} heights, got {got}")]
    Length {
        rows: usize,
        cols: usize,
        expected: usize,
        got: usize,
    },
    #[error("the sample spacing must be positive and finite, got {0}")]
    Spacing(f64),
    #[error("height {index} (row {row}, column {col}) is not finite")]
    NotFinite {
        index: usize,
        row: usize,
        col: usize,
    },
}

/// Ground heights on a regular grid (m).
#[derive(Clone, Debug, PartialEq)]
pub struct HeightField {
    rows: usize,
    cols: usize,
    spacing: f64,
    origin: [f64; 2],
    heights: Vec<f32>,
    /// Per block (as `block_top`), which of the edges leaving each of its
    /// samples are ridges (the two triangles that share the edge fold down
    /// on both sides): bit 12 rr + 3 cc + b for the sample at row rr and
    /// column cc of the block, b 0 the edge to (r, c + 1), 1 to (r + 1, c),
    /// 2 the diagonal to (r + 1, c + 1). One word a block: a geom's square
    /// reads one to four of them (a 5 MB grid's are 0.6 MB), where a byte a
    /// sample took a cache line a row.
    ridge_bits: Vec<u64>,
    /// The highest sample of each block of `BLOCK × BLOCK` samples
    /// (row-major, `block_cols` a row): the broad phase's bound, read in
    /// one to four loads instead of a scan of every sample under a geom.
    block_top: Vec<f32>,
    /// The lowest sample of each block: where it equals the highest over
    /// the blocks under a geom, the ground there is level.
    block_low: Vec<f32>,
    block_rows: usize,
    block_cols: usize,
    /// 1 / (spacing · BLOCK): world metres to block indices.
    block_inv: f64,
    /// Per block, the planar region it belongs to (an index into
    /// `planes`), or [`NOT_PLANAR`]: its samples, and those of the row
    /// and column after it (the far corners of its cells), lie on the
    /// region's plane ([`planar_tol`]): a ramp, a slope, a tread.
    block_region: Vec<u32>,
    /// Each planar region's plane.
    planes: Vec<Plane>,
    /// 1 / spacing: the lookups multiply, as a division costs ten times more.
    inv_spacing: f64,
}

/// Samples on a side of a block of [`HeightField`]'s `block_top`.
const BLOCK: usize = 4;

/// Points per pass of [`HeightField::heights_at`]: one AVX-512 register of
/// f64s.
pub const HEIGHTS_CHUNK: usize = 8;

/// The triangle of a cell with corner heights `[h00, h10, h01, h11]` ((c, r),
/// (c+1, r), (c, r+1), (c+1, r+1)) under the point at fractions (u, v):
/// the height there and the rises per cell along x and y. Below the
/// diagonal (u ≥ v) the triangle is (c, r), (c+1, r), (c+1, r+1); above
/// it, (c, r), (c+1, r+1), (c, r+1).
#[inline(always)]
fn on_triangle([h00, h10, h01, h11]: [f64; 4], u: f64, v: f64) -> (f64, f64, f64) {
    // Selects, not a branch: the batched lookup vectorises them.
    let below = u >= v;
    let du = if below { h10 - h00 } else { h11 - h01 };
    let dv = if below { h11 - h10 } else { h01 - h00 };
    (h00 + du * u + dv * v, du, dv)
}

/// A block in no planar region.
const NOT_PLANAR: u32 = u32::MAX;

/// How far (m) a triangle's far vertex must lie below its neighbour's
/// plane for their shared edge to be a ridge: stair and obstacle edges and
/// bumps, not the float rounding of a plane.
pub const RIDGE_FOLD: f64 = 1e-4;

/// How far (m) a sample at height `h` may lie from a plane and count as
/// on it: a micrometre, and the few `f32` roundings a plane's heights and
/// the plane fitted to them carry (12 µm at 12 m). Below [`RIDGE_FOLD`],
/// so planar ground has no ridges.
pub fn planar_tol(h: f64) -> f64 {
    (1e-6 + 8.0 * f64::from(f32::EPSILON) * h.abs()).min(0.5 * RIDGE_FOLD)
}

/// A plane z = `height` + `slope` · (x, y) in the world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Plane {
    /// Its height over the world's origin (m).
    pub height: f64,
    /// (∂z/∂x, ∂z/∂y).
    pub slope: [f64; 2],
    /// Its upward unit normal (kept: the collision reads it per geom).
    pub normal: [f64; 3],
}

impl Plane {
    pub fn new(height: f64, slope: [f64; 2]) -> Self {
        let [gx, gy] = slope;
        let inv = 1.0 / (1.0 + gx * gx + gy * gy).sqrt();
        Self {
            height,
            slope,
            normal: [-gx * inv, -gy * inv, inv],
        }
    }

    /// Its height over (x, y) (m).
    #[inline]
    pub fn at(&self, x: f64, y: f64) -> f64 {
        self.height + self.slope[0] * x + self.slope[1] * y
    }
}

/// Where a point falls on the grid: its cell, the position inside it
/// (0 ≤ u, v ≤ 1 along x and y), and the triangle.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Cell {
    r: usize,
    c: usize,
    u: f64,
    v: f64,
}

impl HeightField {
    /// A field of `rows × cols` heights (row-major, rows along y), sample
    /// (0, 0) at `origin`, `spacing` apart in x and y.
    pub fn new(
        rows: usize,
        cols: usize,
        spacing: f64,
        origin: [f64; 2],
        heights: Vec<f32>,
    ) -> Result<Self, HeightFieldError> {
        if rows < 2 || cols < 2 {
            return Err(HeightFieldError::TooSmall { rows, cols });
        }
        if heights.len() != rows * cols {
            return Err(HeightFieldError::Length {
                rows,
                cols,
                expected: rows * cols,
                got: heights.len(),
            });
        }
        if !(spacing > 0.0 && spacing.is_finite()) {
            return Err(HeightFieldError::Spacing(spacing));
        }
        if let Some(index) = heights.iter().position(|h| !h.is_finite()) {
            return Err(HeightFieldError::NotFinite {
                index,
                row: index / cols,
                col: index % cols,
            });
        }
        let mut field = Self {
            rows,
            cols,
            spacing,
            origin,
            heights,
            ridge_bits: Vec::new(),
            block_top: Vec::new(),
            block_low: Vec::new(),
            block_rows: rows.div_ceil(BLOCK),
            block_cols: cols.div_ceil(BLOCK),
            block_inv: 1.0 / (spacing * BLOCK as f64),
            block_region: Vec::new(),
            planes: Vec::new(),
            inv_spacing: 1.0 / spacing,
        };
        (field.block_top, field.block_low) = field.find_block_bounds();
        field.ridge_bits = vec![0; field.block_top.len()];
        for (k, &flags) in field.find_ridges().iter().enumerate() {
            let (r, c) = (k / cols, k % cols);
            let bit = 12 * (r % BLOCK) + 3 * (c % BLOCK);
            field.ridge_bits[(r / BLOCK) * field.block_cols + c / BLOCK] |= u64::from(flags) << bit;
        }
        (field.block_region, field.planes) = field.find_planar_regions();
        Ok(field)
    }

    /// The samples of block (br, bc) with the row and column after it:
    /// rows, then columns (first, last).
    fn block_samples(&self, br: usize, bc: usize) -> ([usize; 2], [usize; 2]) {
        let (r0, c0) = (br * BLOCK, bc * BLOCK);
        let (r1, c1) = (
            (r0 + BLOCK).min(self.rows - 1),
            (c0 + BLOCK).min(self.cols - 1),
        );
        ([r0, r1], [c0, c1])
    }

    /// Whether every sample of block (br, bc) (with the row and column
    /// after it) lies on `plane`.
    fn block_on(&self, br: usize, bc: usize, plane: &Plane) -> bool {
        let ([r0, r1], [c0, c1]) = self.block_samples(br, bc);
        let s = self.spacing;
        (r0..=r1).all(|r| {
            (c0..=c1).all(|c| {
                let h = f64::from(self.heights[r * self.cols + c]);
                let (x, y) = (self.origin[0] + c as f64 * s, self.origin[1] + r as f64 * s);
                (h - plane.at(x, y)).abs() <= planar_tol(h)
            })
        })
    }

    /// The planar regions (see `block_region`): from each block not yet
    /// in one that is planar, the plane through three of its corners,
    /// grown over the neighbouring blocks that lie on that same plane.
    /// Each block is checked against its region's first plane, so that
    /// no tolerance adds up across a region.
    fn find_planar_regions(&self) -> (Vec<u32>, Vec<Plane>) {
        let (rows, cols) = (self.block_rows, self.block_cols);
        let mut region = vec![NOT_PLANAR; rows * cols];
        let mut planes = Vec::new();
        let mut tried = vec![false; rows * cols];
        let mut todo = Vec::new();
        for start in 0..rows * cols {
            if tried[start] {
                continue;
            }
            tried[start] = true;
            let (br, bc) = (start / cols, start % cols);
            let ([r0, r1], [c0, c1]) = self.block_samples(br, bc);
            // A block of one row or column (the last, on some grids) has
            // no cells of its own to span a plane.
            if r1 == r0 || c1 == c0 {
                continue;
            }
            let (s, h) = (self.spacing, |r: usize, c: usize| {
                f64::from(self.heights[r * self.cols + c])
            });
            let gx = (h(r0, c1) - h(r0, c0)) / ((c1 - c0) as f64 * s);
            let gy = (h(r1, c0) - h(r0, c0)) / ((r1 - r0) as f64 * s);
            let (x0, y0) = (
                self.origin[0] + c0 as f64 * s,
                self.origin[1] + r0 as f64 * s,
            );
            let plane = Plane::new(h(r0, c0) - gx * x0 - gy * y0, [gx, gy]);
            if !self.block_on(br, bc, &plane) {
                continue;
            }
            let id = planes.len() as u32;
            planes.push(plane);
            region[start] = id;
            todo.push(start);
            while let Some(k) = todo.pop() {
                let (br, bc) = (k / cols, k % cols);
                let next = [
                    (br > 0).then(|| k - cols),
                    (br + 1 < rows).then(|| k + cols),
                    (bc > 0).then(|| k - 1),
                    (bc + 1 < cols).then(|| k + 1),
                ];
                for n in next.into_iter().flatten() {
                    if region[n] == NOT_PLANAR && self.block_on(n / cols, n % cols, &plane) {
                        region[n] = id;
                        tried[n] = true;
                        todo.push(n);
                    }
                }
            }
        }
        (region, planes)
    }

    /// Each block's highest and lowest sample (see `block_top`).
    fn find_block_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        let mut tops = vec![f32::MIN; self.block_rows * self.block_cols];
        let mut lows = vec![f32::MAX; self.block_rows * self.block_cols];
        for (r, row) in self.heights.chunks_exact(self.cols).enumerate() {
            for (c, &h) in row.iter().enumerate() {
                let k = (r / BLOCK) * self.block_cols + c / BLOCK;
                tops[k] = tops[k].max(h);
                lows[k] = lows[k].min(h);
            }
        }
        (tops, lows)
    }

    /// Each sample's ridge flags (see `ridge_bits`). An edge is a ridge when the
    /// far vertex of each triangle beside it lies below the other
    /// triangle's plane by more than [`RIDGE_FOLD`].
    fn find_ridges(&self) -> Vec<u8> {
        let (rows, cols) = (self.rows as isize, self.cols as isize);
        let at = |r: isize, c: isize| -> Option<[f64; 3]> {
            (0..rows).contains(&r).then_some(())?;
            (0..cols).contains(&c).then_some(())?;
            Some([c as f64, r as f64, self.sample(r as usize, c as usize)])
        };
        // The height at q's (x, y) of the plane through a, b, p, in grid units.
        let plane_at = |a: [f64; 3], b: [f64; 3], p: [f64; 3], q: [f64; 3]| {
            let (u, v) = ([b[0] - a[0], b[1] - a[1]], [p[0] - a[0], p[1] - a[1]]);
            let det = u[0] * v[1] - u[1] * v[0];
            let (wx, wy) = (q[0] - a[0], q[1] - a[1]);
            let s = (wx * v[1] - wy * v[0]) / det;
            let t = (u[0] * wy - u[1] * wx) / det;
            a[2] + s * (b[2] - a[2]) + t * (p[2] - a[2])
        };
        let ridge = |a, b, p: Option<[f64; 3]>, q: Option<[f64; 3]>| match (p, q) {
            (Some(p), Some(q)) => {
                plane_at(a, b, p, q) - q[2] > RIDGE_FOLD && plane_at(a, b, q, p) - p[2] > RIDGE_FOLD
            }
            _ => false,
        };
        let mut flags = vec![0u8; self.rows * self.cols];
        for r in 0..rows {
            for c in 0..cols {
                let a = at(r, c).expect("in the grid");
                let mut f = 0u8;
                // Along x: the triangles (c, r) (c+1, r) (c+1, r+1) above and
                // (c, r−1) (c+1, r) (c, r) below.
                if let Some(b) = at(r, c + 1) {
                    f |= u8::from(ridge(a, b, at(r + 1, c + 1), at(r - 1, c)));
                }
                // Along y: (c, r) (c+1, r+1) (c, r+1) on the +x side and
                // (c−1, r) (c, r) (c, r+1) on the −x side.
                if let Some(b) = at(r + 1, c) {
                    f |= u8::from(ridge(a, b, at(r + 1, c + 1), at(r, c - 1))) << 1;
                }
                // The diagonal of cell (r, c), between its two triangles.
                if let Some(b) = at(r + 1, c + 1) {
                    f |= u8::from(ridge(a, b, at(r, c + 1), at(r + 1, c))) << 2;
                }
                flags[(r * cols + c) as usize] = f;
            }
        }
        flags
    }

    /// Every ridge edge with an end in the cells a square of half-side
    /// `radius` around (x, y) overlaps, as its two end points (m).
    pub fn ridges_near(&self, x: f64, y: f64, radius: f64, mut f: impl FnMut([f64; 3], [f64; 3])) {
        let s = self.spacing;
        // One sample further back: edges that start there reach into the square.
        let ([r0, r1], [c0, c1]) = self.samples_near(x, y, radius);
        let (r0, c0) = (r0.saturating_sub(1), c0.saturating_sub(1));
        // Most ground has no ridges: look at the blocks' words first.
        let (bc0, bc1) = (c0 / BLOCK, c1 / BLOCK);
        let ridged = (r0 / BLOCK..=r1 / BLOCK).any(|br| {
            self.ridge_bits[br * self.block_cols..][bc0..=bc1]
                .iter()
                .any(|&w| w != 0)
        });
        if !ridged {
            return;
        }
        let point = |r: usize, c: usize| {
            [
                self.origin[0] + c as f64 * s,
                self.origin[1] + r as f64 * s,
                f64::from(self.heights[r * self.cols + c]),
            ]
        };
        // Row by row, and along a row sample by sample and edge by edge, as
        // the words' bits run.
        for r in r0..=r1 {
            let words = &self.ridge_bits[(r / BLOCK) * self.block_cols..];
            for (bc, &word) in (bc0..=bc1).zip(&words[bc0..=bc1]) {
                let row = (word >> (12 * (r % BLOCK))) & 0xfff;
                // The row's columns of this block within c0..=c1.
                let first = c0.max(bc * BLOCK) - bc * BLOCK;
                let last = c1.min(bc * BLOCK + BLOCK - 1) - bc * BLOCK;
                let mut bits = row & ((1u64 << (3 * last + 3)) - (1u64 << (3 * first)));
                while bits != 0 {
                    let k = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let (c, (dr, dc)) = (bc * BLOCK + k / 3, [(0, 1), (1, 0), (1, 1)][k % 3]);
                    f(point(r, c), point(r + dr, c + dc));
                }
            }
        }
    }

    /// A flat field at height `z` over `[x0, x1] × [y0, y1]`.
    pub fn flat(x: [f64; 2], y: [f64; 2], spacing: f64, z: f32) -> Result<Self, HeightFieldError> {
        let cols = ((x[1] - x[0]) / spacing).round() as usize + 1;
        let rows = ((y[1] - y[0]) / spacing).round() as usize + 1;
        Self::new(rows, cols, spacing, [x[0], y[0]], vec![z; rows * cols])
    }

    pub fn rows(&self) -> usize {
        self.rows
    }
    pub fn cols(&self) -> usize {
        self.cols
    }
    pub fn spacing(&self) -> f64 {
        self.spacing
    }
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }
    /// The far corner: the position of sample (rows − 1, cols − 1).
    pub fn extent(&self) -> [f64; 2] {
        [
            self.origin[0] + (self.cols - 1) as f64 * self.spacing,
            self.origin[1] + (self.rows - 1) as f64 * self.spacing,
        ]
    }
    /// Row-major heights (m), rows along y.
    pub fn heights(&self) -> &[f32] {
        &self.heights
    }
    /// Sample (r, c), clamped to the grid.
    pub fn sample(&self, r: usize, c: usize) -> f64 {
        let (r, c) = (r.min(self.rows - 1), c.min(self.cols - 1));
        f64::from(self.heights[r * self.cols + c])
    }
    /// The lowest and highest sample (m).
    pub fn range(&self) -> [f64; 2] {
        self.heights
            .iter()
            .fold([f64::MAX, f64::MIN], |[lo, hi], &h| {
                [lo.min(f64::from(h)), hi.max(f64::from(h))]
            })
    }

    fn cell(&self, x: f64, y: f64) -> Cell {
        let (c, u) = self.along(x, self.origin[0], self.cols);
        let (r, v) = self.along(y, self.origin[1], self.rows);
        Cell { r, c, u, v }
    }

    /// The cell index and the fraction within it of coordinate `p` along
    /// an axis from `origin` with `n` samples, clamped to the grid.
    #[inline(always)]
    fn along(&self, p: f64, origin: f64, n: usize) -> (usize, f64) {
        let t = ((p - origin) * self.inv_spacing).clamp(0.0, (n - 1) as f64);
        // The last sample belongs to the last cell (u = 1).
        let i = (t.floor() as usize).min(n - 2);
        (i, t - i as f64)
    }

    /// The plane of the triangle under (x, y): height there and the slopes
    /// (∂z/∂x, ∂z/∂y).
    fn plane(&self, x: f64, y: f64) -> (f64, [f64; 2]) {
        let Cell { r, c, u, v } = self.cell(x, y);
        let h00 = self.sample(r, c);
        let h10 = self.sample(r, c + 1);
        let h01 = self.sample(r + 1, c);
        let h11 = self.sample(r + 1, c + 1);
        let (h, du, dv) = on_triangle([h00, h10, h01, h11], u, v);
        (h, [du * self.inv_spacing, dv * self.inv_spacing])
    }

    /// The surface's height under (x, y) (m).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        self.plane(x, y).0
    }

    /// The surface's heights under many points: `out[k] = height(xs[k],
    /// ys[k])`, the same numbers. A height scan asks for hundreds of points
    /// per world and step; taken [`HEIGHTS_CHUNK`] at a time through fixed
    /// arrays, the cell arithmetic and the interpolation are straight-line
    /// loops the compiler vectorises, and only the four sample loads stay
    /// scalar.
    pub fn heights_at(&self, xs: &[f64], ys: &[f64], out: &mut [f64]) {
        assert!(
            xs.len() == out.len() && ys.len() == out.len(),
            "heights_at: {} xs, {} ys, {} outputs",
            xs.len(),
            ys.len(),
            out.len()
        );
        let chunks = xs
            .chunks(HEIGHTS_CHUNK)
            .zip(ys.chunks(HEIGHTS_CHUNK))
            .zip(out.chunks_mut(HEIGHTS_CHUNK));
        for ((xs, ys), out) in chunks {
            if let (Ok(xs), Ok(ys), Ok(out)) = (xs.try_into(), ys.try_into(), out.try_into()) {
                self.heights_chunk(xs, ys, out);
            } else {
                for ((&x, &y), h) in xs.iter().zip(ys).zip(out) {
                    *h = self.height(x, y);
                }
            }
        }
    }

    /// [`HeightField::heights_at`] on one full chunk: [`HeightField::cell`]
    /// and [`HeightField::plane`]'s arithmetic, lane by lane.
    fn heights_chunk(
        &self,
        xs: &[f64; HEIGHTS_CHUNK],
        ys: &[f64; HEIGHTS_CHUNK],
        out: &mut [f64; HEIGHTS_CHUNK],
    ) {
        let (mut at, mut u, mut v) = (
            [0usize; HEIGHTS_CHUNK],
            [0.0; HEIGHTS_CHUNK],
            [0.0; HEIGHTS_CHUNK],
        );
        for k in 0..HEIGHTS_CHUNK {
            let (c, uk) = self.along(xs[k], self.origin[0], self.cols);
            let (r, vk) = self.along(ys[k], self.origin[1], self.rows);
            (at[k], u[k], v[k]) = (r * self.cols + c, uk, vk);
        }
        // The cell's corners: (r, c), (r, c+1), (r+1, c), (r+1, c+1); the
        // cell is inside the grid (r ≤ rows − 2, c ≤ cols − 2), as `sample`
        // would clamp it.
        let mut h = [[0.0; HEIGHTS_CHUNK]; 4];
        for k in 0..HEIGHTS_CHUNK {
            let corners = &self.heights[at[k]..at[k] + self.cols + 2];
            h[0][k] = f64::from(corners[0]);
            h[1][k] = f64::from(corners[1]);
            h[2][k] = f64::from(corners[self.cols]);
            h[3][k] = f64::from(corners[self.cols + 1]);
        }
        for k in 0..HEIGHTS_CHUNK {
            out[k] = on_triangle([h[0][k], h[1][k], h[2][k], h[3][k]], u[k], v[k]).0;
        }
    }

    /// The surface's height and its upward unit normal under (x, y).
    pub fn height_and_normal(&self, x: f64, y: f64) -> (f64, [f64; 3]) {
        let (h, [gx, gy]) = self.plane(x, y);
        let inv = 1.0 / (1.0 + gx * gx + gy * gy).sqrt();
        (h, [-gx * inv, -gy * inv, inv])
    }

    /// The point of the surface nearest to `center`, among the triangles
    /// of the cells under a disc of `reach` around it: the signed distance
    /// from `center` (negative below the surface), the unit normal from the
    /// surface towards `center`, and the surface point. For a sphere of
    /// radius ≤ `reach` this is its exact contact with the surface (as
    /// MuJoCo's convex collider finds per prism, the deepest of them).
    pub fn nearest(&self, center: [f64; 3], reach: f64) -> Nearest {
        let [x, y, z] = center;
        let (h, n) = self.height_and_normal(x, y);
        if z <= h {
            // Below the surface: out along the normal of the triangle above.
            let depth = (z - h) * n[2];
            let point = [x - depth * n[0], y - depth * n[1], z - depth * n[2]];
            return Nearest {
                distance: depth,
                normal: n,
                point,
            };
        }
        self.nearest_on_plane(center, reach, h, n)
            .unwrap_or_else(|| self.nearest_by_search(center, reach, h, n))
    }

    /// [`HeightField::nearest`] above a surface that is locally planar or
    /// convex (no sample within reach rises above the plane under the
    /// centre), when the foot of the perpendicular falls on that same
    /// triangle: then the foot is the nearest point, as the surface is
    /// nowhere nearer than its plane. `None` elsewhere.
    fn nearest_on_plane(
        &self,
        center: [f64; 3],
        reach: f64,
        h: f64,
        n: [f64; 3],
    ) -> Option<Nearest> {
        let [x, y, z] = center;
        let depth = (z - h) * n[2];
        let foot = [x - depth * n[0], y - depth * n[1], z - depth * n[2]];
        (self.same_triangle([x, y], [foot[0], foot[1]]) && !self.rises_above(x, y, h, n, reach))
            .then_some(Nearest {
                distance: depth,
                normal: n,
                point: foot,
            })
    }

    /// [`HeightField::nearest`] above the surface by a search of every
    /// triangle of the cells under the disc (`h`, `n`: the height and
    /// normal under the centre).
    fn nearest_by_search(&self, center: [f64; 3], reach: f64, h: f64, n: [f64; 3]) -> Nearest {
        let [x, y, z] = center;
        let (s, inv) = (self.spacing, self.inv_spacing);
        let index =
            |p: f64, o: f64, n: usize| ((p - o) * inv).floor().clamp(0.0, (n - 2) as f64) as usize;
        let (c0, c1) = (
            index(x - reach, self.origin[0], self.cols),
            index(x + reach, self.origin[0], self.cols),
        );
        let (r0, r1) = (
            index(y - reach, self.origin[1], self.rows),
            index(y + reach, self.origin[1], self.rows),
        );
        let mut best = (f64::MAX, [x, y, h]);
        for r in r0..=r1 {
            for c in c0..=c1 {
                let corner = |dr: usize, dc: usize| {
                    [
                        self.origin[0] + (c + dc) as f64 * s,
                        self.origin[1] + (r + dr) as f64 * s,
                        self.sample(r + dr, c + dc),
                    ]
                };
                let (p00, p10, p01, p11) = (corner(0, 0), corner(0, 1), corner(1, 0), corner(1, 1));
                for tri in [[p00, p10, p11], [p00, p11, p01]] {
                    let q = closest_on_triangle(center, tri);
                    let d2 = dist2(center, q);
                    if d2 < best.0 {
                        best = (d2, q);
                    }
                }
            }
        }
        let (d2, point) = best;
        let distance = d2.sqrt();
        let normal = if distance > 1e-12 {
            [
                (x - point[0]) / distance,
                (y - point[1]) / distance,
                (z - point[2]) / distance,
            ]
        } else {
            n
        };
        Nearest {
            distance,
            normal,
            point,
        }
    }

    /// Whether two points fall on the same triangle of the same cell.
    fn same_triangle(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let (ca, cb) = (self.cell(a[0], a[1]), self.cell(b[0], b[1]));
        ca.r == cb.r && ca.c == cb.c && (ca.u >= ca.v) == (cb.u >= cb.v)
    }

    /// Whether a sample of the cells under a square of half-side `reach`
    /// around (x, y) lies above the plane through (x, y, h) with upward
    /// unit normal `n`.
    fn rises_above(&self, x: f64, y: f64, h: f64, n: [f64; 3], reach: f64) -> bool {
        let ([r0, r1], [c0, c1]) = self.samples_near(x, y, reach);
        let (gx, gy) = (-n[0] / n[2], -n[1] / n[2]);
        let s = self.spacing;
        (r0..=r1).any(|r| {
            let dy = self.origin[1] + r as f64 * s - y;
            (c0..=c1).any(|c| {
                let dx = self.origin[0] + c as f64 * s - x;
                f64::from(self.heights[r * self.cols + c]) > h + gx * dx + gy * dy
            })
        })
    }

    /// The rows and columns (first, last) of the samples at the corners
    /// of the cells a square of half-side `radius` around (x, y) overlaps.
    fn samples_near(&self, x: f64, y: f64, radius: f64) -> ([usize; 2], [usize; 2]) {
        let inv = self.inv_spacing;
        let index =
            |p: f64, o: f64, n: usize| ((p - o) * inv).floor().clamp(0.0, (n - 1) as f64) as usize;
        let span = |p: f64, o: f64, n: usize| {
            [
                index(p - radius, o, n),
                (index(p + radius, o, n) + 1).min(n - 1),
            ]
        };
        (
            span(y, self.origin[1], self.rows),
            span(x, self.origin[0], self.cols),
        )
    }

    /// The highest sample of the cells a disc of `radius` around (x, y)
    /// overlaps (m): an upper bound of the surface there, for a broad phase.
    pub fn max_near(&self, x: f64, y: f64, radius: f64) -> f64 {
        self.sample_bounds(x, y, radius).0
    }

    /// The highest and lowest sample of the cells a disc of `radius`
    /// around (x, y) overlaps (m).
    fn sample_bounds(&self, x: f64, y: f64, radius: f64) -> (f64, f64) {
        let ([r0, r1], [c0, c1]) = self.samples_near(x, y, radius);
        let (mut top, mut low) = (f32::MIN, f32::MAX);
        for r in r0..=r1 {
            for &h in &self.heights[r * self.cols + c0..=r * self.cols + c1] {
                // Comparisons, not `f32::max`: the heights are finite (checked
                // in `new`), so the NaN handling `max` compiles to is dead
                // weight here, and it was most of this loop's time on a slope.
                top = if h > top { h } else { top };
                low = if h < low { h } else { low };
            }
        }
        (f64::from(top), f64::from(low))
    }

    /// An upper bound of the surface under a disc of `radius` around
    /// (x, y) (m), at least [`HeightField::max_near`]: for a wide disc the
    /// highest block the disc's samples fall in, cheaper and looser, for
    /// the broad phase.
    #[inline]
    pub fn top_near(&self, x: f64, y: f64, radius: f64) -> f64 {
        self.bounds_near(x, y, radius).0
    }

    /// [`HeightField::top_near`], and a lower bound of the surface there:
    /// where the two are equal, the ground under the disc is level at that
    /// height, exactly. For a disc of up to a cell's radius (a foot, a
    /// shin), the bounds are the highest and lowest corner of the cells
    /// under it, so that a foot finds level ground on a stair's tread;
    /// beyond, the highest and lowest block.
    #[inline]
    pub fn bounds_near(&self, x: f64, y: f64, radius: f64) -> (f64, f64) {
        if radius <= self.spacing {
            return self.sample_bounds(x, y, radius);
        }
        let (rows, cols) = self.blocks_under(x, y, radius);
        let (mut top, mut low) = (f32::MIN, f32::MAX);
        for br in rows {
            let row = br * self.block_cols..;
            for (&t, &l) in self.block_top[row.clone()][cols.clone()]
                .iter()
                .zip(&self.block_low[row][cols.clone()])
            {
                // Comparisons, not `f32::max`, as in `sample_bounds`.
                top = if t > top { t } else { top };
                low = if l < low { l } else { low };
            }
        }
        (f64::from(top), f64::from(low))
    }

    /// The blocks (rows, columns) under the square of half-side `radius`
    /// around (x, y), widened by a sample each way so that every corner of
    /// the cells it overlaps is in them.
    #[inline(always)]
    fn blocks_under(
        &self,
        x: f64,
        y: f64,
        radius: f64,
    ) -> (RangeInclusive<usize>, RangeInclusive<usize>) {
        let inv = self.block_inv;
        let reach = radius + self.spacing;
        // `as usize` floors the non-negative and sends NaN to 0.
        let span = |p: f64, o: f64, n: usize| {
            let at = |p: f64| (((p - o) * inv).max(0.0) as usize).min(n - 1);
            at(p - reach)..=at(p + reach)
        };
        (
            span(y, self.origin[1], self.block_rows),
            span(x, self.origin[0], self.block_cols),
        )
    }

    /// [`HeightField::bounds_near`] by blocks (for a wide disc, the same)
    /// and [`HeightField::planar_near`] in one pass over the blocks: the
    /// broad phase's look at the ground under a whole robot.
    pub fn bounds_and_plane_near(&self, x: f64, y: f64, radius: f64) -> (f64, f64, Option<Plane>) {
        let (rows, cols) = self.blocks_under(x, y, radius);
        let first = self.block_region[rows.start() * self.block_cols + cols.start()];
        let (mut top, mut low) = (f32::MIN, f32::MAX);
        let mut one_region = first != NOT_PLANAR;
        for br in rows {
            let row = br * self.block_cols..;
            for ((&t, &l), &id) in self.block_top[row.clone()][cols.clone()]
                .iter()
                .zip(&self.block_low[row.clone()][cols.clone()])
                .zip(&self.block_region[row][cols.clone()])
            {
                top = if t > top { t } else { top };
                low = if l < low { l } else { low };
                one_region &= id == first;
            }
        }
        // Beyond the grid the surface keeps its edge's height, not the plane.
        let reach = radius + self.spacing;
        let [x1, y1] = self.extent();
        let inside = x - reach >= self.origin[0]
            && x + reach <= x1
            && y - reach >= self.origin[1]
            && y + reach <= y1;
        let plane = (one_region && inside).then(|| self.planes[first as usize]);
        (f64::from(top), f64::from(low), plane)
    }

    /// The plane the surface under a disc of `radius` around (x, y) lies
    /// on, if it lies on one (every sample of the cells under it within
    /// [`planar_tol`] of it, inside the grid): there a plane's collision
    /// is exact. As [`HeightField::bounds_near`], it looks at the blocks
    /// under the disc, so it may miss a plane that only the disc's own
    /// cells lie on, and one that two planar regions share.
    pub fn planar_near(&self, x: f64, y: f64, radius: f64) -> Option<Plane> {
        self.bounds_and_plane_near(x, y, radius).2
    }
}

/// What [`HeightField::nearest`] finds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearest {
    pub distance: f64,
    pub normal: [f64; 3],
    pub point: [f64; 3],
}

fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]) * (a[k] - b[k])).sum()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The point of triangle `t` nearest to `p`, by the Voronoi regions of its
/// vertices, edges and face (Ericson, Real-Time Collision Detection, 5.1.5).
fn closest_on_triangle(p: [f64; 3], t: [[f64; 3]; 3]) -> [f64; 3] {
    let [a, b, c] = t;
    let along =
        |o: [f64; 3], d: [f64; 3], k: f64| [o[0] + k * d[0], o[1] + k * d[1], o[2] + k * d[2]];
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(ab, bp), dot(ac, bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return along(a, ab, d1 / (d1 - d3));
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(ab, cp), dot(ac, cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return along(a, ac, d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return along(b, sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    [
        a[0] + ab[0] * v + ac[0] * w,
        a[1] + ab[1] * v + ac[1] * w,
        a[2] + ab[2] * v + ac[2] * w,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// z = 0.1 + 0.2 x − 0.3 y on a 5 × 4 grid at 0.5 m from (−1, 2).
    fn tilted() -> HeightField {
        let (rows, cols, s, o) = (5, 4, 0.5, [-1.0, 2.0]);
        let mut h = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                let (x, y) = (o[0] + c as f64 * s, o[1] + r as f64 * s);
                h.push((0.1 + 0.2 * x - 0.3 * y) as f32);
            }
        }
        HeightField::new(rows, cols, s, o, h).unwrap()
    }

    #[test]
    fn a_plane_is_found_where_every_sample_lies_on_it_and_only_there() {
        // z = 0.5 + 0.3 x − 0.2 y on 41 × 41 samples 0.1 m apart from (−2, −2).
        let (n, s, o) = (41, 0.1, [-2.0, -2.0]);
        let z = |x: f64, y: f64| 0.5 + 0.3 * x - 0.2 * y;
        let heights = |bump: f32| {
            (0..n * n)
                .map(|k| {
                    let (r, c) = (k / n, k % n);
                    let h = z(o[0] + s * c as f64, o[1] + s * r as f64) as f32;
                    // One sample (x = 1, y = 1) lifted by `bump`.
                    if (r, c) == (30, 30) {
                        h + bump
                    } else {
                        h
                    }
                })
                .collect::<Vec<f32>>()
        };
        let field = HeightField::new(n, n, s, o, heights(0.0)).unwrap();
        let p = field.planar_near(-0.3, 0.4, 0.5).expect("planar");
        assert!((p.slope[0] - 0.3).abs() < 1e-6 && (p.slope[1] + 0.2).abs() < 1e-6);
        assert!((p.at(-0.3, 0.4) - z(-0.3, 0.4)).abs() < 1e-6);
        let [nx, ny, nz] = p.normal;
        let l = (1.0f64 + 0.09 + 0.04).sqrt();
        assert!(
            (nx + 0.3 / l).abs() < 1e-6
                && (ny - 0.2 / l).abs() < 1e-6
                && (nz - 1.0 / l).abs() < 1e-6
        );
        // Within reach (and a sample) of the grid's edge, where the surface
        // stops following the plane: none.
        assert!(field.planar_near(-1.55, 0.0, 0.4).is_none());
        assert!(field.planar_near(-1.45, 0.0, 0.4).is_some());
        assert!(field.planar_near(0.0, 1.55, 0.4).is_none());
        // A sample 0.1 mm off the plane (a bump that is not a ridge yet):
        // none over it, the plane away from it.
        let bumped = HeightField::new(n, n, s, o, heights(1e-4)).unwrap();
        assert!(bumped.planar_near(0.8, 0.8, 0.3).is_none());
        assert!(bumped.planar_near(-1.0, -1.0, 0.3).is_some());
        // A fold: two planes meeting along x = 0.
        let folded: Vec<f32> = (0..n * n)
            .map(|k| (0.2 * (o[0] + s * (k % n) as f64).abs()) as f32)
            .collect();
        let folded = HeightField::new(n, n, s, o, folded).unwrap();
        assert!(folded.planar_near(0.05, 0.0, 0.3).is_none());
        let right = folded.planar_near(1.0, 0.0, 0.3).expect("x > 0 is planar");
        assert!((right.slope[0] - 0.2).abs() < 1e-6 && right.slope[1].abs() < 1e-6);
        // The broad phase's one pass finds the bounds `bounds_near` finds
        // (its plane is `planar_near`'s, checked above).
        for f in [&field, &bumped, &folded] {
            for (x, y) in [
                (-0.3, 0.4),
                (0.8, 0.8),
                (0.05, 0.0),
                (1.0, 0.0),
                (-1.55, 0.0),
                (1.2, -1.3),
            ] {
                let (top, low, _) = f.bounds_and_plane_near(x, y, 0.3);
                assert_eq!((top, low), f.bounds_near(x, y, 0.3));
            }
        }
    }

    #[test]
    fn ridges_are_the_convex_folds_only() {
        // A 10 cm step up at x = 0.1 (samples x ≤ 0 low, x ≥ 0.1 high)...
        let step = |x: f64| if x > 0.05 { 0.1 } else { 0.0 };
        let h: Vec<f32> = (0..5)
            .flat_map(|r| (0..9).map(move |c| (r, c)))
            .map(|(_, c)| step(-0.4 + 0.1 * c as f64) as f32)
            .collect();
        let f = HeightField::new(5, 9, 0.1, [-0.4, -0.2], h).unwrap();
        let mut edges = Vec::new();
        f.ridges_near(0.0, 0.0, 1.0, |a, b| edges.push((a, b)));
        // ...has its ridge along the top of the riser, x = 0.1, four edges
        // along y, at the step's height; the riser's foot (x = 0) folds up.
        assert_eq!(edges.len(), 4, "{edges:?}");
        for (a, b) in &edges {
            assert!(
                (a[0] - 0.1).abs() < 1e-9 && (b[0] - 0.1).abs() < 1e-9,
                "{a:?} {b:?}"
            );
            assert!((a[2] - 0.1).abs() < 1e-6 && (b[1] - a[1] - 0.1).abs() < 1e-9);
        }
        // A plane, flat or tilted, has none.
        let tilted: Vec<f32> = (0..25)
            .map(|k| (0.3 * (k % 5) as f64 + 0.1 * (k / 5) as f64) as f32)
            .collect();
        let plane = HeightField::new(5, 5, 0.1, [0.0, 0.0], tilted).unwrap();
        let mut n = 0;
        plane.ridges_near(0.2, 0.2, 1.0, |_, _| n += 1);
        assert_eq!(n, 0);
    }

    #[test]
    fn a_plane_is_exact_everywhere_on_the_grid_with_its_normal() {
        let f = tilted();
        // The normal of z = a + b x + c y is (−b, −c, 1)/‖·‖.
        let n = 1.0 / (1.0f64 + 0.04 + 0.09).sqrt();
        for k in 0..50 {
            let (x, y) = (
                -1.0 + 1.5 * (k as f64 / 49.0),
                2.0 + 2.0 * ((k * 7 % 50) as f64 / 49.0),
            );
            let (h, normal) = f.height_and_normal(x, y);
            assert!(
                (h - (0.1 + 0.2 * x - 0.3 * y)).abs() < 1e-6,
                "({x}, {y}): {h}"
            );
            for (got, want) in normal.iter().zip([-0.2 * n, 0.3 * n, n]) {
                assert!((got - want).abs() < 1e-6, "{normal:?}");
            }
        }
        assert_eq!(f.extent(), [0.5, 4.0]);
    }

    /// One raised sample: the two triangles of each cell it touches, on the
    /// diagonal from (c, r) to (c + 1, r + 1) (MuJoCo's).
    #[test]
    fn cells_split_along_the_rising_diagonal() {
        let mut h = vec![0.0f32; 9];
        h[4] = 1.0; // row 1, column 1 (3 · 1 + 1), at (1, 1)
        let f = HeightField::new(3, 3, 1.0, [0.0, 0.0], h).unwrap();
        // Cell (0, 0): its diagonal ends at the raised sample, so the
        // height rises linearly along the diagonal, and each triangle is a
        // plane through it: below the diagonal z = v, above it z = u.
        assert!((f.height(0.5, 0.5) - 0.5).abs() < 1e-12);
        assert!((f.height(0.75, 0.25) - 0.25).abs() < 1e-12);
        assert!((f.height(0.25, 0.75) - 0.25).abs() < 1e-12);
        // Cell (0, 1) (x from 1 to 2): the raised sample is its (c, r+1)
        // corner, off the diagonal: the lower triangle is flat at 0.
        assert_eq!(f.height(1.75, 0.25), 0.0);
        assert!((f.height(1.25, 0.75) - 0.5).abs() < 1e-12);
        let (_, n) = f.height_and_normal(1.25, 0.75);
        // Above the diagonal of that cell z = v − u: slopes (−1, 1).
        let k = 1.0 / 3.0f64.sqrt();
        assert!(
            (n[0] - k).abs() < 1e-12 && (n[1] + k).abs() < 1e-12 && (n[2] - k).abs() < 1e-12,
            "{n:?}"
        );
        // At samples the surface passes through the data.
        assert_eq!(f.height(1.0, 1.0), 1.0);
        assert_eq!(f.height(2.0, 2.0), 0.0);
    }

    /// The batched lookup: on a tilted plane, the plane's heights (an
    /// independent reference); on random bumps, `height`'s numbers bit for
    /// bit, inside and outside the grid, on its last samples and on cell
    /// diagonals, in full chunks and a short tail.
    #[test]
    fn many_heights_at_once_are_the_heights_one_at_a_time() {
        let f = tilted();
        let n = 37; // four full chunks and a tail of 5
        let xs: Vec<f64> = (0..n).map(|k| -1.0 + 1.5 * (k as f64 / 36.0)).collect();
        let ys: Vec<f64> = (0..n)
            .map(|k| 2.0 + 2.0 * ((k * 7 % 37) as f64 / 36.0))
            .collect();
        let mut out = vec![0.0; n];
        f.heights_at(&xs, &ys, &mut out);
        for k in 0..n {
            let want = 0.1 + 0.2 * xs[k] - 0.3 * ys[k];
            assert!(
                (out[k] - want).abs() < 1e-6,
                "({}, {}): {}",
                xs[k],
                ys[k],
                out[k]
            );
        }
        let (rows, cols) = (9, 13);
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut unit = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let bumps: Vec<f32> = (0..rows * cols).map(|_| unit() as f32).collect();
        let f = HeightField::new(rows, cols, 0.1, [-0.5, 0.2], bumps).unwrap();
        let [x1, y1] = f.extent();
        let mut xs: Vec<f64> = (0..203).map(|_| -0.8 + (x1 + 1.1) * unit()).collect();
        let mut ys: Vec<f64> = (0..203).map(|_| -0.1 + (y1 + 0.6) * unit()).collect();
        // The far corner, a sample, a cell's diagonal (u = v), the origin.
        xs[..4].copy_from_slice(&[x1, -0.3, -0.45, -0.5]);
        ys[..4].copy_from_slice(&[y1, 0.4, 0.25, 0.2]);
        let mut out = vec![0.0; 203];
        f.heights_at(&xs, &ys, &mut out);
        for k in 0..203 {
            assert_eq!(
                out[k].to_bits(),
                f.height(xs[k], ys[k]).to_bits(),
                "point {k}"
            );
        }
    }

    #[test]
    fn outside_the_grid_the_edge_extends_and_the_broad_bound_holds() {
        let f = tilted();
        assert!((f.height(-5.0, 2.0) - f.height(-1.0, 2.0)).abs() < 1e-12);
        assert!((f.height(0.5, 10.0) - f.height(0.5, 4.0)).abs() < 1e-12);
        for k in 0..40 {
            let (x, y) = (-1.2 + 0.05 * k as f64, 1.9 + 0.06 * k as f64);
            let top = f.max_near(x, y, 0.3);
            for (dx, dy) in [(0.0, 0.0), (0.3, 0.0), (0.0, -0.3), (0.2, 0.2)] {
                assert!(f.height(x + dx, y + dy) <= top + 1e-6);
            }
        }
    }

    /// The block bound is never below the exact one, inside the grid and
    /// out, over a field of distinct heights; and equals it where a block
    /// holds the highest sample near (a flat field's everywhere).
    #[test]
    fn the_block_bound_holds_the_exact_one() {
        let (rows, cols) = (23, 37);
        let h: Vec<f32> = (0..rows * cols)
            .map(|k| ((k * 7919) % 101) as f32 * 0.01)
            .collect();
        let f = HeightField::new(rows, cols, 0.1, [-1.0, -0.5], h).unwrap();
        let mut equal = 0;
        for k in 0..2000 {
            let x = -1.5 + 4.6 * ((k * 37) % 1000) as f64 / 1000.0;
            let y = -1.0 + 3.3 * ((k * 61) % 997) as f64 / 997.0;
            let r = 0.02 + 0.5 * ((k * 13) % 89) as f64 / 89.0;
            let (exact, block) = (f.max_near(x, y, r), f.top_near(x, y, r));
            assert!(block >= exact, "({x}, {y}) r {r}: {block} < {exact}");
            equal += usize::from(block == exact);
        }
        assert!(equal > 200, "{equal}");
        let flat = HeightField::flat([-1.0, 1.0], [-1.0, 1.0], 0.1, 0.25).unwrap();
        assert_eq!(flat.top_near(0.3, -0.7, 0.2), 0.25);
        assert_eq!(flat.top_near(9.0, 9.0, 0.2), 0.25);
    }

    /// The shortcut over planar and convex ground finds what the search of
    /// every triangle finds, over bumps, pits and flat patches.
    #[test]
    fn the_planar_shortcut_finds_what_the_search_finds() {
        let (rows, cols) = (30, 30);
        let h: Vec<f32> = (0..rows * cols)
            .map(|k| {
                let (r, c) = (k / cols, k % cols);
                if r < 10 {
                    0.05 // flat
                } else if r < 20 {
                    0.02 * c as f32 // a slope
                } else {
                    ((k * 7919) % 13) as f32 * 0.004 // bumps and pits
                }
            })
            .collect();
        let f = HeightField::new(rows, cols, 0.1, [0.0, 0.0], h).unwrap();
        let mut shortcuts = 0;
        for k in 0..3000 {
            let x = 0.1 + 2.7 * ((k * 37) % 1000) as f64 / 1000.0;
            let y = 0.1 + 2.7 * ((k * 61) % 997) as f64 / 997.0;
            let reach = 0.02 + 0.1 * ((k * 13) % 89) as f64 / 89.0;
            let (h, n) = f.height_and_normal(x, y);
            let z = h + reach * ((k * 17) % 101) as f64 / 100.0;
            let searched = f.nearest_by_search([x, y, z], reach, h, n);
            if let Some(near) = f.nearest_on_plane([x, y, z], reach, h, n) {
                shortcuts += 1;
                assert!(
                    (near.distance - searched.distance).abs() < 1e-12,
                    "({x}, {y}, {z}): {near:?} against {searched:?}"
                );
            }
        }
        assert!(shortcuts > 1000, "{shortcuts} of 3000");
    }

    /// A step: z = 0 for x < 1, z = 0.1 for x ≥ 1.1 (the riser over one cell).
    fn step() -> HeightField {
        let (rows, cols) = (4, 31);
        let h = (0..rows * cols)
            .map(|i| if i % cols >= 11 { 0.1 } else { 0.0 })
            .collect();
        HeightField::new(rows, cols, 0.1, [0.0, 0.0], h).unwrap()
    }

    #[test]
    fn the_nearest_point_is_on_the_plane_or_the_step_edge() {
        // Over a tilted plane: the foot of the perpendicular, at the plane's normal.
        let f = tilted();
        let n = 1.0 / (1.0f64 + 0.04 + 0.09).sqrt();
        let (x, y) = (-0.2, 3.1);
        let h = 0.1 + 0.2 * x - 0.3 * y;
        let c = [x, y, h + 0.05];
        let near = f.nearest(c, 0.1);
        assert!((near.distance - 0.05 * n).abs() < 1e-6, "{near:?}");
        for (got, want) in near.normal.iter().zip([-0.2 * n, 0.3 * n, n]) {
            assert!((got - want).abs() < 1e-6, "{near:?}");
        }
        // Below it: a negative distance along the same normal.
        let below = f.nearest([x, y, h - 0.01], 0.1);
        assert!((below.distance + 0.01 * n).abs() < 1e-6, "{below:?}");
        // Near a step's top edge (x = 1.1, z = 0.1), a centre between the
        // tread's and the riser's normals there is nearest to the edge line.
        let f = step();
        let near = f.nearest([1.09, 0.15, 0.13], 0.05);
        assert!(
            (near.point[0] - 1.1).abs() < 1e-6 && (near.point[2] - 0.1).abs() < 1e-6,
            "{near:?}"
        );
        assert!(
            (near.distance - 0.01f64.hypot(0.03)).abs() < 1e-6,
            "{near:?}"
        );
        // Over the tread, beyond the riser's reach, straight down.
        let near = f.nearest([1.5, 0.2, 0.13], 0.05);
        assert!(
            (near.distance - 0.03).abs() < 1e-6 && (near.normal[2] - 1.0).abs() < 1e-12,
            "{near:?}"
        );
        // Facing the riser (slope 1 over the cell x ∈ [1, 1.1]): the normal
        // points up and back along (−1, 0, 1)/√2.
        let near = f.nearest([1.0, 0.2, 0.06], 0.03);
        let k = 0.5f64.sqrt();
        assert!(
            (near.normal[0] + k).abs() < 1e-6 && (near.normal[2] - k).abs() < 1e-6,
            "{near:?}"
        );
    }

    #[test]
    fn bad_fields_say_what_is_wrong() {
        assert_eq!(
            HeightField::new(1, 3, 0.1, [0.0; 2], vec![0.0; 3]),
            Err(HeightFieldError::TooSmall { rows: 1, cols: 3 })
        );
        let e = HeightField::new(2, 3, 0.1, [0.0; 2], vec![0.0; 5]).unwrap_err();
        assert_eq!(e.to_string(), "2 × 3 samples need 6 heights, got 5");
        let mut h = vec![0.0; 6];
        h[4] = f32::NAN;
        let e = HeightField::new(2, 3, 0.1, [0.0; 2], h).unwrap_err();
        assert_eq!(e.to_string(), "height 4 (row 1, column 1) is not finite");
        assert_eq!(
            HeightField::new(2, 2, 0.0, [0.0; 2], vec![0.0; 4]),
            Err(HeightFieldError::Spacing(0.0))
        );
    }
}
