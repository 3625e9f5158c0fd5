//! PNG figures drawn with `plotters`: every panel has a title, axes with
//! numbers and units, and a legend. The font is embedded in the binary (a
//! subset of DejaVu Sans, `assets/`), so a figure reads the same on every
//! machine, fonts installed or not.
//!
//! The figures: a run's learning curve (`metrics.csv`), eval's commanded
//! against actual velocity, and the sim-to-sim comparison (gait and MuJoCo
//! side by side). `gait plot` redraws each from its files.

use anyhow::{anyhow, bail, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::OnceLock;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans-plots.ttf");
const FAMILY: &str = "gait-sans";

/// Registers the embedded font with plotters, once per process.
fn font() -> Result<&'static str> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(FAMILY)
    } else {
        bail!("the embedded plot font (assets/DejaVuSans-plots.ttf) does not parse")
    }
}

/// Line colours, distinguishable in print and for most colour vision.
pub const COMMANDED: RGBColor = RGBColor(230, 159, 0);
pub const GAIT: RGBColor = RGBColor(0, 114, 178);
pub const MUJOCO: RGBColor = RGBColor(213, 94, 0);
pub const SECOND: RGBColor = RGBColor(0, 158, 115);

/// One line of a panel.
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    /// Dashed lines mark references (commands).
    pub dashed: bool,
    /// Faint lines (thin and pale) show raw data under a smoothed line.
    pub faint: bool,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    pub fn new(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            color,
            dashed: false,
            faint: false,
            points,
        }
    }
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
    pub fn faint(mut self) -> Self {
        self.faint = true;
        self
    }
}

/// The running mean over `window` points (fewer at the start), NaNs skipped.
pub fn running_mean(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    let window = window.max(1);
    (0..points.len())
        .map(|i| {
            let from = (i + 1).saturating_sub(window);
            let finite: Vec<f64> = points[from..=i]
                .iter()
                .map(|p| p.1)
                .filter(|v| v.is_finite())
                .collect();
            let mean = if finite.is_empty() {
                f64::NAN
            } else {
                finite.iter().sum::<f64>() / finite.len() as f64
            };
            (points[i].0, mean)
        })
        .collect()
}

/// An axis number as people write it: 200, 0.5, −0.25 (no "200.0", no "−0").
fn tick(v: &f64) -> String {
    let v = if v.abs() < 1e-12 { 0.0 } else { *v };
    let text = if (v - v.round()).abs() < 1e-9 {
        format!("{v:.0}")
    } else {
        let t = format!("{v:.3}");
        t.trim_end_matches('0').trim_end_matches('.').to_string()
    };
    text.replacen('-', "\u{2212}", 1)
}

/// One panel: a line chart with its own axes.
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Draw the legend in this panel (figures with many panels draw it once).
    pub legend: bool,
}

/// The data range of a panel's finite points, padded by 5 % (and by a
/// little when flat), with y always including 0 when `with_zero`.
fn ranges(series: &[Series], with_zero: bool) -> Option<((f64, f64), (f64, f64))> {
    let finite = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let mut any = false;
    for &(x, y) in finite {
        any = true;
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if !any {
        return None;
    }
    if with_zero {
        (y0, y1) = (y0.min(0.0), y1.max(0.0));
    }
    let pad = |a: f64, b: f64| {
        let d = (b - a).abs().max(1e-3 * a.abs().max(b.abs())).max(1e-6);
        (a - 0.05 * d, b + 0.05 * d)
    };
    let x = if x1 > x0 { (x0, x1) } else { pad(x0, x1) };
    Some((x, pad(y0, y1)))
}

/// The corner the data leave free: where the right half of the data runs
/// high, the lower right, otherwise the upper right.
fn legend_corner(series: &[Series], xr: (f64, f64), yr: (f64, f64)) -> SeriesLabelPosition {
    let mid_x = 0.5 * (xr.0 + xr.1);
    let right: Vec<f64> = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.0 >= mid_x && p.1.is_finite())
        .map(|p| p.1)
        .collect();
    let mean = right.iter().sum::<f64>() / right.len().max(1) as f64;
    if mean > 0.5 * (yr.0 + yr.1) {
        SeriesLabelPosition::LowerRight
    } else {
        SeriesLabelPosition::UpperRight
    }
}

/// Draws one panel into `area`.
fn draw_panel(area: &DrawingArea<BitMapBackend<'_>, Shift>, panel: &Panel) -> Result<()> {
    let family = font()?;
    let Some((xr, yr)) = ranges(&panel.series, true) else {
        // Nothing finite to draw: say so rather than leave a blank square.
        area.draw_text(
            &format!("{}: no data", panel.title),
            &(family, 16).into_font().color(&BLACK),
            (10, 10),
        )?;
        return Ok(());
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (family, 17))
        .margin(8)
        .x_label_area_size(38)
        .y_label_area_size(56)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .label_style((family, 13))
        .axis_desc_style((family, 14))
        .max_light_lines(0)
        .bold_line_style(RGBColor(225, 225, 225))
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()?;
    if yr.0 < 0.0 && yr.1 > 0.0 {
        chart.draw_series(LineSeries::new(
            [(xr.0, 0.0), (xr.1, 0.0)],
            RGBColor(120, 120, 120).stroke_width(1),
        ))?;
    }
    for s in &panel.series {
        let style = if s.faint {
            s.color.mix(0.3).stroke_width(1)
        } else {
            s.color.stroke_width(2)
        };
        let points = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        let drawn = if s.dashed {
            chart.draw_series(DashedLineSeries::new(points, 7, 5, style))?
        } else {
            chart.draw_series(LineSeries::new(points, style))?
        };
        if !s.label.is_empty() {
            drawn
                .label(&s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
        }
    }
    if panel.legend {
        chart
            .configure_series_labels()
            .position(legend_corner(&panel.series, xr, yr))
            .label_font((family, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .draw()?;
    }
    Ok(())
}

/// A figure: a title over `panels` laid out in `cols` columns, each
/// `panel_size` pixels, as PNG bytes.
pub fn figure(
    title: &str,
    panels: &[Panel],
    cols: usize,
    panel_size: (u32, u32),
) -> Result<Vec<u8>> {
    if panels.is_empty() {
        bail!("a figure needs at least one panel ({title})");
    }
    let family = font()?;
    let cols = cols.clamp(1, panels.len());
    let rows = panels.len().div_ceil(cols);
    const TITLE_H: u32 = 34;
    let (w, h) = (
        panel_size.0 * cols as u32,
        panel_size.1 * rows as u32 + TITLE_H,
    );
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let body = root.titled(title, (family, 20))?;
        for (area, panel) in body.split_evenly((rows, cols)).iter().zip(panels) {
            draw_panel(area, panel).with_context(|| format!("drawing '{}'", panel.title))?;
        }
        root.present()?;
    }
    encode_png(&rgb, w, h)
}

fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(out)
}

/// A column of `metrics.csv` by name, as (iteration, value) points.
fn column(csv: &str, name: &str) -> Result<Vec<(f64, f64)>> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| anyhow!("empty metrics"))?
        .split(',')
        .collect();
    let find = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .ok_or_else(|| anyhow!("metrics have no column '{n}'"))
    };
    let (it, col) = (find("iteration")?, find(name)?);
    Ok(lines
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let get = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok());
            Some((get(it)?, get(col).unwrap_or(f64::NAN)))
        })
        .collect())
}

/// Iterations the learning curve's running means span.
const SMOOTHING: usize = 20;

/// Raw values faint, under their running mean (which carries the label).
fn smoothed(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Vec<Series> {
    let mean = running_mean(&points, SMOOTHING);
    vec![
        Series::new("", color, points).faint(),
        Series::new(format!("{label} ({SMOOTHING}-iteration mean)"), color, mean),
    ]
}

/// A run's learning curve from its `metrics.csv`: mean episode return and
/// mean episode length against iteration, and the tracking terms'
/// per-episode sums. `None` before two rows exist.
pub fn learning_curve(csv: &str, run: &str) -> Result<Option<Vec<u8>>> {
    let reward = column(csv, "mean_reward")?;
    if reward.len() < 2 {
        return Ok(None);
    }
    let length = column(csv, "mean_episode_length")?;
    let mut panels = vec![
        Panel {
            title: "Mean episode return".into(),
            x_label: "iteration".into(),
            y_label: "return (sum of rewards)".into(),
            series: smoothed("mean return", GAIT, reward),
            legend: true,
        },
        Panel {
            title: "Mean episode length".into(),
            x_label: "iteration".into(),
            y_label: "policy steps".into(),
            series: smoothed("mean length", SECOND, length),
            legend: true,
        },
    ];
    // The tracking terms, when the run logs them (every gait run does).
    if let (Ok(lin), Ok(yaw)) = (
        column(csv, "episode_lin_vel"),
        column(csv, "episode_yaw_rate"),
    ) {
        panels.push(Panel {
            title: "Tracking rewards per episode".into(),
            x_label: "iteration".into(),
            y_label: "episode sum of the term".into(),
            series: smoothed("linear velocity", GAIT, lin)
                .into_iter()
                .chain(smoothed("yaw rate", MUJOCO, yaw))
                .collect(),
            legend: true,
        });
    }
    // The terrain curriculum's mean level, on terrain runs.
    if let Ok(level) = column(csv, "episode_terrain_level") {
        panels.push(Panel {
            title: "Terrain curriculum".into(),
            x_label: "iteration".into(),
            y_label: "mean terrain level".into(),
            series: smoothed("mean level", SECOND, level),
            legend: true,
        });
    }
    let cols = panels.len();
    figure(&format!("Learning curve: {run}"), &panels, cols, (460, 340)).map(Some)
}

/// One scenario's velocity traces for [`velocity_figure`].
pub struct ScenarioTraces {
    pub name: String,
    /// (vx, vy, ωz): the largest component chooses the panel's axis.
    pub command: [f64; 3],
    /// Seconds between rows.
    pub dt: f64,
    /// Commanded (vx, vy, ωz) then actual (vx, vy, ωz), per row.
    pub commanded: Vec<[f64; 6]>,
    /// Actual velocity in each simulator: (label, colour, rows of the same layout).
    pub actual: Vec<(String, RGBColor, Vec<[f64; 6]>)>,
}

/// The component a scenario commands (0 vx, 1 vy, 2 ωz), its name and unit.
pub fn commanded_axis(command: &[f64; 3]) -> (usize, &'static str, &'static str) {
    let k = (0..3)
        .max_by(|&a, &b| command[a].abs().total_cmp(&command[b].abs()))
        .unwrap_or(0);
    match k {
        0 => (0, "forward velocity vx", "m/s"),
        1 => (1, "sideways velocity vy", "m/s"),
        _ => (2, "yaw rate ωz", "rad/s"),
    }
}

/// Commanded against actual velocity, one panel per scenario that commands
/// a velocity (3 columns): the commanded component dashed, each simulator's
/// actual one solid, against time.
pub fn velocity_figure(title: &str, scenarios: &[ScenarioTraces]) -> Result<Vec<u8>> {
    let mut panels = Vec::new();
    for s in scenarios
        .iter()
        .filter(|s| s.command.iter().any(|c| *c != 0.0))
    {
        let (k, what, unit) = commanded_axis(&s.command);
        let at = |rows: &[[f64; 6]], col: usize| -> Vec<(f64, f64)> {
            rows.iter()
                .enumerate()
                .map(|(t, r)| ((t as f64 + 0.5) * s.dt, r[col]))
                .collect()
        };
        let mut series = vec![Series::new("commanded", COMMANDED, at(&s.commanded, k)).dashed()];
        for (label, color, rows) in &s.actual {
            series.push(Series::new(label.clone(), *color, at(rows, 3 + k)));
        }
        panels.push(Panel {
            title: s.name.clone(),
            x_label: "time (s)".into(),
            y_label: format!("{what} ({unit})"),
            series,
            legend: panels.is_empty(),
        });
    }
    if panels.is_empty() {
        bail!("no scenario commands a velocity: nothing to plot");
    }
    figure(title, &panels, 3, (400, 270))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(png_bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    /// Pixels that are neither white nor one of the series' colours: text
    /// and axes, drawn in black and greys.
    fn dark_pixels(rgb: &[u8], rows: std::ops::Range<u32>, w: u32) -> usize {
        rgb.chunks(3)
            .enumerate()
            .filter(|(i, p)| {
                let y = *i as u32 / w;
                rows.contains(&y) && p[0] < 80 && p[1] < 80 && p[2] < 80
            })
            .count()
    }

    #[test]
    fn the_embedded_font_draws_a_title_and_the_series_draw_in_their_colours() {
        let points: Vec<(f64, f64)> = (0..50)
            .map(|i| (i as f64, (i as f64 * 0.1).sin()))
            .collect();
        let panel = Panel {
            title: "sine".into(),
            x_label: "time (s)".into(),
            y_label: "value (m)".into(),
            series: vec![Series::new("sin", GAIT, points)],
            legend: true,
        };
        let png_bytes = figure("A title", &[panel], 1, (400, 300)).unwrap();
        let (w, h, rgb) = decode(&png_bytes);
        assert_eq!((w, h), (400, 334));
        // The title band (34 px) holds dark text: the font drew glyphs.
        assert!(dark_pixels(&rgb, 0..34, w) > 40, "no title text");
        // The series' colour appears in the plot.
        let blue = rgb
            .chunks(3)
            .filter(|p| p[0] == GAIT.0 && p[1] == GAIT.1 && p[2] == GAIT.2)
            .count();
        assert!(blue > 100, "{blue} pixels of the series");
        // A figure with a different title differs only in its title band.
        let panel2 = Panel {
            title: "sine".into(),
            x_label: "time (s)".into(),
            y_label: "value (m)".into(),
            series: vec![Series::new(
                "sin",
                GAIT,
                (0..50)
                    .map(|i| (i as f64, (i as f64 * 0.1).sin()))
                    .collect(),
            )],
            legend: true,
        };
        let (_, _, rgb2) =
            decode(&figure("Another, longer title", &[panel2], 1, (400, 300)).unwrap());
        let row = (w * 3) as usize;
        assert_ne!(rgb[..34 * row], rgb2[..34 * row]);
        assert_eq!(rgb[34 * row..], rgb2[34 * row..]);
    }

    #[test]
    fn ranges_pad_the_data_and_include_zero() {
        let s = [Series::new(
            "a",
            GAIT,
            vec![(0.0, 1.0), (10.0, 2.0), (5.0, f64::NAN)],
        )];
        let ((x0, x1), (y0, y1)) = ranges(&s, true).unwrap();
        assert_eq!((x0, x1), (0.0, 10.0));
        assert!(y0 < 0.0 && y0 > -0.2 && y1 > 2.0 && y1 < 2.2, "{y0} {y1}");
        assert!(ranges(&[Series::new("b", GAIT, vec![(1.0, f64::NAN)])], true).is_none());
    }

    #[test]
    fn ticks_read_as_written_numbers_and_running_means_skip_gaps() {
        assert_eq!(tick(&200.0), "200");
        assert_eq!(tick(&-0.0), "0");
        assert_eq!(tick(&0.5), "0.5");
        assert_eq!(tick(&-0.25), "\u{2212}0.25");
        let p = [(0.0, 1.0), (1.0, f64::NAN), (2.0, 4.0), (3.0, 7.0)];
        let m = running_mean(&p, 2);
        assert_eq!(m[0], (0.0, 1.0));
        assert_eq!(m[1], (1.0, 1.0));
        assert_eq!(m[2], (2.0, 4.0));
        assert_eq!(m[3], (3.0, 5.5));
    }

    #[test]
    fn the_commanded_axis_is_the_largest_command() {
        assert_eq!(commanded_axis(&[1.0, 0.0, 0.0]).0, 0);
        assert_eq!(commanded_axis(&[0.0, -0.5, 0.0]).0, 1);
        assert_eq!(commanded_axis(&[0.0, 0.0, -1.0]).2, "rad/s");
    }

    #[test]
    fn a_learning_curve_needs_two_rows_and_names_a_missing_column() {
        let csv = "iteration,mean_reward,mean_episode_length\n0,1.0,10\n";
        assert!(learning_curve(csv, "r").unwrap().is_none());
        let csv2 = format!("{csv}1,2.0,20\n");
        let (w, _, _) = decode(&learning_curve(&csv2, "r").unwrap().unwrap());
        assert_eq!(w, 2 * 460, "two panels without the tracking columns");
        let err = learning_curve("iteration,x\n0,1\n", "r")
            .unwrap_err()
            .to_string();
        assert!(err.contains("mean_reward"), "{err}");
    }
}
