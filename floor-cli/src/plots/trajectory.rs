//! `trajectory.svg`: the query frames over the map's image footprints, coloured by their
//! position error on a colour bar.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axes::{Scale, draw_axes, draw_err, draw_legend, text};
use crate::CliError;
use crate::stats::quantile;

/// The pale grey of the map's image footprints.
const FOOTPRINT: RGBColor = RGBColor(150, 150, 150);

/// The failed frames' crosses.
const FAILED: RGBColor = RGBColor(220, 30, 30);

/// The estimated path.
const ESTIMATE: RGBColor = RGBColor(230, 120, 0);

/// Map images beyond which only the convex hull of their footprints is drawn.
pub const MAX_OUTLINES: usize = 4000;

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
        draw_axes(&mut chart, "x (mm, map frame)", "y (mm, map frame)")?;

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
            draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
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
