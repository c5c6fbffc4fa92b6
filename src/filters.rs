//! `shadercore filters`: the lecture's "Filtering – comparison" as numbers.
//! The program runs with its sampler set to nearest, bilinear and trilinear
//! in turn; each image is compared with the ground truth, the f64 footprint
//! average of the texture over each pixel (shadercore-reference), beside what
//! the filter cost: texels per fragment and cycles.

use shadercore_core::cycle::{run_cycle, CycleConfig, NoObserver};
use shadercore_core::{Batch, Kernel, RunConfig};
use shadercore_isa::{Opcode, Operand, Program, RegFile, SrcBase};
use shadercore_reference::filter::{TexRef, Wrap as RefWrap};
use shadercore_reference::footprint::{footprint_average, image_error, ImageError, UvImage};
use shadercore_texture::{Filter, MipMode, Sampler, TextureKind, Wrap};

/// The texture rate `filters` uses unless told otherwise (texels per cycle).
pub const DEFAULT_TEX_RATE: u64 = 4;

/// One filter's row of the table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    pub filter: &'static str,
    pub rmse: f64,
    pub psnr_db: f64,
    pub max_abs: f64,
    pub pixels_off: usize,
    pub texels_per_fragment: f64,
    pub cycles: u64,
    pub issue_utilization: f64,
}

pub struct Comparison {
    pub rows: Vec<Row>,
    /// RGBA8 images: nearest, bilinear, trilinear, ground truth.
    pub images: Vec<Vec<u8>>,
    pub width: u32,
    pub height: u32,
}

/// Runs the comparison; errors are worded for the user.
pub fn compare(program: &Program, batch: &Batch, run: &RunConfig, cycle: &CycleConfig) -> Result<Comparison, String> {
    let (w, h) = batch
        .image_size
        .ok_or("the filter comparison needs a batch that is an image (\"width\" and \"height\"): footprints come from neighbouring pixels")?;
    let Some((pc, instr)) = program.instructions.iter().enumerate().find(|(_, i)| i.opcode == Opcode::Sample) else {
        return Err("the program has no `sample` to compare filters on".into());
    };
    let (coord, t, s) = match (&instr.operands[1], &instr.operands[2], &instr.operands[3]) {
        (Operand::Src(c), Operand::Tex(t), Operand::Sampler(s)) => (c, *t as usize, *s as usize),
        _ => return Err(format!("instruction {pc} is not a well-formed sample")),
    };
    let SrcBase::Reg(r) = coord.base else {
        return Err(format!("instruction {pc}: sample coordinates must be registers"));
    };
    if r.file != RegFile::Input {
        return Err(format!(
            "instruction {pc} samples at {r}..: the comparison needs the coordinates straight from inputs (v registers), \
             so the ground truth can follow them"
        ));
    }
    let columns = |k: u8| {
        batch.inputs[k as usize].as_deref().ok_or(format!("the batch has no input v{k}, which the sample reads"))
    };
    let (u, v) = (columns(r.index)?, columns(r.index + 1)?);
    let tex = batch.textures[t].as_ref().ok_or(format!("the batch has no texture t{t}"))?;
    if tex.kind() != TextureKind::Color {
        return Err(format!("t{t} is not a 2D colour texture"));
    }
    let base_sampler = batch.samplers[s].unwrap_or_default();
    let wrap = match base_sampler.wrap_u {
        Wrap::Repeat => RefWrap::Repeat,
        Wrap::Clamp => RefWrap::Clamp,
        Wrap::Mirror => RefWrap::Mirror,
    };
    let uv = UvImage { width: w as usize, height: h as usize, u, v };
    let texref = TexRef { width: tex.width(), height: tex.height(), texels: tex.texels() };
    let truth = footprint_average(texref, wrap, &uv);
    let mut rows = Vec::new();
    let mut images = Vec::new();
    for (name, filter, mip) in [
        ("nearest", Filter::Nearest, MipMode::None),
        ("bilinear", Filter::Bilinear, MipMode::None),
        ("trilinear", Filter::Bilinear, MipMode::Linear),
    ] {
        let mut b = batch.clone();
        b.samplers[s] = Some(Sampler { mag: filter, min: filter, mip, ..base_sampler });
        let kernel = Kernel::compile(program, &b).map_err(|e| format!("{e:?}"))?;
        let r = run_cycle(&kernel, &b, run, cycle, &mut NoObserver).map_err(|e| e.to_string())?;
        let n = b.fragments;
        let channel = |o: u8| {
            r.outputs.register(o).map(|c| c.to_vec()).unwrap_or_else(|| vec![if o == 3 { 1.0 } else { 0.0 }; n])
        };
        let chans: Vec<Vec<f32>> = (0..4).map(channel).collect();
        let pixels: Vec<[f32; 4]> = (0..n).map(|i| [chans[0][i], chans[1][i], chans[2][i], chans[3][i]]).collect();
        let ImageError { rmse, psnr, max_abs, pixels_off } = image_error(&pixels, &truth);
        rows.push(Row {
            filter: name,
            rmse,
            psnr_db: psnr,
            max_abs,
            pixels_off,
            texels_per_fragment: r.stats.texels as f64 / n as f64,
            cycles: r.cycle.cycles,
            issue_utilization: r.cycle.issue_utilization,
        });
        images.push(shadercore_batch::outputs_rgba8(&r.outputs));
    }
    let truth8: Vec<u8> =
        truth.iter().flat_map(|p| [p[0], p[1], p[2], 1.0].map(|c| shadercore_batch::image::to_u8(c as f32))).collect();
    images.push(truth8);
    Ok(Comparison { rows, images, width: w, height: h })
}

/// The images side by side, 4 black pixels apart.
pub fn side_by_side(c: &Comparison) -> (u32, u32, Vec<u8>) {
    let gap = 4u32;
    let k = c.images.len() as u32;
    let total_w = c.width * k + gap * (k - 1);
    let mut out = vec![0u8; (total_w * c.height * 4) as usize];
    for (i, img) in c.images.iter().enumerate() {
        let x0 = i as u32 * (c.width + gap);
        for y in 0..c.height {
            let src = &img[(y * c.width * 4) as usize..((y + 1) * c.width * 4) as usize];
            let at = ((y * total_w + x0) * 4) as usize;
            out[at..at + src.len()].copy_from_slice(src);
        }
        // The gaps stay opaque black.
        if i + 1 < c.images.len() {
            for y in 0..c.height {
                for g in 0..gap {
                    out[((y * total_w + x0 + c.width + g) * 4 + 3) as usize] = 255;
                }
            }
        }
    }
    (total_w, c.height, out)
}

/// The table as text.
pub fn table(rows: &[Row]) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let _ =
        writeln!(t, "filter       RMSE    PSNR dB  max error  pixels > 1/255  texels/fragment     cycles  issue util.");
    for r in rows {
        let _ = writeln!(
            t,
            "{:<10} {:>7.4} {:>9.2} {:>10.4} {:>15} {:>16.2} {:>10} {:>11.1}%",
            r.filter,
            r.rmse,
            r.psnr_db,
            r.max_abs,
            r.pixels_off,
            r.texels_per_fragment,
            r.cycles,
            r.issue_utilization * 100.0
        );
    }
    t
}
