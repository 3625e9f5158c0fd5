//! Rough terrain for training, laid out as legged_gym and Isaac Lab lay it
//! out: a grid of square tiles, difficulty levels along x and terrain types
//! along y, on one height field that every world shares; the curriculum
//! that moves a robot between levels; and the height scan a policy sees.
//!
//! Every tile has a flat platform in its centre, where robots start, and
//! meets the ground (height 0) along its edges, so tiles join without
//! walls. "Up" tiles sink their centre (the robot climbs as it walks out),
//! "down" tiles raise it (the robot descends). Heights are multiples of
//! `vertical_scale`, positions of `horizontal_scale`; a stair riser is one
//! grid cell wide, as on any height field.

use crate::rng::Rng;
use gait_sim::heightfield::HeightField;
use serde::{Deserialize, Serialize};

/// The kinds of tile.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TileKind {
    /// A smooth pyramid slope, climbed (centre lowest).
    SlopeUp,
    /// A smooth pyramid slope, descended (centre highest).
    SlopeDown,
    /// A climbed slope with random bumps on it.
    RoughSlope,
    /// Square rings of steps, climbed.
    StairsUp,
    /// Square rings of steps, descended.
    StairsDown,
    /// Random boxes standing up from and sunk into flat ground.
    Obstacles,
    /// Square stones over a pit.
    SteppingStones,
    /// A ring-shaped gap around the platform.
    Gap,
}

impl TileKind {
    /// The kind's name in configs and on the command line (`stairs_up`).
    pub fn name(self) -> &'static str {
        match self {
            TileKind::SlopeUp => "slope_up",
            TileKind::SlopeDown => "slope_down",
            TileKind::RoughSlope => "rough_slope",
            TileKind::StairsUp => "stairs_up",
            TileKind::StairsDown => "stairs_down",
            TileKind::Obstacles => "obstacles",
            TileKind::SteppingStones => "stepping_stones",
            TileKind::Gap => "gap",
        }
    }

    pub fn from_name(name: &str) -> Option<TileKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    pub const ALL: [TileKind; 8] = [
        TileKind::SlopeUp,
        TileKind::SlopeDown,
        TileKind::RoughSlope,
        TileKind::StairsUp,
        TileKind::StairsDown,
        TileKind::Obstacles,
        TileKind::SteppingStones,
        TileKind::Gap,
    ];
}

/// The share of type columns of each kind, in [`TileKind::ALL`] order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Proportions {
    pub slope_up: f64,
    pub slope_down: f64,
    pub rough_slope: f64,
    pub stairs_up: f64,
    pub stairs_down: f64,
    pub obstacles: f64,
    pub stepping_stones: f64,
    pub gap: f64,
}

impl Default for Proportions {
    /// legged_gym's rough-terrain mix (slopes 0.1 and 0.1 in two
    /// directions, rough 0.35, stairs up 0.25, down 0.2, obstacles 0.2;
    /// here the smooth share is split into up and down).
    fn default() -> Self {
        Self {
            slope_up: 0.05,
            slope_down: 0.05,
            rough_slope: 0.1,
            stairs_up: 0.3,
            stairs_down: 0.25,
            obstacles: 0.25,
            stepping_stones: 0.0,
            gap: 0.0,
        }
    }
}

impl Proportions {
    fn shares(&self) -> [f64; 8] {
        [
            self.slope_up,
            self.slope_down,
            self.rough_slope,
            self.stairs_up,
            self.stairs_down,
            self.obstacles,
            self.stepping_stones,
            self.gap,
        ]
    }
}

/// The terrain grid and the ranges of each kind, easiest level first.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainConfig {
    /// Difficulty levels (tiles along x) and type columns (along y).
    pub levels: usize,
    pub columns: usize,
    /// Side of a square tile (m).
    pub tile_m: f64,
    /// Flat ground around the grid (m).
    pub border_m: f64,
    /// Grid spacing and height quantum (m).
    pub horizontal_scale: f64,
    pub vertical_scale: f64,
    pub proportions: Proportions,
    /// Side of the flat platform in each tile's centre (m).
    pub platform_m: f64,
    /// Slope (rise over run) at the easiest and hardest level.
    pub slope: [f64; 2],
    /// Peak-to-peak height of the rough slope's bumps (m), and the spacing
    /// of the random samples they are interpolated from (m).
    pub roughness: f64,
    pub roughness_spacing: f64,
    /// Stair step height (m) at the easiest and hardest level, and tread (m).
    pub step_height: [f64; 2],
    pub step_width: f64,
    /// Obstacle height (m), count per tile, and side range (m).
    pub obstacle_height: [f64; 2],
    pub obstacles: usize,
    pub obstacle_size: [f64; 2],
    /// Stepping stones: side (m) and gap between them (m), easiest and hardest.
    pub stone_size: [f64; 2],
    pub stone_gap: [f64; 2],
    /// Gap width (m), easiest and hardest.
    pub gap_width: [f64; 2],
    /// Depth of pits under stones and gaps (m).
    pub pit_depth: f64,
    /// Highest level a robot may start on.
    pub max_init_level: usize,
    pub seed: u64,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        Self {
            levels: 10,
            columns: 20,
            tile_m: 8.0,
            border_m: 8.0,
            horizontal_scale: 0.1,
            vertical_scale: 0.005,
            proportions: Proportions::default(),
            platform_m: 3.0,
            // Up to 25° (tan 25° = 0.466) at the top level.
            slope: [0.0, 0.47],
            roughness: 0.05,
            roughness_spacing: 0.2,
            step_height: [0.05, 0.23],
            step_width: 0.3,
            obstacle_height: [0.05, 0.25],
            obstacles: 20,
            obstacle_size: [1.0, 2.0],
            stone_size: [2.0, 0.5],
            stone_gap: [0.05, 0.3],
            gap_width: [0.1, 1.0],
            pit_depth: 1.0,
            max_init_level: 4,
            seed: 1,
        }
    }
}

/// Where a tile is and what it holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tile {
    pub level: usize,
    pub column: usize,
    pub kind: TileKind,
    /// 0 at the easiest level, 1 at the hardest.
    pub difficulty: f64,
    /// The platform's centre: where robots start (m).
    pub origin: [f64; 3],
}

/// The generated terrain: the height field and its tiles.
#[derive(Clone, Debug)]
pub struct Terrain {
    pub field: HeightField,
    pub tiles: Vec<Tile>,
    pub config: TerrainConfig,
}

impl TerrainConfig {
    /// Samples along a tile's side.
    fn tile_samples(&self) -> usize {
        (self.tile_m / self.horizontal_scale).round() as usize
    }
    fn border_samples(&self) -> usize {
        (self.border_m / self.horizontal_scale).round() as usize
    }
    /// The kind of a type column: the columns are shared out by the
    /// proportions, in [`TileKind::ALL`] order, by each column's centre.
    pub fn kind_of_column(&self, column: usize) -> TileKind {
        let shares = self.proportions.shares();
        let total: f64 = shares.iter().sum();
        let at = (column as f64 + 0.5) / self.columns.max(1) as f64 * total;
        let mut acc = 0.0;
        let mut last = TileKind::SlopeUp;
        for (kind, share) in TileKind::ALL.into_iter().zip(shares) {
            if share > 0.0 {
                last = kind;
            }
            acc += share;
            if at < acc {
                return kind;
            }
        }
        // Rounding past the last share: the last kind that has one.
        last
    }
    /// 0 at level 0, 1 at the top level.
    pub fn difficulty(&self, level: usize) -> f64 {
        if self.levels <= 1 {
            1.0
        } else {
            level.min(self.levels - 1) as f64 / (self.levels - 1) as f64
        }
    }
    fn quantise(&self, h: f64) -> f32 {
        ((h / self.vertical_scale).round() * self.vertical_scale) as f32
    }
}

fn lerp(r: [f64; 2], t: f64) -> f64 {
    r[0] + (r[1] - r[0]) * t
}

impl Terrain {
    /// The whole grid: `levels × columns` tiles with a flat border, seeded.
    pub fn generate(cfg: &TerrainConfig) -> Terrain {
        Self::lay_out(cfg, &|level, column| {
            (cfg.kind_of_column(column), cfg.difficulty(level))
        })
    }

    /// A grid of `levels × columns` tiles (from `cfg`) that are all of one
    /// kind at one difficulty in [0, 1]: the ground to look at a terrain
    /// type on (`gait play --terrain stairs_up:0.5`).
    pub fn uniform(cfg: &TerrainConfig, kind: TileKind, difficulty: f64) -> Terrain {
        let d = difficulty.clamp(0.0, 1.0);
        Self::lay_out(cfg, &|_, _| (kind, d))
    }

    /// `cfg`'s grid with each tile's kind and difficulty from `tile(level,
    /// column)`; each tile's random draws seeded by its place alone.
    fn lay_out(cfg: &TerrainConfig, tile_of: &dyn Fn(usize, usize) -> (TileKind, f64)) -> Terrain {
        let n = cfg.tile_samples();
        let b = cfg.border_samples();
        let cols = cfg.levels * n + 2 * b + 1;
        let rows = cfg.columns * n + 2 * b + 1;
        let mut heights = vec![0.0f32; rows * cols];
        let mut tiles = Vec::with_capacity(cfg.levels * cfg.columns);
        for column in 0..cfg.columns {
            for level in 0..cfg.levels {
                let (kind, d) = tile_of(level, column);
                let mut rng = Rng::new(cfg.seed, (level * cfg.columns + column) as u64);
                let tile = tile_heights(cfg, kind, d, &mut rng);
                let (x0, y0) = (b + level * n, b + column * n);
                for j in 0..=n {
                    for i in 0..=n {
                        heights[(y0 + j) * cols + x0 + i] = tile[j * (n + 1) + i];
                    }
                }
                let s = cfg.horizontal_scale;
                let c = n / 2;
                let centre = [(x0 + c) as f64 * s, (y0 + c) as f64 * s];
                tiles.push(Tile {
                    level,
                    column,
                    kind,
                    difficulty: d,
                    origin: [centre[0], centre[1], f64::from(tile[c * (n + 1) + c])],
                });
            }
        }
        let field = HeightField::new(rows, cols, cfg.horizontal_scale, [0.0, 0.0], heights)
            .expect("a generated field is well formed");
        Terrain {
            field,
            tiles,
            config: cfg.clone(),
        }
    }

    pub fn tile(&self, level: usize, column: usize) -> &Tile {
        &self.tiles[column * self.config.levels + level.min(self.config.levels - 1)]
    }
}

/// One tile's `(n + 1)²` heights (row-major, rows along y), 0 on its edges.
fn tile_heights(cfg: &TerrainConfig, kind: TileKind, d: f64, rng: &mut Rng) -> Vec<f32> {
    let n = cfg.tile_samples();
    let s = cfg.horizontal_scale;
    let half = 0.5 * cfg.tile_m;
    let platform = 0.5 * cfg.platform_m;
    // The run from the platform's edge to the tile's.
    let run = (half - platform).max(0.0);
    let mut h = vec![0.0f64; (n + 1) * (n + 1)];
    // ρ: the Chebyshev distance from the tile's centre (square rings).
    let rho = |i: usize, j: usize| {
        let (x, y) = (i as f64 * s - half, j as f64 * s - half);
        x.abs().max(y.abs())
    };
    let each = |h: &mut Vec<f64>, f: &mut dyn FnMut(f64, usize, usize) -> f64| {
        for j in 0..=n {
            for i in 0..=n {
                h[j * (n + 1) + i] = f(rho(i, j), i, j);
            }
        }
    };
    // How far out of the platform, up to the edge (m).
    let out = |r: f64| (r - platform).clamp(0.0, run);
    match kind {
        TileKind::SlopeUp | TileKind::SlopeDown | TileKind::RoughSlope => {
            let slope = lerp(cfg.slope, d);
            let sign = if kind == TileKind::SlopeDown {
                1.0
            } else {
                -1.0
            };
            each(&mut h, &mut |r, _, _| sign * slope * (run - out(r)));
            if kind == TileKind::RoughSlope {
                add_bumps(cfg, &mut h, n, rng);
            }
        }
        TileKind::StairsUp | TileKind::StairsDown => {
            let step = lerp(cfg.step_height, d);
            let steps = (run / cfg.step_width).floor();
            let sign = if kind == TileKind::StairsDown {
                1.0
            } else {
                -1.0
            };
            // Ring k (0 on the platform) stands (steps − k) steps from the edge.
            each(&mut h, &mut |r, _, _| {
                let k = (out(r) / cfg.step_width).ceil().min(steps);
                sign * step * (steps - k)
            });
        }
        TileKind::Obstacles => {
            let top = lerp(cfg.obstacle_height, d);
            for _ in 0..cfg.obstacles {
                let side = |rng: &mut Rng| (rng.uniform(cfg.obstacle_size) / s).round() as usize;
                let (w, l) = (side(rng), side(rng));
                let (i0, j0) = (
                    (rng.unit() * (n.saturating_sub(w)) as f64) as usize,
                    (rng.unit() * (n.saturating_sub(l)) as f64) as usize,
                );
                let height = top * [-1.0, -0.5, 0.5, 1.0][(rng.next() % 4) as usize];
                for j in j0..(j0 + l).min(n + 1) {
                    for i in i0..(i0 + w).min(n + 1) {
                        h[j * (n + 1) + i] = height;
                    }
                }
            }
            // The platform stays clear, and a rim of one sample where tiles meet.
            let rim = |i: usize, j: usize| i == 0 || j == 0 || i == n || j == n;
            each_keep(&mut h, n, &|i, j| rho(i, j) <= platform || rim(i, j), 0.0);
        }
        TileKind::SteppingStones => {
            let (stone, gap) = (lerp(cfg.stone_size, d), lerp(cfg.stone_gap, d));
            let pitch = stone + gap;
            each(&mut h, &mut |r, i, j| {
                // The platform, and a rim of one sample where tiles meet.
                if r <= platform || i == 0 || j == 0 || i == n || j == n {
                    return 0.0;
                }
                let (x, y) = (i as f64 * s, j as f64 * s);
                let on = |p: f64| p.rem_euclid(pitch) < stone;
                if on(x) && on(y) {
                    0.0
                } else {
                    -cfg.pit_depth
                }
            });
        }
        TileKind::Gap => {
            let width = lerp(cfg.gap_width, d);
            each(&mut h, &mut |r, _, _| {
                if r > platform && r <= platform + width {
                    -cfg.pit_depth
                } else {
                    0.0
                }
            });
        }
    }
    h.into_iter().map(|x| cfg.quantise(x)).collect()
}

/// Sets `value` wherever `inside(i, j)`.
fn each_keep(h: &mut [f64], n: usize, inside: &dyn Fn(usize, usize) -> bool, value: f64) {
    for j in 0..=n {
        for i in 0..=n {
            if inside(i, j) {
                h[j * (n + 1) + i] = value;
            }
        }
    }
}

/// Uniform random heights of `roughness` peak to peak on a coarse grid,
/// interpolated bilinearly, added to the tile, and faded to 0 on its edge.
fn add_bumps(cfg: &TerrainConfig, h: &mut [f64], n: usize, rng: &mut Rng) {
    let every = (cfg.roughness_spacing / cfg.horizontal_scale)
        .round()
        .max(1.0) as usize;
    let m = n / every + 2;
    let coarse: Vec<f64> = (0..m * m)
        .map(|_| (rng.unit() - 0.5) * cfg.roughness)
        .collect();
    for j in 0..=n {
        for i in 0..=n {
            if i == 0 || j == 0 || i == n || j == n {
                continue;
            }
            let (ci, cj) = (i / every, j / every);
            let (u, v) = (
                (i % every) as f64 / every as f64,
                (j % every) as f64 / every as f64,
            );
            let at = |a: usize, b: usize| coarse[b.min(m - 1) * m + a.min(m - 1)];
            let z = at(ci, cj) * (1.0 - u) * (1.0 - v)
                + at(ci + 1, cj) * u * (1.0 - v)
                + at(ci, cj + 1) * (1.0 - u) * v
                + at(ci + 1, cj + 1) * u * v;
            h[j * (n + 1) + i] += z;
        }
    }
}

/// One straight evaluation course: flat ground, then a feature that starts
/// [`COURSE_FEATURE_X`] m ahead of the start and spans the rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Course {
    Flat,
    /// Steps of this height (m), [`COURSE_TREAD`] deep, up or down.
    StairsUp(f64),
    StairsDown(f64),
    /// A climb at this angle (degrees) for [`COURSE_CLIMB`] m, then flat.
    Slope(f64),
    /// Uniform random heights of this range (m) on a 0.2 m grid, interpolated.
    Rough(f64),
    /// Blocks this high (m), 0.4–1.0 m on a side, over about a third of the ground.
    Obstacles(f64),
}

/// Where a course's feature begins, ahead of its start (m).
pub const COURSE_FEATURE_X: f64 = 1.0;
/// Stair tread depth (m) and steps per staircase.
pub const COURSE_TREAD: f64 = 0.3;
pub const COURSE_STEPS: usize = 10;
/// A slope's run (m).
pub const COURSE_CLIMB: f64 = 3.0;
/// Course length and width (m).
pub const COURSE_LENGTH: f64 = 12.0;
pub const COURSE_WIDTH: f64 = 6.0;

impl Course {
    /// The course's height at `x` m ahead of its start (for `Rough` and
    /// `Obstacles`, the flat part only; their features are drawn).
    fn profile(self, x: f64) -> f64 {
        let d = x - COURSE_FEATURE_X;
        let steps = |h: f64| {
            let k = (d / COURSE_TREAD).floor() + 1.0;
            h * k.clamp(0.0, COURSE_STEPS as f64)
        };
        match self {
            Course::StairsUp(h) => steps(h),
            // Down from a landing as high as the stairs go up.
            Course::StairsDown(h) => h * COURSE_STEPS as f64 - steps(h),
            Course::Slope(deg) => deg.to_radians().tan() * d.clamp(0.0, COURSE_CLIMB),
            Course::Flat | Course::Rough(_) | Course::Obstacles(_) => 0.0,
        }
    }
}

impl Terrain {
    /// Straight courses side by side (course k along +x in the band
    /// y ∈ [k, k + 1) · [`COURSE_WIDTH`]), each a tile of level 0 and
    /// column k whose origin is the course's start, 1 m from its end;
    /// seeded for `Rough` and `Obstacles`.
    pub fn courses(courses: &[Course], horizontal_scale: f64, seed: u64) -> Terrain {
        let s = horizontal_scale;
        let cols = (COURSE_LENGTH / s).round() as usize + 1;
        let band = (COURSE_WIDTH / s).round() as usize;
        let rows = band * courses.len().max(1) + 1;
        let mut heights = vec![0.0f32; rows * cols];
        let mut tiles = Vec::with_capacity(courses.len());
        let start = 1.0;
        for (k, &course) in courses.iter().enumerate() {
            let mut rng = Rng::new(seed, k as u64);
            let mut band_h = vec![0.0f64; (band + 1) * cols];
            for j in 0..=band {
                for i in 0..cols {
                    band_h[j * cols + i] = course.profile(i as f64 * s - start);
                }
            }
            let feature = ((start + COURSE_FEATURE_X) / s).round() as usize;
            match course {
                Course::Rough(range) => {
                    let every = (0.2 / s).round().max(1.0) as usize;
                    let (cw, ch) = (cols / every + 2, band / every + 2);
                    let coarse: Vec<f64> = (0..cw * ch).map(|_| rng.unit() * range).collect();
                    for j in 0..=band {
                        for i in feature..cols {
                            let (ci, cj) = (i / every, j / every);
                            let (u, v) = (
                                (i % every) as f64 / every as f64,
                                (j % every) as f64 / every as f64,
                            );
                            let at =
                                |a: usize, b: usize| coarse[b.min(ch - 1) * cw + a.min(cw - 1)];
                            band_h[j * cols + i] = at(ci, cj) * (1.0 - u) * (1.0 - v)
                                + at(ci + 1, cj) * u * (1.0 - v)
                                + at(ci, cj + 1) * (1.0 - u) * v
                                + at(ci + 1, cj + 1) * u * v;
                        }
                    }
                }
                Course::Obstacles(top) => {
                    let area = ((cols - feature) * band) as f64;
                    let mut covered = 0.0;
                    while covered < area / 3.0 {
                        let side = |rng: &mut Rng| (rng.uniform([0.4, 1.0]) / s).round() as usize;
                        let (w, l) = (side(&mut rng), side(&mut rng));
                        let i0 = feature
                            + (rng.unit() * (cols - feature).saturating_sub(w) as f64) as usize;
                        let j0 = (rng.unit() * band.saturating_sub(l) as f64) as usize;
                        for j in j0..(j0 + l).min(band + 1) {
                            for i in i0..(i0 + w).min(cols) {
                                band_h[j * cols + i] = top;
                            }
                        }
                        covered += (w * l) as f64;
                    }
                }
                _ => {}
            }
            for j in 0..=band {
                for i in 0..cols {
                    heights[(k * band + j) * cols + i] = band_h[j * cols + i] as f32;
                }
            }
            let y = (k as f64 + 0.5) * COURSE_WIDTH;
            tiles.push(Tile {
                level: 0,
                column: k,
                kind: TileKind::SlopeUp,
                difficulty: 0.0,
                origin: [start, y, course.profile(0.0)],
            });
        }
        let field = HeightField::new(rows, cols, s, [0.0, 0.0], heights)
            .expect("a course field is well formed");
        let config = TerrainConfig {
            levels: 1,
            columns: courses.len().max(1),
            horizontal_scale: s,
            ..TerrainConfig::default()
        };
        Terrain {
            field,
            tiles,
            config,
        }
    }
}

/// What the curriculum does with a robot at the end of an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LevelMove {
    Up,
    Stay,
    Down,
}

/// The curriculum's rule for a robot whose episode ended after walking
/// `distance` (m) from its tile's origin, where tracking its commands
/// would have taken it `commanded` (m) away: up past half a tile, down
/// below half the commanded distance.
pub fn level_move(cfg: &TerrainConfig, distance: f64, commanded: f64) -> LevelMove {
    if distance > 0.5 * cfg.tile_m {
        LevelMove::Up
    } else if distance < 0.5 * commanded {
        LevelMove::Down
    } else {
        LevelMove::Stay
    }
}

/// The curriculum's next level (see [`level_move`]). Past the top level a
/// robot goes to a level drawn from `unit` (uniform in [0, 1)), as
/// legged_gym and Isaac Lab do, so the hardest tiles do not collect every
/// robot. (So even a robot promoted from every episode spends its time
/// over the levels in proportion to l + 1: the mean level of such a
/// policy is Σ l(l + 1) / Σ (l + 1) = 6 of 10 levels, the most any
/// policy can hold.)
pub fn next_level(
    cfg: &TerrainConfig,
    level: usize,
    distance: f64,
    commanded: f64,
    unit: f64,
) -> usize {
    match level_move(cfg, distance, commanded) {
        LevelMove::Up if level + 1 >= cfg.levels => {
            ((unit * cfg.levels as f64) as usize).min(cfg.levels - 1)
        }
        LevelMove::Up => level + 1,
        LevelMove::Down => level.saturating_sub(1),
        LevelMove::Stay => level,
    }
}

/// The height scan's grid: `nx × ny` points over `size` (m) centred on
/// the base, yaw-aligned, x the inner index (Isaac Lab's `ordering = "xy"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScanConfig {
    pub points: [usize; 2],
    pub size: [f64; 2],
    /// Subtracted from the base's height above the ground (m).
    pub offset: f64,
    /// The scan's values are clipped to ±clip (m).
    pub clip: f64,
}

impl Default for ScanConfig {
    /// 17 × 11 = 187 points over 1.6 × 1.0 m, 0.1 m apart.
    fn default() -> Self {
        Self {
            points: [17, 11],
            size: [1.6, 1.0],
            offset: 0.5,
            clip: 1.0,
        }
    }
}

impl ScanConfig {
    pub fn len(&self) -> usize {
        self.points[0] * self.points[1]
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Point k's offset from the base in its yaw frame (m).
    pub fn point(&self, k: usize) -> [f64; 2] {
        let (ix, iy) = (k % self.points[0], k / self.points[0]);
        [
            scan_offset(ix, self.points[0], self.size[0]),
            scan_offset(iy, self.points[1], self.size[1]),
        ]
    }

    /// Every point's offset ([`ScanConfig::point`]), in scan order.
    pub fn offsets(&self) -> Vec<[f64; 2]> {
        (0..self.len()).map(|k| self.point(k)).collect()
    }

    /// The scan under a base at `base` (x, y, z) with heading `yaw`: for
    /// each point, base height − ground height − offset, clipped. The
    /// ground is `field`, or level at height 0 without one.
    pub fn scan(&self, field: Option<&HeightField>, base: [f64; 3], yaw: f64, out: &mut [f64]) {
        self.scan_from(&self.offsets(), field, base, yaw, out);
    }

    /// [`ScanConfig::scan`] from the points' `offsets` worked out once
    /// ([`ScanConfig::offsets`]): what a training step calls, for every
    /// world, allocating nothing.
    pub fn scan_from(
        &self,
        offsets: &[[f64; 2]],
        field: Option<&HeightField>,
        base: [f64; 3],
        yaw: f64,
        out: &mut [f64],
    ) {
        // The points go to the field's batched lookup a block at a time.
        const BLOCK: usize = 64;
        let (s, c) = yaw.sin_cos();
        let (mut xs, mut ys) = ([0.0; BLOCK], [0.0; BLOCK]);
        let len = offsets.len().min(out.len());
        for (out, offsets) in out[..len].chunks_mut(BLOCK).zip(offsets.chunks(BLOCK)) {
            let n = out.len();
            for ((x, y), [px, py]) in xs.iter_mut().zip(&mut ys).zip(offsets) {
                (*x, *y) = (base[0] + c * px - s * py, base[1] + s * px + c * py);
            }
            match field {
                Some(f) => f.heights_at(&xs[..n], &ys[..n], out),
                None => out.fill(0.0),
            }
            for v in out.iter_mut() {
                *v = (base[2] - *v - self.offset).clamp(-self.clip, self.clip);
            }
        }
    }
}

/// Offset (m) of index `i` of `n` points spread over `size`, centred.
fn scan_offset(i: usize, n: usize, size: f64) -> f64 {
    if n <= 1 {
        0.0
    } else {
        -0.5 * size + size * i as f64 / (n - 1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> TerrainConfig {
        TerrainConfig {
            levels: 3,
            columns: 8,
            proportions: Proportions {
                slope_up: 1.0,
                slope_down: 1.0,
                rough_slope: 1.0,
                stairs_up: 1.0,
                stairs_down: 1.0,
                obstacles: 1.0,
                stepping_stones: 1.0,
                gap: 1.0,
            },
            ..TerrainConfig::default()
        }
    }

    #[test]
    fn columns_follow_the_proportions_and_tiles_join_at_height_zero() {
        let cfg = small();
        let kinds: Vec<_> = (0..8).map(|c| cfg.kind_of_column(c)).collect();
        assert_eq!(kinds, TileKind::ALL.to_vec());
        let t = Terrain::generate(&cfg);
        let f = &t.field;
        assert_eq!((f.cols(), f.rows()), (3 * 80 + 161, 8 * 80 + 161));
        // Every tile edge, and the border, is at 0.
        for tile in &t.tiles {
            let [cx, cy, _] = tile.origin;
            for k in 0..=80 {
                let e = -4.0 + 0.1 * k as f64;
                for (x, y) in [
                    (cx + e, cy - 4.0),
                    (cx + e, cy + 4.0),
                    (cx - 4.0, cy + e),
                    (cx + 4.0, cy + e),
                ] {
                    assert!(
                        f.height(x, y).abs() < 1e-6,
                        "{:?} at ({x}, {y}): {}",
                        tile.kind,
                        f.height(x, y)
                    );
                }
            }
        }
        assert_eq!(f.height(1.0, 1.0), 0.0, "the border is flat");
    }

    #[test]
    fn stairs_have_the_levels_step_height_and_tread() {
        let cfg = small();
        let t = Terrain::generate(&cfg);
        for level in 0..3 {
            let tile = t.tile(level, 3);
            assert_eq!(tile.kind, TileKind::StairsUp);
            let step = lerp(cfg.step_height, cfg.difficulty(level));
            let quantised = (step / 0.005).round() * 0.005;
            // Walking out along +x from the platform edge (1.5 m): 8 steps of
            // 0.3 m climb to 0 at the tile's edge, 2.5 m out; the centre is
            // 8 steps down.
            assert!(
                (tile.origin[2] + 8.0 * quantised).abs() < 1e-5,
                "{}",
                tile.origin[2]
            );
            let [cx, cy, _] = tile.origin;
            for k in 0..8 {
                // Mid-tread of ring k + 1 (between 1.5 + 0.3k and 1.5 + 0.3(k + 1)).
                let x = cx + 1.5 + 0.3 * k as f64 + 0.15;
                let z = t.field.height(x, cy);
                let want = -(7 - k) as f64 * quantised;
                assert!(
                    (z - want).abs() < 1e-5,
                    "level {level} ring {k}: {z} vs {want}"
                );
            }
        }
        assert!((lerp(cfg.step_height, 1.0) - 0.23).abs() < 1e-12);
        // Down stairs are the mirror image.
        let down = t.tile(2, 4);
        assert_eq!(down.kind, TileKind::StairsDown);
        assert!((down.origin[2] - 8.0 * 0.23).abs() < 1e-5);
    }

    #[test]
    fn a_uniform_terrain_is_one_kind_at_one_difficulty() {
        let cfg = TerrainConfig {
            levels: 3,
            columns: 3,
            ..TerrainConfig::default()
        };
        let t = Terrain::uniform(&cfg, TileKind::StairsDown, 0.5);
        assert_eq!(t.tiles.len(), 9);
        // Halfway between 5 and 23 cm: 14 cm steps, 8 of them down from
        // each platform, in every tile.
        for tile in &t.tiles {
            assert_eq!((tile.kind, tile.difficulty), (TileKind::StairsDown, 0.5));
            assert!((tile.origin[2] - 8.0 * 0.14).abs() < 1e-5, "{tile:?}");
        }
        // Clamped into [0, 1].
        assert_eq!(
            Terrain::uniform(&cfg, TileKind::Gap, 7.0).tiles[0].difficulty,
            1.0
        );
        for kind in TileKind::ALL {
            assert_eq!(TileKind::from_name(kind.name()), Some(kind));
            // The same name as in a config file.
            let toml = toml::Value::try_from(kind).unwrap();
            assert_eq!(toml.as_str(), Some(kind.name()));
        }
        assert_eq!(TileKind::from_name("stairs"), None);
    }

    #[test]
    fn slopes_rise_at_the_levels_gradient() {
        let cfg = small();
        let t = Terrain::generate(&cfg);
        let top = t.tile(2, 0);
        assert_eq!(top.kind, TileKind::SlopeUp);
        let [cx, cy, cz] = top.origin;
        // 0.47 over the 2.5 m run: the platform 1.175 m down.
        assert!((cz + 0.47 * 2.5).abs() < 0.003, "{cz}");
        // Over 2 m of the slope (heights quantised to 5 mm): 25°.
        let rise = t.field.height(cx + 3.6, cy) - t.field.height(cx + 1.6, cy);
        let angle = (rise / 2.0).atan().to_degrees();
        assert!(
            (angle - 0.47f64.atan().to_degrees()).abs() < 0.2,
            "{angle}°"
        );
        assert!(angle > 25.0 - 0.2);
        // Climbing along +x, the normal leans back (−x), within a cell's
        // quantisation of the slope's 25°.
        let (_, n) = t.field.height_and_normal(cx + 2.5, cy + 0.05);
        assert!(
            n[0] < 0.0 && (n[2].acos().to_degrees() - angle).abs() < 2.0,
            "{n:?}"
        );
        // Level 0 is flat.
        assert!(t.tile(0, 0).origin[2].abs() < 1e-9);
    }

    #[test]
    fn the_same_seed_gives_the_same_terrain() {
        let cfg = small();
        let (a, b) = (Terrain::generate(&cfg), Terrain::generate(&cfg));
        assert_eq!(a.field, b.field);
        let other = Terrain::generate(&TerrainConfig { seed: 2, ..cfg });
        assert_ne!(a.field, other.field, "rough and obstacle tiles differ");
        // Rough bumps stay within the peak-to-peak range.
        let rough = a.tile(0, 2);
        assert_eq!(rough.kind, TileKind::RoughSlope);
        let [cx, cy, _] = rough.origin;
        for k in 0..50 {
            let z = a.field.height(cx - 3.0 + 0.12 * k as f64, cy + 1.0);
            assert!(z.abs() <= 0.025 + 1e-6, "{z}");
        }
    }

    /// legged_gym's rule on constructed episodes.
    #[test]
    fn the_curriculum_moves_up_past_half_a_tile_and_down_below_half_the_command() {
        let cfg = TerrainConfig::default();
        assert_eq!(
            next_level(&cfg, 3, 4.1, 10.0, 0.0),
            4,
            "walked out of its tile"
        );
        assert_eq!(
            next_level(&cfg, 3, 3.9, 6.0, 0.0),
            3,
            "far enough for its command"
        );
        assert_eq!(
            next_level(&cfg, 3, 2.9, 6.0, 0.0),
            2,
            "less than half of 6 m"
        );
        assert_eq!(next_level(&cfg, 0, 0.0, 6.0, 0.0), 0, "no level below 0");
        assert_eq!(
            next_level(&cfg, 3, 0.0, 0.0, 0.0),
            3,
            "standing, as commanded"
        );
        // Past the top: a random level.
        assert_eq!(next_level(&cfg, 9, 5.0, 0.0, 0.0), 0);
        assert_eq!(next_level(&cfg, 9, 5.0, 0.0, 0.75), 7);
        assert_eq!(next_level(&cfg, 9, 5.0, 0.0, 0.999), 9);
    }

    /// The scan on a known terrain: a slope z = 0.2 x under a base at
    /// height 0.8, turned 90°: the scan's x axis runs along world y (flat)
    /// and its y axis along world −x.
    #[test]
    fn the_scan_reads_a_known_slope_in_the_bases_yaw_frame() {
        let (rows, cols, s) = (41, 41, 0.1);
        let heights: Vec<f32> = (0..rows * cols)
            .map(|k| (0.2 * ((k % cols) as f64 * s - 2.0)) as f32)
            .collect();
        let field = HeightField::new(rows, cols, s, [-2.0, -2.0], heights).unwrap();
        let scan = ScanConfig::default();
        assert_eq!(scan.len(), 187);
        assert_eq!(scan.point(0), [-0.8, -0.5]);
        assert_eq!(scan.point(16), [0.8, -0.5]);
        let last = scan.point(186);
        assert!((last[0] - 0.8).abs() < 1e-12 && (last[1] - 0.5).abs() < 1e-12);
        let mut out = vec![0.0; 187];
        scan.scan(
            Some(&field),
            [0.0, 0.0, 0.8],
            std::f64::consts::FRAC_PI_2,
            &mut out,
        );
        for (k, v) in out.iter().enumerate() {
            let [_, py] = scan.point(k);
            // World x of the point = −py; ground = 0.2 (−py).
            let want = 0.8 - 0.2 * (-py) - 0.5;
            assert!((v - want).abs() < 1e-6, "point {k}: {v} vs {want}");
        }
        // Clipped at ±1 m.
        scan.scan(Some(&field), [0.0, 0.0, 5.0], 0.0, &mut out);
        assert!(out.iter().all(|v| *v == 1.0));
    }
}
