//! The sweep plots of `examples/plot_sweep.rs`: a sweep table read from CSV, drawn as one
//! line per series.

use std::path::Path;

use plotters::prelude::*;

use super::axes::{Scale, draw_axes, draw_err, draw_legend, number, text};
use crate::CliError;

/// The rows of a sweep table, one line per series.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SweepTable {
    /// `(series name, points sorted by x)` in the order the series first appear.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
    /// Why each skipped row was skipped (its row number and cells).
    pub skipped: Vec<String>,
}

/// Reads `x`, `y` and optionally `series` from a CSV file with a header: rows whose x or y
/// cell is empty or not a number are skipped and listed in [`SweepTable::skipped`] (a
/// configuration that failed every frame has no error to plot). Without `series`, one series
/// named after `y`.
///
/// # Errors
/// The file cannot be read or parsed, or a column is missing (the error names the file and
/// the column, and lists the columns it has).
pub fn read_sweep(
    path: &Path,
    x: &str,
    y: &str,
    series: Option<&str>,
) -> Result<SweepTable, CliError> {
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(file);
    let header = reader
        .headers()
        .map_err(|e| format!("{}: {e}", path.display()))?
        .clone();
    let column = |name: &str, flag: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            format!(
                "{}: no column `{name}` (given as {flag}); its columns are {}",
                path.display(),
                header
                    .iter()
                    .map(|h| format!("`{h}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
    };
    let (xi, yi) = (column(x, "--x")?, column(y, "--y")?);
    let si = series.map(|s| column(s, "--series")).transpose()?;
    let mut table = SweepTable::default();
    for (i, row) in reader.records().enumerate() {
        // Row 1 is the header.
        let line = i + 2;
        let row = row.map_err(|e| format!("{}: row {line}: {e}", path.display()))?;
        let cell = |j: usize| row.get(j).unwrap_or("");
        let name = si.map_or_else(|| y.to_owned(), |j| cell(j).to_owned());
        let parse = |j: usize, col: &str| match cell(j).parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ if cell(j).is_empty() => Err(format!("`{col}` is empty")),
            _ => Err(format!("`{col}` = `{}` is not a number", cell(j))),
        };
        match (parse(xi, x), parse(yi, y)) {
            (Ok(vx), Ok(vy)) => match table.series.iter_mut().find(|s| s.0 == name) {
                Some(s) => s.1.push((vx, vy)),
                None => table.series.push((name, vec![(vx, vy)])),
            },
            (Err(why), _) | (_, Err(why)) => table.skipped.push(format!(
                "{}: row {line}{}: {why}",
                path.display(),
                si.map_or_else(String::new, |_| format!(" ({name})"))
            )),
        }
    }
    for s in &mut table.series {
        s.1.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    Ok(table)
}

/// An axis label from a column name: `median_position_mm` -> `median position (mm)`.
pub fn column_label(name: &str) -> String {
    let words: Vec<&str> = name.split(['_', ' ']).filter(|w| !w.is_empty()).collect();
    let unit = match words.last().map(|w| w.to_ascii_lowercase()) {
        Some(u) if ["mm", "m", "ms", "s", "deg", "rad", "px", "hz"].contains(&u.as_str()) => {
            Some(if u == "hz" { "Hz".to_owned() } else { u })
        }
        Some(u) if u == "pct" || u == "percent" => Some("%".to_owned()),
        _ => None,
    };
    match unit {
        Some(u) if words.len() > 1 => format!("{} ({u})", words[..words.len() - 1].join(" ")),
        _ => words.join(" "),
    }
}

/// How [`sweep_svg`] labels and scales its axes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SweepStyle {
    /// The title, if any.
    pub title: Option<String>,
    /// The x axis' label.
    pub x_label: String,
    /// The y axis' label.
    pub y_label: String,
    /// Logarithmic x.
    pub log_x: bool,
    /// Logarithmic y.
    pub log_y: bool,
}

/// Distinct x values at or below which the ticks are the x values themselves.
const FEW_X: usize = 12;

/// The series' colours, in turn.
const SERIES: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// A sweep: one line with markers per series, x ticks at the x values present when there are
/// at most 12 of them. On a log axis points at or below zero cannot be drawn: they are left
/// out and listed in the returned notes.
///
/// # Errors
/// No point to draw, or a plotters drawing error.
pub fn sweep_svg(
    table: &SweepTable,
    style: &SweepStyle,
) -> Result<(String, Vec<String>), CliError> {
    let mut notes = Vec::new();
    let series: Vec<(&str, Vec<(f64, f64)>)> = table
        .series
        .iter()
        .map(|(name, pts)| {
            let kept: Vec<(f64, f64)> = pts
                .iter()
                .copied()
                .filter(|&(x, y)| {
                    let ok = (!style.log_x || x > 0.0) && (!style.log_y || y > 0.0);
                    if !ok {
                        notes.push(format!(
                            "{name}: ({}, {}) left out: not positive on a log axis",
                            number(x),
                            number(y)
                        ));
                    }
                    ok
                })
                .collect();
            (name.as_str(), kept)
        })
        .filter(|s| !s.1.is_empty())
        .collect();
    if series.is_empty() {
        return Err("no point to plot (every row was skipped)".into());
    }
    let all = || series.iter().flat_map(|s| s.1.iter().copied());
    let mut xs: Vec<f64> = all().map(|p| p.0).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let sx = Scale::over(style.log_x, xs.iter().copied(), 0.05);
    let sy = Scale::over(style.log_y, all().map(|p| p.1), 0.08);
    let x_ticks = if xs.len() <= FEW_X {
        xs.clone()
    } else {
        sx.ticks()
    };

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (880, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let area = match &style.title {
            Some(t) => root.titled(t, text(20)).map_err(draw_err)?,
            None => root.clone(),
        };
        let mut chart = ChartBuilder::on(&area)
            .margin(16)
            .x_label_area_size(52)
            .y_label_area_size(80)
            .build_cartesian_2d(sx.coord(&x_ticks), sy.coord(&sy.ticks()))
            .map_err(draw_err)?;
        draw_axes(&mut chart, style.x_label.as_str(), style.y_label.as_str())?;
        for (i, (name, pts)) in series.iter().enumerate() {
            let c = SERIES[i % SERIES.len()];
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                .map_err(draw_err)?
                .label(*name)
                .legend(move |(x, y)| {
                    EmptyElement::at((x + 10, y))
                        + PathElement::new(vec![(-10, 0), (10, 0)], c.stroke_width(2))
                        + Circle::new((0, 0), 4, c.filled())
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                .map_err(draw_err)?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        root.present().map_err(draw_err)?;
    }
    Ok((svg, notes))
}
