//! `errors.svg`: the histogram of the position errors above their empirical CDF.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axes::{Scale, draw_axes, draw_err, significant, text};
use crate::CliError;
use crate::stats::quantile;

/// Histogram bars.
const BARS: RGBColor = RGBColor(70, 130, 180);

/// `errors.svg`: the position errors (mm) of the localized frames as a histogram above
/// their empirical CDF, on a shared error axis (logarithmic when they span two decades or
/// more), median and 95th percentile marked in both.
///
/// # Errors
/// A plotters drawing error (none is expected when drawing into a string).
pub fn errors_svg(errors_mm: &[f64], failed: usize) -> Result<String, CliError> {
    const W: u32 = 880;
    const H: u32 = 760;
    let mut sorted: Vec<f64> = errors_mm
        .iter()
        .copied()
        .filter(|e| e.is_finite())
        .collect();
    let median = quantile(&mut sorted, 0.5);
    let p95 = quantile(&mut sorted, 0.95);
    let n = sorted.len();
    let (lo, hi) = (
        sorted.iter().copied().find(|&e| e > 0.0).unwrap_or(0.0),
        sorted.last().copied().unwrap_or(1.0),
    );
    let x = if Scale::wants_log(lo, hi) {
        Scale::over(true, [lo, hi], 0.03)
    } else {
        Scale::new(false, 0.0, if hi > 0.0 { hi * 1.03 } else { 1.0 })
    };
    let bins = ((n as f64).sqrt().round() as usize).clamp(8, 40);
    let r = x.range();
    let edge = |i: usize| x.inv(r.start + (r.end - r.start) * i as f64 / bins as f64);
    let mut counts = vec![0usize; bins];
    for &e in &sorted {
        let f = (x.t(e) - r.start) / (r.end - r.start);
        counts[((f * bins as f64) as usize).min(bins - 1)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(0).max(1);
    let y_hist = Scale::new(false, 0.0, top as f64 * 1.12);
    let y_cdf = Scale::new(false, 0.0, 1.05);
    let x_desc = if x.log {
        "position error (mm, log scale)"
    } else {
        "position error (mm)"
    };
    let marks: Vec<(f64, String, RGBColor)> = if n > 0 {
        vec![
            (
                median,
                format!("median {} mm", significant(median, 3)),
                RGBColor(0, 120, 0),
            ),
            (
                p95,
                format!("p95 {} mm", significant(p95, 3)),
                RGBColor(200, 0, 0),
            ),
        ]
    } else {
        Vec::new()
    };

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let title = format!(
            "Position errors of the {n} localized frames{}",
            match failed {
                0 => String::new(),
                1 => " (1 failed frame not shown)".to_owned(),
                f => format!(" ({f} failed frames not shown)"),
            }
        );
        let body = root.titled(&title, text(20)).map_err(draw_err)?;
        let (upper, lower) = body.split_vertically((H - 40) / 2);
        for (area, y, y_desc, cdf) in [
            (&upper, y_hist, "frames per bin", false),
            (&lower, y_cdf, "fraction of localized frames (CDF)", true),
        ] {
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .x_label_area_size(48)
                .y_label_area_size(72)
                .build_cartesian_2d(x.coord(&x.ticks()), y.coord(&y.ticks()))
                .map_err(draw_err)?;
            draw_axes(&mut chart, x_desc, y_desc)?;
            if cdf {
                let mut steps = vec![(x.lo, 0.0)];
                for (i, &e) in sorted.iter().enumerate() {
                    let e = e.max(x.lo);
                    steps.push((e, i as f64 / n as f64));
                    steps.push((e, (i + 1) as f64 / n as f64));
                }
                if n > 0 {
                    steps.push((x.hi, 1.0));
                }
                chart
                    .draw_series(LineSeries::new(steps, BARS.stroke_width(2)))
                    .map_err(draw_err)?;
            } else {
                chart
                    .draw_series(
                        counts
                            .iter()
                            .enumerate()
                            .filter(|c| *c.1 > 0)
                            .map(|(i, &c)| {
                                Rectangle::new(
                                    [(edge(i), 0.0), (edge(i + 1), c as f64)],
                                    BARS.mix(0.8).filled(),
                                )
                            }),
                    )
                    .map_err(draw_err)?;
            }
            let y_top = y.hi;
            for (k, (v, label, c)) in marks.iter().enumerate() {
                let t = *v;
                chart
                    .draw_series(DashedLineSeries::new(
                        [(t, 0.0), (t, y_top)],
                        6,
                        4,
                        c.stroke_width(2),
                    ))
                    .map_err(draw_err)?;
                // A mark in the axis's right third is labelled on its left, so the label
                // stays inside the plot.
                let r = x.range();
                let right = (x.t(t) - r.start) / (r.end - r.start) > 0.67;
                let (anchor, dx) = if right {
                    (Pos::new(HPos::Right, VPos::Top), -5)
                } else {
                    (Pos::new(HPos::Left, VPos::Top), 5)
                };
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at((t, y_top * (0.97 - 0.08 * k as f64)))
                            + Text::new(label.clone(), (dx, 0), text(13).color(c).pos(anchor)),
                    ))
                    .map_err(draw_err)?;
            }
        }
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}
