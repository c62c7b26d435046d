//! The per-keypoint data every stage shares.

use core::fmt;

/// Length of a SIFT descriptor: 4 x 4 spatial cells x 8 orientation bins.
pub const DESCRIPTOR_LEN: usize = 128;

/// One detected keypoint, in the image's pixel frame.
///
/// Pixel centres sit at integer coordinates: `(0, 0)` is the centre of the top-left pixel, `x`
/// grows to the right (`+u`) and `y` downwards (`+v`), as in OpenCV.
#[derive(Clone, Copy, Debug, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
pub struct Keypoint {
    /// Column of the keypoint centre, pixels.
    pub x: f32,
    /// Row of the keypoint centre, pixels.
    pub y: f32,
    /// Diameter of the meaningful neighbourhood, pixels (OpenCV's `size`).
    pub size: f32,
    /// Dominant orientation, radians in `[0, 2 pi)`, measured as OpenCV measures its degrees.
    pub angle: f32,
    /// Detector response (contrast); larger is stronger.
    pub response: f32,
    /// Pyramid octave and layer, packed as OpenCV packs them (octave in the low byte, signed;
    /// layer in bits 8..16).
    pub octave: i32,
}

impl Keypoint {
    /// A keypoint at `(x, y)` with the given response and zero size, angle and octave.
    pub const fn at(x: f32, y: f32, response: f32) -> Self {
        Self {
            x,
            y,
            size: 0.0,
            angle: 0.0,
            response,
            octave: 0,
        }
    }

    /// Whether every field is a finite number.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite()
            && self.y.is_finite()
            && self.size.is_finite()
            && self.angle.is_finite()
            && self.response.is_finite()
    }
}

/// A 128-byte SIFT descriptor, quantised to `u8` as OpenCV quantises it.
#[derive(Clone, Copy, PartialEq, Eq, Hash, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(transparent)]
pub struct Descriptor(pub [u8; DESCRIPTOR_LEN]);

impl Descriptor {
    /// The all-zero descriptor.
    pub const ZERO: Self = Self([0; DESCRIPTOR_LEN]);

    /// The bytes of the descriptor.
    pub const fn as_bytes(&self) -> &[u8; DESCRIPTOR_LEN] {
        &self.0
    }

    /// Squared Euclidean distance to `other`, exact in integers.
    pub fn distance_squared(&self, other: &Self) -> u32 {
        self.0
            .iter()
            .zip(other.0.iter())
            .map(|(&a, &b)| {
                let d = i32::from(a) - i32::from(b);
                d.unsigned_abs() * d.unsigned_abs()
            })
            .sum()
    }
}

impl Default for Descriptor {
    fn default() -> Self {
        Self::ZERO
    }
}

impl From<[u8; DESCRIPTOR_LEN]> for Descriptor {
    fn from(bytes: [u8; DESCRIPTOR_LEN]) -> Self {
        Self(bytes)
    }
}

impl fmt::Debug for Descriptor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Descriptor(")?;
        for (i, b) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            write!(f, "{b}")?;
        }
        f.write_str(")")
    }
}

#[cfg(feature = "serde")]
mod descriptor_serde {
    use super::{DESCRIPTOR_LEN, Descriptor};
    use core::fmt;
    use serde::de::{Error, SeqAccess, Visitor};

    impl serde::Serialize for Descriptor {
        fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            s.serialize_bytes(&self.0)
        }
    }

    struct DescriptorVisitor;

    impl<'de> Visitor<'de> for DescriptorVisitor {
        type Value = Descriptor;

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "{DESCRIPTOR_LEN} bytes")
        }

        fn visit_bytes<E: Error>(self, v: &[u8]) -> Result<Descriptor, E> {
            let bytes: [u8; DESCRIPTOR_LEN] = v
                .try_into()
                .map_err(|_| E::invalid_length(v.len(), &self))?;
            Ok(Descriptor(bytes))
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Descriptor, A::Error> {
            let mut bytes = [0u8; DESCRIPTOR_LEN];
            for (i, b) in bytes.iter_mut().enumerate() {
                *b = seq
                    .next_element()?
                    .ok_or_else(|| A::Error::invalid_length(i, &self))?;
            }
            if seq.next_element::<u8>()?.is_some() {
                return Err(A::Error::invalid_length(DESCRIPTOR_LEN + 1, &self));
            }
            Ok(Descriptor(bytes))
        }
    }

    impl<'de> serde::Deserialize<'de> for Descriptor {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            d.deserialize_bytes(DescriptorVisitor)
        }
    }
}

/// The size of the image a set of keypoints was detected in, pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ImageSize {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

impl ImageSize {
    /// An image size; zero sides are refused later by the graph builder.
    pub const fn new(width: u32, height: u32) -> Self {
        Self { width, height }
    }

    /// Length of the image diagonal in pixels, the unit of normalised coordinates.
    pub fn diagonal(&self) -> f32 {
        let (w, h) = (self.width as f32, self.height as f32);
        libm::sqrtf(w * w + h * h)
    }

    /// Whether `(x, y)` lies on the image, that is inside the area of its pixels
    /// (`-0.5 <= x < width - 0.5`, same for `y`).
    pub fn contains(&self, x: f32, y: f32) -> bool {
        x >= -0.5 && y >= -0.5 && x < self.width as f32 - 0.5 && y < self.height as f32 - 0.5
    }
}
