//! Compares the images of two folders (e.g. the same `floor synth` run by two builds): for
//! every image file of the first folder tree with the same relative path in the second,
//! the largest grey-level difference and how many pixels differ. Exits with status 1 when a
//! pair differs by more than the optional third argument (grey levels, default 255: report
//! only) or differs in size, or when an image is missing from the second folder.
//!
//! `cargo run --release -p floor-io --example compare_frames -- OLD NEW [MAX_DN]`

use std::path::{Path, PathBuf};

fn images(dir: &Path, rel: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir.join(rel))?.collect::<Result<_, _>>()?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let rel = rel.join(e.file_name());
        if e.file_type()?.is_dir() {
            images(dir, &rel, out)?;
        } else if rel
            .extension()
            .is_some_and(|x| x.eq_ignore_ascii_case("png") || x.eq_ignore_ascii_case("jpg"))
        {
            out.push(rel);
        }
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(a), Some(b)) = (args.get(1), args.get(2)) else {
        return Err("usage: compare_frames OLD NEW [MAX_DN]".into());
    };
    let limit: u8 = args.get(3).map_or(Ok(255), |s| s.parse())?;
    let (a, b) = (Path::new(a), Path::new(b));
    let mut files = Vec::new();
    images(a, Path::new(""), &mut files)?;
    let (mut worst, mut differing, mut pixels, mut bad) = (0u8, 0usize, 0usize, 0usize);
    let mut histogram = [0usize; 256];
    for rel in &files {
        let Ok(y) = image::open(b.join(rel)) else {
            println!(
                "{}: missing or unreadable in {}",
                rel.display(),
                b.display()
            );
            bad += 1;
            continue;
        };
        let (x, y) = (image::open(a.join(rel))?.to_luma8(), y.to_luma8());
        if x.dimensions() != y.dimensions() {
            println!("{}: sizes differ", rel.display());
            bad += 1;
            continue;
        }
        let mut max = 0u8;
        for (p, q) in x.as_raw().iter().zip(y.as_raw()) {
            let d = p.abs_diff(*q);
            histogram[usize::from(d)] += 1;
            max = max.max(d);
            differing += usize::from(d > 0);
        }
        pixels += x.as_raw().len();
        worst = worst.max(max);
        bad += usize::from(max > limit);
    }
    println!(
        "{} images, {pixels} pixels: {differing} differ ({:.4} %), largest difference {worst} DN",
        files.len(),
        100.0 * differing as f64 / pixels.max(1) as f64
    );
    for (d, count) in histogram
        .iter()
        .enumerate()
        .skip(1)
        .filter(|(_, c)| **c > 0)
    {
        println!("  {d} DN: {count} pixels");
    }
    if bad > 0 {
        println!("{bad} images beyond {limit} DN, missing or resized");
        std::process::exit(1);
    }
    Ok(())
}
