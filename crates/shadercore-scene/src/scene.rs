//! The scene file (JSON): camera, lights, materials and meshes, as in the
//! lecture's summary of surface, light and scene properties. Every error names
//! the file and the JSON path.

use crate::mesh::{self, Mesh};
use glam::{EulerRot, Mat4, Quat, Vec3};
use serde_json::Value;
use shadercore_batch::json::{self, At, JsonError};
use std::path::{Path, PathBuf};

/// The largest image side a scene may ask for.
pub const MAX_IMAGE_SIDE: u64 = 8192;

#[derive(Clone, Debug, PartialEq)]
pub enum Projection {
    /// Vertical field of view in degrees.
    Perspective { fov_y: f32 },
    /// Height of the view volume in world units.
    Orthographic { height: f32 },
}

#[derive(Clone, Debug, PartialEq)]
pub struct CameraDesc {
    pub projection: Projection,
    pub position: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    pub near: f32,
    pub far: f32,
    pub width: u32,
    pub height: u32,
}

impl CameraDesc {
    pub fn view_proj(&self) -> Mat4 {
        let aspect = self.width as f32 / self.height as f32;
        let view = Mat4::look_at_rh(self.position, self.target, self.up);
        let proj = match self.projection {
            Projection::Perspective { fov_y } => Mat4::perspective_rh(fov_y.to_radians(), aspect, self.near, self.far),
            Projection::Orthographic { height } => {
                let (h, w) = (height / 2.0, height * aspect / 2.0);
                Mat4::orthographic_rh(-w, w, -h, h, self.near, self.far)
            }
        };
        proj * view
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightKind {
    Directional,
    Point,
    Spot,
}

/// A light, with the lecture's properties. Vectors are in world coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct Light {
    pub kind: LightKind,
    /// Directional: the direction the light travels (normalized).
    pub direction: Vec3,
    pub position: Vec3,
    /// Spot: the cone's axis (normalized).
    pub cone_direction: Vec3,
    pub cos_inner_cone: f32,
    pub cos_outer_cone: f32,
    pub diffuse_light: Vec3,
    pub specular_light: Vec3,
    /// A shadow map is rendered from this light when a material samples it.
    pub shadow_map: Option<ShadowMapDesc>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ShadowMapDesc {
    pub size: u32,
    /// Perspective (point and spot lights): field of view in degrees; orthographic (directional): view height.
    pub extent: f32,
    pub near: f32,
    pub far: f32,
}

/// What a material's texture binding holds.
#[derive(Clone, Debug)]
pub enum TextureSource {
    /// A texture as in a batch file.
    Texture(shadercore_texture::Texture),
    /// The depth map rendered from light `k`.
    ShadowMap(usize),
}

#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    pub program_path: PathBuf,
    /// Named constants (each a list of numbers).
    pub constants: Vec<(String, Vec<f32>)>,
    /// By binding name (or `tN`).
    pub textures: Vec<(String, TextureSource)>,
    /// By binding name (or `sN`).
    pub samplers: Vec<(String, shadercore_texture::Sampler)>,
    /// The JSON path of this material, for messages.
    pub path: String,
}

#[derive(Clone, Debug)]
pub struct MeshDesc {
    /// Already in world space.
    pub mesh: Mesh,
    pub material: usize,
    pub path: String,
}

#[derive(Clone, Debug)]
pub struct Scene {
    pub file: String,
    pub camera: CameraDesc,
    pub background: [f32; 4],
    pub ambient_light: Vec3,
    pub eye_position: Vec3,
    pub lights: Vec<Light>,
    pub materials: Vec<Material>,
    pub meshes: Vec<MeshDesc>,
}

fn vec3(at: &At, v: &Value) -> Result<Vec3, JsonError> {
    let a = at.f32_array(v, Some(3))?;
    if a.iter().any(|x| !x.is_finite()) {
        return Err(at.err("expected three finite numbers"));
    }
    Ok(Vec3::new(a[0], a[1], a[2]))
}

fn number(at: &At, v: &Value, range: std::ops::RangeInclusive<f32>) -> Result<f32, JsonError> {
    let x = at.f32(v)?;
    if !range.contains(&x) {
        return Err(at.err(format!("expected a number in {}..={}, found {x}", range.start(), range.end())));
    }
    Ok(x)
}

fn required<'v>(at: &At, map: &'v serde_json::Map<String, Value>, key: &str) -> Result<&'v Value, JsonError> {
    map.get(key).ok_or_else(|| at.err(format!("missing \"{key}\"")))
}

pub fn load_scene(path: &Path) -> Result<Scene, JsonError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| JsonError {
        file: file.clone(),
        path: String::new(),
        message: format!("cannot read the scene: {e}"),
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_scene(&file, &text, &base)
}

pub fn parse_scene(file: &str, text: &str, base: &Path) -> Result<Scene, JsonError> {
    let root = json::parse(file, text)?;
    let at = At::root(file);
    let top =
        at.object(&root, &["camera", "background", "ambientLight", "eyePosition", "lights", "materials", "meshes"])?;
    let camera = parse_camera(&at.field("camera"), required(&at, top, "camera")?)?;
    let background = match top.get("background") {
        None => [0.0, 0.0, 0.0, 1.0],
        Some(v) => {
            let a = at.field("background");
            let c = a.f32_array(v, None)?;
            match c.len() {
                3 => [c[0], c[1], c[2], 1.0],
                4 => [c[0], c[1], c[2], c[3]],
                n => return Err(a.err(format!("expected [r, g, b] or [r, g, b, a], found {n} numbers"))),
            }
        }
    };
    let ambient_light =
        top.get("ambientLight").map(|v| vec3(&at.field("ambientLight"), v)).transpose()?.unwrap_or(Vec3::ZERO);
    let eye_position =
        top.get("eyePosition").map(|v| vec3(&at.field("eyePosition"), v)).transpose()?.unwrap_or(camera.position);
    let mut lights = Vec::new();
    if let Some(v) = top.get("lights") {
        let la = at.field("lights");
        for (i, l) in la.array(v)?.iter().enumerate() {
            lights.push(parse_light(&la.index(i), l)?);
        }
    }
    let mut materials = Vec::new();
    let ma = at.field("materials");
    for (i, m) in ma.array(required(&at, top, "materials")?)?.iter().enumerate() {
        materials.push(parse_material(&ma.index(i), m, base, lights.len())?);
    }
    let mut meshes = Vec::new();
    let mesh_at = at.field("meshes");
    for (i, m) in mesh_at.array(required(&at, top, "meshes")?)?.iter().enumerate() {
        meshes.push(parse_mesh(&mesh_at.index(i), m, base, &materials)?);
    }
    Ok(Scene { file: file.to_string(), camera, background, ambient_light, eye_position, lights, materials, meshes })
}

fn parse_camera(at: &At, v: &Value) -> Result<CameraDesc, JsonError> {
    let m =
        at.object(v, &["type", "fov", "height_world", "position", "target", "up", "near", "far", "width", "height"])?;
    let kind = m
        .get("type")
        .map(|t| at.field("type").string(t, &["perspective", "orthographic"]))
        .transpose()?
        .unwrap_or("perspective");
    let projection = if kind == "perspective" {
        Projection::Perspective {
            fov_y: m.get("fov").map(|f| number(&at.field("fov"), f, 1.0..=179.0)).transpose()?.unwrap_or(60.0),
        }
    } else {
        let h =
            m.get("height_world").map(|f| number(&at.field("height_world"), f, 1e-6..=1e6)).transpose()?.unwrap_or(2.0);
        Projection::Orthographic { height: h }
    };
    let position = vec3(&at.field("position"), required(at, m, "position")?)?;
    let target = m.get("target").map(|t| vec3(&at.field("target"), t)).transpose()?.unwrap_or(Vec3::ZERO);
    let up = m.get("up").map(|t| vec3(&at.field("up"), t)).transpose()?.unwrap_or(Vec3::Y);
    if (target - position).length() < 1e-6 {
        return Err(at.field("target").err("the camera's target is its position: no view direction"));
    }
    if (target - position).normalize().cross(up.normalize_or_zero()).length() < 1e-6 {
        return Err(at.field("up").err("\"up\" is parallel to the view direction"));
    }
    let near = m.get("near").map(|f| number(&at.field("near"), f, 1e-6..=1e6)).transpose()?.unwrap_or(0.1);
    let far = m.get("far").map(|f| number(&at.field("far"), f, 1e-6..=1e9)).transpose()?.unwrap_or(100.0);
    if far <= near {
        return Err(at.field("far").err(format!("far ({far}) must be beyond near ({near})")));
    }
    let side = 1..=MAX_IMAGE_SIDE;
    let width = at.field("width").uint(required(at, m, "width")?, side.clone())? as u32;
    let height = at.field("height").uint(required(at, m, "height")?, side)? as u32;
    Ok(CameraDesc { projection, position, target, up, near, far, width, height })
}

fn parse_light(at: &At, v: &Value) -> Result<Light, JsonError> {
    let m = at.object(
        v,
        &[
            "type",
            "direction",
            "position",
            "coneDirection",
            "cosInnerCone",
            "cosOuterCone",
            "diffuseLight",
            "specularLight",
            "shadow_map",
        ],
    )?;
    let kind = match at.field("type").string(required(at, m, "type")?, &["directional", "point", "spot"])? {
        "directional" => LightKind::Directional,
        "point" => LightKind::Point,
        _ => LightKind::Spot,
    };
    let get3 = |k: &str| m.get(k).map(|v| vec3(&at.field(k), v)).transpose();
    let direction = match kind {
        LightKind::Directional => get3("direction")?
            .ok_or_else(|| at.err("missing \"direction\" (a directional light has only a direction)"))?,
        _ => get3("direction")?.unwrap_or(Vec3::NEG_Y),
    };
    let position = match kind {
        LightKind::Directional => get3("position")?.unwrap_or(Vec3::ZERO),
        _ => get3("position")?.ok_or_else(|| at.err("missing \"position\""))?,
    };
    let cone = get3("coneDirection")?.unwrap_or(direction);
    let cos_inner =
        m.get("cosInnerCone").map(|v| number(&at.field("cosInnerCone"), v, -1.0..=1.0)).transpose()?.unwrap_or(0.95);
    let cos_outer =
        m.get("cosOuterCone").map(|v| number(&at.field("cosOuterCone"), v, -1.0..=1.0)).transpose()?.unwrap_or(0.9);
    if kind == LightKind::Spot && (m.get("cosInnerCone").is_none() || m.get("cosOuterCone").is_none()) {
        return Err(at.err("a spot light needs \"cosInnerCone\" and \"cosOuterCone\""));
    }
    for (k, d) in [("direction", direction), ("coneDirection", cone)] {
        if d.length() < 1e-12 {
            return Err(at.field(k).err("a direction cannot be the zero vector"));
        }
    }
    let shadow_map = match m.get("shadow_map") {
        None => None,
        Some(s) => {
            let sa = at.field("shadow_map");
            let sm = sa.object(s, &["size", "fov", "height_world", "near", "far"])?;
            let size = sm.get("size").map(|v| sa.field("size").uint(v, 1..=4096)).transpose()?.unwrap_or(512) as u32;
            let extent = if kind == LightKind::Directional {
                sm.get("height_world")
                    .map(|v| number(&sa.field("height_world"), v, 1e-6..=1e6))
                    .transpose()?
                    .unwrap_or(10.0)
            } else {
                sm.get("fov").map(|v| number(&sa.field("fov"), v, 1.0..=179.0)).transpose()?.unwrap_or(90.0)
            };
            let near = sm.get("near").map(|v| number(&sa.field("near"), v, 1e-6..=1e6)).transpose()?.unwrap_or(0.1);
            let far = sm.get("far").map(|v| number(&sa.field("far"), v, 1e-6..=1e9)).transpose()?.unwrap_or(50.0);
            Some(ShadowMapDesc { size, extent, near, far })
        }
    };
    Ok(Light {
        kind,
        direction: direction.normalize(),
        position,
        cone_direction: cone.normalize(),
        cos_inner_cone: cos_inner,
        cos_outer_cone: cos_outer,
        diffuse_light: get3("diffuseLight")?.unwrap_or(Vec3::ONE),
        specular_light: get3("specularLight")?.unwrap_or(Vec3::ONE),
        shadow_map,
    })
}

fn parse_material(at: &At, v: &Value, base: &Path, lights: usize) -> Result<Material, JsonError> {
    let m = at.object(v, &["name", "program", "constants", "textures", "samplers"])?;
    let name =
        m.get("name").map(|n| at.field("name").string(n, &[]).map(str::to_string)).transpose()?.unwrap_or_default();
    let program = at.field("program").string(required(at, m, "program")?, &[])?;
    let program_path = base.join(program);
    if !program_path.exists() {
        return Err(at.field("program").err(format!("no such file '{}'", program_path.display())));
    }
    let mut constants = Vec::new();
    if let Some(c) = m.get("constants") {
        let ca = at.field("constants");
        let Value::Object(map) = c else { return Err(ca.expected("an object of named constants", c)) };
        for (k, v) in map {
            let values = match v {
                Value::Array(_) => ca.field(k).f32_array(v, None)?,
                _ => vec![ca.field(k).f32(v)?],
            };
            constants.push((k.clone(), values));
        }
    }
    let mut textures = Vec::new();
    if let Some(t) = m.get("textures") {
        let ta = at.field("textures");
        let Value::Object(map) = t else { return Err(ta.expected("an object of textures by binding name", t)) };
        for (k, v) in map {
            let tat = ta.field(k);
            if let Some(sm) = v.get("shadow_map") {
                let i = tat.field("shadow_map").uint(sm, 0..=u32::MAX as u64)? as usize;
                if i >= lights {
                    return Err(tat.field("shadow_map").err(format!("there is no light {i}: the scene has {lights}")));
                }
                textures.push((k.clone(), TextureSource::ShadowMap(i)));
            } else {
                textures
                    .push((k.clone(), TextureSource::Texture(shadercore_batch::parse_texture_value(&tat, v, base)?)));
            }
        }
    }
    let mut samplers = Vec::new();
    if let Some(s) = m.get("samplers") {
        let sa = at.field("samplers");
        let Value::Object(map) = s else { return Err(sa.expected("an object of samplers by binding name", s)) };
        for (k, v) in map {
            samplers.push((k.clone(), shadercore_batch::parse_sampler_value(&sa.field(k), v)?));
        }
    }
    Ok(Material { name, program_path, constants, textures, samplers, path: at.path.clone() })
}

fn parse_transform(at: &At, v: &Value) -> Result<Mat4, JsonError> {
    let m = at.object(v, &["translate", "rotate", "scale", "matrix"])?;
    if let Some(mv) = m.get("matrix") {
        let a = at.field("matrix").f32_array(mv, Some(16))?;
        return Ok(Mat4::from_cols_slice(&a));
    }
    let t = m.get("translate").map(|v| vec3(&at.field("translate"), v)).transpose()?.unwrap_or(Vec3::ZERO);
    let r = m.get("rotate").map(|v| vec3(&at.field("rotate"), v)).transpose()?.unwrap_or(Vec3::ZERO);
    let s = match m.get("scale") {
        None => Vec3::ONE,
        Some(Value::Array(_)) => vec3(&at.field("scale"), &m["scale"])?,
        Some(x) => Vec3::splat(number(&at.field("scale"), x, -1e6..=1e6)?),
    };
    let q = Quat::from_euler(EulerRot::XYZ, r.x.to_radians(), r.y.to_radians(), r.z.to_radians());
    Ok(Mat4::from_scale_rotation_translation(s, q, t))
}

fn parse_mesh(at: &At, v: &Value, base: &Path, materials: &[Material]) -> Result<MeshDesc, JsonError> {
    let m = at.object(
        v,
        &[
            "shape",
            "obj",
            "material",
            "transform",
            "size",
            "width",
            "depth",
            "subdivisions",
            "radius",
            "segments",
            "rings",
            "height",
            "major",
            "minor",
            "sides",
        ],
    )?;
    let u = |k: &str, d: u64| -> Result<u32, JsonError> {
        m.get(k).map(|x| at.field(k).uint(x, 1..=1024)).transpose().map(|o| o.unwrap_or(d) as u32)
    };
    let f = |k: &str, d: f32| -> Result<f32, JsonError> {
        m.get(k).map(|x| number(&at.field(k), x, 1e-6..=1e6)).transpose().map(|o| o.unwrap_or(d))
    };
    let local = if let Some(o) = m.get("obj") {
        let p = base.join(at.field("obj").string(o, &[])?);
        mesh::load_obj(&p).map_err(|e| at.field("obj").err(e))?
    } else {
        let shape =
            at.field("shape").string(required(at, m, "shape")?, &["plane", "cube", "sphere", "cylinder", "torus"])?;
        let built = match shape {
            "plane" => Ok(mesh::plane(f("width", 2.0)?, f("depth", 2.0)?, u("subdivisions", 1)?)),
            "cube" => Ok(mesh::cube(f("size", 1.0)?)),
            "sphere" => mesh::uv_sphere(f("radius", 1.0)?, u("segments", 32)?, u("rings", 16)?),
            "cylinder" => mesh::cylinder(f("radius", 0.5)?, f("height", 1.0)?, u("segments", 32)?),
            _ => mesh::torus(f("major", 1.0)?, f("minor", 0.3)?, u("segments", 48)?, u("sides", 16)?),
        };
        built.map_err(|e| at.err(e))?
    };
    let transform =
        m.get("transform").map(|t| parse_transform(&at.field("transform"), t)).transpose()?.unwrap_or(Mat4::IDENTITY);
    let material = match required(at, m, "material")? {
        Value::String(name) => materials
            .iter()
            .position(|x| &x.name == name)
            .ok_or_else(|| at.field("material").err(format!("no material named '{name}'")))?,
        other => {
            let i = at.field("material").uint(other, 0..=u32::MAX as u64)? as usize;
            if i >= materials.len() {
                return Err(at
                    .field("material")
                    .err(format!("there is no material {i}: the scene has {}", materials.len())));
            }
            i
        }
    };
    let mesh = local.transformed(transform);
    mesh.validate().map_err(|e| at.err(e))?;
    Ok(MeshDesc { mesh, material, path: at.path.clone() })
}
