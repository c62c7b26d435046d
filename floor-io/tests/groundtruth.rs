//! The ground truth agrees with the pixels: overlapping rendered frames, registered by an
//! exact image method, move as their poses say to within a twentieth of a pixel.

mod temp_dir;

use floor_graph::random::unit_f64;
use floor_io::synth::{CameraSim, ProceduralFloor, TextureKind, render_dataset};
use floor_io::{Camera, Dataset, Pose2};

fn to_f32(img: &image::GrayImage) -> Vec<f32> {
    img.as_raw().iter().map(|&v| f32::from(v)).collect()
}

fn blur(img: &[f32], w: usize, h: usize, sigma: f32) -> Vec<f32> {
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f32> = (-r..=r)
        .map(|i| (-((i * i) as f32) / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f32 = k.iter().sum();
    let pass = |src: &[f32], horizontal: bool| {
        let mut out = vec![0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for (i, kv) in k.iter().enumerate() {
                    let d = i as isize - r;
                    let (xx, yy) = if horizontal {
                        ((x as isize + d).clamp(0, w as isize - 1) as usize, y)
                    } else {
                        (x, (y as isize + d).clamp(0, h as isize - 1) as usize)
                    };
                    acc += src[yy * w + xx] * kv;
                }
                out[y * w + x] = acc / s;
            }
        }
        out
    };
    pass(&pass(img, true), false)
}

fn bilinear(img: &[f32], w: usize, x: f64, y: f64) -> f32 {
    let (xi, yi) = (x.floor() as usize, y.floor() as usize);
    let (fx, fy) = ((x - xi as f64) as f32, (y - yi as f64) as f32);
    let i = yi * w + xi;
    let a = img[i] + (img[i + 1] - img[i]) * fx;
    let b = img[i + w] + (img[i + w + 1] - img[i + w]) * fx;
    a + (b - a) * fy
}

/// Integer translation from A to B (x_B = x_A + t) by normalised cross-correlation on
/// 4x-downsampled images.
fn coarse_shift(a: &[f32], b: &[f32], w: usize, h: usize) -> (f64, f64) {
    const F: usize = 4;
    let (sw, sh) = (w / F, h / F);
    let down = |img: &[f32]| {
        let mut out = vec![0f32; sw * sh];
        for y in 0..sh {
            for x in 0..sw {
                let mut acc = 0.0;
                for dy in 0..F {
                    for dx in 0..F {
                        acc += img[(y * F + dy) * w + x * F + dx];
                    }
                }
                out[y * sw + x] = acc;
            }
        }
        out
    };
    let (da, db) = (down(a), down(b));
    let (mut best, mut best_t) = (f64::MIN, (0, 0));
    let (rx, ry) = (sw as isize / 2, sh as isize / 2);
    for ty in -ry..=ry {
        for tx in -rx..=rx {
            let (mut sa, mut sb, mut saa, mut sbb, mut sab, mut n) =
                (0f64, 0f64, 0f64, 0f64, 0f64, 0f64);
            for y in 0..sh as isize {
                let yb = y + ty;
                if yb < 0 || yb >= sh as isize {
                    continue;
                }
                for x in 0..sw as isize {
                    let xb = x + tx;
                    if xb < 0 || xb >= sw as isize {
                        continue;
                    }
                    let va = f64::from(da[y as usize * sw + x as usize]);
                    let vb = f64::from(db[yb as usize * sw + xb as usize]);
                    sa += va;
                    sb += vb;
                    saa += va * va;
                    sbb += vb * vb;
                    sab += va * vb;
                    n += 1.0;
                }
            }
            if n < 0.3 * (sw * sh) as f64 {
                continue;
            }
            let cov = sab - sa * sb / n;
            let ncc = cov / ((saa - sa * sa / n) * (sbb - sb * sb / n)).sqrt().max(1e-9);
            if ncc > best {
                best = ncc;
                best_t = (tx, ty);
            }
        }
    }
    (
        (best_t.0 * F as isize) as f64,
        (best_t.1 * F as isize) as f64,
    )
}

/// Gauss-Newton (Lucas-Kanade) for a rigid motion in pixel space,
/// `x_B = R(theta) (x_A - c) + c + t`, on blurred images. Returns `(theta, tx, ty)`.
fn refine(a: &[f32], b: &[f32], w: usize, h: usize, init: (f64, f64)) -> (f64, f64, f64) {
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let mut gx = vec![0f32; w * h];
    let mut gy = vec![0f32; w * h];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            gx[y * w + x] = 0.5 * (b[y * w + x + 1] - b[y * w + x - 1]);
            gy[y * w + x] = 0.5 * (b[(y + 1) * w + x] - b[(y - 1) * w + x]);
        }
    }
    let mut p = [0.0, init.0, init.1];
    for _ in 0..50 {
        let (s, c) = p[0].sin_cos();
        let mut jtj = [[0f64; 3]; 3];
        let mut jtr = [0f64; 3];
        for y in 4..h - 4 {
            for x in 4..w - 4 {
                let (dx, dy) = (x as f64 - cx, y as f64 - cy);
                let xb = c * dx - s * dy + cx + p[1];
                let yb = s * dx + c * dy + cy + p[2];
                if xb < 4.0 || yb < 4.0 || xb > (w - 5) as f64 || yb > (h - 5) as f64 {
                    continue;
                }
                let r = f64::from(bilinear(b, w, xb, yb) - a[y * w + x]);
                let (ix, iy) = (
                    f64::from(bilinear(&gx, w, xb, yb)),
                    f64::from(bilinear(&gy, w, xb, yb)),
                );
                let j = [ix * (-s * dx - c * dy) + iy * (c * dx - s * dy), ix, iy];
                for m in 0..3 {
                    jtr[m] += j[m] * r;
                    for n in 0..3 {
                        jtj[m][n] += j[m] * j[n];
                    }
                }
            }
        }
        let d = solve3(jtj, jtr);
        for k in 0..3 {
            p[k] -= d[k];
        }
        if d[0].abs() < 1e-8 && d[1].abs() < 1e-5 && d[2].abs() < 1e-5 {
            break;
        }
    }
    (p[0], p[1], p[2])
}

fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> [f64; 3] {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let mut mk = m;
        for row in 0..3 {
            mk[row][k] = r[row];
        }
        *o = det(&mk) / d;
    }
    out
}

#[test]
fn registered_motion_matches_poses() {
    let dir = temp_dir::TempDir::new("groundtruth");
    let camera = Camera::HALF;
    let sim = CameraSim::new(camera);
    let floor =
        ProceduralFloor::new(TextureKind::Epoxy, 11, camera.metres_per_pixel / 2.0).unwrap();
    let mut rng = rand_pcg::Pcg64::new(0xcafe, 0xf00d);
    let mut unit = || unit_f64(&mut rng);
    let mut frames = Vec::new();
    const PAIRS: usize = 8;
    for i in 0..PAIRS {
        // Any yaw (the raster is axis-aligned, the camera is not), small relative rotation.
        let a = Pose2::new(0.1 * unit(), 0.1 * unit(), std::f64::consts::TAU * unit());
        let b = Pose2::new(
            a.x + 0.03 * (unit() - 0.5),
            a.y + 0.03 * (unit() - 0.5),
            a.yaw + 0.06 * (unit() - 0.5),
        );
        frames.push((2.0 * i as f64, a));
        frames.push((2.0 * i as f64 + 1.0, b));
    }
    render_dataset(
        dir.path(),
        &sim,
        &floor,
        &frames,
        Pose2::IDENTITY,
        5,
        &|| {},
    )
    .unwrap();
    let ds = Dataset::open_map(dir.path()).unwrap();
    assert_eq!(ds.len(), 2 * PAIRS);
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut residuals = Vec::new();
    for k in 0..PAIRS {
        let (ia, ib) = (2 * k, 2 * k + 1);
        let pa = ds.camera_pose(ia).unwrap();
        let pb = ds.camera_pose(ib).unwrap();
        let a = blur(&to_f32(&ds.load_image(ia).unwrap()), w, h, 1.0);
        let b = blur(&to_f32(&ds.load_image(ib).unwrap()), w, h, 1.0);
        let init = coarse_shift(&a, &b, w, h);
        let (theta, tx, ty) = refine(&a, &b, w, h, init);
        // Compare the estimated and pose-predicted maps over A's pixels that B also sees.
        let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        let (s, c) = theta.sin_cos();
        let mut sum = 0.0;
        let mut n = 0.0;
        for y in (0..h).step_by(8) {
            for x in (0..w).step_by(8) {
                let floor = camera.pixel_to_world(&pa, [x as f64, y as f64]);
                let pred = floor
                    .and_then(|p| camera.world_to_pixel(&pb, p))
                    .expect("ideal camera");
                if pred[0] < 0.0
                    || pred[1] < 0.0
                    || pred[0] > (w - 1) as f64
                    || pred[1] > (h - 1) as f64
                {
                    continue;
                }
                let (dx, dy) = (x as f64 - cx, y as f64 - cy);
                let est = [c * dx - s * dy + cx + tx, s * dx + c * dy + cy + ty];
                sum += (est[0] - pred[0]).powi(2) + (est[1] - pred[1]).powi(2);
                n += 1.0;
            }
        }
        assert!(n > 100.0, "pair {k}: too little overlap");
        let rms = (sum / n).sqrt();
        println!("pair {k}: yaw {:.3} rad, rms {rms:.4} px", pa.yaw);
        residuals.push(rms);
    }
    residuals.sort_by(f64::total_cmp);
    let median = residuals[PAIRS / 2];
    println!(
        "median residual {median:.4} px, max {:.4} px",
        residuals[PAIRS - 1]
    );
    assert!(median < 0.05, "median residual {median} px");
    assert!(
        residuals[PAIRS - 1] < 0.2,
        "max residual {} px",
        residuals[PAIRS - 1]
    );
}
