//! Small raster plots written as PNG (no fonts: axes and series only; the
//! captions live in the README and the JSON beside them).

/// An RGB raster with panels of line plots.
pub struct Canvas {
    width: usize,
    height: usize,
    pixels: Vec<[u8; 3]>,
}

pub const BACKGROUND: [u8; 3] = [30, 34, 40];
pub const GRID: [u8; 3] = [58, 64, 72];
pub const AXIS: [u8; 3] = [120, 128, 138];
pub const YELLOW: [u8; 3] = [255, 212, 121];
pub const BLUE: [u8; 3] = [124, 196, 255];
pub const GREEN: [u8; 3] = [120, 220, 150];

/// A panel: a pixel rectangle and the data ranges it shows.
#[derive(Clone, Copy)]
pub struct Panel {
    pub x: usize,
    pub y: usize,
    pub w: usize,
    pub h: usize,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
}

impl Panel {
    fn px(&self, x: f64) -> i64 {
        let (a, b) = self.x_range;
        self.x as i64 + ((x - a) / (b - a).max(1e-12) * self.w as f64) as i64
    }
    fn py(&self, y: f64) -> i64 {
        let (a, b) = self.y_range;
        let y = y.clamp(a, b);
        (self.y + self.h) as i64 - ((y - a) / (b - a).max(1e-12) * self.h as f64) as i64
    }
}

impl Canvas {
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            pixels: vec![BACKGROUND; width * height],
        }
    }

    fn dot(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            self.pixels[y as usize * self.width + x as usize] = c;
        }
    }

    /// Horizontal grid lines every `step` in y (the zero line brighter).
    pub fn grid(&mut self, p: &Panel, step: f64) {
        let mut g = (p.y_range.0 / step).ceil() * step;
        while g <= p.y_range.1 + 1e-9 {
            let c = if g.abs() < 1e-9 { AXIS } else { GRID };
            let y = p.py(g);
            for x in p.x..p.x + p.w {
                self.dot(x as i64, y, c);
            }
            g += step;
        }
        for y in p.y..=p.y + p.h {
            self.dot(p.x as i64, y as i64, AXIS);
        }
    }

    /// A polyline, two pixels thick.
    pub fn line(&mut self, p: &Panel, points: impl IntoIterator<Item = (f64, f64)>, c: [u8; 3]) {
        let mut last: Option<(i64, i64)> = None;
        for (x, y) in points {
            if !(x.is_finite() && y.is_finite()) {
                continue;
            }
            let (px, py) = (p.px(x), p.py(y));
            if let Some((lx, ly)) = last {
                let n = (px - lx).abs().max((py - ly).abs()).max(1);
                for k in 0..=n {
                    let (qx, qy) = (lx + (px - lx) * k / n, ly + (py - ly) * k / n);
                    for (dx, dy) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                        self.dot(qx + dx, qy + dy, c);
                    }
                }
            }
            last = Some((px, py));
        }
    }

    pub fn to_png(&self) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut out, self.width as u32, self.height as u32);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header().expect("an in-memory PNG");
            let data: Vec<u8> = self.pixels.iter().flatten().copied().collect();
            writer.write_image_data(&data).expect("an in-memory PNG");
        }
        out
    }
}

/// The learning curve of a run from its `metrics.csv`: mean episode reward
/// (blue, left panel) and mean episode length (green, right panel) against
/// iteration; grid lines every 5 reward units and every 100 steps.
pub fn learning_curve(csv: &str) -> Option<Vec<u8>> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next()?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (it, reward, length) = (
        col("iteration")?,
        col("mean_reward")?,
        col("mean_episode_length")?,
    );
    let rows: Vec<(f64, f64, f64)> = lines
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let get = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok());
            Some((
                get(it)?,
                get(reward).unwrap_or(f64::NAN),
                get(length).unwrap_or(f64::NAN),
            ))
        })
        .collect();
    if rows.len() < 2 {
        return None;
    }
    let last = rows.last()?.0;
    let finite = |v: f64| v.is_finite();
    let rmax = rows
        .iter()
        .map(|r| r.1)
        .filter(|v| finite(*v))
        .fold(1.0f64, f64::max);
    let rmin = rows
        .iter()
        .map(|r| r.1)
        .filter(|v| finite(*v))
        .fold(0.0f64, f64::min);
    let lmax = rows
        .iter()
        .map(|r| r.2)
        .filter(|v| finite(*v))
        .fold(1.0f64, f64::max);
    let mut canvas = Canvas::new(900, 320);
    let panel = |x: usize, top: f64, bottom: f64| Panel {
        x,
        y: 20,
        w: 410,
        h: 280,
        x_range: (0.0, last),
        y_range: (bottom, top),
    };
    let left = panel(20, rmax * 1.05, rmin);
    let right = panel(470, lmax * 1.05, 0.0);
    canvas.grid(&left, 5.0);
    canvas.grid(&right, 100.0);
    canvas.line(&left, rows.iter().map(|r| (r.0, r.1)), BLUE);
    canvas.line(&right, rows.iter().map(|r| (r.0, r.2)), GREEN);
    Some(canvas.to_png())
}
