//! SIFT on arbitrary small images: never a panic; a view the detector accepts gives at most
//! `max_features` keypoints, each on the image with finite fields.
#![no_main]

use floor_features::{ImageView, Sift, SiftConfig};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let [w, h, pad, mode, pixels @ ..] = data else { return };
    let (width, height) = (u32::from(*w % 80), u32::from(*h % 80));
    let stride = width as usize + usize::from(*pad % 4);
    let Ok(view) = ImageView::new(pixels, width, height, stride) else { return };
    let mut config = if mode & 1 == 0 { SiftConfig::fast() } else { SiftConfig::default() };
    config.max_features = usize::from(mode >> 1);
    let Ok(mut sift) = Sift::new(config) else { return };
    let (mut keypoints, mut descriptors) = (Vec::new(), Vec::new());
    if sift.detect_and_compute(view, &mut keypoints, &mut descriptors).is_err() {
        return;
    }
    assert_eq!(keypoints.len(), descriptors.len());
    assert!(config.max_features == 0 || keypoints.len() <= config.max_features);
    for k in &keypoints {
        assert!(k.is_finite());
        assert!(k.x >= -0.5 && k.y >= -0.5 && k.x < width as f32 && k.y < height as f32);
    }
});
