//! A batch of fragments in memory: what the core runs a program on.
//! (Reading one from a file is the batch crate's job; the core knows no files.)

use shadercore_isa::{CONSTANTS, INPUT_REGISTERS, SAMPLERS, TEXTURES};
use shadercore_texture::{Sampler, Texture};

/// The largest batch accepted, in fragments.
pub const MAX_FRAGMENTS: usize = 1 << 28;

/// Fragments with their inputs, and the uniform state they are shaded with.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    pub fragments: usize,
    /// `inputs[k]` is register `vk` for every fragment; `None` reads 0.
    pub inputs: [Option<Vec<f32>>; INPUT_REGISTERS as usize],
    /// `cb0`; entries past its end read 0.
    pub constants: Vec<f32>,
    pub textures: [Option<Texture>; TEXTURES as usize],
    pub samplers: [Option<Sampler>; SAMPLERS as usize],
    /// Set when the fragments are an image's pixels, row-major.
    pub image_size: Option<(u32, u32)>,
}

impl Batch {
    /// An empty batch of `fragments` fragments.
    pub fn new(fragments: usize) -> Batch {
        Batch { fragments, ..Batch::default() }
    }

    /// Constant `i` (0 past the end of the buffer).
    pub fn constant(&self, i: usize) -> f32 {
        self.constants.get(i).copied().unwrap_or(0.0)
    }

    pub fn set_input(&mut self, register: usize, values: Vec<f32>) {
        self.inputs[register] = Some(values);
    }

    /// Checks internal consistency: every column has one value per fragment.
    pub fn check(&self) -> Result<(), String> {
        if self.fragments > MAX_FRAGMENTS {
            return Err(format!("{} fragments, more than the limit of {MAX_FRAGMENTS}", self.fragments));
        }
        for (k, column) in self.inputs.iter().enumerate() {
            if let Some(c) = column {
                if c.len() != self.fragments {
                    return Err(format!("input v{k} has {} values, expected {}", c.len(), self.fragments));
                }
            }
        }
        if self.constants.len() > CONSTANTS as usize {
            return Err(format!("{} constants, but cb0 holds {CONSTANTS}", self.constants.len()));
        }
        Ok(())
    }
}
