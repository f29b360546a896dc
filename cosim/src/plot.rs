//! PNG plots of trajectories (plotters, bitmap backend, embedded font so
//! nothing depends on the machine's fonts).

use plotters::prelude::*;
use plotters::style::{FontFamily, FontStyle};
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Extras of a plot: vertical markers at x values with a label (fault,
/// clearing, outage and DoS windows), and a logarithmic y axis.
#[derive(Debug, Clone, Default)]
pub struct PlotOptions {
    pub markers: Vec<(f64, String)>,
    pub log_y: bool,
    /// A dot on every point, and a cross at the axis' foot for every
    /// missing (NaN) one: sweeps, where NaN means an unstable run.
    pub points: bool,
}

/// Tick labels with as many decimals as the range needs (not a fixed four).
fn label(v: f64, range: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.1e}");
    }
    let step = range / 8.0;
    let decimals = if step > 0.0 { (-step.log10().floor()).max(0.0) as usize } else { 2 };
    format!("{v:.decimals$}")
}

/// Draw one line per series against `t_s` (the x values).
pub fn lines_png(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    t_s: &[f64],
    series: &[(String, Vec<f64>)],
) -> Result<(), String> {
    lines_png_with(path, title, x_label, y_label, t_s, series, &PlotOptions::default())
}

/// The same with markers and/or a log y axis. The legend sits in its own
/// panel to the right of the traces, in as many columns as it needs.
pub fn lines_png_with(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    t_s: &[f64],
    series: &[(String, Vec<f64>)],
    opts: &PlotOptions,
) -> Result<(), String> {
    register_font();
    let err = |e: &dyn std::fmt::Display| format!("plot {}: {e}", path.display());
    let rows_per_col = 28usize;
    let cols = series.len().div_ceil(rows_per_col).max(1);
    let longest = series.iter().map(|(n, _)| n.chars().count()).max().unwrap_or(4) as u32;
    let col_w = 34 + 8 * longest;
    let legend_w = col_w * cols as u32;
    let root = BitMapBackend::new(path, (1000 + legend_w, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (plot_area, legend_area) = root.split_horizontally(1000);
    let (t0, t1) = (t_s.first().copied().unwrap_or(0.0), t_s.last().copied().unwrap_or(1.0));
    let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, v) in series {
        for &y in v.iter().filter(|y| y.is_finite() && (!opts.log_y || **y > 0.0)) {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = if opts.log_y { (1.0, 10.0) } else { (0.0, 1.0) };
    }
    // A flat run gets a sensible band around its value, not 1e-9.
    if hi - lo < 1e-12 * lo.abs().max(1.0) {
        let d = if opts.log_y { lo * 0.5 } else { (lo.abs() * 1e-3).max(1e-6) };
        (lo, hi) = (lo - d, hi + d);
    }
    let font = FontFamily::Name("sans-serif");
    let colors: Vec<RGBAColor> = (0..series.len()).map(|k| Palette99::pick(k).to_rgba()).collect();
    let draw_segments = |v: &[f64]| -> Vec<Vec<(f64, f64)>> {
        // Non-finite values (e.g. unstable runs) break the line.
        let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for (&x, &y) in t_s.iter().zip(v) {
            if y.is_finite() && (!opts.log_y || y > 0.0) {
                segments.last_mut().unwrap().push((x, y));
            } else if !segments.last().unwrap().is_empty() {
                segments.push(Vec::new());
            }
        }
        segments.into_iter().filter(|s| !s.is_empty()).collect()
    };
    if opts.log_y {
        let mut chart = ChartBuilder::on(&plot_area)
            .caption(title, (font, 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(t0..t1, (lo * 0.8..hi * 1.25).log_scale())
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style((font, 14))
            .x_label_formatter(&|v| label(*v, t1 - t0))
            .y_label_formatter(&|v| label(*v, *v))
            .draw()
            .map_err(|e| err(&e))?;
        for (k, (_, v)) in series.iter().enumerate() {
            for seg in draw_segments(v) {
                if seg.len() == 1 {
                    chart
                        .draw_series(seg.iter().map(|&p| Circle::new(p, 3, colors[k].filled())))
                        .map_err(|e| err(&e))?;
                } else {
                    chart.draw_series(LineSeries::new(seg, colors[k].stroke_width(2))).map_err(|e| err(&e))?;
                }
            }
        }
    } else {
        let pad = (hi - lo) * 0.05;
        let (ylo, yhi) = (lo - pad, hi + pad);
        let mut chart = ChartBuilder::on(&plot_area)
            .caption(title, (font, 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(90)
            .build_cartesian_2d(t0..t1, ylo..yhi)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style((font, 14))
            .x_label_formatter(&|v| label(*v, t1 - t0))
            .y_label_formatter(&|v| label(*v, yhi - ylo))
            .draw()
            .map_err(|e| err(&e))?;
        for (i, (x, text)) in opts.markers.iter().filter(|(x, _)| (t0..=t1).contains(x)).enumerate() {
            let grey = RGBColor(120, 120, 120);
            // Labels of close markers on rows of their own, not on top of each other.
            let label_y = yhi - (yhi - ylo) * 0.035 * (i % 5) as f64;
            chart
                .draw_series(LineSeries::new(vec![(*x, ylo), (*x, yhi)], grey.stroke_width(1)))
                .map_err(|e| err(&e))?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!(" {text}"),
                    (*x, label_y),
                    (font, 12).into_font().color(&grey),
                )))
                .map_err(|e| err(&e))?;
        }
        for (k, (_, v)) in series.iter().enumerate() {
            for seg in draw_segments(v) {
                if seg.len() == 1 || opts.points {
                    chart
                        .draw_series(seg.iter().map(|&p| Circle::new(p, 4, colors[k].filled())))
                        .map_err(|e| err(&e))?;
                }
                if seg.len() > 1 {
                    chart.draw_series(LineSeries::new(seg, colors[k].stroke_width(2))).map_err(|e| err(&e))?;
                }
            }
            if opts.points {
                // Missing values (unstable runs in a sweep): a cross at the foot.
                let foot = ylo + (yhi - ylo) * (0.02 + 0.025 * k as f64);
                let missing = t_s.iter().zip(v).filter(|(_, y)| !y.is_finite()).map(|(&x, _)| (x, foot));
                chart.draw_series(missing.map(|p| Cross::new(p, 5, colors[k].stroke_width(2)))).map_err(|e| err(&e))?;
            }
        }
    }
    // The legend panel: a colour swatch and the name, column by column.
    for (k, (name, _)) in series.iter().enumerate() {
        let (col, row) = (k / rows_per_col, k % rows_per_col);
        let (x, y) = (8 + (col_w as i32) * col as i32, 40 + 19 * row as i32);
        legend_area
            .draw(&PathElement::new(vec![(x, y + 7), (x + 18, y + 7)], colors[k].stroke_width(3)))
            .map_err(|e| err(&e))?;
        legend_area.draw(&Text::new(name.clone(), (x + 24, y), (font, 13))).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
