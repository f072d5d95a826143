//! PNG plots (plotters): line charts and heat maps.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// A plot's drawing area: an RGB buffer in memory.
type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Draw a `w` × `h` plot with `draw` into memory, then write it as PNG
/// through the one safe writer ([`cat_env::io::write_atomic`]): a pipe, a
/// device or a folder at `path` is refused, and a reader never sees half a
/// file.
fn write_png(
    path: &Path,
    (w, h): (u32, u32),
    draw: impl FnOnce(&Area) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root).map_err(|e| anyhow::anyhow!("drawing the plot {}: {e}", path.display()))?;
        root.present()
            .map_err(|e| anyhow::anyhow!("drawing the plot {}: {e}", path.display()))?;
    }
    let mut png = Vec::new();
    use image::ImageEncoder as _;
    image::codecs::png::PngEncoder::new(&mut png).write_image(
        &rgb,
        w,
        h,
        image::ColorType::Rgb8,
    )?;
    cat_env::io::write_atomic(path, &png)?;
    Ok(())
}

/// One line of a chart: label, points, and whether to draw markers only.
pub struct Series<'a> {
    pub label: &'a str,
    pub points: Vec<(f64, f64)>,
    pub markers_only: bool,
}

/// Matplotlib's tab10 colours, the grey moved up, then black, a dark gold,
/// navy, magenta and a dark teal: fifteen series before one repeats.
const COLORS: [RGBColor; 15] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(90, 90, 90),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(0, 0, 0),
    RGBColor(150, 110, 0),
    RGBColor(0, 0, 128),
    RGBColor(170, 0, 170),
    RGBColor(0, 120, 90),
];

/// A readable tick label: no trailing ".0", thousands as k and millions as M
/// (as TensorBoard shows steps), at most 3 significant digits otherwise.
pub fn tick(v: &f64) -> String {
    let a = v.abs();
    let trim = |x: String| {
        if x.contains('.') {
            x.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            x
        }
    };
    match a {
        0.0 => "0".into(),
        a if a >= 1e6 => trim(format!("{:.2}", v / 1e6)) + "M",
        a if a >= 1e4 => trim(format!("{:.1}", v / 1e3)) + "k",
        a if a >= 100.0 => format!("{v:.0}"),
        a if a >= 1.0 => trim(format!("{v:.2}")),
        _ => trim(format!("{v:.3}")),
    }
}

/// The tick label of a log10 axis value: 10^v to 2 significant digits.
fn log_tick(v: &f64) -> String {
    let x = 10f64.powf(*v);
    let unit = 10f64.powi(x.log10().floor() as i32 - 1);
    let rounded = (x / unit).round() * unit;
    // Printed at the rounding's own precision, so no binary residue shows.
    let digits = (-(unit.log10().round() as i32)).max(0) as usize;
    tick(&format!("{rounded:.digits$}").parse().unwrap_or(rounded))
}

/// One panel of [`panels`]: its y-axis label (with the unit), its series, and
/// whether its y axis is logarithmic (non-positive values are left out).
pub struct Panel<'a> {
    pub y_label: &'a str,
    pub series: Vec<Series<'a>>,
    pub log_y: bool,
}

impl<'a> Panel<'a> {
    /// A panel with a linear y axis.
    pub fn linear(y_label: &'a str, series: Vec<Series<'a>>) -> Self {
        Panel {
            y_label,
            series,
            log_y: false,
        }
    }
}

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let pts = series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let pad = |a: f64, b: f64| {
        let d = if b > a { 0.06 * (b - a) } else { 1.0 };
        (a - d, b + d)
    };
    (pad(x0, x1), pad(y0, y1))
}

/// A line chart with a legend, written as PNG.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> anyhow::Result<()> {
    let draw = |root: &Area| -> anyhow::Result<()> {
        root.fill(&WHITE)?;
        let ((x0, x1), (y0, y1)) = bounds(series);
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .label_style(("sans-serif", 15))
            .draw()?;
        for (k, s) in series.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            let style = c.stroke_width(2);
            if s.markers_only {
                chart
                    .draw_series(s.points.iter().map(|&p| Circle::new(p, 5, c.filled())))?
                    .label(s.label)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
            } else {
                chart
                    .draw_series(LineSeries::new(s.points.clone(), style))?
                    .label(s.label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
                chart.draw_series(s.points.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .position(legend_corner(series, ((x0, x1), (y0, y1))))
            .draw()?;
        root.present()?;
        Ok(())
    };
    write_png(path, (900, 600), draw)
}

/// The corner of the chart whose box (the outer 45 % of the width, 35 % of
/// the height) holds the fewest points, upper left on a tie: where the
/// legend hides the least.
fn legend_corner(series: &[Series], bounds: ((f64, f64), (f64, f64))) -> SeriesLabelPosition {
    let ((x0, x1), (y0, y1)) = bounds;
    let in_box = |x: f64, y: f64, left: bool, top: bool| {
        let near_x = if left {
            x <= x0 + 0.45 * (x1 - x0)
        } else {
            x >= x1 - 0.45 * (x1 - x0)
        };
        let near_y = if top {
            y >= y1 - 0.35 * (y1 - y0)
        } else {
            y <= y0 + 0.35 * (y1 - y0)
        };
        near_x && near_y
    };
    let corners = [
        (SeriesLabelPosition::UpperLeft, true, true),
        (SeriesLabelPosition::UpperRight, false, true),
        (SeriesLabelPosition::LowerRight, false, false),
        (SeriesLabelPosition::LowerLeft, true, false),
    ];
    let count = |left: bool, top: bool| {
        let pts = series.iter().flat_map(|s| s.points.iter());
        pts.filter(|&&(x, y)| in_box(x, y, left, top)).count()
    };
    let mut best = (SeriesLabelPosition::UpperLeft, usize::MAX);
    for (pos, left, top) in corners {
        let n = count(left, top);
        if n < best.1 {
            best = (pos, n);
        }
    }
    best.0
}

/// A heat map of `values[i][j]` at `(xs[i], ys[j])`, with each cell's value printed.
pub fn heat_map(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    xs: &[f64],
    ys: &[f64],
    values: &[Vec<f64>],
) -> anyhow::Result<()> {
    let draw = |root: &Area| -> anyhow::Result<()> {
        root.fill(&WHITE)?;
        let (nx, ny) = (xs.len(), ys.len());
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(0..nx, 0..ny)?;
        let xs_l: Vec<String> = xs.iter().map(|x| format!("{x}")).collect();
        let ys_l: Vec<String> = ys.iter().map(|y| format!("{y}")).collect();
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_labels(nx)
            .y_labels(ny)
            .x_label_formatter(&|i| xs_l.get(*i).cloned().unwrap_or_default())
            .y_label_formatter(&|j| ys_l.get(*j).cloned().unwrap_or_default())
            .label_style(("sans-serif", 15))
            .draw()?;
        let flat: Vec<f64> = values.iter().flatten().copied().collect();
        let lo = flat.iter().copied().fold(f64::MAX, f64::min);
        let hi = flat.iter().copied().fold(f64::MIN, f64::max);
        for (i, col) in values.iter().enumerate() {
            for (j, &v) in col.iter().enumerate() {
                let u = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
                let c = HSLColor(0.66 * (1.0 - u), 0.75, 0.55);
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(i, j), (i + 1, j + 1)],
                    c.filled(),
                )))?;
                chart.draw_series(std::iter::once(Text::new(
                    format!("{v:.1}"),
                    (i, j + 1),
                    ("sans-serif", 14).into_font().color(&BLACK),
                )))?;
            }
        }
        root.present()?;
        Ok(())
    };
    write_png(path, (900, 600), draw)
}

/// A column of line charts sharing the x axis, one per `(y_label, series)`, as PNG.
pub fn panels(path: &Path, title: &str, x_label: &str, panels: &[Panel]) -> anyhow::Result<()> {
    let h = 220 * panels.len() as u32 + 60;
    let draw = |root: &Area| -> anyhow::Result<()> {
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 24))?;
        let areas = root.split_evenly((panels.len(), 1));
        let x_all: Vec<(f64, f64)> = panels
            .iter()
            .flat_map(|p| p.series.iter().flat_map(|s| s.points.iter().copied()))
            .collect();
        let x0 = x_all.iter().map(|p| p.0).fold(f64::MAX, f64::min);
        let x1 = x_all.iter().map(|p| p.0).fold(f64::MIN, f64::max);
        for (area, panel) in areas.iter().zip(panels) {
            // A log axis plots log10 of the values, and labels its ticks 10^v.
            let series: Vec<Series> = panel
                .series
                .iter()
                .map(|s| Series {
                    label: s.label,
                    points: match panel.log_y {
                        false => s.points.clone(),
                        true => s
                            .points
                            .iter()
                            .filter(|p| p.1 > 0.0)
                            .map(|&(x, y)| (x, y.log10()))
                            .collect(),
                    },
                    markers_only: s.markers_only,
                })
                .collect();
            let ((_, _), (y0, y1)) = bounds(&series);
            let mut chart = ChartBuilder::on(area)
                .margin(8)
                .x_label_area_size(35)
                .y_label_area_size(65)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            let y_ticks: &dyn Fn(&f64) -> String = if panel.log_y { &log_tick } else { &tick };
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(panel.y_label)
                .x_label_formatter(&tick)
                .y_label_formatter(y_ticks)
                .label_style(("sans-serif", 14))
                .draw()?;
            for (k, s) in series.iter().enumerate() {
                let c = COLORS[k % COLORS.len()];
                chart
                    .draw_series(LineSeries::new(s.points.clone(), c.stroke_width(2)))?
                    .label(s.label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .position(SeriesLabelPosition::UpperLeft)
                .draw()?;
        }
        root.present()?;
        Ok(())
    };
    write_png(path, (900, h), draw)
}

/// A histogram of `values` in `bins` equal bins, as PNG.
pub fn histogram(
    path: &Path,
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
) -> anyhow::Result<()> {
    let draw = |root: &Area| -> anyhow::Result<()> {
        root.fill(&WHITE)?;
        let lo = values.iter().copied().fold(f64::MAX, f64::min).min(0.0);
        let hi = values
            .iter()
            .copied()
            .fold(f64::MIN, f64::max)
            .max(lo + 1e-9);
        let width = (hi - lo) / bins as f64;
        let mut counts = vec![0u32; bins];
        for v in values {
            counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
        }
        let top = counts.iter().copied().max().unwrap_or(1);
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(lo..hi, 0u32..top + top / 10 + 1)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("releases")
            .x_label_formatter(&tick)
            .label_style(("sans-serif", 15))
            .draw()?;
        chart.draw_series(counts.iter().enumerate().map(|(k, &c)| {
            let x0 = lo + k as f64 * width;
            Rectangle::new([(x0, 0), (x0 + width, c)], COLORS[0].mix(0.8).filled())
        }))?;
        root.present()?;
        Ok(())
    };
    write_png(path, (900, 600), draw)
}

/// The landing after touch-down: tilts, joint slips, ground force, kinetic energy.
pub fn landing(path: &Path, trace: &[cat_env::landing::LandingSample]) -> anyhow::Result<()> {
    anyhow::ensure!(!trace.is_empty(), "no landing samples to plot");
    let line = |label, f: &dyn Fn(&cat_env::landing::LandingSample) -> f64| Series {
        label,
        points: trace.iter().map(|s| (s.t_s, f(s))).collect(),
        markers_only: false,
    };
    let slips: Vec<Series> = cat_env::flight::JOINT_NAMES
        .iter()
        .enumerate()
        .map(|(j, name)| line(name, &|s| s.slip_rad[j].to_degrees()))
        .collect();
    panels(
        path,
        "After touch-down (rapier3d)",
        "time since touch-down (s)",
        &[
            Panel::linear(
                "landing tilt (deg)",
                vec![
                    line("front half", &|s| s.tilt_front_deg),
                    line("back half", &|s| s.tilt_back_deg),
                ],
            ),
            Panel::linear("joint slip q - q_ref (deg)", slips),
            Panel::linear(
                "ground force (N)",
                vec![line("total", &|s| s.ground_force_n)],
            ),
            Panel::linear(
                "kinetic energy (J)",
                vec![line("robot", &|s| s.kinetic_energy_j)],
            ),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_as_people_write_numbers() {
        let t = |v: f64| tick(&v);
        assert_eq!(t(100_000.0), "100k");
        assert_eq!(t(12_000_000.0), "12M");
        assert_eq!(t(1_500_000.0), "1.5M");
        assert_eq!(t(60.0), "60");
        assert_eq!(t(2.5), "2.5");
        assert_eq!(t(0.044), "0.044");
        assert_eq!(t(-20.0), "-20");
        assert_eq!(t(0.0), "0");
        // A log axis labels 10^v.
        assert_eq!(log_tick(&1.0), "10");
        assert_eq!(log_tick(&0.2), "1.6");
        assert_eq!(log_tick(&-1.0), "0.1");
        assert_eq!(log_tick(&2.2), "160");
    }
}
