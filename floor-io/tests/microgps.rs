//! The Micro-GPS / HD Ground importer on small hand-made files.

mod temp_dir;

use std::f64::consts::FRAC_PI_2;
use std::path::Path;

use floor_io::import::{MicroGpsOptions, PixelOrigin, import_microgps, parse_database};
use floor_io::{Camera, DataError, Dataset, GrayImage};

const DB: &str = "\
images/a.png
1 0 100  0 1 200  0 0 1

* images/bad.png
* 1 0 0 0 1 0 0 0 1
images/b.png
0,1,300,-1,0,400,0,0,1
";

#[test]
fn parses_entries_and_skips_unreliable_ones() {
    let (entries, skipped) = parse_database(Path::new("database.txt"), DB).unwrap();
    assert_eq!(skipped, 1);
    assert_eq!(entries.len(), 2);
    assert_eq!(entries[0].image, "images/a.png");
    assert_eq!(entries[0].line, 1);
    assert_eq!(entries[1].image, "images/b.png");
    assert_eq!(entries[1].line, 6);
    assert_eq!(
        entries[1].transform,
        [0.0, 1.0, 300.0, -1.0, 0.0, 400.0, 0.0, 0.0, 1.0]
    );
}

#[test]
fn pose_is_image_centre_and_u_direction_in_metres() {
    let (e, _) = parse_database(Path::new("database.txt"), DB).unwrap();
    let (w, h) = (5, 3);
    // Identity rotation: the translation is where the top-left pixel lands, not the centre.
    let (p, scale) = e[0].pose(w, h, PixelOrigin::TopLeftPixel, 0.5).unwrap();
    assert!((p.x - 102.0 * 0.5e-3).abs() < 1e-12, "{p:?}");
    assert!((p.y + 201.0 * 0.5e-3).abs() < 1e-12, "{p:?}");
    assert!(p.yaw.abs() < 1e-12 && (scale - 1.0).abs() < 1e-12);
    // The top-left-corner convention moves the centre by half a pixel.
    let (p, _) = e[0].pose(w, h, PixelOrigin::TopLeftCorner, 0.5).unwrap();
    assert!(
        (p.x - 102.5 * 0.5e-3).abs() < 1e-12 && (p.y + 201.5 * 0.5e-3).abs() < 1e-12,
        "{p:?}"
    );
    let (p, _) = e[0].pose(w, h, PixelOrigin::OneBased, 0.5).unwrap();
    assert!(
        (p.x - 103.0 * 0.5e-3).abs() < 1e-12 && (p.y + 202.0 * 0.5e-3).abs() < 1e-12,
        "{p:?}"
    );
    let (p, _) = e[0].pose(w, h, PixelOrigin::Centre, 0.5).unwrap();
    assert!(
        (p.x - 100.0 * 0.5e-3).abs() < 1e-12 && (p.y + 200.0 * 0.5e-3).abs() < 1e-12,
        "{p:?}"
    );
    // (u, v) -> (v + 300, -u + 400): +u goes up the map (-v), which is +y: yaw +90 degrees.
    let (p, _) = e[1].pose(w, h, PixelOrigin::TopLeftPixel, 1.0).unwrap();
    assert!((p.yaw - FRAC_PI_2).abs() < 1e-12, "{p:?}");
    assert!(
        (p.x - 0.301).abs() < 1e-12 && (p.y + 0.398).abs() < 1e-12,
        "{p:?}"
    );
}

#[test]
fn imported_pose_reproduces_the_transform_at_every_pixel() {
    // A rigid stitch transform at 30 degrees; the pose must map every pixel as it does.
    let (s, c) = 0.5f64.sin_cos();
    let text = format!("x.png\n{c} {} 1234.5 {s} {c} -87.25 0 0 1\n", -s);
    let (e, _) = parse_database(Path::new("db"), &text).unwrap();
    let mm = 0.135;
    let cam = Camera::ideal(808, 608, mm * 1e-3);
    for (origin, shift) in [
        (PixelOrigin::TopLeftPixel, 0.0),
        (PixelOrigin::TopLeftCorner, 0.5),
    ] {
        let (pose, _) = e[0].pose(cam.width, cam.height, origin, mm).unwrap();
        for (u, v) in [
            (0.0, 0.0),
            (807.0, 0.0),
            (0.0, 607.0),
            (403.5, 303.5),
            (12.0, 500.0),
        ] {
            let (uu, vv) = (u + shift, v + shift);
            let m = [c * uu - s * vv + 1234.5, s * uu + c * vv - 87.25];
            let expect = [m[0] * mm * 1e-3, -m[1] * mm * 1e-3];
            let got = cam.pixel_to_world(&pose, [u, v]).expect("ideal camera");
            assert!(
                (got[0] - expect[0]).abs() < 1e-12 && (got[1] - expect[1]).abs() < 1e-12,
                "{origin:?} {u},{v}: {got:?} vs {expect:?}"
            );
        }
    }
}

#[test]
fn bad_lines_are_named() {
    let p = Path::new("database.txt");
    let cases: [(&str, usize); 4] = [
        ("a.png\n1 0 0 0 1 0 0 0 1\nb.png\n", 4),
        ("a.png\n1 0 0 0 1 0 0 0\n", 2),
        ("a.png\n1 0 0 0 1 0 0 0 1 1\n", 2),
        ("a.png\n1 0 0 0 1 0 0 zero 1\n", 2),
    ];
    for (text, line) in cases {
        let e = parse_database(p, text).unwrap_err();
        assert_eq!(e.line(), Some(line), "{text:?}: {e}");
        assert!(
            e.to_string().starts_with(&format!("database.txt:{line}:")),
            "{e}"
        );
    }
    let e = parse_database(p, "a.png\n1 0 0 0 1 0 0 NaN 1\n").unwrap_err();
    assert!(matches!(e, DataError::NonFinite { line: 2, .. }), "{e}");
}

#[test]
fn mirrored_transforms_are_refused() {
    let p = Path::new("database.txt");
    // x flipped: determinant -1.
    let e = parse_database(p, "a.png\n1 0 0 0 1 0 0 0 1\nb.png\n-1 0 5 0 1 0 0 0 1\n").unwrap_err();
    assert_eq!(e.line(), Some(4), "{e}");
    assert!(e.to_string().contains("mirrors"), "{e}");
    // The same rotation scaled by -1 is the same map, not a mirror.
    let (ok, _) = parse_database(
        p,
        "a.png\n0 1 3 -1 0 4 0 0 1\nb.png\n0 -1 -3 1 0 -4 0 0 -1\n",
    )
    .unwrap();
    assert_eq!(ok.len(), 2);
    // An unreliable mirrored entry is skipped, not refused.
    let (_, skipped) = parse_database(
        p,
        "a.png\n1 0 0 0 1 0 0 0 1\n* b.png\n* -1 0 0 0 1 0 0 0 1\n",
    )
    .unwrap();
    assert_eq!(skipped, 1);
}

#[test]
fn imports_into_a_dataset_folder() {
    let dir = temp_dir::TempDir::new("microgps");
    let src = dir.path().join("src");
    std::fs::create_dir_all(src.join("images")).unwrap();
    for (name, v) in [("a.png", 10u8), ("b.png", 20)] {
        // Colour source images become grey.
        image::RgbImage::from_pixel(5, 3, image::Rgb([v, v, v]))
            .save(src.join("images").join(name))
            .unwrap();
    }
    std::fs::write(src.join("database.txt"), DB).unwrap();
    let out = dir.path().join("out");
    let opts = MicroGpsOptions {
        mm_per_px: 0.5,
        origin: PixelOrigin::TopLeftPixel,
        rate_hz: 2.0,
    };
    let summary = import_microgps(&src.join("database.txt"), &out, &opts).unwrap();
    assert_eq!((summary.frames, summary.skipped), (2, 1));
    let ds = Dataset::open_map(&out).unwrap();
    assert_eq!(ds.meta().camera.width, 5);
    assert!((ds.meta().camera.metres_per_pixel - 0.0005).abs() < 1e-15);
    assert_eq!(ds.frames()[1].timestamp, 0.5);
    let p = ds.frames()[0].pose.unwrap();
    assert!((p.x - 0.051).abs() < 1e-12 && (p.y + 0.1005).abs() < 1e-12);
    assert_eq!(
        ds.load_image(1).unwrap(),
        GrayImage::from_pixel(5, 3, image::Luma([20]))
    );
    // An image of another size is refused, naming it.
    image::RgbImage::new(6, 3)
        .save(src.join("images/b.png"))
        .unwrap();
    let e =
        import_microgps(&src.join("database.txt"), &dir.path().join("out2"), &opts).unwrap_err();
    assert!(
        matches!(&e, DataError::ImageSize { path, .. } if path.ends_with("b.png")),
        "{e}"
    );
}
