//! Whether a set fits: the memory and the disk a set of frames needs, against what is left,
//! checked before anything is rendered.

use floor_io::Camera;

use super::SynthArgs;
use crate::CliError;

/// Memory `floor synth` holds per frame while rendering a set: the path, its motion, the
/// truths, the writer's index rows, the reopened dataset (625 B measured, see the README).
pub const MEMORY_PER_FRAME: u64 = 700;

/// Memory it holds whatever the size: the procedural floor's tile cache and the render
/// buffers.
pub const MEMORY_FIXED: u64 = floor_io::synth::DEFAULT_CACHE_BYTES as u64 + (256 << 20);

/// PNG bytes per pixel of a rendered frame (synthetic floors hardly compress: 0.41 to 0.65
/// measured), with a margin.
pub const PNG_BYTES_PER_PIXEL: f64 = 0.7;

fn human(bytes: f64) -> String {
    const UNITS: [&str; 5] = ["B", "KB", "MB", "GB", "TB"];
    let mut v = bytes;
    let mut unit = 0;
    while v >= 1000.0 && unit + 1 < UNITS.len() {
        v /= 1000.0;
        unit += 1;
    }
    format!("{v:.1} {}", UNITS[unit])
}

/// Refuses a set of `frames` frames that cannot fit in the memory or on the disk left,
/// before anything is rendered.
pub(super) fn check_size(args: &SynthArgs, camera: Camera, frames: usize) -> Result<(), CliError> {
    let pixels = f64::from(camera.width) * f64::from(camera.height);
    let disk = frames as f64 * (pixels * PNG_BYTES_PER_PIXEL + 64.0);
    let memory = (frames as u64)
        .saturating_mul(MEMORY_PER_FRAME)
        .saturating_add(MEMORY_FIXED);
    let free_disk = floor_io::space::available_disk(&args.out);
    let free_memory = floor_io::space::available_memory();
    let too_big_for_disk = free_disk.is_some_and(|free| disk > free as f64);
    let too_big_for_memory = free_memory.is_some_and(|free| memory > free);
    if too_big_for_disk || too_big_for_memory {
        let show = |free: Option<u64>| free.map_or("unknown".to_owned(), |f| human(f as f64));
        return Err(format!(
            "{frames} frames of {}x{} px need about {} on disk ({} free under {}) and {} of \
             memory ({} available): choose a smaller --area or a lower --density (or a larger \
             --spacing, fewer --queries)",
            camera.width,
            camera.height,
            human(disk),
            show(free_disk),
            args.out.display(),
            human(memory as f64),
            show(free_memory),
        )
        .into());
    }
    Ok(())
}
