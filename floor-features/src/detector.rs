//! The detector: scale space, extrema, orientations, selection of the strongest, descriptors.

use crate::blur::{BlurScratch, Kernel};
use crate::descriptor::{DescribeScratch, Site, describe};
use crate::extrema::{Candidate, ExtremaParams, ExtremaScratch, Scan};
use crate::image::{ImageView, Pixel};
use crate::orientation::{ORI_BINS, orientation_histogram, peak_angles};
use crate::scale_space::{
    Base, Octave, UPSAMPLE_OFFSET, base_kernel, build_octave, decimate2, ensure, layer_kernels,
    octave_count, upsample2,
};
use crate::{MAX_PIXELS, MAX_SIDE, MIN_SIDE, SiftConfig, SiftError};
use alloc::vec::Vec;
use core::cmp::Ordering;
use floor_graph::{Descriptor, Keypoint};

/// A keypoint with what describing it needs.
#[derive(Clone, Copy, Debug)]
struct Detected {
    kp: Keypoint,
    octave: u8,
    layer: u8,
    x: f32,
    y: f32,
    angle_deg: f32,
    scale: f32,
}

/// A reusable SIFT detector: holds the configuration and every buffer, so repeated calls on
/// same-sized images do not allocate after the first.
#[derive(Clone, Debug)]
pub struct Sift {
    config: SiftConfig,
    base_kernel: Kernel,
    layer_kernels: Vec<Kernel>,
    input: Vec<f32>,
    upsampled: Vec<f32>,
    octaves: Vec<Octave>,
    blur: BlurScratch,
    candidates: Vec<Candidate>,
    detected: Vec<Detected>,
    describe: DescribeScratch,
    extrema: ExtremaScratch,
}

impl Sift {
    /// A detector with `config`.
    ///
    /// # Errors
    ///
    /// [`SiftError::BadConfig`] if a field is out of range (see [`SiftConfig`]).
    pub fn new(config: SiftConfig) -> Result<Self, SiftError> {
        config.validate()?;
        Ok(Self {
            config,
            base_kernel: base_kernel(config.sigma, config.upsample, config.kernel_extent),
            layer_kernels: layer_kernels(config.sigma, config.octave_layers, config.kernel_extent),
            input: Vec::new(),
            upsampled: Vec::new(),
            octaves: Vec::new(),
            blur: BlurScratch::default(),
            candidates: Vec::new(),
            detected: Vec::new(),
            describe: DescribeScratch::default(),
            extrema: ExtremaScratch::default(),
        })
    }

    /// The configuration.
    pub const fn config(&self) -> &SiftConfig {
        &self.config
    }

    /// Detects keypoints and computes their descriptors. `keypoints` and `descriptors` are
    /// cleared and filled with equal lengths, strongest first (ties broken by position,
    /// size, angle), at most [`SiftConfig::max_features`] of them.
    ///
    /// # Errors
    ///
    /// [`SiftError::TooSmall`] or [`SiftError::TooLarge`] for a side outside
    /// [`MIN_SIDE`]`..=`[`MAX_SIDE`] or more than [`MAX_PIXELS`] pixels;
    /// [`SiftError::NonFinitePixel`] for a NaN or infinite `f32` pixel.
    pub fn detect_and_compute<P: Pixel>(
        &mut self,
        image: ImageView<'_, P>,
        keypoints: &mut Vec<Keypoint>,
        descriptors: &mut Vec<Descriptor>,
    ) -> Result<(), SiftError> {
        self.run(image, keypoints)?;
        // Described in pyramid order (octave, layer, row) for cache locality, stored in
        // output order.
        let mut order: Vec<u32> = (0..self.detected.len() as u32).collect();
        order.sort_unstable_by_key(|&i| {
            let d = &self.detected[i as usize];
            (d.octave, d.layer, libm::rintf(d.y) as i32, i)
        });
        descriptors.clear();
        descriptors.resize(self.detected.len(), Descriptor::ZERO);
        for i in order {
            let d = &self.detected[i as usize];
            let o = &self.octaves[usize::from(d.octave)];
            descriptors[i as usize] = describe(
                o.layer(usize::from(d.layer)),
                o.w,
                o.h,
                Site {
                    x: d.x,
                    y: d.y,
                    angle_deg: d.angle_deg,
                    scale: d.scale,
                    rounded_centre: self.config.opencv_compat,
                    stride: self.config.descriptor_stride,
                },
                &mut self.describe,
            );
        }
        Ok(())
    }

    /// Detects keypoints only (no descriptors), as [`Sift::detect_and_compute`].
    ///
    /// # Errors
    ///
    /// As [`Sift::detect_and_compute`].
    pub fn detect<P: Pixel>(
        &mut self,
        image: ImageView<'_, P>,
        keypoints: &mut Vec<Keypoint>,
    ) -> Result<(), SiftError> {
        self.run(image, keypoints)
    }

    fn run<P: Pixel>(
        &mut self,
        image: ImageView<'_, P>,
        keypoints: &mut Vec<Keypoint>,
    ) -> Result<(), SiftError> {
        keypoints.clear();
        self.detected.clear();
        let (width, height) = (image.width(), image.height());
        if width < MIN_SIDE || height < MIN_SIDE {
            return Err(SiftError::TooSmall { width, height });
        }
        if width > MAX_SIDE
            || height > MAX_SIDE
            || (width as usize) * (height as usize) > MAX_PIXELS
        {
            return Err(SiftError::TooLarge { width, height });
        }
        image.to_f32(&mut self.input)?;
        self.build_and_scan(width as usize, height as usize);
        self.assign_orientations();
        keypoints.extend(self.detected.iter().map(|d| d.kp));
        Ok(())
    }

    /// Builds every octave and collects the refined extrema.
    fn build_and_scan(&mut self, w: usize, h: usize) {
        let layers = self.config.octave_layers;
        let (mut w, mut h) = (w, h);
        let first_octave = if self.config.upsample { -1 } else { 0 };
        if self.config.upsample {
            upsample2(&self.input, w, h, &mut self.upsampled);
            w *= 2;
            h *= 2;
        }
        let n_octaves = octave_count(w, h, first_octave);
        self.octaves.resize_with(n_octaves, Octave::default);
        self.candidates.clear();
        let params = ExtremaParams {
            layers,
            contrast_threshold: self.config.contrast_threshold,
            edge_threshold: self.config.edge_threshold,
        };
        for o in 0..n_octaves {
            let (done, rest) = self.octaves.split_at_mut(o);
            let octave = &mut rest[0];
            let base = if let Some(prev) = done.last() {
                let (pw, ph) = (prev.w, prev.h);
                w = pw / 2;
                h = ph / 2;
                decimate2(prev.layer(layers), pw, ph, ensure(&mut octave.gauss, w * h));
                Base::Ready
            } else if self.config.upsample {
                Base::Blur(&self.upsampled[..w * h], &self.base_kernel)
            } else {
                Base::Blur(&self.input[..w * h], &self.base_kernel)
            };
            octave.w = w;
            octave.h = h;
            let mut scan = Scan::new(
                &mut self.extrema,
                &mut self.candidates,
                o as u8,
                w,
                h,
                &params,
            );
            build_octave(
                octave,
                base,
                &self.layer_kernels,
                layers,
                &mut self.blur,
                &mut scan,
            );
            scan.finish(&octave.gauss);
        }
    }

    /// Orientation for the strongest candidates until `max_features` keypoints are certain,
    /// then the final order and truncation.
    fn assign_orientations(&mut self) {
        let cands = &mut self.candidates;
        cands.sort_unstable_by(|a, b| {
            b.response
                .total_cmp(&a.response)
                .then(a.octave.cmp(&b.octave))
                .then(a.layer.cmp(&b.layer))
                .then(a.r.cmp(&b.r))
                .then(a.c.cmp(&b.c))
        });
        // The same extremum reached from two start pixels: identical in every field.
        cands.dedup_by(|a, b| {
            a.octave == b.octave && a.layer == b.layer && a.r == b.r && a.c == b.c
        });
        let max = self.config.max_features;
        let layers = self.config.octave_layers as f32;
        let sigma = self.config.sigma;
        let first_octave: i32 = if self.config.upsample { -1 } else { 0 };
        // Where the pyramid's pixel frame sits in the image's (see `upsample2`).
        let offset = if self.config.upsample && !self.config.opencv_compat {
            UPSAMPLE_OFFSET
        } else {
            0.0
        };
        let mut last_response = f32::INFINITY;
        let mut hist = [0.0f32; ORI_BINS];
        for cand in cands.iter() {
            if max > 0 && self.detected.len() >= max && cand.response < last_response {
                break;
            }
            last_response = cand.response;
            let o = &self.octaves[usize::from(cand.octave)];
            let scale = sigma * libm::powf(2.0, (f32::from(cand.layer) + cand.xi) / layers);
            let omax = orientation_histogram(
                o.layer(usize::from(cand.layer)),
                o.w,
                o.h,
                cand.c as usize,
                cand.r as usize,
                scale,
                &mut hist,
            );
            let oct = i32::from(cand.octave) + first_octave;
            let to_image = libm::ldexpf(1.0, oct);
            let octave_packed = (oct & 255)
                | (i32::from(cand.layer) << 8)
                | ((libm::rintf((cand.xi + 0.5) * 255.0) as i32 & 255) << 16);
            let detected = &mut self.detected;
            peak_angles(&hist, omax, |angle_deg| {
                let mut angle = angle_deg * (core::f32::consts::PI / 180.0);
                if angle >= core::f32::consts::TAU {
                    angle = 0.0;
                }
                detected.push(Detected {
                    kp: Keypoint {
                        x: cand.x * to_image + offset,
                        y: cand.y * to_image + offset,
                        size: scale * 2.0 * to_image,
                        angle,
                        response: cand.response,
                        octave: octave_packed,
                    },
                    octave: cand.octave,
                    layer: cand.layer,
                    x: cand.x,
                    y: cand.y,
                    angle_deg,
                    scale,
                });
            });
        }
        self.detected.sort_unstable_by(|a, b| order(&a.kp, &b.kp));
        if max > 0 {
            self.detected.truncate(max);
        }
    }
}

/// Strongest first; ties by `x`, `y`, `size`, `angle`, `octave`.
fn order(a: &Keypoint, b: &Keypoint) -> Ordering {
    b.response
        .total_cmp(&a.response)
        .then(a.x.total_cmp(&b.x))
        .then(a.y.total_cmp(&b.y))
        .then(a.size.total_cmp(&b.size))
        .then(a.angle.total_cmp(&b.angle))
        .then(a.octave.cmp(&b.octave))
}
