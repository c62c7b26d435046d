//! `list_images` and `FolderSource`: folders, glob patterns, and what they refuse.

use std::fs;
use std::path::{Path, PathBuf};

use floor_io::{DataError, FolderSource, FrameSource, GrayImage, list_images};

/// A folder under the system's temporary directory, removed at the end of the test.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("floor-io-source-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn png(path: &Path, value: u8) {
    GrayImage::from_pixel(8, 6, image::Luma([value]))
        .save(path)
        .unwrap();
}

fn names(files: &[PathBuf]) -> Vec<String> {
    files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn a_folder_lists_its_images_in_name_order() {
    let dir = Scratch::new("folder");
    png(&dir.0.join("b.png"), 2);
    png(&dir.0.join("a.PNG"), 1);
    fs::write(dir.0.join("notes.txt"), "not an image").unwrap();
    fs::create_dir(dir.0.join("sub.png")).unwrap();
    assert_eq!(names(&list_images(&dir.0).unwrap()), ["a.PNG", "b.png"]);
}

#[test]
fn a_pattern_selects_files_across_folders() {
    let dir = Scratch::new("glob");
    fs::create_dir_all(dir.0.join("cam0")).unwrap();
    fs::create_dir_all(dir.0.join("cam1")).unwrap();
    for (i, sub) in ["cam0", "cam1"].iter().enumerate() {
        png(&dir.0.join(sub).join("frame_001.png"), i as u8);
        png(&dir.0.join(sub).join("frame_002.png"), i as u8);
        png(&dir.0.join(sub).join("calib_001.png"), i as u8);
    }
    let pattern = dir.0.join("cam0").join("frame_*.png");
    assert_eq!(
        names(&list_images(&pattern).unwrap()),
        ["frame_001.png", "frame_002.png"]
    );
    let nested = dir.0.join("**").join("frame_00[2-9].png");
    let found = list_images(&nested).unwrap();
    assert_eq!(found.len(), 2);
    assert!(found[0].starts_with(dir.0.join("cam0")) && found[1].starts_with(dir.0.join("cam1")));

    // The stream plays them in that order, timestamps at the rate.
    let mut source = FolderSource::open(&pattern, 50.0).unwrap();
    let first = source.next_frame().unwrap().unwrap();
    let second = source.next_frame().unwrap().unwrap();
    assert!(source.next_frame().is_none());
    assert_eq!((first.timestamp, second.timestamp), (0.0, 0.02));
    assert!(second.name.ends_with("frame_002.png"));
}

#[test]
fn nothing_to_play_is_refused_with_the_spec_named() {
    let dir = Scratch::new("refused");
    let message = |r: Result<Vec<PathBuf>, DataError>| r.unwrap_err().to_string();

    let empty = message(list_images(&dir.0));
    assert!(empty.contains("no image files"), "{empty}");

    let pattern = dir.0.join("*.png");
    let none = message(list_images(&pattern));
    assert!(
        none.contains("no file matches") && none.contains("*.png"),
        "{none}"
    );

    let missing = dir.0.join("missing.png");
    let plain = message(list_images(&missing));
    assert!(plain.contains("neither a folder nor a pattern"), "{plain}");

    let bad = dir.0.join("frame_[.png");
    let syntax = message(list_images(&bad));
    assert!(syntax.contains("bad pattern"), "{syntax}");

    png(&dir.0.join("a.png"), 0);
    for rate in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = FolderSource::open(&dir.0, rate).unwrap_err().to_string();
        assert!(e.contains("frame rate"), "{e}");
    }
}

#[test]
fn a_known_size_blames_the_wrong_frame_even_when_it_comes_first() {
    let dir = Scratch::new("sized");
    GrayImage::from_pixel(1, 1, image::Luma([9]))
        .save(dir.0.join("0.png"))
        .unwrap();
    png(&dir.0.join("1.png"), 1);
    png(&dir.0.join("2.png"), 2);
    // Without the size the 1x1 frame sets it and the good frames are refused.
    let mut guess = FolderSource::open(&dir.0, 10.0).unwrap();
    assert!(guess.next_frame().unwrap().is_ok());
    assert!(guess.next_frame().unwrap().is_err());
    // With the camera's size only the 1x1 frame is.
    let mut sized = FolderSource::open(&dir.0, 10.0).unwrap().with_size(8, 6);
    let first = sized.next_frame().unwrap().unwrap_err().to_string();
    assert!(first.contains("0.png"), "{first}");
    assert_eq!(
        sized.next_frame().unwrap().unwrap().image.dimensions(),
        (8, 6)
    );
    assert_eq!(
        sized.next_frame().unwrap().unwrap().image.dimensions(),
        (8, 6)
    );
}
