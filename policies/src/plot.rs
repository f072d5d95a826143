//! PNG plots (plotters): line charts and heat maps.

use plotters::prelude::*;
use std::path::Path;

/// One line of a chart: label, points, and whether to draw markers only.
pub struct Series<'a> {
    pub label: &'a str,
    pub points: Vec<(f64, f64)>,
    pub markers_only: bool,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(90, 90, 90),
];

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
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let ((x0, x1), (y0, y1)) = bounds(series);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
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
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    root.present()?;
    Ok(())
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
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let (nx, ny) = (xs.len(), ys.len());
    let mut chart = ChartBuilder::on(&root)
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
}

/// A column of line charts sharing the x axis, one per `(y_label, series)`, as PNG.
pub fn panels(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[(&str, Vec<Series>)],
) -> anyhow::Result<()> {
    let h = 220 * panels.len() as u32 + 60;
    let root = BitMapBackend::new(path, (900, h)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 24))?;
    let areas = root.split_evenly((panels.len(), 1));
    let x_all: Vec<(f64, f64)> = panels
        .iter()
        .flat_map(|(_, s)| s.iter().flat_map(|s| s.points.iter().copied()))
        .collect();
    let x0 = x_all.iter().map(|p| p.0).fold(f64::MAX, f64::min);
    let x1 = x_all.iter().map(|p| p.0).fold(f64::MIN, f64::max);
    for (area, (y_label, series)) in areas.iter().zip(panels) {
        let ((_, _), (y0, y1)) = bounds(series);
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(65)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(*y_label)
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
}

/// A histogram of `values` in `bins` equal bins, as PNG.
pub fn histogram(
    path: &Path,
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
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
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(lo..hi, 0u32..top + top / 10 + 1)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("releases")
        .label_style(("sans-serif", 15))
        .draw()?;
    chart.draw_series(counts.iter().enumerate().map(|(k, &c)| {
        let x0 = lo + k as f64 * width;
        Rectangle::new([(x0, 0), (x0 + width, c)], COLORS[0].mix(0.8).filled())
    }))?;
    root.present()?;
    Ok(())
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
            (
                "landing tilt (deg)",
                vec![
                    line("front half", &|s| s.tilt_front_deg),
                    line("back half", &|s| s.tilt_back_deg),
                ],
            ),
            ("joint slip q - q_ref (deg)", slips),
            (
                "ground force (N)",
                vec![line("total", &|s| s.ground_force_n)],
            ),
            (
                "kinetic energy (J)",
                vec![line("robot", &|s| s.kinetic_energy_j)],
            ),
        ],
    )
}
