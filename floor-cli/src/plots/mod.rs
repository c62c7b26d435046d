//! The SVG figures, drawn with plotters' SVG backend (text is written as SVG `<text>`
//! elements, so no font is read): `floor eval --plots` ([`trajectory_svg`], [`errors_svg`])
//! and the sweep plots of `examples/plot_sweep.rs` ([`read_sweep`], [`sweep_svg`]).
//!
//! Every function renders into a `String`; the callers write it with floor-io's atomic
//! writes. `axes` holds what every figure shares (the scales, their ticks and labels, the
//! mesh and the legend box); each figure has its own module.

mod axes;
mod errors;
mod sweep;
mod trajectory;

pub use axes::{Axis, Scale, number, significant};
pub use errors::errors_svg;
pub use sweep::{SweepStyle, SweepTable, column_label, read_sweep, sweep_svg};
pub use trajectory::{
    MAX_OUTLINES, MapFootprint, Query, convex_hull, error_scale, is_path, trajectory_svg, viridis,
};

#[cfg(test)]
mod tests {
    use super::axes::linear_ticks;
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
