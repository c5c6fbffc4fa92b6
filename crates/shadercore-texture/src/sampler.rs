//! Samplers: how a texture is filtered, wrapped and compared.

use serde::{Deserialize, Serialize};

/// How one level is reconstructed between texel centres.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Filter {
    /// The texel whose square contains the point.
    Nearest,
    /// The weighted average of the four nearest texel centres.
    #[default]
    Bilinear,
}

impl Filter {
    /// Texels one lane reads from one level.
    pub fn taps(self) -> u32 {
        match self {
            Filter::Nearest => 1,
            Filter::Bilinear => 4,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Filter::Nearest => "nearest",
            Filter::Bilinear => "bilinear",
        }
    }
}

/// How minification uses the mip chain.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum MipMode {
    /// Only the base level.
    #[default]
    None,
    /// The level nearest to the LOD.
    Nearest,
    /// The two levels around the LOD, blended (with a bilinear filter: trilinear).
    Linear,
}

/// What happens to coordinates outside [0, 1] on one axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Wrap {
    /// The texture tiles the plane.
    #[default]
    Repeat,
    /// Clamp to the edge texels.
    Clamp,
    /// Tiles, every other copy mirrored (GL_MIRRORED_REPEAT).
    Mirror,
}

/// The comparison of a depth-texture sample with the reference value:
/// a tap passes when `reference OP texel` holds (OpenGL's convention).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Compare {
    Never,
    Less,
    LessEqual,
    Equal,
    NotEqual,
    GreaterEqual,
    Greater,
    Always,
}

impl Compare {
    #[inline]
    pub fn passes(self, reference: f32, texel: f32) -> bool {
        match self {
            Compare::Never => false,
            Compare::Less => reference < texel,
            Compare::LessEqual => reference <= texel,
            Compare::Equal => reference == texel,
            Compare::NotEqual => reference != texel,
            Compare::GreaterEqual => reference >= texel,
            Compare::Greater => reference > texel,
            Compare::Always => true,
        }
    }

    pub const NAMES: [(&'static str, Compare); 8] = [
        ("never", Compare::Never),
        ("less", Compare::Less),
        ("lequal", Compare::LessEqual),
        ("equal", Compare::Equal),
        ("notequal", Compare::NotEqual),
        ("gequal", Compare::GreaterEqual),
        ("greater", Compare::Greater),
        ("always", Compare::Always),
    ];
}

/// A sampler, as OpenGL's sampler objects.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sampler {
    /// Filter when the texture is magnified (LOD ≤ 0).
    pub mag: Filter,
    /// Filter within a level when it is minified (LOD > 0).
    pub min: Filter,
    pub mip: MipMode,
    pub wrap_u: Wrap,
    pub wrap_v: Wrap,
    /// Added to every computed LOD.
    pub lod_bias: f32,
    pub min_lod: f32,
    pub max_lod: f32,
    /// Set for comparison sampling of depth textures (shadow maps).
    pub compare: Option<Compare>,
}

impl Default for Sampler {
    fn default() -> Sampler {
        Sampler::new(Filter::Bilinear, Wrap::Repeat)
    }
}

impl Sampler {
    /// One filter for magnification and minification, no mip-maps, one wrap mode.
    pub fn new(filter: Filter, wrap: Wrap) -> Sampler {
        Sampler {
            mag: filter,
            min: filter,
            mip: MipMode::None,
            wrap_u: wrap,
            wrap_v: wrap,
            lod_bias: 0.0,
            min_lod: -1000.0,
            max_lod: 1000.0,
            compare: None,
        }
    }

    /// Bilinear within levels, linear between them.
    pub fn trilinear(wrap: Wrap) -> Sampler {
        Sampler { mip: MipMode::Linear, ..Sampler::new(Filter::Bilinear, wrap) }
    }

    /// Whether a texture sampled through this sampler needs its mip chain.
    pub fn uses_mips(&self) -> bool {
        self.mip != MipMode::None
    }

    /// The common filter combination this sampler is, for statistics.
    pub fn filter_kind(&self) -> FilterKind {
        match (self.mag, self.min, self.mip) {
            (Filter::Nearest, Filter::Nearest, MipMode::None) => FilterKind::Nearest,
            (Filter::Bilinear, Filter::Bilinear, MipMode::None) => FilterKind::Bilinear,
            (Filter::Bilinear, Filter::Bilinear, MipMode::Linear) => FilterKind::Trilinear,
            _ => FilterKind::Mixed,
        }
    }

    /// The name of [`Sampler::filter_kind`].
    pub fn kind_name(&self) -> &'static str {
        self.filter_kind().name()
    }
}

/// The filter combinations the statistics count separately.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FilterKind {
    Nearest,
    Bilinear,
    Trilinear,
    /// Any other combination of mag, min and mip.
    Mixed,
}

impl FilterKind {
    pub fn name(self) -> &'static str {
        match self {
            FilterKind::Nearest => "nearest",
            FilterKind::Bilinear => "bilinear",
            FilterKind::Trilinear => "trilinear",
            FilterKind::Mixed => "mixed",
        }
    }
}
