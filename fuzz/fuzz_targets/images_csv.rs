//! `images.csv` on arbitrary text: parsing never panics, and rows that parse are written back
//! by `write_images_csv_lines` to a file that parses to the same timestamps and paths.
#![no_main]

use std::path::Path;

use floor_io::dataset::{parse_images_csv, write_images_csv_lines};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    let path = Path::new("images.csv");
    let Ok(rows) = parse_images_csv(path, text) else {
        return;
    };
    for row in &rows {
        assert!(row.timestamp.is_finite());
        assert!(!row.image.is_empty());
    }
    let mut out = Vec::new();
    write_images_csv_lines(
        &mut out,
        rows.iter().map(|r| (r.timestamp, r.image.as_str())),
    )
    .expect("writing to a Vec");
    let written = String::from_utf8(out).expect("the writer writes UTF-8");
    let again = parse_images_csv(path, &written)
        .unwrap_or_else(|e| panic!("written images.csv does not parse: {e}\n{written}"));
    assert_eq!(again.len(), rows.len());
    for (a, r) in again.iter().zip(&rows) {
        assert_eq!(a.timestamp.to_bits(), r.timestamp.to_bits(), "{written}");
        assert_eq!(a.image, r.image, "{written}");
    }
});
