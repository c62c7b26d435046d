//! Dataset folders: round trips, and an error naming the file and line for every bad input.

mod temp_dir;

use std::fs;
use std::path::Path;

use floor_io::{
    Camera, DataError, Dataset, DatasetMeta, DatasetSource, DatasetWriter, FolderSource,
    FrameSource, GrayImage, Pose2,
};

const CAM: Camera = Camera::ideal(8, 6, 0.001);

fn img(seed: u8) -> GrayImage {
    GrayImage::from_fn(CAM.width, CAM.height, |x, y| {
        image::Luma([seed.wrapping_add((x * 7 + y * 13) as u8)])
    })
}

/// Writes a valid 3-frame map set and returns its folder.
fn write_map(dir: &Path) -> Dataset {
    let meta = DatasetMeta {
        mount: Pose2::new(0.01, -0.02, 0.3),
        ..DatasetMeta::new(CAM)
    };
    let mut w = DatasetWriter::create(dir, meta).unwrap();
    for i in 0..3 {
        let t = 0.1 * f64::from(i);
        w.add_frame(t, &img(i as u8), Some(Pose2::new(0.5 + t, -0.25, 1.0 - t)))
            .unwrap();
    }
    w.finish().unwrap()
}

#[test]
fn map_set_round_trips() {
    let dir = temp_dir::TempDir::new("roundtrip");
    let written = write_map(dir.path());
    let ds = Dataset::open_map(dir.path()).unwrap();
    assert_eq!(ds.len(), 3);
    assert_eq!(ds.meta(), written.meta());
    assert_eq!(ds.meta().mount, Pose2::new(0.01, -0.02, 0.3));
    for i in 0..3 {
        let f = &ds.frames()[i];
        let t = 0.1 * i as f64;
        assert_eq!(f.timestamp, t);
        assert_eq!(f.image, format!("images/{i:06}.png"));
        let p = f.pose.unwrap();
        assert_eq!((p.x, p.y), (0.5 + t, -0.25));
        assert!((p.yaw - (1.0 - t)).abs() < 1e-12);
        assert_eq!(ds.load_image(i).unwrap(), img(i as u8));
        let cam = ds.camera_pose(i).unwrap();
        let expect = p.compose(&ds.meta().mount);
        assert!((cam.x - expect.x).abs() < 1e-12 && (cam.yaw - expect.yaw).abs() < 1e-12);
    }
    ds.verify_images().unwrap();
    // No temporary files are left behind.
    let leftovers: Vec<_> = fs::read_dir(dir.path())
        .unwrap()
        .chain(fs::read_dir(dir.path().join("images")).unwrap())
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
    // DatasetSource streams the same frames with camera poses.
    let mut src = DatasetSource::new(ds.clone());
    assert_eq!(src.remaining(), Some(3));
    let f = src.next_frame().unwrap().unwrap();
    assert_eq!(f.image, img(0));
    assert_eq!(f.camera_pose, ds.camera_pose(0));
    assert_eq!(src.by_ref_count(), 2);
}

trait CountExt {
    fn by_ref_count(&mut self) -> usize;
}

impl<S: FrameSource> CountExt for S {
    fn by_ref_count(&mut self) -> usize {
        let mut n = 0;
        while let Some(f) = self.next_frame() {
            f.unwrap();
            n += 1;
        }
        n
    }
}

#[test]
fn query_set_without_groundtruth() {
    let dir = temp_dir::TempDir::new("query");
    let mut w = DatasetWriter::create(dir.path(), DatasetMeta::new(CAM)).unwrap();
    w.add_frame(1.0, &img(1), None).unwrap();
    w.add_frame(2.0, &img(2), None).unwrap();
    let ds = w.finish().unwrap();
    assert!(!ds.has_groundtruth());
    assert!(ds.frames().iter().all(|f| f.pose.is_none()));
    assert!(!dir.path().join("groundtruth.tum").exists());
    let text = fs::read_to_string(dir.path().join("dataset.toml")).unwrap();
    assert!(text.contains("format = \"floor-dataset/1\""), "{text}");
    assert!(!text.contains("mount"), "{text}");
    // A map set needs the ground truth.
    let e = Dataset::open_map(dir.path()).unwrap_err();
    assert!(
        matches!(&e, DataError::Io { path, .. } if path.ends_with("groundtruth.tum")),
        "{e}"
    );
}

/// Writes a map set, applies `edit` to one file, and returns the error of opening it.
fn broken(name: &str, file: &str, edit: impl FnOnce(&str) -> String) -> DataError {
    let dir = temp_dir::TempDir::new(name);
    write_map(dir.path());
    let p = dir.path().join(file);
    let text = fs::read_to_string(&p).unwrap();
    fs::write(&p, edit(&text)).unwrap();
    Dataset::open_map(dir.path()).unwrap_err()
}

fn assert_at(e: &DataError, file: &str, line: usize) {
    assert!(e.path().is_some_and(|p| p.ends_with(file)), "{e}");
    assert_eq!(e.line(), Some(line), "{e}");
    let shown = e.to_string();
    assert!(shown.contains(&format!("{file}:{line}:")), "{shown}");
}

#[test]
fn bad_dataset_toml() {
    let e = broken("fmt", "dataset.toml", |t| {
        t.replace("floor-dataset/1", "floor-dataset/9")
    });
    assert!(
        matches!(&e, DataError::UnknownFormat { found, .. } if found == "floor-dataset/9"),
        "{e}"
    );
    assert_at(&e, "dataset.toml", 1);
    let e = broken("width", "dataset.toml", |t| {
        t.replace("width = 8", "width = \"eight\"")
    });
    assert!(matches!(e, DataError::Parse { .. }), "{e}");
    assert!(e.line().is_some_and(|l| l > 1), "{e}");
    let e = broken("mpp", "dataset.toml", |t| {
        t.replace("meters_per_pixel = 0.001", "meters_per_pixel = -1.0")
    });
    assert!(matches!(e, DataError::Parse { .. }), "{e}");
    let e = broken("nomm", "dataset.toml", |t| {
        t.replace("meters_per_pixel = 0.001", "")
    });
    assert!(matches!(e, DataError::Parse { .. }), "{e}");
    let dir = temp_dir::TempDir::new("nometa");
    let e = Dataset::open(dir.path()).unwrap_err();
    assert!(
        matches!(&e, DataError::Io { path, .. } if path.ends_with("dataset.toml")),
        "{e}"
    );
}

#[test]
fn bad_images_csv() {
    let e = broken("hdr", "images.csv", |t| {
        t.replace("timestamp,image", "time,file")
    });
    assert_at(&e, "images.csv", 1);
    let e = broken("fields", "images.csv", |t| {
        t.replace("0.1,images/000001.png", "0.1,images/000001.png,extra")
    });
    assert_at(&e, "images.csv", 3);
    let e = broken("ts", "images.csv", |t| t.replace("0.1,", "zero point one,"));
    assert_at(&e, "images.csv", 3);
    let e = broken("nan", "images.csv", |t| t.replace("0.1,", "NaN,"));
    assert!(
        matches!(
            e,
            DataError::NonFinite {
                field: "timestamp",
                ..
            }
        ),
        "{e}"
    );
    assert_at(&e, "images.csv", 3);
    let e = broken("abs", "images.csv", |t| {
        t.replace("images/000001.png", "/etc/passwd")
    });
    assert_at(&e, "images.csv", 3);
    let e = broken("dup", "images.csv", |t| t.replace("0.2,", "0.1000001,"));
    assert!(
        matches!(e, DataError::DuplicateTimestamp { first_line: 3, .. }),
        "{e}"
    );
    assert_at(&e, "images.csv", 4);
    let e = broken("missing", "images.csv", |t| {
        t.replace("000002.png", "000009.png")
    });
    assert!(matches!(e, DataError::MissingImage { .. }), "{e}");
    assert_at(&e, "images.csv", 4);
}

#[test]
fn bad_groundtruth() {
    let e = broken("tumfields", "groundtruth.tum", |t| {
        let mut l: Vec<&str> = t.lines().collect();
        l[1] = "0.1 1 2 3";
        l.join("\n")
    });
    assert_at(&e, "groundtruth.tum", 2);
    let e = broken("tuminf", "groundtruth.tum", |t| {
        format!("# comment\n{}", t.replacen("0.5", "inf", 1))
    });
    assert!(matches!(e, DataError::NonFinite { field: "tx", .. }), "{e}");
    assert_at(&e, "groundtruth.tum", 2);
    let e = broken("tumdup", "groundtruth.tum", |t| {
        format!("{t}0.2 0 0 0 0 0 0 1\n")
    });
    assert!(
        matches!(
            e,
            DataError::DuplicateTimestamp {
                line: 4,
                first_line: 3,
                ..
            }
        ),
        "{e}"
    );
    // An image without a pose in a map set.
    let e = broken("nopose", "groundtruth.tum", |t| {
        t.lines().take(2).collect::<Vec<_>>().join("\n")
    });
    assert!(matches!(e, DataError::MissingPose { .. }), "{e}");
    assert_at(&e, "images.csv", 4);
    // A query set tolerates it.
    let dir = temp_dir::TempDir::new("partial");
    write_map(dir.path());
    let p = dir.path().join("groundtruth.tum");
    let t = fs::read_to_string(&p).unwrap();
    fs::write(&p, t.lines().take(2).collect::<Vec<_>>().join("\n")).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    assert!(ds.frames()[1].pose.is_some() && ds.frames()[2].pose.is_none());
}

#[test]
fn bad_image_files() {
    let dir = temp_dir::TempDir::new("images");
    let ds = write_map(dir.path());
    // Corrupt: a truncated PNG.
    let p1 = dir.path().join("images/000001.png");
    let bytes = fs::read(&p1).unwrap();
    fs::write(&p1, &bytes[..bytes.len() / 2]).unwrap();
    let e = ds.load_image(1).unwrap_err();
    assert!(
        matches!(&e, DataError::Image { path, .. } if path.ends_with("000001.png")),
        "{e}"
    );
    // Not an image at all.
    fs::write(&p1, b"hello").unwrap();
    let e = ds.load_image(1).unwrap_err();
    assert!(e.path().is_some_and(|p| p.ends_with("000001.png")), "{e}");
    // Wrong size.
    let p2 = dir.path().join("images/000002.png");
    GrayImage::new(9, 6).save(&p2).unwrap();
    let e = ds.load_image(2).unwrap_err();
    assert!(
        matches!(
            e,
            DataError::ImageSize {
                expected: (8, 6),
                found: (9, 6),
                ..
            }
        ),
        "{e}"
    );
    assert!(ds.verify_images().is_err());
    assert!(ds.load_image(99).is_err());
}

#[test]
fn any_depth_and_colour_becomes_grey8() {
    let dir = temp_dir::TempDir::new("depth");
    let p16 = dir.path().join("g16.png");
    image::ImageBuffer::<image::Luma<u16>, _>::from_fn(4, 2, |x, _| {
        image::Luma([if x == 0 { 65535 } else { 0x8080 }])
    })
    .save(&p16)
    .unwrap();
    let g = floor_io::image::load_grey(&p16).unwrap();
    assert_eq!(g.get_pixel(0, 0).0, [255]);
    assert_eq!(g.get_pixel(1, 0).0, [128]);
    let prgb = dir.path().join("rgb.png");
    image::RgbImage::from_fn(4, 2, |x, _| {
        if x == 0 {
            image::Rgb([255, 255, 255])
        } else {
            image::Rgb([0, 255, 0])
        }
    })
    .save(&prgb)
    .unwrap();
    let g = floor_io::image::load_grey(&prgb).unwrap();
    assert_eq!(g.get_pixel(0, 0).0, [255]);
    // Rec. 709 luma of pure green is 0.7152.
    assert!(
        (i32::from(g.get_pixel(1, 0).0[0]) - 182).abs() <= 1,
        "{:?}",
        g.get_pixel(1, 0)
    );
    let prgb16 = dir.path().join("rgb16.png");
    image::ImageBuffer::<image::Rgb<u16>, _>::from_pixel(3, 3, image::Rgb([65535, 65535, 65535]))
        .save(&prgb16)
        .unwrap();
    assert_eq!(
        floor_io::image::load_grey(&prgb16)
            .unwrap()
            .get_pixel(2, 2)
            .0,
        [255]
    );
}

#[test]
fn folder_source_streams_in_name_order() {
    let dir = temp_dir::TempDir::new("folder");
    for name in ["b.png", "a.png", "c.PNG"] {
        img(name.as_bytes()[0])
            .save_with_format(dir.path().join(name), image::ImageFormat::Png)
            .unwrap();
    }
    fs::write(dir.path().join("notes.txt"), "not an image").unwrap();
    let mut src = FolderSource::open(dir.path(), 10.0).unwrap();
    assert_eq!(src.remaining(), Some(3));
    let names: Vec<String> = src
        .files()
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["a.png", "b.png", "c.PNG"]);
    let f0 = src.next_frame().unwrap().unwrap();
    assert_eq!(f0.image, img(b'a'));
    let f1 = src.next_frame().unwrap().unwrap();
    assert_eq!(f1.timestamp, 0.1);
    assert!(f1.camera_pose.is_none());
    assert!(FolderSource::open(dir.path(), 0.0).is_err());
    assert!(FolderSource::open(dir.path().join("nope"), 1.0).is_err());
}

#[test]
fn writer_refuses_duplicate_timestamps_and_bad_sizes() {
    let dir = temp_dir::TempDir::new("writer");
    let mut w = DatasetWriter::create(dir.path(), DatasetMeta::new(CAM)).unwrap();
    assert!(matches!(
        w.add_frame(0.0, &GrayImage::new(3, 3), None),
        Err(DataError::ImageSize { .. })
    ));
    w.add_frame(0.0, &img(0), None).unwrap();
    w.add_frame(0.0000005, &img(1), None).unwrap();
    assert!(matches!(
        w.finish(),
        Err(DataError::DuplicateTimestamp {
            line: 3,
            first_line: 2,
            ..
        })
    ));
    assert!(!dir.path().join("dataset.toml").exists());
}

#[test]
fn a_real_camera_round_trips_and_bad_optics_are_refused() {
    let path = Path::new("dataset.toml");
    let text = "format = \"floor-dataset/1\"\n[camera]\nwidth = 404\nheight = 304\nmeters_per_pixel = 0.00027\n\
                [camera.lens]\nfx = 485.0\nfy = 484.0\ncx = 200.0\ncy = 150.0\nk1 = -0.04\np2 = 1e-4\n\
                [camera.mount]\nyaw = 0.5\nheight = 0.13095\npitch = 0.02\n";
    let meta = floor_io::dataset::parse_meta(path, text).unwrap();
    let (lens, mount) = meta.camera.optics.unwrap();
    assert_eq!(
        (lens.fx, lens.k1, lens.p2, lens.k2),
        (485.0, -0.04, 1e-4, 0.0)
    );
    assert_eq!(
        (mount.height, mount.roll, mount.pitch),
        (0.13095, 0.0, 0.02)
    );
    assert_eq!(meta.mount.yaw, 0.5);
    let again =
        floor_io::dataset::parse_meta(path, &floor_io::dataset::meta_to_string(&meta)).unwrap();
    assert_eq!(again, meta);
    assert!(meta.camera.pixel_to_floor([10.0, 20.0]).is_some());
    // Without a height, the scale gives it.
    let no_height = text.replace("height = 0.13095\n", "");
    let meta = floor_io::dataset::parse_meta(path, &no_height).unwrap();
    assert!((meta.camera.optics.unwrap().1.height - 485.0 * 0.00027).abs() < 1e-12);
    // A scale that disagrees with the lens, a tilt without a lens, a non-finite focal length.
    let cases = [
        (text.replace("0.00027", "0.0003"), "meters_per_pixel = mount height / fx"),
        (text.replace("[camera.lens]\nfx = 485.0\nfy = 484.0\ncx = 200.0\ncy = 150.0\nk1 = -0.04\np2 = 1e-4\n", ""), "[camera.lens]"),
        (text.replace("fx = 485.0", "fx = nan"), "fx"),
        (text.replace("pitch = 0.02", "pitch = 1.2"), "mount"),
    ];
    for (bad, says) in cases {
        let err = floor_io::dataset::parse_meta(path, &bad)
            .unwrap_err()
            .to_string();
        assert!(err.contains(says), "{err}");
    }
}
