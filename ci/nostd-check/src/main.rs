//! A bare-metal binary that calls the public API of every `no_std` floor-loc crate. It has its
//! own `#[panic_handler]` and no `std`: if any crate (or a dependency) pulls in `std`, linking
//! fails. CI builds it for `thumbv7em-none-eabihf` and `riscv32imac-unknown-none-elf`.
#![no_std]
#![no_main]

use core::hint::black_box;
use core::panic::PanicInfo;

use floor_graph::{Descriptor, EdgeWeight, Graph, ImageSize, Keypoint, NormalizedAdjacency};

const N: usize = 16;

fn graph_api() -> f32 {
    let image = ImageSize::new(808, 608);
    let keypoints: [Keypoint; 20] = core::array::from_fn(|i| {
        let f = i as f32;
        Keypoint::at(17.0 * f % 800.0, 29.0 * f % 600.0, black_box(f))
    });
    let descriptors = [Descriptor::ZERO; 20];
    let Ok(graph) = Graph::<N>::from_features(image, black_box(&keypoints), &descriptors) else {
        return -1.0;
    };
    let mut sum = 0.0;
    for weight in [
        EdgeWeight::Distance,
        EdgeWeight::Gaussian { sigma: 0.1 },
        EdgeWeight::Knn { k: 4, sigma: 0.1 },
    ] {
        let Ok(adj) = NormalizedAdjacency::new(&graph, black_box(weight)) else {
            return -1.0;
        };
        let x = [1.0f32; N * 4];
        let mut y = [0.0f32; N * 4];
        let mut dense = [0.0f32; N * N];
        if adj.apply(&x, &mut y, 4, 4).is_err() || adj.fill_dense(&mut dense).is_err() {
            return -1.0;
        }
        sum += y.iter().sum::<f32>() + floor_graph::math::exp(black_box(-1.0));
    }
    sum
}

#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    black_box(graph_api());
    loop {
        core::hint::spin_loop();
    }
}

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
