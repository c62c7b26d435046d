//! Keyframes: the frames of a survey that a map needs. A survey at camera rate holds far more
//! frames than cover the floor; a new keyframe is kept when the overlap with the last one
//! drops below a threshold.

use floor_graph::Pose2;
use floor_io::Camera;

/// The keyframes among `frames` (`(frame index, camera pose)` in drive order): the first,
/// then each frame whose footprint overlaps the last keyframe's by less than `max_overlap`.
/// Returns positions into `frames`.
pub fn keyframes(camera: &Camera, frames: &[(usize, Pose2)], max_overlap: f64) -> Vec<usize> {
    let mut kept: Vec<usize> = Vec::new();
    for (k, (_, pose)) in frames.iter().enumerate() {
        match kept.last() {
            Some(&last) if camera.overlap(&frames[last].1, pose) >= max_overlap => {}
            _ => kept.push(k),
        }
    }
    kept
}

/// The floor area the footprints of `poses` cover together, square metres (rasterised on a
/// grid of `cell` metres).
pub fn covered_area(camera: &Camera, poses: &[Pose2], cell: f64) -> f64 {
    if poses.is_empty() || !(cell.is_finite() && cell > 0.0) {
        return 0.0;
    }
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in poses {
        for c in camera.footprint_corners(p) {
            b = [
                b[0].min(c[0]),
                b[1].min(c[1]),
                b[2].max(c[0]),
                b[3].max(c[1]),
            ];
        }
    }
    let nx = ((b[2] - b[0]) / cell).ceil() as usize + 1;
    let ny = ((b[3] - b[1]) / cell).ceil() as usize + 1;
    if nx.saturating_mul(ny) > 400_000_000 {
        return f64::NAN;
    }
    let mut covered = vec![false; nx * ny];
    let [fw, fh] = camera.footprint();
    for p in poses {
        let corners = camera.footprint_corners(p);
        let lo = |i: usize, o: f64| {
            ((corners.iter().map(|c| c[i]).fold(f64::INFINITY, f64::min) - o) / cell)
                .floor()
                .max(0.0) as usize
        };
        let hi = |i: usize, o: f64, n: usize| {
            (((corners
                .iter()
                .map(|c| c[i])
                .fold(f64::NEG_INFINITY, f64::max)
                - o)
                / cell)
                .ceil() as usize)
                .min(n - 1)
        };
        let inverse = p.inverse();
        for iy in lo(1, b[1])..=hi(1, b[1], ny) {
            for ix in lo(0, b[0])..=hi(0, b[0], nx) {
                let q = inverse.transform_point([
                    b[0] + (ix as f64 + 0.5) * cell,
                    b[1] + (iy as f64 + 0.5) * cell,
                ]);
                if q[0].abs() <= 0.5 * fw && q[1].abs() <= 0.5 * fh {
                    covered[iy * nx + ix] = true;
                }
            }
        }
    }
    covered.iter().filter(|&&c| c).count() as f64 * cell * cell
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_a_frame_when_the_overlap_drops() {
        let camera = Camera::HALF;
        // 1 cm steps along x with a 10.9 cm footprint: overlap drops by about 0.09 a step.
        let frames: Vec<(usize, Pose2)> = (0..30)
            .map(|i| (i, Pose2::new(0.01 * i as f64, 0.0, 0.0)))
            .collect();
        let kept = keyframes(&camera, &frames, 0.7);
        assert_eq!(kept[0], 0);
        for w in kept.windows(2) {
            let o = camera.overlap(&frames[w[0]].1, &frames[w[1]].1);
            assert!(o < 0.7, "{o}");
            let before = camera.overlap(&frames[w[0]].1, &frames[w[1] - 1].1);
            assert!(before >= 0.7, "{before}");
        }
        assert!(keyframes(&camera, &frames, 1.01).len() == 30);
    }

    #[test]
    fn covered_area_of_one_and_two_footprints() {
        let camera = Camera::HALF;
        let [fw, fh] = camera.footprint();
        let one = covered_area(&camera, &[Pose2::IDENTITY], 1e-4);
        assert!((one - fw * fh).abs() < 0.01 * fw * fh, "{one}");
        let apart = [Pose2::IDENTITY, Pose2::new(1.0, 0.0, 0.5)];
        let two = covered_area(&camera, &apart, 2e-4);
        assert!((two - 2.0 * fw * fh).abs() < 0.02 * fw * fh, "{two}");
    }
}
