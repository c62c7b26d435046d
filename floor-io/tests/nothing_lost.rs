//! Writing over an existing dataset (a failure part-way leaves the old one whole, success
//! replaces it whole), mixed folders refused, and images too large refused before decoding.

mod temp_dir;

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use floor_io::import::{MicroGpsOptions, PixelOrigin, import_microgps};
use floor_io::{Camera, DataError, Dataset, DatasetMeta, DatasetWriter, GrayImage, Pose2};
use temp_dir::TempDir;

const CAM: Camera = Camera::ideal(8, 6, 0.001);

/// Every file under `dir` with its bytes, by relative path.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in fs::read_dir(dir).unwrap() {
            let e = e.unwrap();
            if e.file_type().unwrap().is_dir() {
                walk(root, &e.path(), out);
            } else {
                let rel = e.path().strip_prefix(root).unwrap().display().to_string();
                out.insert(rel, fs::read(e.path()).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn hidden(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

fn write_set(dir: &Path, n: usize, shade: u8) -> Dataset {
    let mut w = DatasetWriter::create(dir, DatasetMeta::new(CAM)).unwrap();
    for i in 0..n {
        let img = GrayImage::from_pixel(8, 6, image::Luma([shade.wrapping_add(i as u8)]));
        w.add_frame(i as f64, &img, Some(Pose2::new(i as f64, 0.0, 0.0)))
            .unwrap();
    }
    w.finish().unwrap()
}

#[test]
fn a_write_stopped_part_way_leaves_the_old_dataset_whole() {
    let tmp = TempDir::new("stopped");
    let set = tmp.path().join("map");
    write_set(&set, 5, 10);
    let before = snapshot(&set);

    // Images replaced one by one used to land in the old folder: now they never do.
    let mut w = DatasetWriter::create(&set, DatasetMeta::new(CAM)).unwrap();
    for i in 0..3 {
        let img = GrayImage::from_pixel(8, 6, image::Luma([200]));
        w.add_frame(i as f64, &img, None).unwrap();
        assert_eq!(
            snapshot(&set),
            before,
            "the old folder is untouched while writing"
        );
    }
    drop(w);
    assert_eq!(snapshot(&set), before);
    assert_eq!(hidden(tmp.path()), Vec::<String>::new());

    // A write that fails at the end (duplicate timestamps) changes nothing either.
    let mut w = DatasetWriter::create(&set, DatasetMeta::new(CAM)).unwrap();
    let img = GrayImage::from_pixel(8, 6, image::Luma([1]));
    w.add_frame(0.0, &img, None).unwrap();
    w.add_frame(0.0, &img, None).unwrap();
    assert!(matches!(
        w.finish(),
        Err(DataError::DuplicateTimestamp { .. })
    ));
    assert_eq!(snapshot(&set), before);
    assert_eq!(hidden(tmp.path()), Vec::<String>::new());
}

#[test]
fn a_finished_write_replaces_the_old_dataset_whole() {
    let tmp = TempDir::new("replace");
    let set = tmp.path().join("map");
    write_set(&set, 5, 10);
    fs::write(set.join("odometry.tum"), "# old odometry\n").unwrap();
    let ds = write_set(&set, 2, 100);
    assert_eq!(ds.len(), 2);
    let after = snapshot(&set);
    let names: Vec<&str> = after.keys().map(String::as_str).collect();
    assert_eq!(
        names,
        [
            "dataset.toml",
            "groundtruth.tum",
            "images.csv",
            "images/000000.png",
            "images/000001.png"
        ],
        "nothing of the old write is left"
    );
    assert_eq!(ds.load_image(1).unwrap().get_pixel(0, 0).0, [101]);
    ds.verify_folder().unwrap();
    assert_eq!(hidden(tmp.path()), Vec::<String>::new());
}

#[test]
fn a_folder_with_other_files_is_not_replaced() {
    let tmp = TempDir::new("foreign");
    let out = tmp.path().join("home");
    fs::create_dir_all(&out).unwrap();
    fs::write(out.join("notes.txt"), "mine").unwrap();
    let err = DatasetWriter::create(&out, DatasetMeta::new(CAM)).unwrap_err();
    assert!(
        matches!(&err, DataError::NotADatasetFolder { entry, .. } if entry == "notes.txt"),
        "{err}"
    );
    assert!(err.to_string().contains("home"), "{err}");
    assert_eq!(fs::read(out.join("notes.txt")).unwrap(), b"mine");
    assert_eq!(hidden(tmp.path()), Vec::<String>::new());
}

#[test]
fn an_import_failing_part_way_leaves_the_old_dataset_whole() {
    let tmp = TempDir::new("import");
    let src = tmp.path().join("src");
    fs::create_dir_all(src.join("images")).unwrap();
    for name in ["a", "b"] {
        GrayImage::from_pixel(8, 6, image::Luma([50]))
            .save(src.join(format!("images/{name}.png")))
            .unwrap();
    }
    // The third image is not a PNG: the import fails after writing two.
    fs::write(src.join("images/c.png"), "not an image").unwrap();
    let db = src.join("database.txt");
    fs::write(
        &db,
        "images/a.png\n1 0 0 0 1 0 0 0 1\nimages/b.png\n1 0 10 0 1 0 0 0 1\n\
         images/c.png\n1 0 20 0 1 0 0 0 1\n",
    )
    .unwrap();
    let out = tmp.path().join("imported");
    write_set(&out, 4, 10);
    let before = snapshot(&out);
    let opts = MicroGpsOptions {
        mm_per_px: 1.0,
        origin: PixelOrigin::TopLeftPixel,
        rate_hz: 1.0,
    };
    let err = import_microgps(&db, &out, &opts).unwrap_err();
    assert!(
        err.to_string().contains("c.png"),
        "names the bad image: {err}"
    );
    assert_eq!(snapshot(&out), before);
    assert_eq!(hidden(tmp.path()), Vec::<String>::new());

    // With the image fixed the import replaces the old dataset whole.
    GrayImage::from_pixel(8, 6, image::Luma([50]))
        .save(src.join("images/c.png"))
        .unwrap();
    let summary = import_microgps(&db, &out, &opts).unwrap();
    assert_eq!(summary.frames, 3);
    let ds = Dataset::open(&out).unwrap();
    assert_eq!(ds.len(), 3);
    assert!(!out.join("images/000003.png").exists());
    ds.verify_folder().unwrap();
}

#[test]
fn a_folder_mixed_by_an_older_writer_is_refused() {
    let tmp = TempDir::new("mixed");
    let set = tmp.path().join("map");
    write_set(&set, 3, 10);
    // A hand-made index over a subset of the images, written after them, is fine.
    fs::copy(set.join("images/000000.png"), set.join("images/000003.png")).unwrap();
    Dataset::open(&set).unwrap().verify_folder().unwrap();

    // What an interrupted older version left: images rewritten after the old index, and
    // more of them than it lists.
    let later = std::time::SystemTime::now() + std::time::Duration::from_secs(5);
    fs::File::options()
        .write(true)
        .open(set.join("images/000000.png"))
        .unwrap()
        .set_modified(later)
        .unwrap();
    let ds = Dataset::open(&set).unwrap();
    let err = ds.verify_folder().unwrap_err();
    assert!(
        matches!(&err, DataError::UnlistedImages { listed: 3, found: 4, example, .. } if example == "images/000003.png"),
        "{err}"
    );
    assert!(err.to_string().contains("write the dataset again"), "{err}");

    // An image of another size (a write with another camera) is caught from its header.
    fs::remove_file(set.join("images/000003.png")).unwrap();
    GrayImage::new(9, 6)
        .save(set.join("images/000001.png"))
        .unwrap();
    let err = Dataset::open(&set).unwrap().verify_folder().unwrap_err();
    assert!(
        matches!(err, DataError::ImageSize { found: (9, 6), .. }),
        "{err}"
    );
}

/// CRC-32 (ISO-HDLC), as PNG chunks carry it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// A PNG of 8-bit grey whose header says `width x height` and whose data is one empty
/// deflate stream: a few dozen bytes that would decode to `width * height` bytes.
fn png_claiming(width: u32, height: u32) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        out.extend_from_slice(&body);
        out.extend_from_slice(&crc32(&body).to_be_bytes());
    }
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]); // 8-bit grey, deflate, no filter, no interlace
    chunk(&mut png, b"IHDR", &ihdr);
    chunk(
        &mut png,
        b"IDAT",
        &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
    );
    chunk(&mut png, b"IEND", &[]);
    png
}

#[test]
fn the_crc_matches_the_standard_check_value() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
}

#[test]
fn an_image_claiming_a_huge_size_is_refused_before_decoding() {
    let tmp = TempDir::new("huge");
    let path = tmp.path().join("bomb.png");
    fs::write(&path, png_claiming(40_000, 30_000)).unwrap();
    assert_eq!(
        floor_io::image::image_size(&path).unwrap(),
        (40_000, 30_000)
    );

    let err = floor_io::image::load_grey(&path).unwrap_err();
    assert!(
        matches!(
            &err,
            DataError::ImageTooLarge {
                found: (40_000, 30_000),
                limit: (16384, 16384),
                ..
            }
        ),
        "{err}"
    );
    assert!(
        err.to_string().contains("bomb.png"),
        "names the file: {err}"
    );

    // A dataset frame is held to its camera's size, from the header.
    let set = tmp.path().join("set");
    write_set(&set, 2, 10);
    fs::write(set.join("images/000001.png"), png_claiming(800, 600)).unwrap();
    let ds = Dataset::open(&set).unwrap();
    let err = ds.load_image(1).unwrap_err();
    assert!(
        matches!(
            &err,
            DataError::ImageSize {
                found: (800, 600),
                expected: (8, 6),
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("000001.png"), "{err}");
    // One within the limit still loads.
    assert_eq!(ds.load_image(0).unwrap().dimensions(), (8, 6));
}
