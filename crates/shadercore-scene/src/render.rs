//! Rendering a scene on the simulated core: shadow passes for the lights
//! whose depth maps a material samples, a depth pre-pass, then one run of
//! the core per draw with the fragments bound to the program's registers by
//! the program's binding directives.

use crate::raster::{self, Camera, DepthBuffer, FragmentSlice, Fragments, Kept, RasterOptions, RasterStats};
use crate::scene::{Light, LightKind, Scene, TextureSource};
use glam::{Mat4, Vec3};
use shadercore_batch::image::rgba8_pair;
use shadercore_core::cycle::{run_cycle, CycleConfig, CycleStats, Observer};
use shadercore_core::{Batch, Kernel, RunConfig, Stats};
use shadercore_isa::{BindingKind, Program};
use shadercore_texture::Texture;

/// How to render.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    pub run: RunConfig,
    /// `None` runs the core in functional mode.
    pub cycle: Option<CycleConfig>,
    pub raster: RasterOptions,
}

/// One draw: a mesh with its material's program and the batch of its fragments.
pub struct Draw {
    pub mesh: usize,
    pub material: usize,
    pub fragments: Fragments,
    pub batch: Batch,
}

/// A scene ready to shade: programs assembled, shadow maps and depth rendered,
/// fragments rasterized and bound.
pub struct Prepared {
    pub programs: Vec<Option<Program>>,
    pub shadow_maps: Vec<Option<Texture>>,
    pub draws: Vec<Draw>,
    pub raster: RasterStats,
    /// What this scene made the simulator model, for the stats.
    pub modelled: Vec<String>,
    pub width: u32,
    pub height: u32,
}

/// The image and what it cost.
pub struct Rendered {
    /// RGBA, row-major from the top-left.
    pub image: Vec<[f32; 4]>,
    /// Pixels some draw shaded.
    pub covered: Vec<bool>,
    pub stats: Stats,
    pub cycle: Option<CycleStats>,
}

/// Where a varying's values come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// The rasterizer's interpolated values from this component on
    /// ([`Kept`]'s numbering, [`raster::attr`]).
    Interpolated(usize),
    /// The pixel centre, from every fragment's [`raster::Pos`].
    Screen,
}

/// The varyings a program can bind with `.in`: the name, how many
/// registers it takes, and where its values come from.
pub const VARYINGS: [(&str, usize, Source); 10] = {
    use raster::attr;
    use Source::{Interpolated, Screen};
    [
        ("world_pos", 3, Interpolated(attr::WORLD_POS)),
        ("worldPos", 3, Interpolated(attr::WORLD_POS)),
        ("position", 3, Interpolated(attr::WORLD_POS)),
        ("normal", 3, Interpolated(attr::NORMAL)),
        ("uv", 2, Interpolated(attr::UV)),
        ("texcoord", 2, Interpolated(attr::UV)),
        ("tangent", 3, Interpolated(attr::TANGENT)),
        ("screen", 2, Screen),
        ("screen_pos", 2, Screen),
        ("depth", 1, Interpolated(attr::DEPTH)),
    ]
};

/// The varying `name` of [`VARYINGS`]: how many registers it takes and
/// where its values come from.
fn varying(name: &str) -> Option<(usize, Source)> {
    VARYINGS.iter().find(|v| v.0 == name).map(|&(_, count, source)| (count, source))
}

/// The rasterizer's component ([`Kept`]'s numbering) behind component `k`
/// of varying `name`, or `None` for the screen position and names that are
/// not varyings.
fn component(name: &str, k: usize) -> Option<usize> {
    match varying(name)? {
        (_, Source::Interpolated(first)) => Some(first + k),
        (_, Source::Screen) => None,
    }
}

/// The values the rasterizer must keep for `program`'s `.in` bindings.
fn kept_for(program: &Program) -> Kept {
    let components = program
        .bindings
        .iter()
        .filter(|b| b.kind == BindingKind::In)
        .flat_map(|b| (0..b.count as usize).filter_map(|k| component(&b.name, k)));
    components.fold(Kept::NONE, |kept, c| kept.union(Kept::component(c)))
}

/// Component `k` of varying `name` of each fragment of `fragments`, into `out`.
fn fill_varying(out: &mut [f32], fragments: FragmentSlice, name: &str, k: usize) {
    fn fill(out: &mut [f32], values: impl Iterator<Item = f32>) {
        for (x, v) in out.iter_mut().zip(values) {
            *x = v;
        }
    }
    match varying(name) {
        Some((_, Source::Interpolated(first))) => {
            // `kept_for` kept every component a binding names.
            if let Some(values) = fragments.component(first + k) {
                out.copy_from_slice(values);
            }
        }
        Some((_, Source::Screen)) if k == 0 => fill(out, fragments.pos.iter().map(|p| f32::from(p.x) + 0.5)),
        Some((_, Source::Screen)) => fill(out, fragments.pos.iter().map(|p| f32::from(p.y) + 0.5)),
        // `bind` takes only the names of `VARYINGS`.
        None => {}
    }
}

/// The camera a light's shadow map is rendered from.
pub fn shadow_camera(light: &Light) -> Option<(Camera, Mat4)> {
    let sm = light.shadow_map.as_ref()?;
    let up = |d: Vec3| if d.cross(Vec3::Y).length() < 1e-3 { Vec3::Z } else { Vec3::Y };
    let view_proj = match light.kind {
        LightKind::Directional => {
            let d = light.direction;
            let eye = light.position - d * (sm.far * 0.5);
            let view = Mat4::look_at_rh(eye, light.position, up(d));
            let h = sm.extent / 2.0;
            Mat4::orthographic_rh(-h, h, -h, h, sm.near, sm.far) * view
        }
        LightKind::Spot | LightKind::Point => {
            let d = if light.kind == LightKind::Spot { light.cone_direction } else { light.direction };
            let view = Mat4::look_at_rh(light.position, light.position + d, up(d));
            Mat4::perspective_rh(sm.extent.to_radians(), 1.0, sm.near, sm.far) * view
        }
    };
    Some((Camera { view_proj, width: sm.size, height: sm.size }, view_proj))
}

/// A scene property a `.const` binding may name, with the lights it refers to.
fn scene_constant(scene: &Scene, name: &str) -> Option<(Vec<f32>, Option<usize>)> {
    match name {
        "ambientLight" => return Some((scene.ambient_light.to_array().to_vec(), None)),
        "eyePosition" => return Some((scene.eye_position.to_array().to_vec(), None)),
        _ => {}
    }
    let digits = name.len() - name.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    let (prop, index) = name.split_at(name.len() - digits);
    let k: usize = if index.is_empty() { 0 } else { index.parse().ok()? };
    let l = scene.lights.get(k)?;
    let v = match prop {
        "lightDirection" => l.direction.to_array().to_vec(),
        "lightPosition" => l.position.to_array().to_vec(),
        "coneDirection" => l.cone_direction.to_array().to_vec(),
        "cosInnerCone" => vec![l.cos_inner_cone],
        "cosOuterCone" => vec![l.cos_outer_cone],
        "diffuseLight" => l.diffuse_light.to_array().to_vec(),
        "specularLight" => l.specular_light.to_array().to_vec(),
        "lightViewProj" => shadow_camera(l)?.1.to_cols_array().to_vec(),
        _ => return None,
    };
    Some((v, Some(k)))
}

/// Shadow maps the scene's materials sample, by light.
fn needed_shadow_maps(scene: &Scene, programs: &[Option<Program>]) -> Vec<bool> {
    let mut need = vec![false; scene.lights.len()];
    for (m, p) in scene.materials.iter().zip(programs) {
        if p.is_some() {
            for (_, t) in &m.textures {
                if let TextureSource::ShadowMap(k) = t {
                    need[*k] = true;
                }
            }
        }
    }
    need
}

/// Assembles the used programs, renders what they need, rasterizes and binds every draw.
pub fn prepare(scene: &Scene, options: &RenderOptions) -> Result<Prepared, String> {
    prepare_on(scene, options, None)
}

/// [`prepare`], rasterizing (depth passes and fragments) by bands of rows on
/// `pool`'s threads; the result is the same whatever the pool.
pub fn prepare_on(
    scene: &Scene,
    options: &RenderOptions,
    pool: Option<&rayon::ThreadPool>,
) -> Result<Prepared, String> {
    prepare_with(scene, options, pool, Values::Copied)
}

/// [`prepare`] with every fragment keeping every interpolated value
/// ([`Kept::ALL`]), bound or not: what an independent reference of the
/// lighting (`shadercore_reference::scenes`) reads. The batches are the same.
pub fn prepare_keeping_all(scene: &Scene, options: &RenderOptions) -> Result<Prepared, String> {
    prepare_with(scene, options, None, Values::KeptAll)
}

/// [`prepare_on`] for shading and compositing only: the batches take the
/// fragments' value columns as they are instead of copies, so the draws'
/// fragments keep their positions and nothing else
/// ([`Fragments::drop_values`]). The batches are the same as
/// [`prepare_on`]'s.
pub fn prepare_to_shade_on(
    scene: &Scene,
    options: &RenderOptions,
    pool: Option<&rayon::ThreadPool>,
) -> Result<Prepared, String> {
    prepare_with(scene, options, pool, Values::Taken)
}

/// What becomes of the fragments' interpolated values when a draw is bound.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Values {
    /// The bound ones are kept, and copied into the batch.
    Copied,
    /// The bound ones become the batch's inputs; the fragments keep none.
    Taken,
    /// Every one is kept, bound or not; the bound ones are copied.
    KeptAll,
}

fn prepare_with(
    scene: &Scene,
    options: &RenderOptions,
    pool: Option<&rayon::ThreadPool>,
    values: Values,
) -> Result<Prepared, String> {
    let mut modelled = Vec::new();
    // Only materials some mesh uses are compiled.
    let mut programs: Vec<Option<Program>> = vec![None; scene.materials.len()];
    for d in &scene.meshes {
        if programs[d.material].is_none() {
            let m = &scene.materials[d.material];
            let path = m.program_path.display().to_string();
            let src = std::fs::read_to_string(&m.program_path)
                .map_err(|e| format!("{}: {}: cannot read its program {path}: {e}", scene.file, m.path))?;
            let a = shadercore_isa::assemble(&path, &src)
                .map_err(|d| format!("{}: {}: its program {path} does not assemble:\n{d}", scene.file, m.path))?;
            programs[d.material] = Some(a.program);
        }
    }
    let options_raster = options.raster;
    let meshes: Vec<&crate::mesh::Mesh> = scene.meshes.iter().map(|m| &m.mesh).collect();
    let mut shadow_maps: Vec<Option<Texture>> = vec![None; scene.lights.len()];
    for (k, need) in needed_shadow_maps(scene, &programs).into_iter().enumerate() {
        if !need {
            continue;
        }
        let light = &scene.lights[k];
        let Some((cam, _)) = shadow_camera(light) else {
            return Err(format!(
                "{}: a material samples the shadow map of light {k}, which has no \"shadow_map\"",
                scene.file
            ));
        };
        let depth =
            raster::depth_prepass_on(&meshes, &cam, &RasterOptions { cull_back_faces: false, ..options_raster }, pool);
        let t = Texture::depth(cam.width, cam.height, &depth.depth).map_err(|e| e.to_string())?;
        modelled.push(format!("shadow map of light {k} ({}x{} depth pass)", cam.width, cam.height));
        shadow_maps[k] = Some(t);
    }
    let camera = Camera { view_proj: scene.camera.view_proj(), width: scene.camera.width, height: scene.camera.height };
    let depth: DepthBuffer = raster::depth_prepass_on(&meshes, &camera, &options_raster, pool);
    modelled.push(format!(
        "rasterizer ({}x{}, {} interpolation, early depth test after a depth pre-pass)",
        camera.width,
        camera.height,
        if options_raster.affine { "affine" } else { "perspective-correct" }
    ));
    let mut raster_stats = RasterStats::default();
    let mut draws = Vec::new();
    let mut lights_used = std::collections::BTreeSet::new();
    // Every draw rasterized before any is bound, so that the depth buffer is
    // freed before the bound columns (when copied) and the outputs are
    // allocated, which then take its memory.
    let rasterized: Vec<Fragments> = scene
        .meshes
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let kept = match values {
                Values::KeptAll => Kept::ALL,
                _ => programs[d.material].as_ref().map_or(Kept::NONE, kept_for),
            };
            raster::rasterize_kept(&d.mesh, i as u32, &camera, &depth, &options_raster, kept, &mut raster_stats, pool)
        })
        .collect();
    drop(depth);
    for ((i, d), mut fragments) in scene.meshes.iter().enumerate().zip(rasterized) {
        let program = programs[d.material].as_ref().ok_or("internal error: a draw's program was not compiled")?;
        let take = values == Values::Taken;
        let bound = bind(scene, d.material, program, &shadow_maps, &mut fragments, take, &mut lights_used, pool);
        if take {
            fragments.drop_values();
        }
        let batch = bound.map_err(|e| {
            let m = &scene.materials[d.material];
            let name = if m.name.is_empty() { String::new() } else { format!(" (\"{}\")", m.name) };
            format!("{}: {}{name}: {e}", scene.file, m.path)
        })?;
        draws.push(Draw { mesh: i, material: d.material, fragments, batch });
    }
    if !lights_used.is_empty() {
        let list: Vec<String> = lights_used.iter().map(|k| k.to_string()).collect();
        modelled.push(format!("lights used: {} (of {} in the scene)", list.join(", "), scene.lights.len()));
    }
    let mut textured = std::collections::BTreeSet::new();
    for d in &draws {
        for (i, t) in d.batch.textures.iter().enumerate() {
            if let Some(t) = t {
                textured.insert((d.material, i, t.width(), t.height(), format!("{:?}", t.kind())));
            }
        }
    }
    if textured.is_empty() {
        modelled.push("no texture unit (no program samples)".into());
    }
    for (m, i, w, h, kind) in textured {
        modelled.push(format!("texture unit: material {m} t{i} ({w}x{h} {kind})"));
    }
    Ok(Prepared {
        programs,
        shadow_maps,
        draws,
        raster: raster_stats,
        modelled,
        width: camera.width,
        height: camera.height,
    })
}

/// Binds one draw's fragments and its material to the program's registers;
/// with `take`, the fragments' value columns become the inputs themselves.
#[allow(clippy::too_many_arguments)]
fn bind(
    scene: &Scene,
    material: usize,
    program: &Program,
    shadow_maps: &[Option<Texture>],
    fragments: &mut Fragments,
    take: bool,
    lights_used: &mut std::collections::BTreeSet<usize>,
    pool: Option<&rayon::ThreadPool>,
) -> Result<Batch, String> {
    let mat = &scene.materials[material];
    let pname = mat.program_path.display();
    let mut batch = Batch::new(fragments.len());
    // Inputs: every v the program reads must be named by an `.in`.
    let mut bound_inputs = [false; 16];
    // (register, varying, component) of each input column, filled below (on `pool`'s threads).
    let mut columns: Vec<(usize, &str, usize)> = Vec::new();
    for b in program.bindings.iter().filter(|b| b.kind == BindingKind::In) {
        let Some((count, _)) = varying(&b.name) else {
            let names: Vec<&str> = VARYINGS.iter().map(|v| v.0).collect();
            return Err(format!(
                "{pname} binds {} to '{}', which is not a varying the rasterizer provides (it provides {})",
                b,
                b.name,
                names.join(", ")
            ));
        };
        if b.count as usize != count {
            return Err(format!("{pname}: '{}' has {count} components, but `{b}` binds {} registers", b.name, b.count));
        }
        for k in 0..count {
            columns.push((b.first as usize + k, b.name.as_str(), k));
            bound_inputs[b.first as usize + k] = true;
        }
    }
    // With `take`, a value the fragments hold as a column (in the draw's
    // order, as the batch wants it) and only one register binds becomes that
    // register's input as it is; the others are filled below.
    let component_of = |&(_, name, k): &(usize, &str, usize)| component(name, k);
    let mut inputs: Vec<Option<Vec<f32>>> = Vec::with_capacity(columns.len());
    for col in &columns {
        let once = |c| columns.iter().filter(|other| component_of(other) == Some(c)).count() == 1;
        inputs.push(component_of(col).filter(|&c| take && once(c)).and_then(|c| fragments.take_component(c)));
    }
    let fragments = &*fragments;
    // By spans of fragments, on `pool`'s threads.
    const SPAN: usize = 1 << 13;
    let n = fragments.len();
    let to_fill: Vec<(usize, &str, usize)> =
        columns.iter().zip(&inputs).filter(|(_, taken)| taken.is_none()).map(|(&c, _)| c).collect();
    let mut filled: Vec<Vec<f32>> = to_fill.iter().map(|_| vec![0.0f32; n]).collect();
    let mut helpers = vec![false; n];
    {
        let mut column_spans: Vec<std::slice::ChunksMut<f32>> = filled.iter_mut().map(|c| c.chunks_mut(SPAN)).collect();
        // (first fragment, its helper flags, its slice of each column)
        type Span<'a> = (usize, &'a mut [bool], Vec<&'a mut [f32]>);
        let spans: Vec<Span> = helpers
            .chunks_mut(SPAN)
            .enumerate()
            .map(|(k, h)| (k * SPAN, h, column_spans.iter_mut().map(|c| c.next().unwrap_or_default()).collect()))
            .collect();
        let fill = |(start, helpers, mut outs): (usize, &mut [bool], Vec<&mut [f32]>)| {
            let mut at = 0;
            for piece in fragments.slices(start..start + helpers.len()) {
                for (h, p) in helpers[at..].iter_mut().zip(piece.pos) {
                    *h = p.helper;
                }
                for (out, &(_, name, k)) in outs.iter_mut().zip(&to_fill) {
                    fill_varying(&mut out[at..at + piece.len()], piece, name, k);
                }
                at += piece.len();
            }
        };
        raster::map_bands(pool, spans, fill);
    }
    batch.quad_helpers = Some(helpers);
    let mut filled = filled.into_iter();
    for (&(r, _, _), taken) in columns.iter().zip(inputs) {
        batch.inputs[r] = taken.or_else(|| filled.next());
    }
    for v in program.read_inputs() {
        if !bound_inputs[v as usize] {
            return Err(format!("{pname} reads v{v}, but no `.in` directive binds it to a varying"));
        }
    }
    // Constants: every `.const` name resolves in the material, then the scene and its lights.
    let mut constants = vec![0.0f32; program.constants_used() as usize];
    let mut bound = vec![false; constants.len()];
    for b in program.bindings.iter().filter(|b| b.kind == BindingKind::Const) {
        let values = match mat.constants.iter().find(|(n, _)| *n == b.name) {
            Some((_, v)) => v.clone(),
            None => match scene_constant(scene, &b.name) {
                Some((v, light)) => {
                    if let Some(k) = light {
                        lights_used.insert(k);
                    }
                    v
                }
                None => {
                    let have: Vec<&str> = mat.constants.iter().map(|(n, _)| n.as_str()).collect();
                    return Err(format!(
                        "{pname} binds {} to '{}', but the material has no constant '{}' (it has: {}) and no scene or light \
                         property has that name",
                        b.kind.register_name(b.first),
                        b.name,
                        b.name,
                        if have.is_empty() { "none".to_string() } else { have.join(", ") }
                    ));
                }
            },
        };
        if values.len() != b.count as usize {
            return Err(format!(
                "{pname} binds {} registers to '{}', but it has {} values",
                b.count,
                b.name,
                values.len()
            ));
        }
        let end = (b.first as usize + values.len()).max(constants.len());
        constants.resize(end, 0.0);
        bound.resize(end, false);
        for (k, x) in values.into_iter().enumerate() {
            constants[b.first as usize + k] = x;
            bound[b.first as usize + k] = true;
        }
    }
    if let Some(i) = (0..program.constants_used() as usize).find(|&i| !bound[i] && reads_constant(program, i)) {
        return Err(format!("{pname} reads cb0[{i}], but no `.const` directive names it"));
    }
    batch.constants = constants;
    // Textures and samplers, by binding name or by register.
    for (t, s) in program.texture_uses() {
        let tname = program.binding_for(BindingKind::Tex, t as u16).map(|b| b.name.clone()).unwrap_or(format!("t{t}"));
        let source =
            mat.textures.iter().find(|(n, _)| *n == tname || *n == format!("t{t}")).map(|(_, s)| s).ok_or_else(
                || format!("{pname} samples t{t} ('{tname}'), but the material has no texture '{tname}'"),
            )?;
        batch.textures[t as usize] = Some(match source {
            TextureSource::Texture(tex) => tex.clone(),
            TextureSource::ShadowMap(k) => {
                lights_used.insert(*k);
                shadow_maps[*k]
                    .clone()
                    .ok_or_else(|| format!("internal error: the shadow map of light {k} was not rendered"))?
            }
        });
        let sname =
            program.binding_for(BindingKind::Sampler, s as u16).map(|b| b.name.clone()).unwrap_or(format!("s{s}"));
        let sampler = mat
            .samplers
            .iter()
            .find(|(n, _)| *n == sname || *n == format!("s{s}"))
            .map(|(_, s)| *s)
            .unwrap_or_default();
        batch.samplers[s as usize] = Some(sampler);
    }
    Ok(batch)
}

fn reads_constant(program: &Program, i: usize) -> bool {
    use shadercore_isa::{Operand, OperandKind, Src, SrcBase};
    program.instructions.iter().any(|ins| {
        ins.opcode.operands().iter().zip(&ins.operands).any(|(k, o)| match o {
            Operand::Src(Src { base: SrcBase::Const(c), .. }) => {
                let w = if *k == OperandKind::Src3 { 3 } else { 1 };
                (*c as usize..*c as usize + w).contains(&i)
            }
            _ => false,
        })
    })
}

/// Shades every draw on the core and composes the image.
pub fn render(
    scene: &Scene,
    prepared: &Prepared,
    options: &RenderOptions,
    observer: &mut impl Observer,
) -> Result<Rendered, String> {
    render_on(scene, prepared, options, observer, None)
}

/// [`render`], shading each draw's groups on `pool`'s threads in functional
/// mode (the cycle model is one core, so it runs on this thread). The image
/// and statistics are bit-identical whatever the thread count. In cycle mode
/// the observer is told [`Observer::draw`]`(k)` before draw `k`'s run.
pub fn render_on(
    scene: &Scene,
    prepared: &Prepared,
    options: &RenderOptions,
    observer: &mut impl Observer,
    pool: Option<&rayon::ThreadPool>,
) -> Result<Rendered, String> {
    let Shading { outputs, stats, cycle } = shade_on(scene, prepared, options, observer, pool)?;
    let (image, covered) = compose_on(scene, prepared, &outputs, pool);
    Ok(Rendered { image, covered, stats, cycle })
}

/// Every draw's outputs and what they cost, before compositing.
pub struct Shading {
    /// Draw k's outputs, `None` for a draw with no fragments.
    pub outputs: Vec<Option<shadercore_core::Outputs>>,
    pub stats: Stats,
    pub cycle: Option<CycleStats>,
}

/// [`render_on`]'s shading, without compositing: what [`compose_on`] and
/// [`compose_rgba8_on`] take.
pub fn shade_on(
    scene: &Scene,
    prepared: &Prepared,
    options: &RenderOptions,
    observer: &mut impl Observer,
    pool: Option<&rayon::ThreadPool>,
) -> Result<Shading, String> {
    let mut stats = Stats::empty(options.run.lanes);
    let mut cycle: Option<CycleStats> = None;
    let mut all_outputs = Vec::with_capacity(prepared.draws.len());
    for (k, d) in prepared.draws.iter().enumerate() {
        if d.fragments.is_empty() {
            all_outputs.push(None);
            continue;
        }
        let program =
            prepared.programs[d.material].as_ref().ok_or("internal error: a draw's program was not compiled")?;
        let kernel = Kernel::compile(program, &d.batch).map_err(|e| format!("{e:?}"))?;
        let name = scene.materials[d.material].program_path.display().to_string();
        let (outputs, s, c) = match &options.cycle {
            None => {
                let r = shadercore_core::run::run_kernel_on(&kernel, &d.batch, &options.run, pool)
                    .map_err(|e| format!("{name}: {e}"))?;
                (r.outputs, r.stats, None)
            }
            Some(cfg) => {
                // What the observer sees next is this draw's (its instructions are its material's program's).
                observer.draw(k);
                let r =
                    run_cycle(&kernel, &d.batch, &options.run, cfg, observer).map_err(|e| format!("{name}: {e}"))?;
                (r.outputs, r.stats, Some(r.cycle))
            }
        };
        stats.merge(&s);
        if let Some(c) = c {
            match &mut cycle {
                None => cycle = Some(c),
                Some(acc) => acc.merge(&c, options.run.lanes, stats.issued, stats.lane_ops),
            }
        }
        all_outputs.push(Some(outputs));
    }
    Ok(Shading { outputs: all_outputs, stats, cycle })
}

/// Composes an image from each draw's outputs (`outputs[k]` for draw k; `None`
/// for a draw with no fragments), as [`render`] does.
pub fn compose(
    scene: &Scene,
    prepared: &Prepared,
    outputs: &[Option<shadercore_core::Outputs>],
) -> (Vec<[f32; 4]>, Vec<bool>) {
    compose_on(scene, prepared, outputs, None)
}

/// [`compose`], each band of rows ([`raster::bands`]) on one of `pool`'s
/// threads: a band walks, draw by draw, the fragments in its rows and writes
/// them, so each pixel is written in the same order whatever the pool.
pub fn compose_on(
    scene: &Scene,
    prepared: &Prepared,
    outputs: &[Option<shadercore_core::Outputs>],
    pool: Option<&rayon::ThreadPool>,
) -> (Vec<[f32; 4]>, Vec<bool>) {
    let (w, h) = (prepared.width as usize, prepared.height as usize);
    // Zeroed (untouched) pages, filled with the background by each band on
    // its thread.
    let mut image = vec![[0.0f32; 4]; w * h];
    let mut covered = vec![false; w * h];
    // The rasterizer's bands when it ran on the same pool; a band walks the
    // fragments of the draws' bands that meet its rows, so each fragment is
    // read once.
    let bands = raster::bands(prepared.height, pool);
    let parts: Vec<_> = bands
        .iter()
        .copied()
        .zip(raster::split_rows(&mut image, w, &bands))
        .zip(raster::split_rows(&mut covered, w, &bands))
        .collect();
    let band = |((rows, image), covered): ((raster::Band, &mut [[f32; 4]]), &mut [bool])| {
        image.fill(scene.background);
        compose_band(prepared, outputs, rows, |p, px| {
            image[p] = px;
            covered[p] = true;
        })
    };
    raster::map_bands(pool, parts, band);
    (image, covered)
}

/// Every draw's visible fragments in rows `rows`, in draw order: `put(p,
/// rgba)` for each, `p` counted from the first pixel of the first row.
#[inline(always)]
fn compose_band(
    prepared: &Prepared,
    outputs: &[Option<shadercore_core::Outputs>],
    rows: raster::Band,
    mut put: impl FnMut(usize, [f32; 4]),
) {
    let w = prepared.width as usize;
    let (y0, y1) = (rows.y0 as usize, rows.y1 as usize);
    for (d, o) in prepared.draws.iter().zip(outputs) {
        let Some(outputs) = o else { continue };
        let chans: [Option<&[f32]>; 4] = std::array::from_fn(|c| outputs.register(c as u8));
        let at = |f: raster::Pos| (usize::from(f.y) - y0) * w + usize::from(f.x);
        // A run at a time, over slices: the fragment iterator's chain, one
        // call a fragment, made two-thread compositing slower than one thread.
        let visible = |f: &raster::Pos, killed: bool| {
            let y = usize::from(f.y);
            y >= y0 && y <= y1 && !f.helper && !killed
        };
        for (first, pos) in d.fragments.runs_in_rows(rows) {
            let run = first..first + pos.len();
            let killed = &outputs.killed[run.clone()];
            if let [Some(r), Some(g), Some(b), Some(a)] = chans {
                // Every channel written: four plain reads a pixel.
                let (r, g, b, a) = (&r[run.clone()], &g[run.clone()], &b[run.clone()], &a[run]);
                for (k, (f, &dead)) in pos.iter().zip(killed).enumerate() {
                    if visible(f, dead) {
                        put(at(*f), [r[k], g[k], b[k], a[k]]);
                    }
                }
            } else {
                // A missing channel reads as 0, alpha as 1.
                for (k, (f, &dead)) in pos.iter().zip(killed).enumerate() {
                    if visible(f, dead) {
                        let px = std::array::from_fn(|c| match chans[c] {
                            Some(v) => v[first + k],
                            None if c == 3 => 1.0,
                            None => 0.0,
                        });
                        put(at(*f), px);
                    }
                }
            }
        }
    }
}

/// [`compose_on`] straight to RGBA8 bytes (row-major, 4 a pixel), each
/// channel as [`shadercore_batch::image::rgba8_into`] converts the float
/// image ([`rgba8_pair`], two pixels at a time), without the float image: a
/// pixel is 4 bytes here where the float image held 16, and the fresh pages
/// cost more than the conversion.
pub fn compose_rgba8_on(
    scene: &Scene,
    prepared: &Prepared,
    outputs: &[Option<shadercore_core::Outputs>],
    pool: Option<&rayon::ThreadPool>,
) -> Vec<u8> {
    let (w, h) = (prepared.width as usize, prepared.height as usize);
    let mut rgba = vec![[0u8; 4]; w * h];
    let bands = raster::bands(prepared.height, pool);
    let parts: Vec<_> = bands.iter().copied().zip(raster::split_rows(&mut rgba, w, &bands)).collect();
    let to_bytes = |pair: [[f32; 4]; 2]| -> [[u8; 4]; 2] { bytemuck::cast(rgba8_pair(pair)) };
    let background = to_bytes([scene.background; 2])[0];
    let band = |(rows, out): (raster::Band, &mut [[u8; 4]])| {
        out.fill(background);
        // One pixel waiting for a second, to convert them together.
        let mut waiting: Option<(usize, [f32; 4])> = None;
        compose_band(prepared, outputs, rows, |p, px| match waiting.take() {
            None => waiting = Some((p, px)),
            Some((q, qx)) => {
                // In this order, so a pixel written twice keeps the later value.
                let [a, b] = to_bytes([qx, px]);
                out[q] = a;
                out[p] = b;
            }
        });
        if let Some((q, qx)) = waiting {
            out[q] = to_bytes([qx, qx])[0];
        }
    };
    raster::map_bands(pool, parts, band);
    bytemuck::cast_vec(rgba)
}
