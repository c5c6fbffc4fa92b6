//! One level of texels: a row-major RGBA f32 array from the top-left texel.

/// The largest width or height accepted.
pub const MAX_TEXTURE_SIZE: u32 = 16_384;

/// A width × height array of RGBA texels, row-major from the top-left.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    width: u32,
    height: u32,
    texels: Vec<[f32; 4]>,
}

/// Why a texture cannot be built.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TextureError {
    BadSize {
        width: u32,
        height: u32,
    },
    TexelCount {
        expected: usize,
        found: usize,
    },
    /// Cube faces must be square and all the same size.
    CubeFaces {
        face: usize,
        width: u32,
        height: u32,
        expected: u32,
    },
}

impl std::fmt::Display for TextureError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TextureError::BadSize { width, height } => {
                write!(f, "a texture of {width}x{height} texels: width and height must be 1..={MAX_TEXTURE_SIZE}")
            }
            TextureError::TexelCount { expected, found } => {
                write!(f, "expected {expected} texels (width x height), found {found}")
            }
            TextureError::CubeFaces { face, width, height, expected } => write!(
                f,
                "cube face {} is {width}x{height}: every face must be square and {expected}x{expected} like the first",
                crate::cube::FACE_NAMES[*face]
            ),
        }
    }
}

impl std::error::Error for TextureError {}

impl Image {
    pub fn new(width: u32, height: u32, texels: Vec<[f32; 4]>) -> Result<Image, TextureError> {
        if width == 0 || height == 0 || width > MAX_TEXTURE_SIZE || height > MAX_TEXTURE_SIZE {
            return Err(TextureError::BadSize { width, height });
        }
        let expected = width as usize * height as usize;
        if texels.len() != expected {
            return Err(TextureError::TexelCount { expected, found: texels.len() });
        }
        Ok(Image { width, height, texels })
    }

    /// An image from a function of the texel position.
    pub fn from_fn(width: u32, height: u32, f: impl Fn(u32, u32) -> [f32; 4]) -> Result<Image, TextureError> {
        if width == 0 || height == 0 || width > MAX_TEXTURE_SIZE || height > MAX_TEXTURE_SIZE {
            return Err(TextureError::BadSize { width, height });
        }
        let mut texels = Vec::with_capacity(width as usize * height as usize);
        for y in 0..height {
            for x in 0..width {
                texels.push(f(x, y));
            }
        }
        Ok(Image { width, height, texels })
    }

    #[inline]
    pub fn width(&self) -> u32 {
        self.width
    }

    #[inline]
    pub fn height(&self) -> u32 {
        self.height
    }

    pub fn texels(&self) -> &[[f32; 4]] {
        &self.texels
    }

    /// The texel at column `x`, row `y` (both in range).
    #[inline]
    pub fn texel(&self, x: u32, y: u32) -> [f32; 4] {
        self.texels[y as usize * self.width as usize + x as usize]
    }

    /// The next mip level: each side halves (rounding down, at least 1), and
    /// each texel is the box average of the 2×2 texels it covers. Where a side
    /// is odd, the last texel also takes in the leftover row or column, so it
    /// averages 3 (or 3×3) texels and no texel of the level is dropped.
    pub fn downsample(&self) -> Image {
        let (w, h) = (self.width, self.height);
        let nw = (w / 2).max(1);
        let nh = (h / 2).max(1);
        let span = |i: u32, n: u32, size: u32| -> std::ops::Range<u32> {
            if size == 1 {
                return 0..1;
            }
            let start = 2 * i;
            let end = if i + 1 == n { size } else { start + 2 };
            start..end
        };
        let mut texels = Vec::with_capacity(nw as usize * nh as usize);
        for y in 0..nh {
            let ys = span(y, nh, h);
            for x in 0..nw {
                let xs = span(x, nw, w);
                let mut sum = [0.0f64; 4];
                let mut count = 0u32;
                for sy in ys.clone() {
                    for sx in xs.clone() {
                        let t = self.texel(sx, sy);
                        for c in 0..4 {
                            sum[c] += t[c] as f64;
                        }
                        count += 1;
                    }
                }
                texels.push(sum.map(|s| (s / count as f64) as f32));
            }
        }
        Image { width: nw, height: nh, texels }
    }
}
