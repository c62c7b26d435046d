//! `dataset.toml` on arbitrary text: parsing never panics, and a file that parses is written
//! back by `meta_to_string` to one that parses to the same camera and mount.
#![no_main]

use std::path::Path;

use floor_io::dataset::{meta_to_string, parse_meta};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    let path = Path::new("dataset.toml");
    let Ok(meta) = parse_meta(path, text) else {
        return;
    };
    let written = meta_to_string(&meta);
    let again = parse_meta(path, &written)
        .unwrap_or_else(|e| panic!("written meta does not parse: {e}\n{written}"));
    assert_eq!(again, meta, "round trip changed the meta\n{written}");
});
