//! What every figure shares: the axes (a [`Scale`], linear or logarithmic, and its chart
//! coordinate [`Axis`]), round ticks and number labels, the text style, the mesh drawn
//! around a chart and the box of its legend.

use std::ops::Range;

use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, ValueFormatter};
use plotters::prelude::*;

use crate::CliError;

/// The font of every text.
const FONT: &str = "sans-serif";

/// When the largest value is this many times the smallest, a scale is logarithmic.
const LOG_RATIO: f64 = 100.0;

/// A plotters drawing error as the command's error.
pub(super) fn draw_err(e: impl std::fmt::Display) -> CliError {
    format!("drawing an SVG: {e}").into()
}

/// One axis: linear or base-10 logarithmic over `lo..hi` (values, not their logarithms).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scale {
    /// Logarithmic.
    pub log: bool,
    /// The low end.
    pub lo: f64,
    /// The high end.
    pub hi: f64,
}

impl Scale {
    /// The scale over `lo..hi`, widened when empty (and, for a log scale, kept positive).
    pub fn new(log: bool, lo: f64, hi: f64) -> Self {
        let (mut lo, mut hi) = if lo.is_finite() && hi.is_finite() && lo <= hi {
            (lo, hi)
        } else {
            (0.0, 1.0)
        };
        if log {
            if hi <= 0.0 {
                (lo, hi) = (1.0, 10.0);
            } else if lo <= 0.0 {
                lo = hi / 10.0;
            }
            if hi <= lo * (1.0 + 1e-9) {
                (lo, hi) = (lo / 2.0, hi * 2.0);
            }
        } else if hi - lo <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
            let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
            (lo, hi) = (lo - d, hi + d);
        }
        Self { log, lo, hi }
    }

    /// The scale over `values` with `pad` (a fraction of the span, in the axis' own
    /// coordinate) on either side; non-positive values are left out of a log scale.
    pub fn over(log: bool, values: impl IntoIterator<Item = f64>, pad: f64) -> Self {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values {
            if v.is_finite() && (!log || v > 0.0) {
                (lo, hi) = (lo.min(v), hi.max(v));
            }
        }
        let s = Self::new(log, lo, hi);
        let (a, b) = (s.t(s.lo), s.t(s.hi));
        let d = pad * (b - a);
        Self::new(log, s.inv(a - d), s.inv(b + d))
    }

    /// Whether values from `lo` to `hi` span enough decades for a log scale.
    pub fn wants_log(lo: f64, hi: f64) -> bool {
        lo > 0.0 && hi / lo >= LOG_RATIO
    }

    /// A value in the axis' coordinate (its logarithm on a log scale).
    pub fn t(&self, v: f64) -> f64 {
        if self.log {
            v.max(self.lo * 1e-6).log10()
        } else {
            v
        }
    }

    /// The inverse of [`t`](Self::t).
    pub fn inv(&self, t: f64) -> f64 {
        if self.log { 10f64.powf(t) } else { t }
    }

    /// The range in the axis' coordinate.
    pub fn range(&self) -> Range<f64> {
        self.t(self.lo)..self.t(self.hi)
    }

    /// Where `v` lies, 0 at `lo` to 1 at `hi`, clamped.
    pub fn fraction(&self, v: f64) -> f64 {
        let r = self.range();
        ((self.t(v) - r.start) / (r.end - r.start)).clamp(0.0, 1.0)
    }

    /// Round tick values within the scale: steps of 1, 2 or 5 times a power of ten on a linear
    /// scale; 1, 2, 5 (or only the powers of ten) per decade on a log scale.
    pub fn ticks(&self) -> Vec<f64> {
        if self.log {
            let decades = (self.hi / self.lo).log10();
            let mantissas: &[f64] = if decades <= 1.0 {
                &[1.0, 1.5, 2.0, 3.0, 5.0, 7.0]
            } else if decades <= 3.2 {
                &[1.0, 2.0, 5.0]
            } else {
                &[1.0]
            };
            let every = (decades / 8.0).ceil().max(1.0) as i32;
            let mut out = Vec::new();
            let first = self.lo.log10().floor() as i32;
            let last = self.hi.log10().ceil() as i32;
            for e in (first..=last).filter(|e| e.rem_euclid(every) == 0) {
                for m in mantissas {
                    let v = m * 10f64.powi(e);
                    if v >= self.lo * (1.0 - 1e-9) && v <= self.hi * (1.0 + 1e-9) {
                        out.push(v);
                    }
                }
            }
            if out.len() >= 2 {
                return out;
            }
        }
        linear_ticks(self.lo, self.hi, 6)
    }

    /// The chart coordinate of this scale with ticks (and grid lines) at `ticks`.
    pub fn coord(&self, ticks: &[f64]) -> Axis {
        Axis {
            scale: *self,
            ticks: ticks.to_vec(),
        }
    }
}

/// A [`Scale`] with its ticks as a plotters coordinate: every chart has this one coordinate
/// type, linear or logarithmic, and takes values (the logarithm is taken in
/// [`Ranged::map`]); tick labels are [`number`]s.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    scale: Scale,
    ticks: Vec<f64>,
}

impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let r = self.scale.range();
        // Far outside the chart is clipped anyway: keep the pixel in range of an i32.
        let f = ((self.scale.t(*value) - r.start) / (r.end - r.start)).clamp(-8.0, 9.0);
        (f64::from(limit.0) + f * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.scale.lo..self.scale.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format(value: &f64) -> String {
        number(*value)
    }
}

/// About `target` round ticks from `lo` to `hi`.
pub(super) fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let raw = (hi - lo) / target.max(1) as f64;
    if !(raw.is_finite() && raw > 0.0) {
        return vec![lo];
    }
    // The finest of 1, 2, 5 times a power of ten that gives at most `target + 2` ticks.
    let p = 10f64.powf(raw.log10().floor() - 1.0);
    let count = |s: f64| (hi / s).floor() - (lo / s).ceil() + 1.0;
    let step = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&s| count(s) <= (target + 2) as f64)
        .unwrap_or(100.0 * p);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

/// A number as a tick label: at most six significant digits, trailing zeros dropped.
pub fn number(v: f64) -> String {
    significant(v, 6)
}

/// `v` to `digits` significant digits (1 to 10), trailing zeros dropped; exponent notation
/// below 1e-4 and from 1e7.
pub fn significant(v: f64, digits: i32) -> String {
    let digits = digits.clamp(1, 10);
    let a = v.abs();
    if a < 1e-12 {
        return "0".to_owned();
    }
    if !(1e-4..1e7).contains(&a) {
        let s = format!("{v:.*e}", (digits - 1) as usize);
        return match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim_zeros(m)),
            None => s,
        };
    }
    let decimals = (digits - 1 - a.log10().floor() as i32).clamp(0, 12) as usize;
    trim_zeros(&format!("{v:.decimals$}")).to_owned()
}

fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// The text style of every label, at `size` pixels.
pub(super) fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// A chart on two [`Axis`] coordinates, as every figure draws it.
pub(super) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<Axis, Axis>>;

/// Draws the chart's axes: tick labels, the axis descriptions, and pale grid lines at the
/// ticks.
pub(super) fn draw_axes<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    x_desc: &str,
    y_desc: &str,
) -> Result<(), CliError>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(text(13))
        .axis_desc_style(text(15))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .map_err(draw_err)
}

/// Draws the legend of the chart's labelled series in a pale box at `position`.
pub(super) fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    position: SeriesLabelPosition,
) -> Result<(), CliError>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(120, 120, 120))
        .label_font(text(13))
        .draw()
        .map_err(draw_err)
}
