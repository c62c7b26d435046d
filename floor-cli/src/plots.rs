//! The SVG figures, drawn with plotters' SVG backend (text is written as SVG `<text>`
//! elements, so no font is read): `floor eval --plots` ([`trajectory_svg`], [`errors_svg`])
//! and the sweep plots of `examples/plot_sweep.rs` ([`read_sweep`], [`sweep_svg`]).
//!
//! Every function renders into a `String`; the callers write it with floor-io's atomic
//! writes.

use std::ops::Range;
use std::path::Path;

use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, ValueFormatter};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::CliError;
use crate::stats::quantile;

/// The font of every text.
const FONT: &str = "sans-serif";
/// The pale grey of the map's image footprints.
const FOOTPRINT: RGBColor = RGBColor(150, 150, 150);
/// The failed frames' crosses.
const FAILED: RGBColor = RGBColor(220, 30, 30);
/// The estimated path.
const ESTIMATE: RGBColor = RGBColor(230, 120, 0);
/// Histogram bars.
const BARS: RGBColor = RGBColor(70, 130, 180);
/// Map images beyond which only the convex hull of their footprints is drawn.
pub const MAX_OUTLINES: usize = 4000;
/// When the largest value is this many times the smallest, a scale is logarithmic.
const LOG_RATIO: f64 = 100.0;

fn draw_err(e: impl std::fmt::Display) -> CliError {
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
fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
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

fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// One query frame of [`trajectory_svg`]: its true position and, when it localized, its
/// estimate and position error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Query {
    /// Seconds.
    pub timestamp: f64,
    /// True `base_link` position in the map frame, metres.
    pub truth: [f64; 2],
    /// The estimated position and its error in mm; `None` for a failed frame.
    pub fix: Option<([f64; 2], f64)>,
}

/// What [`trajectory_svg`] draws of the map.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapFootprint {
    /// Each map image's footprint on the floor (four corners, metres, map frame).
    pub outlines: Vec<[[f64; 2]; 4]>,
    /// The camera's footprint, metres (width, height).
    pub camera: [f64; 2],
}

/// Whether the queries are a path: at least three, timestamps increasing, and the median
/// step between consecutive true positions both under the camera footprint's shorter side
/// (consecutive frames overlap) and under a quarter of the extent of all positions (random
/// poses over an area step about half its size).
pub fn is_path(queries: &[Query], camera: [f64; 2]) -> bool {
    if queries.len() < 3 || queries.windows(2).any(|w| w[1].timestamp <= w[0].timestamp) {
        return false;
    }
    let mut steps: Vec<f64> = queries
        .windows(2)
        .map(|w| (w[1].truth[0] - w[0].truth[0]).hypot(w[1].truth[1] - w[0].truth[1]))
        .collect();
    let step = quantile(&mut steps, 0.5);
    let (mut x, mut y) = ((f64::MAX, f64::MIN), (f64::MAX, f64::MIN));
    for q in queries {
        x = (x.0.min(q.truth[0]), x.1.max(q.truth[0]));
        y = (y.0.min(q.truth[1]), y.1.max(q.truth[1]));
    }
    let extent = (x.1 - x.0).hypot(y.1 - y.0);
    step < camera[0].min(camera[1]) && step <= 0.25 * extent
}

/// The convex hull of `points`, counter-clockwise (Andrew's monotone chain).
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// The colour scale of position errors (mm): linear from 0, or logarithmic when the errors
/// span two decades or more.
pub fn error_scale(errors_mm: &[f64]) -> Scale {
    let positive = errors_mm
        .iter()
        .copied()
        .filter(|&e| e > 0.0 && e.is_finite());
    let lo = positive.clone().fold(f64::INFINITY, f64::min);
    let hi = errors_mm
        .iter()
        .copied()
        .filter(|e| e.is_finite())
        .fold(0.0, f64::max);
    if Scale::wants_log(lo, hi) {
        Scale::new(true, lo, hi)
    } else {
        Scale::new(false, 0.0, if hi > 0.0 { hi } else { 1.0 })
    }
}

/// Viridis at 0, 1/4, 1/2, 3/4 and 1: dark violet (small errors) to yellow (large).
const VIRIDIS: [[f64; 3]; 5] = [
    [68.0, 1.0, 84.0],
    [59.0, 82.0, 139.0],
    [33.0, 145.0, 140.0],
    [94.0, 201.0, 98.0],
    [253.0, 231.0, 37.0],
];

/// The colour of `f` in `0..=1` on [`VIRIDIS`], linearly between its stops.
pub fn viridis(f: f64) -> RGBColor {
    let x = f.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let (a, b, w) = (VIRIDIS[i], VIRIDIS[i + 1], x - i as f64);
    let c = |k: usize| (a[k] + w * (b[k] - a[k])).round() as u8;
    RGBColor(c(0), c(1), c(2))
}

fn colour(scale: &Scale, mm: f64) -> RGBColor {
    viridis(scale.fraction(mm))
}

/// `trajectory.svg`: the query frames' true positions in the map frame (axes in mm, equal
/// aspect) over the map's footprint, each marker coloured by its position error on a colour
/// bar, failed frames as red crosses, and for a path ([`is_path`]) the true and the
/// estimated path.
///
/// # Errors
/// A plotters drawing error (none is expected when drawing into a string).
pub fn trajectory_svg(queries: &[Query], map: &MapFootprint) -> Result<String, CliError> {
    const W: u32 = 960;
    const H: u32 = 800;
    const BAR: u32 = 150;
    let errors: Vec<f64> = queries.iter().filter_map(|q| q.fix.map(|f| f.1)).collect();
    let failed = queries.len() - errors.len();
    let path = is_path(queries, map.camera);
    let scale = error_scale(&errors);
    let hull_only = map.outlines.len() > MAX_OUTLINES;
    let corners: Vec<[f64; 2]> = map.outlines.iter().flatten().copied().collect();
    let hull = convex_hull(&corners);

    // The extent in mm: truths, estimates of a path, the map.
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    let mut add = |p: [f64; 2]| {
        xs.push(1e3 * p[0]);
        ys.push(1e3 * p[1]);
    };
    for q in queries {
        add(q.truth);
        if let (true, Some((e, _))) = (path, q.fix) {
            add(e);
        }
    }
    for &c in &hull {
        add(c);
    }
    let (sx, sy) = (Scale::over(false, xs, 0.04), Scale::over(false, ys, 0.04));

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let body = root
            .titled(
                "Query positions in the map frame, coloured by position error",
                text(20),
            )
            .map_err(draw_err)?;
        let (_, body_h) = body.dim_in_pixel();
        let (body, foot) = body.split_vertically(body_h - 48);
        let (left, right) = body.split_horizontally(W - BAR);
        let builder = |area| {
            let mut b = ChartBuilder::on(area);
            b.margin(12).x_label_area_size(48).y_label_area_size(72);
            b
        };
        // Equal aspect: the ranges are widened to the plotting area's pixel proportions.
        let (pw, ph) = builder(&left)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)
            .map_err(draw_err)?
            .plotting_area()
            .dim_in_pixel();
        let mm_per_px =
            ((sx.hi - sx.lo) / f64::from(pw.max(1))).max((sy.hi - sy.lo) / f64::from(ph.max(1)));
        let widen = |s: Scale, px: u32| {
            let c = 0.5 * (s.lo + s.hi);
            let half = 0.5 * mm_per_px * f64::from(px);
            Scale::new(false, c - half, c + half)
        };
        let (sx, sy) = (widen(sx, pw), widen(sy, ph));
        let mut chart = builder(&left)
            .build_cartesian_2d(sx.coord(&sx.ticks()), sy.coord(&sy.ticks()))
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc("x (mm, map frame)")
            .y_desc("y (mm, map frame)")
            .label_style(text(13))
            .axis_desc_style(text(15))
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()
            .map_err(draw_err)?;

        let mm = |p: [f64; 2]| (1e3 * p[0], 1e3 * p[1]);
        let outline = |c: &[[f64; 2]]| {
            let mut v: Vec<(f64, f64)> = c.iter().map(|&p| mm(p)).collect();
            v.extend(v.first().copied());
            v
        };
        if !map.outlines.is_empty() {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline(&hull),
                    FOOTPRINT.mix(0.12).filled(),
                )))
                .map_err(draw_err)?;
            let shown = if hull_only {
                format!(
                    "map coverage (hull of {} image footprints)",
                    map.outlines.len()
                )
            } else {
                chart
                    .draw_series(
                        map.outlines
                            .iter()
                            .map(|o| PathElement::new(outline(o), FOOTPRINT.mix(0.4))),
                    )
                    .map_err(draw_err)?;
                format!("map image footprints ({})", map.outlines.len())
            };
            chart
                .draw_series(std::iter::once(PathElement::new(
                    outline(&hull),
                    FOOTPRINT.stroke_width(2),
                )))
                .map_err(draw_err)?
                .label(shown)
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 20, y + 6)], FOOTPRINT.stroke_width(2))
                });
        }
        if path {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    queries.iter().map(|q| mm(q.truth)).collect::<Vec<_>>(),
                    BLACK.stroke_width(1),
                )))
                .map_err(draw_err)?
                .label("true path")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
            // The estimate, broken where a frame failed.
            let mut pieces: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for q in queries {
                match q.fix {
                    Some((e, _)) => pieces.last_mut().into_iter().for_each(|p| p.push(mm(e))),
                    None => pieces.push(Vec::new()),
                }
            }
            pieces.retain(|p| p.len() >= 2);
            chart
                .draw_series(
                    pieces
                        .into_iter()
                        .map(|p| PathElement::new(p, ESTIMATE.stroke_width(1))),
                )
                .map_err(draw_err)?
                .label("estimated path")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], ESTIMATE));
        }
        let r = if queries.len() > 500 { 3 } else { 4 };
        chart
            .draw_series(queries.iter().filter_map(|q| {
                let (_, e) = q.fix?;
                let c = mm(q.truth);
                Some(
                    EmptyElement::at(c)
                        + Circle::new((0, 0), r, colour(&scale, e).filled())
                        + Circle::new((0, 0), r, RGBColor(60, 60, 60).stroke_width(1)),
                )
            }))
            .map_err(draw_err)?;
        if failed > 0 {
            chart
                .draw_series(
                    queries
                        .iter()
                        .filter(|q| q.fix.is_none())
                        .map(|q| Cross::new(mm(q.truth), 5, FAILED.stroke_width(2))),
                )
                .map_err(draw_err)?
                .label(format!("failed frame ({failed})"))
                .legend(|(x, y)| Cross::new((x + 10, y), 5, FAILED.stroke_width(2)));
        }
        if !map.outlines.is_empty() || path || failed > 0 {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(120, 120, 120))
                .label_font(text(13))
                .draw()
                .map_err(draw_err)?;
        }

        colour_bar(&right, &scale, errors.is_empty())?;

        let caption = format!(
            "{} query frames: {} localized (dots at the true base_link position, colour = position error), {} failed (red crosses){}",
            queries.len(),
            errors.len(),
            failed,
            if path {
                "; a path: true path black, estimated orange"
            } else {
                ""
            }
        );
        foot.draw_text(
            &caption,
            &text(13).pos(Pos::new(HPos::Left, VPos::Top)),
            (14, 8),
        )
        .map_err(draw_err)?;
        let scale_note = format!(
            "1 mm in x = 1 mm in y; colour scale {}",
            if scale.log {
                "logarithmic (errors span two decades or more)"
            } else {
                "linear from 0"
            }
        );
        foot.draw_text(
            &scale_note,
            &text(13).pos(Pos::new(HPos::Left, VPos::Top)),
            (14, 28),
        )
        .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

/// The colour bar of `scale` in `area`, labelled in mm.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    scale: &Scale,
    empty: bool,
) -> Result<(), CliError>
where
    DB::ErrorType: 'static,
{
    let x = Scale::new(false, 0.0, 1.0);
    let mut bar = ChartBuilder::on(area);
    bar.margin_top(12)
        .margin_bottom(12)
        .margin_left(8)
        .margin_right(4)
        .x_label_area_size(48)
        .set_label_area_size(LabelAreaPosition::Right, 88);
    let mut bar = bar
        .build_cartesian_2d(x.coord(&[]), scale.coord(&scale.ticks()))
        .map_err(draw_err)?;
    let steps = 128u32;
    let r = scale.range();
    let at = |i: f64| scale.inv(r.start + (r.end - r.start) * i / f64::from(steps));
    bar.draw_series((0..steps).map(|i| {
        let i = f64::from(i);
        Rectangle::new(
            [(0.0, at(i)), (1.0, at(i + 1.0))],
            colour(scale, at(i + 0.5)).filled(),
        )
    }))
    .map_err(draw_err)?;
    let desc = match (empty, scale.log) {
        (true, _) => "position error (mm): none localized",
        (false, true) => "position error (mm, log scale)",
        (false, false) => "position error (mm)",
    };
    bar.configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .disable_x_axis()
        .y_desc(desc)
        .label_style(text(13))
        .axis_desc_style(text(15))
        .draw()
        .map_err(draw_err)?;
    Ok(())
}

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
            chart
                .configure_mesh()
                .x_desc(x_desc)
                .y_desc(y_desc)
                .label_style(text(13))
                .axis_desc_style(text(15))
                .light_line_style(WHITE)
                .bold_line_style(RGBColor(225, 225, 225))
                .draw()
                .map_err(draw_err)?;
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
        chart
            .configure_mesh()
            .x_desc(style.x_label.as_str())
            .y_desc(style.y_label.as_str())
            .label_style(text(13))
            .axis_desc_style(text(15))
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()
            .map_err(draw_err)?;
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
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(120, 120, 120))
            .label_font(text(13))
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok((svg, notes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(svg: &str, needle: &str) -> usize {
        svg.matches(needle).count()
    }

    /// The texts of the SVG's `<text>` elements.
    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                let body = t.split_once('>')?.1;
                Some(body.split_once("</text>")?.0.trim().to_owned())
            })
            .collect()
    }

    /// The centres of the SVG's circles, pixels.
    fn circle_centres(svg: &str) -> Vec<(f64, f64)> {
        let attr = |t: &str, name: &str| -> Option<f64> {
            let start = t.find(&format!(" {name}=\""))? + name.len() + 3;
            t[start..].split('"').next()?.parse().ok()
        };
        svg.split("<circle")
            .skip(1)
            .filter_map(|t| Some((attr(t, "cx")?, attr(t, "cy")?)))
            .collect()
    }

    fn grid_map() -> MapFootprint {
        let camera = [0.109, 0.082];
        let mut outlines = Vec::new();
        for i in 0..3 {
            for j in 0..3 {
                let (x, y) = (0.05 * f64::from(i), 0.04 * f64::from(j));
                let (w, h) = (camera[0] / 2.0, camera[1] / 2.0);
                outlines.push([
                    [x - w, y - h],
                    [x + w, y - h],
                    [x + w, y + h],
                    [x - w, y + h],
                ]);
            }
        }
        MapFootprint { outlines, camera }
    }

    #[test]
    fn ticks_are_round() {
        assert_eq!(
            linear_ticks(0.0, 10.0, 5),
            vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
        );
        let t = Scale::new(false, -0.013, 0.11).ticks();
        assert!(t.len() >= 4 && t.len() <= 13, "{t:?}");
        let log = Scale::new(true, 0.01, 100.0).ticks();
        assert_eq!(log, vec![0.01, 0.1, 1.0, 10.0, 100.0]);
        assert_eq!(number(0.30000000000000004), "0.3");
        assert_eq!(number(512.0), "512");
        assert_eq!(number(-0.0), "0");
        assert_eq!(number(1.5e-6), "1.5e-6");
        assert_eq!(significant(0.00168452, 3), "0.00168");
        assert_eq!(significant(1234.5, 3), "1234");
    }

    #[test]
    fn hull_of_a_square_with_an_inner_point() {
        let h = convex_hull(&[[0.0, 0.0], [1.0, 0.0], [0.5, 0.5], [1.0, 1.0], [0.0, 1.0]]);
        assert_eq!(h, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    }

    #[test]
    fn trajectory_has_axes_colour_bar_and_one_marker_per_fix() {
        // Random-looking poses: not a path.
        let queries: Vec<Query> = (0..12)
            .map(|i| {
                let t = [
                    0.01 * f64::from((i * 7) % 11),
                    0.008 * f64::from((i * 5) % 9),
                ];
                Query {
                    timestamp: f64::from(i),
                    truth: t,
                    fix: (i % 4 != 3).then(|| ([t[0] + 1e-4, t[1]], 0.1 * f64::from(i + 1))),
                }
            })
            .collect();
        let map = grid_map();
        assert!(!is_path(&queries, map.camera));
        let svg = trajectory_svg(&queries, &map).unwrap();
        assert!(svg.starts_with("<svg"));
        let texts = texts(&svg);
        for want in [
            "x (mm, map frame)",
            "y (mm, map frame)",
            "position error (mm)",
            "failed frame (3)",
            "map image footprints (9)",
        ] {
            assert!(texts.iter().any(|t| t == want), "{want} in {texts:?}");
        }
        assert!(
            texts
                .iter()
                .any(|t| t.contains("12 query frames: 9 localized")),
            "{texts:?}"
        );
        // Tick labels in mm: the map spans -55..155 mm in x.
        for tick in ["0", "50", "100"] {
            assert!(texts.iter().any(|t| t == tick), "tick {tick} in {texts:?}");
        }
        // One filled and one outlined circle per localized frame; the colour bar's 128
        // bands are rectangles.
        assert_eq!(count(&svg, "<circle"), 2 * 9);
        assert!(count(&svg, "<rect") >= 128);
        assert!(!texts.iter().any(|t| t == "true path"));
    }

    #[test]
    fn a_path_is_drawn_with_both_lines_and_equal_aspect() {
        let queries: Vec<Query> = (0..40)
            .map(|i| {
                let s = 0.005 * f64::from(i);
                Query {
                    timestamp: f64::from(i) / 60.0,
                    truth: [s, 0.3 * s],
                    fix: Some(([s, 0.3 * s + 2e-4], 0.2)),
                }
            })
            .collect();
        let map = grid_map();
        assert!(is_path(&queries, map.camera));
        let svg = trajectory_svg(&queries, &map).unwrap();
        let texts = texts(&svg);
        assert!(texts.iter().any(|t| t == "true path"), "{texts:?}");
        assert!(texts.iter().any(|t| t == "estimated path"), "{texts:?}");
        assert_eq!(count(&svg, "<circle"), 2 * 40);
        // Equal aspect: the first and last marker are 195 mm apart in x and 58.5 mm in y.
        let centres = circle_centres(&svg);
        let (a, b) = (centres[0], centres[centres.len() - 1]);
        let ratio = (b.0 - a.0) / (a.1 - b.1);
        assert!((ratio - 1.0 / 0.3).abs() < 0.05, "{ratio}");
    }

    #[test]
    fn log_colour_scale_when_errors_span_decades() {
        assert!(error_scale(&[0.01, 0.5, 30.0]).log);
        assert!(!error_scale(&[0.1, 0.5, 3.0]).log);
        let queries = [0.01, 0.5, 30.0].map(|e| Query {
            timestamp: 0.0,
            truth: [e / 100.0, 0.0],
            fix: Some(([0.0, 0.0], e)),
        });
        // Nothing at all: still a figure.
        let svg = trajectory_svg(&[], &MapFootprint::default()).unwrap();
        assert!(
            texts(&svg)
                .iter()
                .any(|t| t == "position error (mm): none localized")
        );
        let svg = trajectory_svg(&queries, &MapFootprint::default()).unwrap();
        assert!(
            texts(&svg)
                .iter()
                .any(|t| t == "position error (mm, log scale)")
        );
    }

    #[test]
    fn errors_has_histogram_cdf_and_marks() {
        let errors: Vec<f64> = (10..110).map(|i| 0.01 * f64::from(i)).collect();
        let svg = errors_svg(&errors, 2).unwrap();
        let texts = texts(&svg);
        for want in [
            "position error (mm)",
            "frames per bin",
            "fraction of localized frames (CDF)",
            "median 0.59 mm",
            "p95 1.04 mm",
            "Position errors of the 100 localized frames (2 failed frames not shown)",
        ] {
            assert!(texts.iter().any(|t| t == want), "{want} in {texts:?}");
        }
        for tick in ["0.2", "0.4", "1"] {
            assert!(texts.iter().any(|t| t == tick), "tick {tick} in {texts:?}");
        }
        // Two decades: a log axis.
        let errors: Vec<f64> = (1..=100).map(|i| 0.01 * f64::from(i)).collect();
        let log = self::texts(&errors_svg(&errors, 0).unwrap());
        assert!(log.iter().any(|t| t == "position error (mm, log scale)"));
        assert!(
            log.iter()
                .any(|t| t == "Position errors of the 100 localized frames")
        );
        // Nothing localized: still a figure.
        assert!(errors_svg(&[], 5).unwrap().starts_with("<svg"));
    }

    fn write(name: &str, body: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("floor-plots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, body).unwrap();
        path
    }

    #[test]
    fn sweep_table_skips_rows_without_a_number_and_names_missing_columns() {
        let path = write(
            "sweep.csv",
            "config,nodes,median_mm\npaper,16,0.9\npaper,32,0.5\ndefault,16,\ndefault,32,0.4\npaper,64,n/a\ndefault,64,0.3\n",
        );
        let t = read_sweep(&path, "nodes", "median_mm", Some("config")).unwrap();
        assert_eq!(
            t.series,
            vec![
                ("paper".to_owned(), vec![(16.0, 0.9), (32.0, 0.5)]),
                ("default".to_owned(), vec![(32.0, 0.4), (64.0, 0.3)]),
            ]
        );
        assert_eq!(t.skipped.len(), 2, "{:?}", t.skipped);
        assert!(
            t.skipped[0].contains("row 4 (default): `median_mm` is empty"),
            "{:?}",
            t.skipped
        );
        assert!(
            t.skipped[1].contains("`median_mm` = `n/a` is not a number"),
            "{:?}",
            t.skipped
        );

        let e = read_sweep(&path, "nodes", "p95_mm", Some("config"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("sweep.csv") && e.contains("no column `p95_mm`") && e.contains("--y"),
            "{e}"
        );
        let e = read_sweep(&path, "k", "median_mm", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no column `k`") && e.contains("`config`, `nodes`, `median_mm`"),
            "{e}"
        );
        let e = read_sweep(&path.with_extension("missing"), "k", "y", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("sweep.missing"), "{e}");

        let style = SweepStyle {
            title: Some("Nodes per graph".to_owned()),
            x_label: column_label("nodes"),
            y_label: column_label("median_mm"),
            log_x: true,
            log_y: false,
        };
        let (svg, notes) = sweep_svg(&t, &style).unwrap();
        assert!(notes.is_empty());
        let texts = texts(&svg);
        for want in [
            "Nodes per graph",
            "nodes",
            "median (mm)",
            "paper",
            "default",
            "16",
            "32",
            "64",
        ] {
            assert!(texts.iter().any(|t| t == want), "{want} in {texts:?}");
        }
        // Four points and one legend marker per series.
        assert_eq!(count(&svg, "<circle"), 4 + 2);
        // Every row skipped: nothing to plot is an error, not an empty figure.
        let e = sweep_svg(&SweepTable::default(), &style).unwrap_err();
        assert!(e.to_string().contains("no point to plot"), "{e}");
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn column_labels_carry_units() {
        assert_eq!(column_label("median_position_mm"), "median position (mm)");
        assert_eq!(column_label("graph_to_pose_ms"), "graph to pose (ms)");
        assert_eq!(column_label("k"), "k");
        assert_eq!(column_label("failed_pct"), "failed (%)");
    }
}
