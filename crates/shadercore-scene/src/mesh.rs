//! Triangle meshes: built-in shapes with uv parameterisations and tangents,
//! and Wavefront OBJ files.
//!
//! A [`Mesh`] is an indexed triangle list. Triangles are wound
//! counter-clockwise when seen from outside (their front side), normals are
//! unit length and point outwards, and every vertex carries a texture
//! coordinate and a unit tangent that points along +u on the surface
//! (`dP/du`, made perpendicular to the normal).
//!
//! The parametric shapes follow the lecture's "Parameterizing parametric
//! surfaces": a surface `F(u, v)` over a parameter domain, with the parameters
//! mapped linearly to texture space `[0, 1] × [0, 1]`, e.g. the cylinder
//! `F(u, v) = (cos u, v, sin u)` over `[0, 2π] × [0, h]` with `ū = u/2π`,
//! `v̄ = v/h`. Seams (where `ū` jumps from 1 back to 0) have duplicated
//! vertices with bit-identical positions so that the rasterizer's fill rule
//! stays watertight across them.
//!
//! [`uv_sphere`], [`cylinder`] and [`torus`] return an error for parameters
//! outside their limits (non-positive or non-finite sizes, counts outside
//! `3..=1024`). [`plane`] and [`cube`] return a [`Mesh`] (empty for invalid
//! parameters); [`try_plane`] and [`try_cube`] say what is wrong instead.

use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use std::f64::consts::{PI, TAU};
use std::path::Path;

/// Smallest `segments`, `rings` and `sides` the round shapes accept.
pub const MIN_SEGMENTS: u32 = 3;
/// Largest `segments`, `rings` and `sides` (and plane `subdivisions`).
pub const MAX_SEGMENTS: u32 = 1024;

/// One mesh vertex.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vertex {
    pub position: Vec3,
    /// Unit, outward.
    pub normal: Vec3,
    pub uv: Vec2,
    /// Unit, perpendicular to `normal`, along +u (`dP/du`).
    pub tangent: Vec3,
}

impl Vertex {
    pub fn new(position: Vec3, normal: Vec3, uv: Vec2, tangent: Vec3) -> Self {
        Vertex { position, normal, uv, tangent }
    }
}

/// An indexed triangle list, counter-clockwise seen from outside (front).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
}

fn check_size(shape: &str, name: &str, value: f32) -> Result<(), String> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(format!("{shape}: {name} must be a finite number greater than 0, got {value}"))
    }
}

fn check_count(shape: &str, name: &str, value: u32, min: u32, max: u32) -> Result<(), String> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(format!("{shape}: {name} must be in {min}..={max}, got {value}"))
    }
}

/// `(cos, sin)` of `2π i / n` for `i` in `0..=n`, with the last entry a bit-exact
/// copy of the first (the seam).
fn circle(n: u32) -> Vec<(f32, f32)> {
    let mut out: Vec<(f32, f32)> = (0..n)
        .map(|i| {
            let a = TAU * f64::from(i) / f64::from(n);
            (a.cos() as f32, a.sin() as f32)
        })
        .collect();
    out.push(out[0]);
    out
}

fn finish(shape: &str, mesh: Mesh) -> Result<Mesh, String> {
    mesh.validate().map_err(|e| format!("{shape}: the parameters give an invalid mesh ({e})"))?;
    Ok(mesh)
}

/// A `width × depth` rectangle in the xz plane at y = 0, centred on the
/// origin, split into `subdivisions × subdivisions` cells of two triangles.
/// Normal +y, tangent +x; `u` runs along +x and `v` along +z, uv (0, 0) at
/// (-width/2, 0, -depth/2) and (1, 1) at (width/2, 0, depth/2).
/// `subdivisions` in `1..=1024`.
pub fn try_plane(width: f32, depth: f32, subdivisions: u32) -> Result<Mesh, String> {
    check_size("plane", "width", width)?;
    check_size("plane", "depth", depth)?;
    check_count("plane", "subdivisions", subdivisions, 1, MAX_SEGMENTS)?;
    let n = subdivisions;
    let row = n + 1;
    let mut mesh = Mesh::default();
    for j in 0..=n {
        let v = j as f32 / n as f32;
        for i in 0..=n {
            let u = i as f32 / n as f32;
            let p = Vec3::new(width * (u - 0.5), 0.0, depth * (v - 0.5));
            mesh.vertices.push(Vertex::new(p, Vec3::Y, Vec2::new(u, v), Vec3::X));
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * row + i;
            let b = a + 1;
            let c = a + row;
            let d = c + 1;
            // (c - a) × (b - a) = +z × +x = +y.
            mesh.indices.extend_from_slice(&[a, c, b, b, c, d]);
        }
    }
    finish("plane", mesh)
}

/// [`try_plane`], or an empty mesh for parameters outside its limits.
pub fn plane(width: f32, depth: f32, subdivisions: u32) -> Mesh {
    try_plane(width, depth, subdivisions).unwrap_or_default()
}

/// An axis-aligned cube of edge `size` centred on the origin: 24 vertices
/// (4 per face, per-face normals), uv [0, 1]² on every face laid out as the
/// face is seen from outside with the cube upright (u to the right, v
/// downwards; the top face is seen with -z up, the bottom face with +z up),
/// tangent = the face's +u direction.
pub fn try_cube(size: f32) -> Result<Mesh, String> {
    check_size("cube", "size", size)?;
    let h = 0.5 * size;
    // (normal, +u direction, +v direction)
    let faces = [
        (Vec3::X, Vec3::NEG_Z, Vec3::NEG_Y),
        (Vec3::NEG_X, Vec3::Z, Vec3::NEG_Y),
        (Vec3::Y, Vec3::X, Vec3::Z),
        (Vec3::NEG_Y, Vec3::X, Vec3::NEG_Z),
        (Vec3::Z, Vec3::X, Vec3::NEG_Y),
        (Vec3::NEG_Z, Vec3::NEG_X, Vec3::NEG_Y),
    ];
    let mut mesh = Mesh::default();
    for (n, t, b) in faces {
        let base = mesh.vertices.len() as u32;
        for (u, v) in [(0.0f32, 0.0f32), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
            let p = h * (n + (2.0 * u - 1.0) * t + (2.0 * v - 1.0) * b);
            mesh.vertices.push(Vertex::new(p, n, Vec2::new(u, v), t));
        }
        let [p00, p10, p01, p11] = [base, base + 1, base + 2, base + 3];
        if t.cross(b).dot(n) > 0.0 {
            mesh.indices.extend_from_slice(&[p00, p10, p01, p10, p11, p01]);
        } else {
            mesh.indices.extend_from_slice(&[p00, p01, p10, p10, p01, p11]);
        }
    }
    finish("cube", mesh)
}

/// [`try_cube`], or an empty mesh for an invalid size.
pub fn cube(size: f32) -> Mesh {
    try_cube(size).unwrap_or_default()
}

/// A sphere of `radius` centred on the origin, as the parametric surface
/// `F(φ, θ) = r (sin θ cos φ, cos θ, sin θ sin φ)` with `u = φ/2π` (longitude,
/// from +x towards +z) and `v = θ/π` (latitude, 0 at the north pole +y, 1 at
/// the south pole). `segments` (around, in `3..=1024`) × `rings` (pole to
/// pole, in `3..=1024`). The seam at u = 0/1 has duplicated vertices; each
/// pole has one vertex per segment with u at the segment's centre, so the
/// pole triangles are not degenerate in uv. Tangent = `dP/du` normalized,
/// at the poles its limit along the segment's longitude.
pub fn uv_sphere(radius: f32, segments: u32, rings: u32) -> Result<Mesh, String> {
    check_size("uv_sphere", "radius", radius)?;
    check_count("uv_sphere", "segments", segments, MIN_SEGMENTS, MAX_SEGMENTS)?;
    check_count("uv_sphere", "rings", rings, MIN_SEGMENTS, MAX_SEGMENTS)?;
    let around = circle(segments);
    let mut mesh = Mesh::default();
    let pole = |mesh: &mut Mesh, y: f32, v: f32| {
        for i in 0..segments {
            let u = (f64::from(i) + 0.5) / f64::from(segments);
            let (c, s) = ((TAU * u).cos() as f32, (TAU * u).sin() as f32);
            let n = Vec3::new(0.0, y, 0.0);
            mesh.vertices.push(Vertex::new(radius * n, n, Vec2::new(u as f32, v), Vec3::new(-s, 0.0, c)));
        }
    };
    // North pole: indices 0..segments.
    pole(&mut mesh, 1.0, 0.0);
    // Inner rings 1..rings, segments + 1 vertices each.
    let row = segments + 1;
    let ring_start = |j: u32| segments + (j - 1) * row;
    for j in 1..rings {
        let v = f64::from(j) / f64::from(rings);
        let (ct, st) = ((PI * v).cos() as f32, (PI * v).sin() as f32);
        for (i, &(c, s)) in around.iter().enumerate() {
            let n = Vec3::new(st * c, ct, st * s);
            let u = i as f32 / segments as f32;
            mesh.vertices.push(Vertex::new(radius * n, n, Vec2::new(u, v as f32), Vec3::new(-s, 0.0, c)));
        }
    }
    let south = segments + (rings - 1) * row;
    pole(&mut mesh, -1.0, 1.0);
    // Grid cell (i, j): a = (i, j), b = (i + 1, j), c = (i, j + 1),
    // d = (i + 1, j + 1); +u × +v is outward here, so (a, b, c), (b, d, c).
    for i in 0..segments {
        let c = ring_start(1) + i;
        mesh.indices.extend_from_slice(&[i, c + 1, c]);
    }
    for j in 1..rings - 1 {
        for i in 0..segments {
            let a = ring_start(j) + i;
            let b = a + 1;
            let c = ring_start(j + 1) + i;
            let d = c + 1;
            mesh.indices.extend_from_slice(&[a, b, c, b, d, c]);
        }
    }
    for i in 0..segments {
        let a = ring_start(rings - 1) + i;
        mesh.indices.extend_from_slice(&[a, a + 1, south + i]);
    }
    finish("uv_sphere", mesh)
}

/// A closed cylinder **with caps**. The side is the lecture's
/// `F(u, v) = (r cos u, v, r sin u)` over `[0, 2π] × [0, height]` with
/// `ū = u/2π`, `v̄ = v/height`: the axis is +y, the base at y = 0 and the top
/// at y = height (not centred), tangent `dP/du` = (-sin u, 0, cos u).
/// The caps (normals +y at the top, -y at the bottom) are triangle fans with
/// the planar uv `(0.5 + x/2r, 0.5 + z/2r)` and tangent +x. `segments` in
/// `3..=1024`. The cap rims reuse the side's positions bit for bit.
pub fn cylinder(radius: f32, height: f32, segments: u32) -> Result<Mesh, String> {
    check_size("cylinder", "radius", radius)?;
    check_size("cylinder", "height", height)?;
    check_count("cylinder", "segments", segments, MIN_SEGMENTS, MAX_SEGMENTS)?;
    let around = circle(segments);
    let mut mesh = Mesh::default();
    let row = segments + 1;
    for (j, y) in [0.0, height].into_iter().enumerate() {
        for (i, &(c, s)) in around.iter().enumerate() {
            let p = Vec3::new(radius * c, y, radius * s);
            let uv = Vec2::new(i as f32 / segments as f32, j as f32);
            mesh.vertices.push(Vertex::new(p, Vec3::new(c, 0.0, s), uv, Vec3::new(-s, 0.0, c)));
        }
    }
    // +u × +v points inwards on the side, so (a, c, b), (b, c, d).
    for i in 0..segments {
        let (a, b, c, d) = (i, i + 1, i + row, i + row + 1);
        mesh.indices.extend_from_slice(&[a, c, b, b, c, d]);
    }
    for (y, n) in [(height, Vec3::Y), (0.0, Vec3::NEG_Y)] {
        let centre = mesh.vertices.len() as u32;
        mesh.vertices.push(Vertex::new(Vec3::new(0.0, y, 0.0), n, Vec2::splat(0.5), Vec3::X));
        for &(c, s) in &around[..segments as usize] {
            let p = Vec3::new(radius * c, y, radius * s);
            mesh.vertices.push(Vertex::new(p, n, Vec2::new(0.5 + 0.5 * c, 0.5 + 0.5 * s), Vec3::X));
        }
        for k in 0..segments {
            let r0 = centre + 1 + k;
            let r1 = centre + 1 + (k + 1) % segments;
            if n.y > 0.0 {
                mesh.indices.extend_from_slice(&[centre, r1, r0]);
            } else {
                mesh.indices.extend_from_slice(&[centre, r0, r1]);
            }
        }
    }
    finish("cylinder", mesh)
}

/// A torus around the y axis centred on the origin:
/// `F(φ, θ) = ((R + r cos θ) cos φ, r sin θ, (R + r cos θ) sin φ)` with
/// `u = φ/2π` (`segments` around the axis) and `v = θ/2π` (`sides` around the
/// tube, θ = 0 on the outer equator, increasing upwards). Requires
/// `major > minor > 0`; `segments`, `sides` in `3..=1024`. Tangent
/// (-sin φ, 0, cos φ).
pub fn torus(major: f32, minor: f32, segments: u32, sides: u32) -> Result<Mesh, String> {
    check_size("torus", "major radius", major)?;
    check_size("torus", "minor radius", minor)?;
    if minor >= major {
        return Err(format!("torus: the minor radius ({minor}) must be smaller than the major radius ({major})"));
    }
    check_count("torus", "segments", segments, MIN_SEGMENTS, MAX_SEGMENTS)?;
    check_count("torus", "sides", sides, MIN_SEGMENTS, MAX_SEGMENTS)?;
    let around = circle(segments);
    let tube = circle(sides);
    let mut mesh = Mesh::default();
    let row = segments + 1;
    for (j, &(ct, st)) in tube.iter().enumerate() {
        for (i, &(c, s)) in around.iter().enumerate() {
            let ring = major + minor * ct;
            let p = Vec3::new(ring * c, minor * st, ring * s);
            let n = Vec3::new(ct * c, st, ct * s);
            let uv = Vec2::new(i as f32 / segments as f32, j as f32 / sides as f32);
            mesh.vertices.push(Vertex::new(p, n, uv, Vec3::new(-s, 0.0, c)));
        }
    }
    for j in 0..sides {
        for i in 0..segments {
            let a = j * row + i;
            let (b, c, d) = (a + 1, a + row, a + row + 1);
            mesh.indices.extend_from_slice(&[a, c, b, b, c, d]);
        }
    }
    finish("torus", mesh)
}

/// The tangent direction `dP/du` of a triangle from its positions and uvs,
/// or `None` when its uv mapping is degenerate.
pub fn triangle_dp_du(p: [Vec3; 3], uv: [Vec2; 3]) -> Option<Vec3> {
    let e1 = p[1] - p[0];
    let e2 = p[2] - p[0];
    let d1 = uv[1] - uv[0];
    let d2 = uv[2] - uv[0];
    let det = d1.x * d2.y - d2.x * d1.y;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    // P - P0 = dP/du (u - u0) + dP/dv (v - v0), solved for dP/du.
    let t = (e1 * d2.y - e2 * d1.y) / det;
    t.is_finite().then_some(t)
}

/// A unit vector perpendicular to the unit vector `n`.
fn any_perpendicular(n: Vec3) -> Vec3 {
    let n = n.normalize_or(Vec3::Y);
    let helper = if n.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
    helper.reject_from_normalized(n).normalize_or(Vec3::Z)
}

/// `t` made perpendicular to the unit `n` and normalized, or any unit vector
/// perpendicular to `n` when that is degenerate.
fn orthonormal_tangent(t: Vec3, n: Vec3) -> Vec3 {
    (t - n * n.dot(t)).try_normalize().unwrap_or_else(|| any_perpendicular(n))
}

impl Mesh {
    /// Number of complete triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// The three vertices of triangle `t`, or `None` if out of range.
    pub fn triangle(&self, t: usize) -> Option<[Vertex; 3]> {
        let i = self.indices.get(3 * t..3 * t + 3)?;
        Some([
            *self.vertices.get(i[0] as usize)?,
            *self.vertices.get(i[1] as usize)?,
            *self.vertices.get(i[2] as usize)?,
        ])
    }

    /// Sum of the triangles' areas (triangles with invalid indices are skipped).
    pub fn surface_area(&self) -> f64 {
        (0..self.triangle_count())
            .filter_map(|t| self.triangle(t))
            .map(|[a, b, c]| {
                let (a, b, c) = (a.position.as_dvec3(), b.position.as_dvec3(), c.position.as_dvec3());
                0.5 * (b - a).cross(c - a).length()
            })
            .sum()
    }

    /// Append `other`'s vertices and triangles.
    pub fn append(&mut self, other: &Mesh) -> Result<(), String> {
        if self.vertices.len() + other.vertices.len() > u32::MAX as usize {
            return Err("mesh: too many vertices for 32-bit indices".to_string());
        }
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.indices.extend(other.indices.iter().map(|&i| i.saturating_add(base)));
        Ok(())
    }

    /// Recompute every vertex tangent from the triangles' uv derivatives:
    /// the area-weighted sum of the adjacent triangles' normalized `dP/du`,
    /// made perpendicular to the vertex normal and normalized; any unit
    /// vector perpendicular to the normal where that is degenerate (no uv
    /// variation, or opposite contributions cancelling). Triangles with
    /// out-of-range indices are ignored.
    pub fn compute_tangents(&mut self) {
        let mut sum = vec![Vec3::ZERO; self.vertices.len()];
        for t in 0..self.triangle_count() {
            let idx = [self.indices[3 * t], self.indices[3 * t + 1], self.indices[3 * t + 2]];
            let Some(tri) = self.triangle(t) else { continue };
            let p = tri.map(|v| v.position);
            let Some(dpdu) = triangle_dp_du(p, tri.map(|v| v.uv)) else { continue };
            let area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
            let contribution = dpdu.normalize_or_zero() * area;
            if !contribution.is_finite() {
                continue;
            }
            for i in idx {
                sum[i as usize] += contribution;
            }
        }
        for (v, t) in self.vertices.iter_mut().zip(sum) {
            v.tangent = orthonormal_tangent(t, v.normal);
        }
    }

    /// The mesh with positions transformed by `model` (divided by w when the
    /// matrix is projective), normals by the inverse transpose of its upper
    /// 3×3 (normalized; the cofactor matrix is used, so a singular matrix
    /// does not produce NaN), tangents by the upper 3×3 (normalized). A
    /// normal or tangent that degenerates to zero keeps its original value.
    /// A mirroring matrix (negative determinant) reverses every triangle's
    /// winding (indices `a b c` → `a c b`) so triangles stay
    /// counter-clockwise from outside; triangle numbering is unchanged.
    pub fn transformed(&self, model: Mat4) -> Mesh {
        let m = Mat3::from_mat4(model);
        let cofactor = Mat3::from_cols(m.y_axis.cross(m.z_axis), m.z_axis.cross(m.x_axis), m.x_axis.cross(m.y_axis));
        let det = m.determinant();
        let normal_matrix = if det < 0.0 { -cofactor } else { cofactor };
        let vertices = self
            .vertices
            .iter()
            .map(|v| {
                let p: Vec4 = model * v.position.extend(1.0);
                let position =
                    if p.w != 1.0 && p.w != 0.0 && p.w.is_finite() { p.truncate() / p.w } else { p.truncate() };
                let normal = (normal_matrix * v.normal).try_normalize().unwrap_or(v.normal);
                let tangent = (m * v.tangent).try_normalize().unwrap_or(v.tangent);
                Vertex { position, normal, uv: v.uv, tangent }
            })
            .collect();
        let mut indices = self.indices.clone();
        if det < 0.0 {
            for tri in indices.chunks_exact_mut(3) {
                tri.swap(1, 2);
            }
        }
        Mesh { vertices, indices }
    }

    /// Check that the index count is a multiple of 3, every index is in
    /// range and every vertex value is finite.
    pub fn validate(&self) -> Result<(), String> {
        if !self.indices.len().is_multiple_of(3) {
            return Err(format!("mesh: {} indices is not a multiple of 3", self.indices.len()));
        }
        if self.vertices.len() > u32::MAX as usize {
            return Err(format!("mesh: {} vertices cannot be addressed by 32-bit indices", self.vertices.len()));
        }
        if let Some((k, &i)) = self.indices.iter().enumerate().find(|(_, &i)| i as usize >= self.vertices.len()) {
            return Err(format!(
                "mesh: index {k} (triangle {}) is {i}, out of range for {} vertices",
                k / 3,
                self.vertices.len()
            ));
        }
        for (k, v) in self.vertices.iter().enumerate() {
            // The values are formatted only for the message: formatting every
            // vertex's took 1% of a large render's instructions, all serial.
            let fields: [(&str, bool, &dyn std::fmt::Display); 4] = [
                ("position", v.position.is_finite(), &v.position),
                ("normal", v.normal.is_finite(), &v.normal),
                ("uv", v.uv.is_finite(), &v.uv),
                ("tangent", v.tangent.is_finite(), &v.tangent),
            ];
            if let Some((name, _, value)) = fields.iter().find(|f| !f.1) {
                return Err(format!("mesh: vertex {k} has a non-finite {name} {value}"));
            }
        }
        Ok(())
    }
}

/// Load a Wavefront OBJ file with tobj (faces triangulated, one index for
/// position/normal/uv; points and lines ignored; materials are not loaded).
/// All objects of the file are merged into one mesh.
///
/// * Objects without normals get flat face normals: each triangle gets its
///   own three vertices with the normal of its plane (+y for a degenerate
///   face). Given normals are normalized.
/// * Missing texture coordinates are (0, 0). They are used as stored: OBJ's
///   `vt` has v = 0 at the bottom of the image, while shadercore's textures
///   have v = 0 at the top row, so OBJ-textured models show their texture
///   flipped vertically unless the file's v was already flipped.
/// * Tangents come from the uv derivatives ([`Mesh::compute_tangents`]),
///   any perpendicular to the normal when they are degenerate.
///
/// Errors name the file and the problem: cannot open/read, a parse error
/// reported by tobj, indices out of range, vertices with and without
/// normals (or uvs) mixed in one object, zero-length or non-finite values,
/// or a file without any triangle.
pub fn load_obj(path: &Path) -> Result<Mesh, String> {
    let name = path.display();
    let file = std::fs::File::open(path).map_err(|e| format!("{name}: cannot open the OBJ file: {e}"))?;
    let mut reader = std::io::BufReader::new(file);
    // `..Default::default()` covers the fields tobj's optional features add.
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let (models, _materials) = tobj::load_obj_buf(&mut reader, &options, |_| Err(tobj::LoadError::OpenFileFailed))
        .map_err(|e| format!("{name}: invalid OBJ file: {e}"))?;
    let mut mesh = Mesh::default();
    for model in &models {
        let part = convert_model(&model.mesh).map_err(|e| {
            if model.name.is_empty() || model.name == "unnamed_object" {
                format!("{name}: {e}")
            } else {
                format!("{name}: object '{}': {e}", model.name)
            }
        })?;
        mesh.append(&part).map_err(|e| format!("{name}: {e}"))?;
    }
    if mesh.indices.is_empty() {
        return Err(format!("{name}: the OBJ file has no faces (no triangles to load)"));
    }
    mesh.validate().map_err(|e| format!("{name}: {e}"))?;
    Ok(mesh)
}

fn convert_model(m: &tobj::Mesh) -> Result<Mesh, String> {
    if !m.positions.len().is_multiple_of(3) {
        return Err("malformed position list".to_string());
    }
    let count = m.positions.len() / 3;
    let has_normals = !m.normals.is_empty();
    if has_normals && m.normals.len() != 3 * count {
        return Err(format!(
            "{} of {count} face vertices have normals: give every face vertex a normal (v/vt/vn) or none",
            m.normals.len() / 3
        ));
    }
    if !m.texcoords.is_empty() && m.texcoords.len() != 2 * count {
        return Err(format!(
            "{} of {count} face vertices have texture coordinates: give every face vertex a uv (v/vt) or none",
            m.texcoords.len() / 2
        ));
    }
    if !m.indices.len().is_multiple_of(3) {
        return Err(format!("{} face indices after triangulation is not a multiple of 3", m.indices.len()));
    }
    if let Some(&i) = m.indices.iter().find(|&&i| i as usize >= count) {
        return Err(format!("face index {i} out of range for {count} vertices"));
    }
    let mut vertices = Vec::with_capacity(count);
    for k in 0..count {
        let position = Vec3::from_slice(&m.positions[3 * k..3 * k + 3]);
        if !position.is_finite() {
            return Err(format!("a vertex position is not finite: {position}"));
        }
        let uv = if m.texcoords.is_empty() { Vec2::ZERO } else { Vec2::from_slice(&m.texcoords[2 * k..2 * k + 2]) };
        if !uv.is_finite() {
            return Err(format!("a texture coordinate is not finite: {uv}"));
        }
        let normal = if has_normals {
            let n = Vec3::from_slice(&m.normals[3 * k..3 * k + 3]);
            if !n.is_finite() {
                return Err(format!("a normal is not finite: {n}"));
            }
            n.try_normalize().ok_or_else(|| "a face vertex has a zero-length normal (vn 0 0 0)".to_string())?
        } else {
            Vec3::ZERO
        };
        vertices.push(Vertex { position, normal, uv, tangent: Vec3::ZERO });
    }
    let mut mesh = if has_normals {
        Mesh { vertices, indices: m.indices.clone() }
    } else {
        // Flat shading: three vertices per triangle with its face normal.
        let mut flat =
            Mesh { vertices: Vec::with_capacity(m.indices.len()), indices: Vec::with_capacity(m.indices.len()) };
        for tri in m.indices.chunks_exact(3) {
            let v = [vertices[tri[0] as usize], vertices[tri[1] as usize], vertices[tri[2] as usize]];
            let n = (v[1].position - v[0].position).cross(v[2].position - v[0].position).normalize_or(Vec3::Y);
            for mut vertex in v {
                vertex.normal = n;
                flat.indices.push(flat.vertices.len() as u32);
                flat.vertices.push(vertex);
            }
        }
        flat
    };
    mesh.compute_tangents();
    Ok(mesh)
}
