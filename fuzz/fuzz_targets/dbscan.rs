//! DBSCAN and the circular median on arbitrary input: never a panic; labels in range and
//! cluster sizes that add up; a median in `[-pi, pi)`.
#![no_main]

use floor_pose::{circular_median, dbscan};
use libfuzzer_sys::fuzz_target;

const N: usize = 64;

fuzz_target!(|input: (Vec<[f64; 2]>, f64, u8, Vec<f64>)| {
    let (points, eps, min_points, angles) = input;
    if let Ok(clustering) = dbscan::<N>(&points, eps, usize::from(min_points)) {
        let clusters = clustering.cluster_count();
        let mut labelled = 0;
        for i in 0..points.len() {
            if let Some(c) = clustering.label(i) {
                assert!(c < clusters);
                labelled += 1;
            }
        }
        assert_eq!(
            (0..clusters)
                .map(|c| clustering.cluster_size(c))
                .sum::<usize>(),
            labelled
        );
    }
    if let Ok(m) = circular_median(&angles) {
        assert!(
            (-core::f64::consts::PI..core::f64::consts::PI).contains(&m),
            "{m}"
        );
    }
});
