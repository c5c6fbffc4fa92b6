//! The reference image of a library scene (`programs/lib_*.sasm` with its
//! scene): every visible fragment shaded in f64 by [`crate::lighting`] from
//! the same rasterized varyings, the material's constants and the lights.
//! Used by the scene tests and by `shadercore tradeoff`.

use crate::filter::TexRef;
use crate::lighting::{self, Environment, Light, LightKind, Shaded, Surface};
use crate::texture as rtex;
use glam::{DMat4, DVec2, DVec3, DVec4};
use shadercore_scene::render::{self, Prepared};
use shadercore_scene::scene::{self, Material, Scene, TextureSource};

fn d3(v: glam::Vec3) -> DVec3 {
    v.as_dvec3()
}

fn constant<'a>(m: &'a Material, name: &str) -> Option<&'a [f32]> {
    m.constants.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_slice())
}

fn vec3_of(m: &Material, name: &str) -> DVec3 {
    match constant(m, name) {
        Some(v) => {
            assert_eq!(v.len(), 3, "{}: constant '{name}' is not three numbers", m.path);
            DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
        }
        None => DVec3::ZERO,
    }
}

fn scalar_of(m: &Material, name: &str) -> f64 {
    constant(m, name).map(|v| v[0] as f64).unwrap_or(0.0)
}

fn surface(m: &Material) -> Surface {
    Surface {
        ambient_color: vec3_of(m, "ambientColor"),
        diffuse_color: vec3_of(m, "diffuseColor"),
        specular_color: vec3_of(m, "specularColor"),
        specular_power: scalar_of(m, "specularPower"),
    }
}

fn light(l: &scene::Light) -> Light {
    Light {
        kind: match l.kind {
            scene::LightKind::Directional => LightKind::Directional,
            scene::LightKind::Point => LightKind::Point,
            scene::LightKind::Spot => LightKind::Spot,
        },
        direction: d3(l.direction),
        position: d3(l.position),
        cone_direction: d3(l.cone_direction),
        cos_inner_cone: l.cos_inner_cone as f64,
        cos_outer_cone: l.cos_outer_cone as f64,
        diffuse_light: d3(l.diffuse_light),
        specular_light: d3(l.specular_light),
    }
}

fn environment(s: &Scene) -> Environment {
    Environment { ambient_light: d3(s.ambient_light), eye_position: d3(s.eye_position) }
}

/// A material's texture and sampler by binding name, for the reference.
fn texture_of(
    m: &Material,
    tex: &str,
    sampler: &str,
) -> Result<(shadercore_texture::Texture, shadercore_texture::Sampler), String> {
    let t = match m.textures.iter().find(|(n, _)| n == tex) {
        Some((_, TextureSource::Texture(t))) => t.clone(),
        _ => return Err(format!("{}: the reference needs a texture '{tex}', and the material has none", m.path)),
    };
    let s = m.samplers.iter().find(|(n, _)| n == sampler).map(|(_, s)| *s).unwrap_or_default();
    Ok((t, s))
}

/// What the reference needs to shade one material.
enum Model {
    Ambient,
    Lambert,
    Phong,
    BlinnPhong,
    Spot,
    MultiLight,
    Textured { tex: rtex::Texture, sampler: rtex::Sampler },
    Procedural { a: DVec3, b: DVec3 },
    NormalMap { tex: rtex::Texture, sampler: rtex::Sampler },
    EnvMap { tex: rtex::Texture, sampler: rtex::Sampler },
    Shadow { view_proj: DMat4, bias: f64, depth: shadercore_texture::Texture, sampler: rtex::Sampler },
    Branchy,
}

fn model(scene: &Scene, prepared: &Prepared, m: &Material) -> Result<Model, String> {
    let stem = m.program_path.file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string();
    let reference = |tex: &str, sampler: &str| {
        let (t, s) = texture_of(m, tex, sampler)?;
        Ok::<_, String>((rtex::Texture::from_texture(&t, s.uses_mips()), rtex::Sampler::from(&s)))
    };
    Ok(match stem.as_str() {
        "lib_ambient" => Model::Ambient,
        "lib_lambert" => Model::Lambert,
        "lib_phong" => Model::Phong,
        "lib_blinn_phong" => Model::BlinnPhong,
        "lib_spot" => Model::Spot,
        "lib_multi_light" => Model::MultiLight,
        "lib_textured_diffuse" => {
            let (tex, sampler) = reference("myTex", "mySamp")?;
            Model::Textured { tex, sampler }
        }
        "lib_procedural" => Model::Procedural { a: vec3_of(m, "checkerColorA"), b: vec3_of(m, "checkerColorB") },
        "lib_normal_map" => {
            let (tex, sampler) = reference("normalMap", "normalSampler")?;
            Model::NormalMap { tex, sampler }
        }
        "lib_env_map" => {
            let (tex, sampler) = reference("envMap", "envSampler")?;
            Model::EnvMap { tex, sampler }
        }
        "lib_shadow" => {
            let k = match m.textures.iter().find(|(n, _)| n == "shadowMap") {
                Some((_, TextureSource::ShadowMap(k))) => *k,
                _ => return Err(format!("{}: the reference needs 'shadowMap' to be a light's shadow map", m.path)),
            };
            // The program binds lightViewProj (no suffix: light 0) and the map of light k.
            if k != 0 {
                return Err(format!("{}: lib_shadow reads light 0's matrix, so it must sample light 0's map", m.path));
            }
            let light = scene.lights.get(k).ok_or_else(|| format!("{}: no light {k}", m.path))?;
            let (_, vp) =
                render::shadow_camera(light).ok_or_else(|| format!("{}: light {k} has no shadow map", m.path))?;
            let view_proj = DMat4::from_cols_array(&vp.to_cols_array().map(f64::from));
            let depth = prepared
                .shadow_maps
                .get(k)
                .cloned()
                .flatten()
                .ok_or_else(|| format!("{}: the shadow map of light {k} was not rendered", m.path))?;
            let s = m.samplers.iter().find(|(n, _)| n == "shadowSampler").map(|(_, s)| *s).unwrap_or_default();
            if s.compare.is_none() {
                return Err(format!("{}: the reference needs 'shadowSampler' to be a comparison sampler", m.path));
            }
            Model::Shadow { view_proj, bias: scalar_of(m, "shadowBias"), depth, sampler: rtex::Sampler::from(&s) }
        }
        "lib_branchy" => Model::Branchy,
        other => {
            return Err(format!(
                "{}: the f64 reference knows only the shader library (lib_*.sasm), not '{other}'",
                m.path
            ))
        }
    })
}

/// The reference image: per pixel, the shading of the last non-helper
/// fragment that covers it (draw order), `None` where nothing does.
pub fn reference_image(scene: &Scene, prepared: &Prepared) -> Result<Vec<Option<Shaded>>, String> {
    let (w, h) = (prepared.width as usize, prepared.height as usize);
    let mut image: Vec<Option<Shaded>> = vec![None; w * h];
    let env = environment(scene);
    let lights: Vec<Light> = scene.lights.iter().map(light).collect();
    let mut models: Vec<Option<Model>> = (0..scene.materials.len()).map(|_| None).collect();
    for draw in &prepared.draws {
        let m = &scene.materials[draw.material];
        let md = match &mut models[draw.material] {
            Some(md) => md,
            slot => slot.insert(model(scene, prepared, m)?),
        };
        let needs = match md {
            Model::Ambient | Model::EnvMap { .. } => 0,
            Model::MultiLight => 3,
            _ => 1,
        };
        if lights.len() < needs {
            return Err(format!("{}: the reference needs {needs} light(s), the scene has {}", m.path, lights.len()));
        }
        if draw.fragments.kept() != shadercore_scene::raster::Kept::ALL {
            return Err(format!(
                "{}: the reference reads every interpolated value; prepare the scene with render::prepare_keeping_all",
                m.path
            ));
        }
        let surf = surface(m);
        let frags: Vec<_> = draw.fragments.iter().collect();
        assert_eq!(frags.len() % 4, 0, "fragments come in quads of 4");
        for (i, f) in frags.iter().enumerate() {
            if f.helper {
                continue;
            }
            let rf = lighting::Fragment::from_f32(
                f.world_pos.to_array(),
                f.normal.to_array(),
                f.uv.to_array(),
                f.tangent.to_array(),
            );
            let q = i / 4 * 4;
            let quad_uv: [DVec2; 4] = std::array::from_fn(|k| frags[q + k].uv.as_dvec2());
            let shaded = match md {
                Model::Ambient => lighting::ambient(&surf, &env),
                Model::Lambert => lighting::lambert_directional(&rf, &surf, &env, &lights[0]),
                Model::Phong => lighting::phong_point(&rf, &surf, &env, &lights[0]),
                Model::BlinnPhong => lighting::blinn_phong_point(&rf, &surf, &env, &lights[0]),
                Model::Spot => lighting::spot(&rf, &surf, &env, &lights[0]),
                Model::MultiLight => lighting::multi_light(&rf, &surf, &env, &lights[..3]),
                Model::Textured { tex, sampler } => lighting::textured_diffuse(&rf, quad_uv, &lights[0], tex, sampler),
                Model::Procedural { a, b } => lighting::procedural_checker(&rf, *a, *b, &env, &lights[0]),
                Model::NormalMap { tex, sampler } => {
                    lighting::normal_mapped(&rf, quad_uv, &surf, &env, &lights[0], tex, sampler)
                }
                Model::EnvMap { tex, sampler } => lighting::environment_mapped(&rf, &surf, &env, tex, sampler),
                Model::Shadow { view_proj, bias, depth, sampler } => {
                    let map = TexRef::new(depth.width(), depth.height(), depth.texels());
                    lighting::shadow_mapped(&rf, &surf, &env, &lights[0], view_proj, *bias, map, sampler)
                }
                Model::Branchy => lighting::branchy(&rf, &surf, &lights[0]),
            };
            image[f.y as usize * w + f.x as usize] = Some(shaded);
        }
    }
    Ok(image)
}

// ---------------------------------------------------------------------------
// The comparison.

/// One pixel's error: the distance of the clamped simulator value from the
/// clamped reference interval, the largest over the four channels.
pub fn pixel_error(sim: [f32; 4], r: &Shaded) -> f64 {
    (0..4)
        .map(|c| {
            let s = sim[c] as f64;
            if s.is_nan() {
                return f64::INFINITY;
            }
            let s = s.clamp(0.0, 1.0);
            let (lo, hi) = (r.lo[c].clamp(0.0, 1.0), r.hi[c].clamp(0.0, 1.0));
            if s < lo {
                lo - s
            } else if s > hi {
                s - hi
            } else {
                0.0
            }
        })
        .fold(0.0, f64::max)
}

pub fn show(c: [f32; 4]) -> String {
    format!("({:.5}, {:.5}, {:.5}, {:.5})", c[0], c[1], c[2], c[3])
}

pub fn show_ref(r: &Shaded) -> String {
    let f = |v: DVec4| format!("({:.5}, {:.5}, {:.5}, {:.5})", v.x, v.y, v.z, v.w);
    if r.lo == r.hi {
        f(r.lo)
    } else {
        format!("{}..{}", f(r.lo), f(r.hi))
    }
}
