//! Rendering speed: one half-preset frame from cached tiles, and making one tile.

use criterion::{Criterion, criterion_group, criterion_main};
use floor_io::synth::{CameraSim, Floor, ProceduralFloor, TILE, TextureKind};
use floor_io::{Camera, Pose2};

fn bench(c: &mut Criterion) {
    let cam = Camera::HALF;
    let floor = ProceduralFloor::new(TextureKind::Epoxy, 1, cam.metres_per_pixel / 2.0).unwrap();
    let sim = CameraSim::new(cam);
    let pose = Pose2::new(0.05, 0.05, 0.7);
    let mut rng = rand_pcg::Pcg64::new(1, 1);
    c.bench_function("render 404x304 frame, tiles cached", |b| {
        b.iter(|| sim.render(&floor, &pose, &mut rng).unwrap())
    });
    let mut buf = vec![0f32; TILE * TILE];
    let mut seed = 0;
    c.bench_function("make one 256x256 epoxy tile", |b| {
        b.iter(|| {
            seed += 1;
            let f =
                ProceduralFloor::new(TextureKind::Epoxy, seed, cam.metres_per_pixel / 2.0).unwrap();
            f.read_texels(0, 0, TILE, TILE, &mut buf).unwrap();
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
