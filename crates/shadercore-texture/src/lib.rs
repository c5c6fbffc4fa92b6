//! The texture unit's data and arithmetic: textures (2D colour, depth, cube)
//! with their mip chains, samplers, filtering, level-of-detail selection,
//! procedural generators, and the optional texture-cache model.
//!
//! Conventions are OpenGL's: u grows to the right and v downwards from the
//! top-left texel, and texel `i`'s centre is at `(i + 0.5) / size`. Texels
//! are linear f32 RGBA.

pub mod cache;
pub mod cube;
pub mod filter;
pub mod image;
pub mod procedural;
pub mod quads;
pub mod sampler;

pub use filter::{
    final_lod, lod_from_derivatives, lod_from_derivatives8, sample, sample8, sample8_applies, sample8_compare_applies,
    sample8_compare_into, sample8_into, sample_texture, sample_texture_touching, wrap_index, Footprint, Footprints8,
    SampleResult, Samples8,
};
pub use image::{Image, TextureError, MAX_TEXTURE_SIZE};
pub use sampler::{Compare, Filter, FilterKind, MipMode, Sampler, Wrap};

/// The largest number of mip levels (a 16384-texel side has 15).
pub const MAX_MIP_LEVELS: usize = 15;

/// What a texture holds, which decides how `sample` addresses it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TextureKind {
    /// RGBA colour (or any data), addressed by (u, v).
    Color,
    /// Depth in the red channel, addressed by (u, v); sampled with comparison for shadow maps.
    Depth,
    /// Six square faces (+x, -x, +y, -y, +z, -z), addressed by a direction (x, y, z).
    Cube,
}

/// A texture: one face (six for a cube), each a chain of mip levels.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    kind: TextureKind,
    /// `faces[f][level]`; level 0 is the base image.
    faces: Vec<Vec<Image>>,
    /// The bilinear footprints of the levels, by wrap modes, built on first
    /// use and shared by clones (which hold the same texels: nothing changes
    /// texels but `build_mips`, which starts a new cache).
    quads: std::sync::Arc<quads::QuadCache>,
}

impl Texture {
    /// A colour texture from row-major RGBA texels.
    pub fn new(width: u32, height: u32, texels: Vec<[f32; 4]>) -> Result<Texture, TextureError> {
        Ok(Texture::from_image(Image::new(width, height, texels)?))
    }

    pub fn from_image(image: Image) -> Texture {
        Texture { kind: TextureKind::Color, faces: vec![vec![image]], quads: Default::default() }
    }

    /// A depth texture: one depth value per texel (kept in the red channel).
    pub fn depth(width: u32, height: u32, depths: &[f32]) -> Result<Texture, TextureError> {
        let image = Image::new(width, height, depths.iter().map(|&d| [d, 0.0, 0.0, 1.0]).collect())?;
        Ok(Texture { kind: TextureKind::Depth, faces: vec![vec![image]], quads: Default::default() })
    }

    /// A cube map from its faces in the order +x, -x, +y, -y, +z, -z.
    pub fn cube(faces: [Image; 6]) -> Result<Texture, TextureError> {
        let size = faces[0].width();
        for (i, f) in faces.iter().enumerate() {
            if f.width() != size || f.height() != size {
                return Err(TextureError::CubeFaces { face: i, width: f.width(), height: f.height(), expected: size });
            }
        }
        Ok(Texture {
            kind: TextureKind::Cube,
            faces: faces.into_iter().map(|f| vec![f]).collect(),
            quads: Default::default(),
        })
    }

    pub fn kind(&self) -> TextureKind {
        self.kind
    }

    /// The base level's width.
    pub fn width(&self) -> u32 {
        self.faces[0][0].width()
    }

    pub fn height(&self) -> u32 {
        self.faces[0][0].height()
    }

    /// The base level of the first face.
    pub fn base(&self) -> &Image {
        &self.faces[0][0]
    }

    pub fn texels(&self) -> &[[f32; 4]] {
        self.base().texels()
    }

    /// A texel of the base level of the first face.
    #[inline]
    pub fn texel(&self, x: u32, y: u32) -> [f32; 4] {
        self.base().texel(x, y)
    }

    /// Mip level `level` of face `face` (levels exist only after [`Texture::build_mips`]).
    #[inline]
    pub fn level(&self, face: usize, level: usize) -> &Image {
        &self.faces[face][level]
    }

    /// How many levels each face has now (1 until the chain is built).
    pub fn levels(&self) -> usize {
        self.faces[0].len()
    }

    /// Builds the mip chain of every face, down to 1×1, by 2×2 box filtering
    /// (see [`Image::downsample`] for odd sizes). Idempotent.
    pub fn build_mips(&mut self) {
        self.quads = std::sync::Arc::new(quads::QuadCache::new(self.quads.is_off()));
        for face in &mut self.faces {
            face.truncate(1);
            while {
                let last = &face[face.len() - 1];
                last.width() > 1 || last.height() > 1
            } {
                let next = face[face.len() - 1].downsample();
                face.push(next);
            }
        }
    }

    /// Every level's bilinear footprints under wrap modes `wrap_u`, `wrap_v`
    /// (see [`quads`]), built on the first call; `None` for a texture that
    /// is not a power-of-two colour texture or whose footprints would pass
    /// [`quads::MAX_QUAD_BYTES`], or when they are turned off
    /// ([`Texture::set_footprint_records`]).
    pub fn quads(&self, wrap_u: Wrap, wrap_v: Wrap) -> Option<&quads::Quads> {
        self.quads.get(self, wrap_u, wrap_v)
    }

    /// Whether bilinear lookups may use footprint records ([`quads`]; on
    /// by default): off saves their memory (4–16× the texels; any built are
    /// dropped, unless a clone still holds them) at the cost of speed, and
    /// changes no result.
    pub fn set_footprint_records(&mut self, on: bool) {
        self.quads = std::sync::Arc::new(quads::QuadCache::new(!on));
    }

    /// Bytes of texel storage, all levels and faces.
    pub fn bytes(&self) -> usize {
        self.faces.iter().flatten().map(|i| i.texels().len() * 16).sum()
    }
}
