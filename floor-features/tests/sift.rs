//! End-to-end tests on seeded procedural floor textures.

mod common;

use common::{Photometry, Scene, Warp, evaluate, median, render};
use floor_features::{
    Descriptor, ImageView, Keypoint, MAX_PIXELS, MAX_SIDE, Sift, SiftConfig, SiftError,
};

fn texture(seed: u64, w: usize, h: usize) -> Vec<u8> {
    render(
        &Scene::for_image(seed, w, h),
        &Warp::identity(w, h),
        w,
        h,
        3,
        &Photometry::default(),
    )
}

fn run(config: SiftConfig, img: &[u8], w: usize, h: usize) -> (Vec<Keypoint>, Vec<Descriptor>) {
    let mut sift = Sift::new(config).unwrap();
    let (mut k, mut d) = (Vec::new(), Vec::new());
    sift.detect_and_compute(
        ImageView::packed(img, w as u32, h as u32).unwrap(),
        &mut k,
        &mut d,
    )
    .unwrap();
    (k, d)
}

#[test]
fn bad_images_are_errors() {
    let buf = vec![0u8; 64 * 64];
    assert_eq!(
        ImageView::new(&buf, 0, 10, 10).err(),
        Some(SiftError::EmptyImage)
    );
    assert_eq!(
        ImageView::new(&buf, 10, 0, 10).err(),
        Some(SiftError::EmptyImage)
    );
    assert_eq!(
        ImageView::new(&buf, 20, 10, 19).err(),
        Some(SiftError::BadStride {
            width: 20,
            stride: 19
        })
    );
    assert_eq!(
        ImageView::new(&buf, 64, 64, 65).err(),
        Some(SiftError::BufferTooShort {
            needed: 65 * 63 + 64,
            given: 64 * 64
        })
    );
    assert!(matches!(
        ImageView::new(&buf, 64, 64, usize::MAX).err(),
        Some(SiftError::BufferTooShort { .. })
    ));
    let mut sift = Sift::new(SiftConfig::default()).unwrap();
    let mut k = Vec::new();
    for (w, h) in [(15u32, 64u32), (64, 15), (1, 1)] {
        let v = ImageView::packed(&buf[..(w * h) as usize], w, h).unwrap();
        assert_eq!(
            sift.detect(v, &mut k).err(),
            Some(SiftError::TooSmall {
                width: w,
                height: h
            })
        );
    }
    // Size limits are checked before any pixel is read: a stride-0 view over one row fakes
    // a tall image without allocating it.
    let row = vec![0u8; MAX_SIDE as usize + 1];
    let v = ImageView::new(&row, MAX_SIDE + 1, 16, 0);
    assert!(v.is_err(), "stride 0 < width is refused");
    let side = (MAX_PIXELS as f64).sqrt() as u32 + 1;
    let wide = vec![0u8; side as usize * side as usize];
    let v = ImageView::packed(&wide, side, side).unwrap();
    assert_eq!(
        sift.detect(v, &mut k).err(),
        Some(SiftError::TooLarge {
            width: side,
            height: side
        })
    );
    let long = vec![0u8; (MAX_SIDE as usize + 1) * 16];
    let v = ImageView::packed(&long, MAX_SIDE + 1, 16).unwrap();
    assert_eq!(
        sift.detect(v, &mut k).err(),
        Some(SiftError::TooLarge {
            width: MAX_SIDE + 1,
            height: 16
        })
    );
    let mut fl = vec![1.0f32; 32 * 20];
    fl[5 * 32 + 7] = f32::NAN;
    let v = ImageView::packed(&fl, 32, 20).unwrap();
    assert_eq!(
        sift.detect(v, &mut k).err(),
        Some(SiftError::NonFinitePixel { x: 7, y: 5 })
    );
    fl[5 * 32 + 7] = f32::INFINITY;
    let v = ImageView::packed(&fl, 32, 20).unwrap();
    assert_eq!(
        sift.detect(v, &mut k).err(),
        Some(SiftError::NonFinitePixel { x: 7, y: 5 })
    );
}

#[test]
fn bad_configs_are_errors() {
    let d = SiftConfig::default();
    for (c, field) in [
        (d.with_octave_layers(0), "octave_layers"),
        (d.with_octave_layers(9), "octave_layers"),
        (d.with_contrast_threshold(-0.1), "contrast_threshold"),
        (d.with_contrast_threshold(f32::NAN), "contrast_threshold"),
        (d.with_edge_threshold(0.0), "edge_threshold"),
        (d.with_edge_threshold(f32::INFINITY), "edge_threshold"),
        (d.with_sigma(0.1), "sigma"),
        (d.with_sigma(f32::NAN), "sigma"),
        (d.with_kernel_extent(1.9), "kernel_extent"),
        (d.with_kernel_extent(4.1), "kernel_extent"),
        (d.with_kernel_extent(f32::NAN), "kernel_extent"),
    ] {
        assert_eq!(Sift::new(c).err(), Some(SiftError::BadConfig { field }));
    }
    assert!(
        SiftError::BadConfig { field: "sigma" }
            .to_string()
            .contains("sigma")
    );
}

#[test]
fn deterministic_and_view_independent() {
    let (w, h) = (200usize, 150usize);
    let img = texture(3, w, h);
    for config in [SiftConfig::fast(), SiftConfig::default()] {
        let config = config.with_max_features(100);
        let a = run(config, &img, w, h);
        assert_eq!(a.0.len(), 100);
        // A reused detector, after an image of another size, gives the same output.
        let mut sift = Sift::new(config).unwrap();
        let other = texture(4, 90, 70);
        let (mut k, mut d) = (Vec::new(), Vec::new());
        sift.detect_and_compute(ImageView::packed(&other, 90, 70).unwrap(), &mut k, &mut d)
            .unwrap();
        sift.detect_and_compute(
            ImageView::packed(&img, w as u32, h as u32).unwrap(),
            &mut k,
            &mut d,
        )
        .unwrap();
        assert_eq!((k.clone(), d.clone()), a);
        // Strided u8 and packed f32 views of the same pixels.
        let stride = w + 13;
        let mut padded = vec![77u8; stride * h];
        for y in 0..h {
            padded[y * stride..y * stride + w].copy_from_slice(&img[y * w..y * w + w]);
        }
        sift.detect_and_compute(
            ImageView::new(&padded, w as u32, h as u32, stride).unwrap(),
            &mut k,
            &mut d,
        )
        .unwrap();
        assert_eq!((k.clone(), d.clone()), a);
        let fl: Vec<f32> = img.iter().map(|&v| f32::from(v)).collect();
        sift.detect_and_compute(
            ImageView::packed(&fl, w as u32, h as u32).unwrap(),
            &mut k,
            &mut d,
        )
        .unwrap();
        assert_eq!((k, d), a);
    }
}

#[test]
fn output_invariants() {
    let (w, h) = (240usize, 180usize);
    let img = texture(5, w, h);
    for config in [SiftConfig::fast(), SiftConfig::default()] {
        let (all, descs) = run(config, &img, w, h);
        assert!(all.len() > 150, "{} keypoints", all.len());
        assert_eq!(all.len(), descs.len());
        for (k, d) in all.iter().zip(&descs) {
            assert!(k.is_finite());
            assert!(k.x >= 0.0 && k.y >= 0.0 && k.x <= (w - 1) as f32 && k.y <= (h - 1) as f32);
            assert!((0.0..core::f32::consts::TAU).contains(&k.angle), "{k:?}");
            assert!(k.size > 0.0 && k.response > 0.0);
            // Normalised to 512 then rounded: the norm stays near 512 (less after saturation).
            let n: f64 =
                d.0.iter()
                    .map(|&v| f64::from(v).powi(2))
                    .sum::<f64>()
                    .sqrt();
            assert!((380.0..=520.0).contains(&n), "descriptor norm {n}");
            let layer = (k.octave >> 8) & 255;
            assert!((1..=3).contains(&layer));
        }
        assert!(all.windows(2).all(|p| p[0].response >= p[1].response));
        // The N strongest are a prefix of all keypoints.
        let (top, top_d) = run(config.with_max_features(64), &img, w, h);
        assert_eq!(top.len(), 64);
        assert_eq!(&top[..], &all[..64]);
        assert_eq!(&top_d[..], &descs[..64]);
        // Upsampled octave: OpenCV packs octave -1 as 255 in the low byte.
        if config.upsample {
            assert!(all.iter().any(|k| k.octave & 255 == 255));
        }
    }
}

#[test]
fn degenerate_images_do_not_panic() {
    let mut sift = Sift::new(SiftConfig::default().with_max_features(50)).unwrap();
    let mut fast = Sift::new(SiftConfig::fast()).unwrap();
    let (mut k, mut d) = (Vec::new(), Vec::new());
    let mut rng = common::Rng::new(99);
    let flat = vec![128u8; 40 * 30];
    let noise: Vec<u8> = (0..97 * 61).map(|_| (rng.next_u64() >> 56) as u8).collect();
    let checker: Vec<u8> = (0..64 * 64)
        .map(|i| {
            if (i % 64 / 4 + i / 64 / 4) % 2 == 0 {
                0
            } else {
                255
            }
        })
        .collect();
    let cases: [(&[u8], u32, u32); 5] = [
        (&flat, 40, 30),
        (&noise, 97, 61),
        (&checker, 64, 64),
        (&noise[..16 * 16], 16, 16),
        (&noise[..16 * 300], 16, 300),
    ];
    for (img, w, h) in cases {
        for s in [&mut sift, &mut fast] {
            s.detect_and_compute(ImageView::packed(img, w, h).unwrap(), &mut k, &mut d)
                .unwrap();
            assert_eq!(k.len(), d.len());
            assert!(k.iter().all(Keypoint::is_finite));
        }
    }
    sift.detect_and_compute(ImageView::packed(&flat, 40, 30).unwrap(), &mut k, &mut d)
        .unwrap();
    assert!(k.is_empty(), "a flat image has no keypoints");
    // Huge finite f32 values overflow inside the blur: still no panic, only finite output.
    let huge: Vec<f32> = noise
        .iter()
        .map(|&v| if v > 128 { f32::MAX } else { -f32::MAX })
        .collect();
    sift.detect_and_compute(ImageView::packed(&huge, 97, 61).unwrap(), &mut k, &mut d)
        .unwrap();
    assert!(k.iter().all(Keypoint::is_finite));
}

/// An exact 180-degree turn of the pixel grid (`x -> W-1-x`): our keypoints land where the
/// transform says to within a few hundredths of a pixel; OpenCV's upsampling (reproduced by
/// `opencv_compat`) is off by its quarter pixel in x and y, twice: 0.7 px.
#[test]
fn upsampled_keypoints_are_exact_under_a_half_turn() {
    let (w, h) = (192usize, 144usize);
    let img = texture(8, w, h);
    let turned: Vec<u8> = img.iter().rev().copied().collect();
    let wa = Warp::identity(w, h);
    let wb = Warp::new(w, h, 180.0, (0.0, 0.0));
    let mut medians = Vec::new();
    for compat in [false, true] {
        let config = SiftConfig::default()
            .with_max_features(200)
            .with_opencv_compat(compat);
        let (ka, da) = run(config, &img, w, h);
        let (kb, db) = run(config, &turned, w, h);
        let mut errs = Vec::new();
        let st = evaluate(&ka, &da, &kb, &db, &wa, &wb, (w, h), 1.5, &mut errs);
        assert!(st.correct > 60, "{st:?}");
        medians.push(median(&mut errs));
    }
    assert!(medians[0] < 0.05, "ours: median error {} px", medians[0]);
    assert!(
        (medians[1] - 0.707).abs() < 0.1,
        "OpenCV-compatible: {} px",
        medians[1]
    );
}

struct Expect {
    repeatability: f64,
    matching: f64,
    subpixel: f64,
}

fn check_pair(config: SiftConfig, angle: f64, shift: (f64, f64), ph: Photometry, e: &Expect) {
    let (w, h) = (256usize, 192usize);
    let scene = Scene::for_image(21, w, h);
    let wa = Warp::identity(w, h);
    let wb = Warp::new(w, h, angle, shift);
    let a = render(&scene, &wa, w, h, 3, &Photometry::default());
    let b = render(&scene, &wb, w, h, 3, &ph);
    let config = config.with_max_features(150);
    let (ka, da) = run(config, &a, w, h);
    let (kb, db) = run(config, &b, w, h);
    let mut errs = Vec::new();
    let st = evaluate(&ka, &da, &kb, &db, &wa, &wb, (w, h), 1.5, &mut errs);
    let med = median(&mut errs);
    let label = format!(
        "upsample {} angle {angle} {ph:?}: {st:?}, median {med}",
        config.upsample
    );
    assert!(
        st.repeatability() >= e.repeatability,
        "repeatability {label}"
    );
    assert!(st.matching_score() >= e.matching, "matching {label}");
    assert!(med <= e.subpixel, "sub-pixel {label}");
}

#[test]
fn rotations_and_shifts() {
    let e = Expect {
        repeatability: 0.6,
        matching: 0.8,
        subpixel: 0.08,
    };
    let p = Photometry::default();
    for config in [SiftConfig::fast(), SiftConfig::default()] {
        for angle in [0.0, 30.0, 90.0, 135.0, 180.0] {
            check_pair(config, angle, (7.3, -4.6), p, &e);
        }
    }
}

#[test]
fn blur_noise_and_gain() {
    let p = Photometry::default();
    let e = Expect {
        repeatability: 0.55,
        matching: 0.75,
        subpixel: 0.15,
    };
    for config in [SiftConfig::fast(), SiftConfig::default()] {
        check_pair(
            config,
            0.0,
            (2.5, 1.25),
            Photometry {
                noise_sigma: 4.0,
                seed: 3,
                ..p
            },
            &e,
        );
        check_pair(
            config,
            0.0,
            (2.5, 1.25),
            Photometry {
                gain: 0.7,
                offset: 20.0,
                ..p
            },
            &e,
        );
        check_pair(
            config,
            20.0,
            (0.0, 0.0),
            Photometry {
                gain: 1.2,
                noise_sigma: 2.0,
                seed: 5,
                ..p
            },
            &e,
        );
    }
    // A blur of 1 px changes the scale of every blob: fewer keypoints survive.
    let e = Expect {
        repeatability: 0.35,
        matching: 0.6,
        subpixel: 0.2,
    };
    for config in [SiftConfig::fast(), SiftConfig::default()] {
        check_pair(
            config,
            0.0,
            (2.5, 1.25),
            Photometry {
                blur_sigma: 1.0,
                ..p
            },
            &e,
        );
    }
}

/// What the fuzz target does, seeded: random small images, strides, pixel types and
/// extreme values never panic, and every output is finite and inside the image.
#[test]
fn random_small_images_never_panic() {
    let mut rng = common::Rng::new(2026);
    // The last one has kernels of radius 0 and 1 (sigma 0.5, two sigmas).
    let mut sifts: Vec<Sift> = [
        SiftConfig::default(),
        SiftConfig::fast().with_max_features(7),
        SiftConfig::fast().with_sigma(0.5).with_kernel_extent(2.0),
    ]
    .into_iter()
    .map(|c| Sift::new(c).unwrap())
    .collect();
    let (mut k, mut d) = (Vec::new(), Vec::new());
    for case in 0..150 {
        let w = 16 + (rng.next_u64() % 40) as u32;
        let h = 16 + (rng.next_u64() % 40) as u32;
        let stride = w as usize + (rng.next_u64() % 5) as usize;
        let len = stride * (h as usize - 1) + w as usize;
        let style = rng.next_u64() % 4;
        let bytes: Vec<u8> = (0..len)
            .map(|i| match style {
                0 => (rng.next_u64() >> 56) as u8,
                1 => {
                    if (rng.next_u64() & 7) == 0 {
                        255
                    } else {
                        0
                    }
                }
                2 => ((i % stride) * 255 / stride) as u8,
                _ => (128 + ((i as u64).wrapping_mul(2654435761) >> 60)) as u8,
            })
            .collect();
        let sift = &mut sifts[case % 3];
        sift.detect_and_compute(
            ImageView::new(&bytes, w, h, stride).unwrap(),
            &mut k,
            &mut d,
        )
        .unwrap();
        let ok = |k: &Keypoint| {
            k.is_finite() && k.x >= -0.5 && k.y >= -0.5 && k.x < w as f32 && k.y < h as f32
        };
        assert!(k.iter().all(ok), "case {case}: {k:?}");
        let floats: Vec<f32> = bytes
            .iter()
            .map(|&b| match b % 3 {
                0 => f32::from(b) * 1e30,
                1 => -f32::from(b) * 1e-30,
                _ => f32::from(b),
            })
            .collect();
        sift.detect_and_compute(
            ImageView::new(&floats, w, h, stride).unwrap(),
            &mut k,
            &mut d,
        )
        .unwrap();
        assert!(k.iter().all(Keypoint::is_finite), "case {case} (f32)");
        assert_eq!(k.len(), d.len());
    }
}
