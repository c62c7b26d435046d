//! Writing map files (feature `alloc`).

use alloc::vec;
use alloc::vec::Vec;

use floor_graph::container::{Tag, Writer, encoded_len};
use floor_graph::{Descriptor, Keypoint};

use crate::format::{CAMR_LEN, DESC_LEN, INFO_LEN, KPT_LEN, POSE_LEN};
use crate::index::MAX_DIM;
use crate::{CameraInfo, FORMAT, MapError, Quantization, VERSION_MINOR, tag};

/// One mapped image as the builder takes it.
#[derive(Clone, Copy, Debug)]
pub struct MapImage<'a> {
    /// Camera pose `x, y, yaw` (metres, radians) in the map frame.
    pub pose: [f64; 3],
    /// The image's embedding, `f32`, as the encoder produced it.
    pub embedding: &'a [f32],
    /// Keypoints to keep for the pose stage (pixels, on `[0, W-1] x [0, H-1]`).
    pub keypoints: &'a [Keypoint],
    /// Their descriptors.
    pub descriptors: &'a [Descriptor],
}

/// Collects mapped images and writes a `.fmap` file.
#[derive(Clone, Debug)]
pub struct MapBuilder {
    camera: CameraInfo,
    model: u64,
    nodes: u16,
    quantization: Quantization,
    dim: usize,
    poses: Vec<[f64; 3]>,
    embeddings: Vec<f32>,
    offsets: Vec<u32>,
    positions: Vec<[f32; 2]>,
    descriptors: Vec<Descriptor>,
}

impl MapBuilder {
    /// A builder for images from `camera`, embedded by the model whose weights file has
    /// identity `model`, with graphs of `nodes` nodes and embeddings of `dim` values.
    ///
    /// # Errors
    /// [`MapError::BadInput`] for a camera with a zero side, a non-positive or non-finite
    /// scale, a non-finite mount, a camera too large for fixed-point keypoints, or `dim`
    /// outside `1..=1024`.
    pub fn new(
        camera: CameraInfo,
        model: u64,
        nodes: u16,
        dim: usize,
        quantization: Quantization,
    ) -> Result<Self, MapError> {
        let bad = |what| Err(MapError::BadInput { what, image: 0 });
        if camera.width == 0 || camera.height == 0 || camera.width.max(camera.height) > 65_536 {
            return bad("camera size must be 1..=65536 pixels per side");
        }
        if !(camera.metres_per_pixel.is_finite() && camera.metres_per_pixel > 0.0) {
            return bad("metres per pixel must be finite and positive");
        }
        if !camera.mount.iter().all(|v| v.is_finite()) {
            return bad("camera mount must be finite");
        }
        if dim == 0 || dim > MAX_DIM {
            return bad("embedding dimension must be 1..=1024");
        }
        Ok(Self {
            camera,
            model,
            nodes,
            quantization,
            dim,
            poses: Vec::new(),
            embeddings: Vec::new(),
            offsets: vec![0],
            positions: Vec::new(),
            descriptors: Vec::new(),
        })
    }

    /// Number of images added.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether no image was added.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Adds one image.
    ///
    /// # Errors
    /// [`MapError::BadInput`] naming the image for a non-finite pose or embedding, an
    /// embedding of the wrong dimension (or negative values under [`Quantization::SqrtU8`]),
    /// keypoint and descriptor counts that differ, a keypoint off the image, or more than
    /// `u32::MAX` keypoints in all.
    pub fn add(&mut self, image: &MapImage<'_>) -> Result<(), MapError> {
        let index = self.poses.len();
        let bad = |what| Err(MapError::BadInput { what, image: index });
        if !image.pose.iter().all(|v| v.is_finite()) {
            return bad("pose is not finite");
        }
        if image.embedding.len() != self.dim || !image.embedding.iter().all(|v| v.is_finite()) {
            return bad("embedding has the wrong dimension or a non-finite value");
        }
        if self.quantization == Quantization::SqrtU8 && image.embedding.iter().any(|&v| v < 0.0) {
            return bad("square-root quantization needs non-negative embeddings");
        }
        if image.keypoints.len() != image.descriptors.len() {
            return bad("keypoint and descriptor counts differ");
        }
        let (xmax, ymax) = (
            (self.camera.width - 1) as f32,
            (self.camera.height - 1) as f32,
        );
        if image
            .keypoints
            .iter()
            .any(|k| !(k.x >= 0.0 && k.x <= xmax && k.y >= 0.0 && k.y <= ymax))
        {
            return bad("keypoint outside the pixel-centre grid [0, W-1] x [0, H-1]");
        }
        let total = self.positions.len() + image.keypoints.len();
        let Ok(total) = u32::try_from(total) else {
            return bad("more than u32::MAX keypoints in the map");
        };
        self.poses.push(image.pose);
        self.embeddings.extend_from_slice(image.embedding);
        self.positions
            .extend(image.keypoints.iter().map(|k| [k.x, k.y]));
        self.descriptors.extend_from_slice(image.descriptors);
        self.offsets.push(total);
        Ok(())
    }

    /// The fractional bits of fixed-point keypoint coordinates: as many as fit in `u16`.
    fn frac_bits(&self) -> u8 {
        let max = u32::from(u16::MAX);
        let side = self.camera.width.max(self.camera.height) - 1;
        (0..=8u8)
            .rev()
            .find(|&b| (u64::from(side) << b) <= u64::from(max))
            .unwrap_or(0)
    }

    /// The quantization scale: the largest magnitude maps to the largest code.
    fn scale(&self) -> f32 {
        let max = self.embeddings.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let s = match self.quantization {
            Quantization::SymmetricI8 => max / 127.0,
            Quantization::SqrtU8 => libm_sqrt(max) / 255.0,
        };
        if s > 0.0 && s.is_finite() { s } else { 1.0 }
    }

    fn quantize(&self, v: f32, scale: f32) -> u8 {
        match self.quantization {
            Quantization::SymmetricI8 => {
                let c = round(v / scale).clamp(-127.0, 127.0);
                (c as i8) as u8
            }
            Quantization::SqrtU8 => round(libm_sqrt(v.max(0.0)) / scale).clamp(0.0, 255.0) as u8,
        }
    }

    /// Writes the map file.
    ///
    /// # Errors
    /// [`MapError::Container`] if the file would exceed the 4 GiB the format addresses.
    pub fn build(&self) -> Result<Vec<u8>, MapError> {
        let images = self.poses.len();
        let keypoints = self.positions.len();
        let too_large = MapError::Container(floor_graph::container::ContainerError::TooLarge);
        let mul = |a: usize, b: usize| a.checked_mul(b).ok_or(too_large);
        let layout: [(Tag, usize); 7] = [
            (tag::INFO, INFO_LEN),
            (tag::CAMR, CAMR_LEN),
            (tag::POSE, mul(images, POSE_LEN)?),
            (tag::EMBD, mul(images, self.dim)?),
            (tag::KOFF, mul(images + 1, 4)?),
            (tag::KPTS, mul(keypoints, KPT_LEN)?),
            (tag::DESC, mul(keypoints, DESC_LEN)?),
        ];
        let mut out = vec![0u8; encoded_len(layout.iter().map(|l| l.1))?];
        let mut w = Writer::new(&mut out, &FORMAT, VERSION_MINOR, &layout)?;
        let frac_bits = self.frac_bits();
        let scale = self.scale();
        let mut fill = |i: usize, f: &mut dyn FnMut(&mut [u8])| {
            if let Some(body) = w.body_mut(i) {
                f(body);
            }
        };
        fill(0, &mut |b| {
            b[0..4].copy_from_slice(&(images as u32).to_le_bytes());
            b[4..8].copy_from_slice(&(keypoints as u32).to_le_bytes());
            b[8..12].copy_from_slice(&(self.dim as u32).to_le_bytes());
            b[12] = self.quantization.code();
            b[13] = frac_bits;
            b[14..16].copy_from_slice(&self.nodes.to_le_bytes());
            b[16..20].copy_from_slice(&scale.to_le_bytes());
            b[24..32].copy_from_slice(&self.model.to_le_bytes());
        });
        fill(1, &mut |b| {
            b[0..4].copy_from_slice(&self.camera.width.to_le_bytes());
            b[4..8].copy_from_slice(&self.camera.height.to_le_bytes());
            b[8..16].copy_from_slice(&self.camera.metres_per_pixel.to_le_bytes());
            for (k, v) in self.camera.mount.iter().enumerate() {
                b[16 + 8 * k..24 + 8 * k].copy_from_slice(&v.to_le_bytes());
            }
        });
        fill(2, &mut |b| {
            for (chunk, pose) in b.chunks_exact_mut(POSE_LEN).zip(&self.poses) {
                for (k, v) in pose.iter().enumerate() {
                    chunk[8 * k..8 * k + 8].copy_from_slice(&v.to_le_bytes());
                }
            }
        });
        fill(3, &mut |b| {
            for (code, &v) in b.iter_mut().zip(&self.embeddings) {
                *code = self.quantize(v, scale);
            }
        });
        fill(4, &mut |b| {
            for (chunk, o) in b.chunks_exact_mut(4).zip(&self.offsets) {
                chunk.copy_from_slice(&o.to_le_bytes());
            }
        });
        let unit = f32::from(1u16 << frac_bits);
        fill(5, &mut |b| {
            for (chunk, p) in b.chunks_exact_mut(KPT_LEN).zip(&self.positions) {
                for (k, &v) in p.iter().enumerate() {
                    let fixed = round(v * unit).clamp(0.0, f32::from(u16::MAX)) as u16;
                    chunk[2 * k..2 * k + 2].copy_from_slice(&fixed.to_le_bytes());
                }
            }
        });
        fill(6, &mut |b| {
            for (chunk, d) in b.chunks_exact_mut(DESC_LEN).zip(&self.descriptors) {
                chunk.copy_from_slice(d.as_bytes());
            }
        });
        w.finish();
        Ok(out)
    }
}

fn round(v: f32) -> f32 {
    // Round half away from zero without libm: exact for |v| < 2^23.
    if v >= 0.0 {
        (v + 0.5) as i64 as f32
    } else {
        -((-v + 0.5) as i64 as f32)
    }
}

fn libm_sqrt(v: f32) -> f32 {
    floor_graph::math::sqrt(v)
}
