//! Detector parameters, OpenCV's names and defaults.

use crate::SiftError;

/// SIFT parameters. [`SiftConfig::default`] is OpenCV's `SIFT_create()` with 2x upsampling;
/// [`SiftConfig::fast`] skips the upsampling (one octave less, about four times less work).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct SiftConfig {
    /// Keep the `max_features` strongest keypoints (`nfeatures`); `0` keeps all.
    pub max_features: usize,
    /// Scales per octave (`nOctaveLayers`), `1..=8`.
    pub octave_layers: usize,
    /// Contrast threshold on the 0..1 scale, divided by `octave_layers` (`contrastThreshold`),
    /// finite and `>= 0`.
    pub contrast_threshold: f32,
    /// Ratio of principal curvatures above which an extremum is an edge (`edgeThreshold`),
    /// finite and `> 0`.
    pub edge_threshold: f32,
    /// Blur of the first layer of each octave (`sigma`), finite, `0.5..=16`.
    pub sigma: f32,
    /// Upsample the image 2x first (OpenCV's default, `firstOctave = -1`).
    pub upsample: bool,
    /// How many sigmas the Gaussian kernels reach on each side (`ksize = round(2 extent
    /// sigma + 1) | 1`), finite, `2..=4`: 4 is OpenCV's rule for float images, which its
    /// SIFT uses (the default), 3 its rule for 8-bit images (a fifth fewer taps, 0.3% of the
    /// weight left out), 2.5 the fast mode's (a third fewer, 1.2% left out; the kernels are
    /// normalised to sum 1 either way).
    pub kernel_extent: f32,
    /// Reproduce OpenCV 4.x instead of correcting it: report upsampled-mode keypoints a
    /// quarter pixel off in x and y as OpenCV does (`x_up / 2` instead of the exact
    /// `x_up / 2 - 0.25`), and centre the descriptor grid on the rounded keypoint position.
    /// For parity tests; off by default.
    pub opencv_compat: bool,
    /// Sample the descriptor window at every `descriptor_stride`-th pixel in each direction,
    /// `1..=2`: 1 is OpenCV's every pixel, 2 a quarter of the samples. The window's layer
    /// image is blurred by at least 2 octave pixels, which leaves 0.7% of the amplitude at a
    /// stride of 2's Nyquist frequency: the samples left out are nearly redundant.
    pub descriptor_stride: usize,
}

impl Default for SiftConfig {
    fn default() -> Self {
        Self {
            max_features: 0,
            octave_layers: 3,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
            sigma: 1.6,
            upsample: true,
            kernel_extent: 4.0,
            opencv_compat: false,
            descriptor_stride: 1,
        }
    }
}

impl SiftConfig {
    /// OpenCV's defaults without the initial upsampling, and Gaussian kernels reaching 2.5
    /// sigmas instead of 4 ([`SiftConfig::kernel_extent`]; the first octave's six blurs
    /// have radii summing to 30 instead of 48): the 60 Hz mode. On the evaluation pairs of the
    /// README it matches as well as with 4 sigmas (and better than OpenCV);
    /// `SiftConfig::fast().with_kernel_extent(4.0)` is the previous fast mode, bit for bit.
    pub fn fast() -> Self {
        Self {
            upsample: false,
            kernel_extent: 2.5,
            descriptor_stride: 2,
            ..Self::default()
        }
    }

    /// The same configuration with kernels reaching `extent` sigmas.
    #[must_use]
    pub fn with_kernel_extent(mut self, extent: f32) -> Self {
        self.kernel_extent = extent;
        self
    }

    /// The same configuration keeping at most `n` keypoints (`0` = all).
    #[must_use]
    pub fn with_max_features(mut self, n: usize) -> Self {
        self.max_features = n;
        self
    }

    /// The same configuration with or without the initial upsampling.
    #[must_use]
    pub fn with_upsample(mut self, upsample: bool) -> Self {
        self.upsample = upsample;
        self
    }

    /// The same configuration reproducing OpenCV's quarter-pixel shift and descriptor grid.
    #[must_use]
    pub fn with_opencv_compat(mut self, compat: bool) -> Self {
        self.opencv_compat = compat;
        self
    }

    /// The same configuration with another contrast threshold.
    #[must_use]
    pub fn with_contrast_threshold(mut self, t: f32) -> Self {
        self.contrast_threshold = t;
        self
    }

    /// The same configuration sampling the descriptor window at every `stride`-th pixel
    /// ([`SiftConfig::descriptor_stride`]).
    #[must_use]
    pub fn with_descriptor_stride(mut self, stride: usize) -> Self {
        self.descriptor_stride = stride;
        self
    }

    /// The same configuration with another edge threshold.
    #[must_use]
    pub fn with_edge_threshold(mut self, t: f32) -> Self {
        self.edge_threshold = t;
        self
    }

    /// The same configuration with another base sigma.
    #[must_use]
    pub fn with_sigma(mut self, sigma: f32) -> Self {
        self.sigma = sigma;
        self
    }

    /// The same configuration with another number of scales per octave.
    #[must_use]
    pub fn with_octave_layers(mut self, layers: usize) -> Self {
        self.octave_layers = layers;
        self
    }

    /// Checks every field against its documented range.
    ///
    /// # Errors
    ///
    /// [`SiftError::BadConfig`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), SiftError> {
        let bad = |field| Err(SiftError::BadConfig { field });
        if !(1..=8).contains(&self.octave_layers) {
            return bad("octave_layers");
        }
        if !(self.contrast_threshold.is_finite() && self.contrast_threshold >= 0.0) {
            return bad("contrast_threshold");
        }
        if !(self.edge_threshold.is_finite() && self.edge_threshold > 0.0) {
            return bad("edge_threshold");
        }
        if !(self.sigma.is_finite() && (0.5..=16.0).contains(&self.sigma)) {
            return bad("sigma");
        }
        if !(1..=2).contains(&self.descriptor_stride) {
            return bad("descriptor_stride");
        }
        if !(self.kernel_extent.is_finite() && (2.0..=4.0).contains(&self.kernel_extent)) {
            return bad("kernel_extent");
        }
        Ok(())
    }
}
