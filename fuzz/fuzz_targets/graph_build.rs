//! Graph building and the normalised adjacency on arbitrary keypoints: never a panic; a built
//! graph keeps the strongest keypoints, every degree is at least 1 (the self-loop) and the
//! propagated features stay finite.
#![no_main]

use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint, NormalizedAdjacency};
use libfuzzer_sys::fuzz_target;

const N: usize = 32;

#[derive(arbitrary::Arbitrary, Debug)]
struct Input {
    width: u16,
    height: u16,
    weight: (u8, u16, f32),
    keypoints: Vec<(f32, f32, f32, f32)>,
    extra_descriptors: bool,
}

fuzz_target!(|input: Input| {
    let image = ImageSize::new(u32::from(input.width), u32::from(input.height));
    let keypoints: Vec<Keypoint> = input
        .keypoints
        .iter()
        .map(|&(x, y, response, angle)| Keypoint {
            x,
            y,
            size: 1.0,
            angle,
            response,
            octave: 0,
        })
        .collect();
    let descriptors =
        vec![Descriptor::ZERO; keypoints.len() + usize::from(input.extra_descriptors)];
    let Ok(graph) = Graph::<N>::from_features(image, &keypoints, &descriptors) else {
        return;
    };
    assert!(graph.len() <= N && graph.len() >= floor_graph::MIN_NODES);
    let weakest_kept = graph
        .keypoints()
        .iter()
        .map(|k| k.response)
        .fold(f32::INFINITY, f32::min);
    let dropped = keypoints.len() - graph.len();
    assert!(
        dropped == 0
            || keypoints
                .iter()
                .filter(|k| k.response > weakest_kept)
                .count()
                <= graph.len()
    );

    let (kind, k, sigma) = input.weight;
    let weight = match kind % 3 {
        0 => EdgeWeight::Distance,
        1 => EdgeWeight::Gaussian { sigma },
        _ => EdgeWeight::Knn { k, sigma },
    };
    let mut buffer = [0.0f32; NormalizedAdjacency::FLOATS_PER_NODE * N];
    let Ok(mut adj) = NormalizedAdjacency::new(graph.view(), weight, &mut buffer) else {
        return;
    };
    let x = [1.0f32; N * 2];
    let mut y = [0.0f32; N * 2];
    adj.apply(&x, &mut y, 2, 2).unwrap();
    for i in 0..graph.len() {
        assert!(adj.degree(i) >= 1.0, "degree {i} = {}", adj.degree(i));
    }
    assert!(y.iter().all(|v| v.is_finite()));
});
