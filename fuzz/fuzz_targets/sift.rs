//! SIFT on arbitrary small images: never a panic; a view the detector accepts gives at most
//! `max_features` keypoints, each on the image with finite fields.
//!
//! The detectors are reused across executions, one per mode byte (fast or default, and
//! `max_features`; at most 256, each holding the buffers of the largest image it has seen,
//! a few MB at most): `Sift` is meant to be reused, so this also exercises its buffers
//! growing and shrinking between images of different sizes and strides, and it saves the
//! allocation, zeroing and page faults of a fresh pyramid per execution (about 7% of a perf
//! profile under ASan). A detector is built with `Sift::new` on the first input of its mode,
//! so `new` and its refusals are still exercised. A crash that depends on what an earlier
//! input left in a detector's buffers needs that input too to reproduce; the detector's
//! contract is that it does not.
#![no_main]

use std::cell::RefCell;

use floor_features::{ImageView, Sift, SiftConfig};
use libfuzzer_sys::fuzz_target;

thread_local! {
    /// `None`: not built yet; `Some(None)`: `Sift::new` refused the mode's configuration.
    static DETECTORS: RefCell<Vec<Option<Option<Sift>>>> = RefCell::new(vec![None; 256]);
}

fuzz_target!(|data: &[u8]| {
    let [w, h, pad, mode, pixels @ ..] = data else {
        return;
    };
    let (width, height) = (u32::from(*w % 80), u32::from(*h % 80));
    let stride = width as usize + usize::from(*pad % 4);
    let Ok(view) = ImageView::new(pixels, width, height, stride) else {
        return;
    };
    let mut config = if mode & 1 == 0 {
        SiftConfig::fast()
    } else {
        SiftConfig::default()
    };
    config.max_features = usize::from(mode >> 1);
    DETECTORS.with(|detectors| {
        let mut detectors = detectors.borrow_mut();
        let slot = detectors[usize::from(*mode)].get_or_insert_with(|| Sift::new(config).ok());
        let Some(sift) = slot else { return };
        assert_eq!(*sift.config(), config);
        let (mut keypoints, mut descriptors) = (Vec::new(), Vec::new());
        if sift
            .detect_and_compute(view, &mut keypoints, &mut descriptors)
            .is_err()
        {
            return;
        }
        assert_eq!(keypoints.len(), descriptors.len());
        assert!(config.max_features == 0 || keypoints.len() <= config.max_features);
        for k in &keypoints {
            assert!(k.is_finite());
            assert!(k.x >= -0.5 && k.y >= -0.5 && k.x < width as f32 && k.y < height as f32);
        }
    });
});
