//! The Micro-GPS / HD Ground `database.txt` importer on arbitrary text and camera settings:
//! parsing never panics, entries have finite transforms and non-empty paths, and the pose of
//! an entry, when there is one, is finite with a positive scale. (The importer's file and
//! image handling is not fuzzed; this is all of its parsing and geometry.)
#![no_main]

use std::path::Path;

use arbitrary::Arbitrary;
use floor_io::import::microgps::{PixelOrigin, parse_database};
use libfuzzer_sys::fuzz_target;

#[derive(Arbitrary, Debug)]
struct Input<'a> {
    width: u32,
    height: u32,
    origin: u8,
    mm_per_px: f64,
    text: &'a str,
}

fuzz_target!(|input: Input<'_>| {
    let Ok((entries, skipped)) = parse_database(Path::new("database.txt"), input.text) else {
        return;
    };
    assert!(entries.len() + skipped <= input.text.lines().count());
    let origin = [
        PixelOrigin::TopLeftPixel,
        PixelOrigin::TopLeftCorner,
        PixelOrigin::OneBased,
        PixelOrigin::Centre,
    ][usize::from(input.origin % 4)];
    for entry in entries.iter().take(64) {
        assert!(!entry.image.is_empty());
        assert!(entry.transform.iter().all(|v| v.is_finite()));
        if let Some((pose, scale)) = entry.pose(input.width, input.height, origin, input.mm_per_px)
        {
            assert!(pose.is_finite() && scale > 0.0, "{pose:?} {scale}");
        }
    }
});
