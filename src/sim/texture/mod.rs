//! Textures of scene layers: what a layer shows at a point of its texture plane, filtered over
//! a pixel's footprint.
//!
//! - [`Raster`]: an image (a file, or a procedural texture rasterised at scene build time) with a
//!   mip pyramid: bilinear where a pixel covers at most one texel, trilinear between pyramid
//!   levels where it covers more (zoomed out, tilted), so minification does not alias.
//! - [`Waves`]: a sum of plane waves evaluated analytically, box-filtered over the pixel's exact
//!   (affine) footprint; smooth, with closed-form RS and blur images — what exactness tests use.
//!   A constant colour is `Waves` with no waves.
//!
//! Values are linear light, RGB; the luminance versions (`C = 1`) are the Rec. 709 weighted sums,
//! precomputed so the event simulator's luma renders cost a third.
mod procedural;
mod raster;
mod waves;

pub use procedural::{checker, noise, stripes, NoiseParams, StripeAxis};
pub use raster::{Addressing, Lod, Raster};
pub use waves::{Wave, Waves};

/// The Jacobian of pixel → texel coordinates at a pixel: how far (in texels) one pixel step
/// in x and in y moves in the texture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint {
    pub dudx: f64,
    pub dvdx: f64,
    pub dudy: f64,
    pub dvdy: f64,
}

impl Footprint {
    /// One texel per pixel, axis-aligned.
    pub const UNIT: Self = Self {
        dudx: 1.0,
        dvdx: 0.0,
        dudy: 0.0,
        dvdy: 1.0,
    };

    /// No extent: point sampling.
    pub const POINT: Self = Self {
        dudx: 0.0,
        dvdx: 0.0,
        dudy: 0.0,
        dvdy: 0.0,
    };

    /// The longer side of the footprint, texels (the mip selector).
    #[inline]
    pub fn extent(&self) -> f64 {
        (self.dudx * self.dudx + self.dvdx * self.dvdx)
            .max(self.dudy * self.dudy + self.dvdy * self.dvdy)
            .sqrt()
    }
}

/// A footprint's decisions for one texture, from [`Texture::filter`].
#[derive(Clone, Debug, PartialEq)]
pub enum Filter {
    Lod(Lod),
    Attenuation(Vec<f64>),
}

/// A layer's texture.
#[derive(Clone, Debug)]
pub enum Texture {
    Raster(Raster),
    Waves(Waves),
}

impl Texture {
    /// The `C`-channel value (3 = linear RGB, 1 = luminance) at texel coordinates `(u, v)`
    /// (texel centres at integers), filtered over `fp`.
    #[inline]
    pub fn sample<const C: usize>(&self, u: f64, v: f64, fp: &Footprint) -> [f32; C] {
        match self {
            Texture::Raster(r) => r.sample::<C>(u, v, fp),
            Texture::Waves(w) => w.sample::<C>(u, v, fp),
        }
    }

    /// What a footprint decides once for many samples (the mip levels of a raster, the
    /// per-wave attenuations of waves): under affine motion, once per row.
    pub fn filter(&self, fp: &Footprint) -> Filter {
        match self {
            Texture::Raster(r) => Filter::Lod(r.lod(fp)),
            Texture::Waves(w) => Filter::Attenuation(w.attenuations(fp)),
        }
    }

    /// [`Texture::sample`] with the footprint's decisions made by [`Texture::filter`].
    #[inline]
    pub fn sample_filtered<const C: usize>(&self, u: f64, v: f64, filter: &Filter) -> [f32; C] {
        match (self, filter) {
            (Texture::Raster(r), Filter::Lod(lod)) => r.sample_lod::<C>(u, v, *lod),
            (Texture::Waves(w), Filter::Attenuation(a)) => w.sample_attenuated::<C>(u, v, a),
            _ => unreachable!("a filter is made by its own texture"),
        }
    }

    /// The average value: what a pixel sees where the footprint is unbounded (at a tilted
    /// plane's horizon).
    pub fn mean<const C: usize>(&self) -> [f32; C] {
        match self {
            Texture::Raster(r) => r.mean::<C>(),
            Texture::Waves(w) => w.mean::<C>(),
        }
    }

    /// A constant colour (linear RGB).
    pub fn solid(rgb: [f32; 3]) -> Self {
        Texture::Waves(Waves {
            offset: rgb,
            waves: Vec::new(),
        })
    }
}

/// The luminance of a linear RGB value.
#[inline]
pub(crate) fn luma(rgb: [f32; 3]) -> f32 {
    let [wr, wg, wb] = crate::image::LUMA_WEIGHTS;
    wr * rgb[0] + wg * rgb[1] + wb * rgb[2]
}

/// `rgb` as a `C`-channel value (its luminance for `C = 1`).
#[inline]
pub(crate) fn channels<const C: usize>(rgb: [f32; 3]) -> [f32; C] {
    let mut out = [0.0; C];
    if C == 3 {
        out.copy_from_slice(&rgb);
    } else {
        out[0] = luma(rgb);
    }
    out
}
