//! PNG plots of trajectories (plotters, bitmap backend, embedded font so
//! nothing depends on the machine's fonts).

use crate::error::CliError;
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
    /// What a missing value means, in the legend (default "unstable run").
    pub missing_means: Option<String>,
}

/// Line colours: ten strong, clearly different hues first (one per machine
/// of NE-39), then their lighter companions; beyond twenty they repeat.
const PALETTE: [(u8, u8, u8); 20] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (64, 64, 64),
    (188, 189, 34),
    (23, 190, 207),
    (174, 199, 232),
    (255, 187, 120),
    (152, 223, 138),
    (255, 152, 150),
    (197, 176, 213),
    (196, 156, 148),
    (247, 182, 210),
    (160, 160, 160),
    (219, 219, 141),
    (158, 218, 229),
];

fn colour(k: usize) -> RGBAColor {
    let (r, g, b) = PALETTE[k % PALETTE.len()];
    RGBColor(r, g, b).to_rgba()
}

/// Rows for marker labels: each label goes on the first row where it does
/// not run into the one before it (widths in pixels, estimated from the
/// font size), so labels of close events never print over each other.
fn label_rows(markers: &[(f64, String)], t0: f64, t1: f64, width_px: f64) -> Vec<usize> {
    let px_per_s = width_px / (t1 - t0);
    let mut order: Vec<usize> = (0..markers.len()).collect();
    order.sort_by(|&a, &b| markers[a].0.total_cmp(&markers[b].0));
    let mut row_end: Vec<f64> = Vec::new();
    let mut rows = vec![0; markers.len()];
    for i in order {
        let x = (markers[i].0 - t0) * px_per_s;
        let w = 7.0 * (markers[i].1.chars().count() + 2) as f64;
        let row = row_end.iter().position(|&end| end <= x).unwrap_or(row_end.len());
        if row == row_end.len() {
            row_end.push(0.0);
        }
        row_end[row] = x + w;
        rows[i] = row;
    }
    rows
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
) -> Result<(), CliError> {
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
) -> Result<(), CliError> {
    register_font();
    let err = |e: &dyn std::fmt::Display| CliError::Output(format!("plot {}: {e}", path.display()));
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
    let colors: Vec<RGBAColor> = (0..series.len()).map(colour).collect();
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
        // Missing values (unstable runs in a sweep) are marked in a band of
        // their own below the data, never among the values.
        let any_missing = opts.points && series.iter().any(|(_, v)| v.iter().any(|y| !y.is_finite()));
        let band = if any_missing { (hi - lo + 2.0 * pad) * (0.06 + 0.03 * series.len() as f64) } else { 0.0 };
        let (ylo, yhi) = (lo - pad - band, hi + pad);
        let visible: Vec<(f64, String)> = opts.markers.iter().filter(|(x, _)| (t0..=t1).contains(x)).cloned().collect();
        let rows = label_rows(&visible, t0, t1, 880.0);
        let n_rows = rows.iter().max().map(|r| r + 1).unwrap_or(0);
        // Room above the data for the label rows.
        let yhi = yhi + (yhi - ylo) * 0.04 * n_rows as f64;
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
        for (i, (x, text)) in visible.iter().enumerate() {
            let grey = RGBColor(120, 120, 120);
            // Labels of close markers on rows of their own, not on top of each other.
            let label_y = yhi - (yhi - ylo) * 0.04 * rows[i] as f64;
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
            if any_missing && k == 0 {
                // The band's top edge: below it, no values, only marks.
                let edge = lo - pad;
                chart
                    .draw_series(LineSeries::new(vec![(t0, edge), (t1, edge)], RGBColor(150, 150, 150).stroke_width(1)))
                    .map_err(|e| err(&e))?;
            }
            if any_missing {
                // Missing values (unstable runs in a sweep): a cross in the band below the data.
                let foot = ylo + band * (0.15 + 0.7 * (k as f64 + 0.5) / series.len() as f64);
                let missing = t_s.iter().zip(v).filter(|(_, y)| !y.is_finite()).map(|(&x, _)| (x, foot));
                chart.draw_series(missing.map(|p| Cross::new(p, 5, colors[k].stroke_width(2)))).map_err(|e| err(&e))?;
            }
        }
    }
    if opts.points && series.iter().any(|(_, v)| v.iter().any(|y| !y.is_finite())) {
        legend_area.draw(&Text::new("x in the bottom band:", (8, 600 - 76), (font, 12))).map_err(|e| err(&e))?;
        legend_area.draw(&Text::new("no value", (8, 600 - 60), (font, 12))).map_err(|e| err(&e))?;
        let means = opts.missing_means.as_deref().unwrap_or("unstable run");
        legend_area.draw(&Text::new(format!("({means})"), (8, 600 - 44), (font, 12))).map_err(|e| err(&e))?;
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

#[cfg(test)]
mod tests {
    /// Close markers go on rows of their own; far ones share the first.
    #[test]
    fn close_labels_get_their_own_rows() {
        let m: Vec<(f64, String)> =
            [(0.5, "fault"), (0.6, "cleared"), (0.7, "control on"), (0.72, "mode switch"), (8.0, "DoS")]
                .iter()
                .map(|(t, s)| (*t, s.to_string()))
                .collect();
        let rows = super::label_rows(&m, 0.0, 10.0, 880.0);
        // 88 px per s: "fault" (49 px) at 44 px ends at 93 px, past "cleared" at 53 px.
        assert_eq!(rows[..4].iter().collect::<std::collections::HashSet<_>>().len(), 4, "{rows:?}");
        assert_eq!(rows[4], 0);
    }

    #[test]
    fn the_first_ten_colours_differ_clearly() {
        for a in 0..10 {
            for b in 0..a {
                let (x, y) = (super::PALETTE[a], super::PALETTE[b]);
                let d =
                    (x.0 as i32 - y.0 as i32).abs() + (x.1 as i32 - y.1 as i32).abs() + (x.2 as i32 - y.2 as i32).abs();
                assert!(d > 90, "colours {a} and {b} are close: {x:?} {y:?}");
            }
        }
    }
}
