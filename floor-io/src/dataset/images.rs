//! `images.csv`: the image list, one `timestamp,image` row per frame.

use std::io::Write;
use std::path::{Component, Path};

use super::check_unique;
use crate::DataError;

/// One row of `images.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageRow {
    /// Seconds.
    pub timestamp: f64,
    /// Path relative to the dataset folder, as written.
    pub image: String,
    /// 1-based line in `images.csv`.
    pub line: usize,
}

pub(crate) fn is_relative_inside(p: &str) -> bool {
    let path = Path::new(p);
    !p.is_empty()
        && path
            .components()
            .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

/// Parses `images.csv` (header `timestamp,image`). `path` is only used in errors.
///
/// # Errors
/// [`DataError::Parse`] for a wrong header, a row without two fields, a bad timestamp or an image
/// path that is absolute or leaves the folder; [`DataError::NonFinite`];
/// [`DataError::DuplicateTimestamp`].
pub fn parse_images_csv(path: &Path, text: &str) -> Result<Vec<ImageRow>, DataError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let mut rows = Vec::new();
    let mut header_seen = false;
    for rec in reader.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(1, |p| p.line() as usize);
            DataError::parse(path, line, "a CSV row", &e.to_string())
        })?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        let joined = rec.iter().collect::<Vec<_>>().join(",");
        if !header_seen {
            if rec.len() != 2 || &rec[0] != "timestamp" || &rec[1] != "image" {
                return Err(DataError::parse(
                    path,
                    line,
                    "the header `timestamp,image`",
                    &joined,
                ));
            }
            header_seen = true;
            continue;
        }
        if rec.len() == 1 && rec[0].is_empty() {
            continue;
        }
        if rec.len() != 2 {
            return Err(DataError::parse(
                path,
                line,
                "2 fields `timestamp,image`",
                &joined,
            ));
        }
        let timestamp: f64 = rec[0]
            .parse()
            .map_err(|_| DataError::parse(path, line, "a timestamp in seconds", &rec[0]))?;
        if !timestamp.is_finite() {
            return Err(DataError::NonFinite {
                path: path.into(),
                line,
                field: "timestamp",
            });
        }
        if !is_relative_inside(&rec[1]) {
            return Err(DataError::parse(
                path,
                line,
                "an image path relative to the dataset folder",
                &rec[1],
            ));
        }
        rows.push(ImageRow {
            timestamp,
            image: rec[1].to_owned(),
            line,
        });
    }
    if !header_seen {
        return Err(DataError::parse(
            path,
            1,
            "the header `timestamp,image`",
            "",
        ));
    }
    check_unique(path, rows.iter().map(|r| (r.timestamp, r.line)))?;
    Ok(rows)
}

/// Writes `images.csv` rows to `w`.
///
/// # Errors
/// Whatever the writer returns.
pub fn write_images_csv_lines<'a>(
    w: &mut dyn Write,
    rows: impl IntoIterator<Item = (f64, &'a str)>,
) -> std::io::Result<()> {
    let mut csv = csv::Writer::from_writer(w);
    csv.write_record(["timestamp", "image"])?;
    for (t, image) in rows {
        csv.write_record([t.to_string().as_str(), image])?;
    }
    csv.flush()
}
