//! The generator against its own statistics (the committed calibration of the rendered epoxy
//! floor): its maps parse with the density asked for, its query frames show the measured
//! fraction of landmarks, and the landmark localizer places them, kidnapped and tracked.

use floor_db::Map;
use floor_localize::{Config, LandmarkConfig, LandmarkLocalizer};
use floor_scale::bench::{self, Summary};
use floor_scale::{QueryModel, Stats, map_file};
use rand_core::SeedableRng;
use rand_pcg::Pcg64;

fn stats() -> Stats {
    let stats: Stats = serde_json::from_str(include_str!("../data/epoxy-stats.json")).unwrap();
    stats.validate().unwrap();
    stats
}

#[test]
fn a_generated_floor_parses_with_the_measured_density() {
    let stats = stats();
    let side = 0.5;
    let bytes = map_file(&stats, side, 11).unwrap();
    let map = Map::parse(&bytes).unwrap();
    let landmarks = map.landmarks().unwrap();
    let expected = stats.density_per_m2 * side * side;
    assert!((landmarks.len() as f64 - expected).abs() < 1.0);
    // Every landmark on the floor, with a views count from the histogram.
    for i in (0..landmarks.len()).step_by(97) {
        let l = landmarks.get(i).unwrap();
        assert!(
            l.position
                .iter()
                .all(|&v| (-1e-6..=side + 1e-6).contains(&v))
        );
        assert!(stats.size_views.iter().any(|e| e.1 == l.seen));
    }
    // The same seed gives the same bytes, another seed other bytes.
    assert_eq!(bytes, map_file(&stats, side, 11).unwrap());
    assert_ne!(bytes, map_file(&stats, side, 12).unwrap());
}

#[test]
fn generated_queries_show_the_measured_fraction_of_landmarks_and_localize() {
    let stats = stats();
    let side = 1.0;
    let bytes = map_file(&stats, side, 5).unwrap();
    let map = Map::parse(&bytes).unwrap();
    let landmarks = *map.landmarks().unwrap();
    let model = QueryModel::new(&stats).unwrap();
    let mut rng = Pcg64::seed_from_u64(9);
    let queries: Vec<_> = (0..12)
        .map(|_| model.query(&landmarks, side, &mut rng))
        .collect();
    let mut fractions: Vec<f64> = queries
        .iter()
        .map(|q| {
            assert!(q.keypoints.len() <= stats.query.max_keypoints);
            q.truth.iter().filter(|t| t.is_some()).count() as f64 / q.keypoints.len() as f64
        })
        .collect();
    let median = bench::quantile(&mut fractions, 0.5);
    let measured = stats.query.matched_fraction.median();
    assert!(
        (median - measured).abs() < 0.1,
        "{median} against {measured}"
    );

    let config = LandmarkConfig::default();
    let localizer = LandmarkLocalizer::new(map, Config::default(), config).unwrap();
    let results = bench::run(&localizer, &queries, &config, &mut rng).unwrap();
    let summary = Summary::of(&results);
    assert!(summary.locate_success >= 11.0 / 12.0, "{summary:?}");
    assert!(summary.track_success >= 11.0 / 12.0, "{summary:?}");
    assert!(summary.locate_median_mm < 0.05, "{summary:?}");
}

#[test]
fn bad_statistics_are_refused() {
    let mut stats = stats();
    stats.dims = 40;
    assert!(stats.validate().is_err());
    let mut stats = self::stats();
    stats.query.detection.push(1.5);
    assert!(stats.validate().is_err());
    let mut stats = self::stats();
    stats.codes.components[0].chol.pop();
    assert!(stats.validate().is_err());
}
