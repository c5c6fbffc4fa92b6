//! The built-in shapes' parameterisations, tangents, normals, winding and
//! areas, `transformed`, `validate` and the OBJ loader.

use glam::{DVec2, DVec3, Mat4, Quat, Vec2, Vec3};
use shadercore_scene::mesh::{self, Mesh, Vertex};
use std::collections::BTreeMap;
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

fn d3(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

/// `dP/du` of a triangle from its positions and uvs, solved here
/// independently of the library: P - P0 = Pu Δu + Pv Δv.
fn dp_du(p: [DVec3; 3], uv: [DVec2; 3]) -> Option<DVec3> {
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    let (a, b) = (uv[1] - uv[0], uv[2] - uv[0]);
    let det = a.x * b.y - b.x * a.y;
    (det.abs() > 1e-12).then(|| (e1 * b.y - e2 * a.y) / det)
}

struct Shape<'a> {
    name: &'a str,
    mesh: Mesh,
    /// The outward direction at a surface point (need not be unit).
    outward: &'a dyn Fn(DVec3) -> DVec3,
    /// The outward direction at a vertex, where the position alone is
    /// ambiguous (rims shared by two faces); `None`: `outward(position)`.
    vertex_outward: Option<&'a dyn Fn(&Vertex) -> DVec3>,
    /// Analytic surface area.
    area: f64,
    /// Relative tolerance of the area.
    area_tol: f64,
    closed: bool,
}

/// Everything the brief asks of every shape.
fn check_shape(s: &Shape) {
    let m = &s.mesh;
    let name = s.name;
    m.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(!m.indices.is_empty(), "{name}: no triangles");
    for (k, v) in m.vertices.iter().enumerate() {
        let (n, t) = (d3(v.normal), d3(v.tangent));
        assert!((n.length() - 1.0).abs() < 1e-5, "{name}: vertex {k} normal {n} not unit");
        assert!((t.length() - 1.0).abs() < 1e-5, "{name}: vertex {k} tangent {t} not unit");
        assert!(n.dot(t).abs() < 1e-5, "{name}: vertex {k} tangent {t} not ⟂ normal {n}");
        let out = match s.vertex_outward {
            Some(f) => f(v),
            None => (s.outward)(d3(v.position)),
        }
        .normalize();
        assert!(n.dot(out) > 0.999, "{name}: vertex {k} normal {n} not outward ({out})");
        assert!((0.0..=1.0).contains(&v.uv.x) && (0.0..=1.0).contains(&v.uv.y), "{name}: vertex {k} uv {}", v.uv);
    }
    for t in 0..m.indices.len() / 3 {
        let tri = m.triangle(t).unwrap();
        let p = tri.map(|v| d3(v.position));
        let g = (p[1] - p[0]).cross(p[2] - p[0]);
        assert!(g.length() > 1e-12, "{name}: triangle {t} is degenerate");
        let centroid = (p[0] + p[1] + p[2]) / 3.0;
        // Counter-clockwise seen from outside: the right-hand normal of the
        // vertex order points outwards and agrees with the vertex normals.
        assert!(g.normalize().dot((s.outward)(centroid).normalize()) > 0.9, "{name}: triangle {t} wound clockwise");
        for v in &tri {
            assert!(g.dot(d3(v.normal)) > 0.0, "{name}: triangle {t} disagrees with its vertex normal");
        }
        // The tangent points along +u: finite differences of position vs uv.
        let du =
            dp_du(p, tri.map(|v| v.uv.as_dvec2())).unwrap_or_else(|| panic!("{name}: triangle {t} has no uv area"));
        for v in &tri {
            let n = d3(v.normal);
            let along = (du - n * n.dot(du)).normalize();
            assert!(d3(v.tangent).dot(along) > 0.9, "{name}: triangle {t}: tangent {} vs dP/du {along}", v.tangent);
        }
    }
    let area = m.surface_area();
    assert!(
        ((area - s.area) / s.area).abs() < s.area_tol,
        "{name}: area {area} vs analytic {} (tolerance {})",
        s.area,
        s.area_tol
    );
    if s.closed {
        check_closed(name, m);
    }
}

/// Every edge (by bit-exact position) is used exactly once in each direction:
/// the surface is closed, consistently wound, and seams are bit-exact.
fn check_closed(name: &str, m: &Mesh) {
    let key = |v: Vec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
    let mut edges: BTreeMap<([u32; 3], [u32; 3]), i32> = BTreeMap::new();
    for t in 0..m.indices.len() / 3 {
        let tri = m.triangle(t).unwrap();
        for k in 0..3 {
            let (a, b) = (key(tri[k].position), key(tri[(k + 1) % 3].position));
            *edges.entry((a, b)).or_default() += 1;
        }
    }
    for (&(a, b), &count) in &edges {
        assert_eq!(count, 1, "{name}: directed edge {a:?}→{b:?} used {count} times");
        assert_eq!(edges.get(&(b, a)), Some(&1), "{name}: edge {a:?}→{b:?} has no opposite (hole or seam gap)");
    }
}

fn sphere_point(r: f64, u: f64, v: f64) -> DVec3 {
    let (phi, theta) = (TAU * u, PI * v);
    r * DVec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin())
}

/// Check that the vertices lie on `f(u, v)` and that their tangents follow
/// `∂f/∂u` (central differences), where that derivative does not vanish.
fn check_parametric(name: &str, vertices: &[Vertex], f: &dyn Fn(f64, f64) -> DVec3, tol: f64) {
    for (k, v) in vertices.iter().enumerate() {
        let (u, w) = (f64::from(v.uv.x), f64::from(v.uv.y));
        let p = f(u, w);
        assert!((p - d3(v.position)).length() < tol, "{name}: vertex {k} at {} but F({u}, {w}) = {p}", v.position);
        let h = 1e-5;
        let du = (f(u + h, w) - f(u - h, w)) / (2.0 * h);
        if du.length() > 1e-3 {
            let t = d3(v.tangent);
            assert!(t.dot(du.normalize()) > 1.0 - 1e-5, "{name}: vertex {k} tangent {t} vs ∂F/∂u {du}");
        }
    }
}

#[test]
fn plane_parameterisation() {
    let m = mesh::plane(4.0, 2.0, 3);
    assert_eq!(m.vertices.len(), 16);
    assert_eq!(m.indices.len(), 3 * 2 * 9);
    check_shape(&Shape {
        name: "plane",
        mesh: m.clone(),
        vertex_outward: None,
        outward: &|_| DVec3::Y,
        area: 8.0,
        area_tol: 1e-6,
        closed: false,
    });
    check_parametric("plane", &m.vertices, &|u, v| DVec3::new(4.0 * (u - 0.5), 0.0, 2.0 * (v - 0.5)), 1e-6);
    for v in &m.vertices {
        assert_eq!(v.normal, Vec3::Y);
        assert_eq!(v.tangent, Vec3::X);
    }
    // uv (0, 0) at (-w/2, -d/2).
    let corner = m.vertices.iter().find(|v| v.uv == Vec2::ZERO).unwrap();
    assert_eq!(corner.position, Vec3::new(-2.0, 0.0, -1.0));
    let corner = m.vertices.iter().find(|v| v.uv == Vec2::ONE).unwrap();
    assert_eq!(corner.position, Vec3::new(2.0, 0.0, 1.0));
}

#[test]
fn cube_faces() {
    let m = mesh::cube(2.0);
    assert_eq!(m.vertices.len(), 24);
    assert_eq!(m.indices.len(), 36);
    // The centre of a face lies in the direction of the dominant axis.
    let outward = |p: DVec3| {
        let a = p.abs();
        if a.x >= a.y && a.x >= a.z {
            DVec3::new(p.x.signum(), 0.0, 0.0)
        } else if a.y >= a.z {
            DVec3::new(0.0, p.y.signum(), 0.0)
        } else {
            DVec3::new(0.0, 0.0, p.z.signum())
        }
    };
    // A vertex (a corner of three faces) must lie in the plane of its face:
    // its normal n is an axis with p·n = size/2.
    let vertex_outward = |v: &Vertex| {
        let n = d3(v.normal);
        if (d3(v.position).dot(n) - 1.0).abs() < 1e-6 && n.abs().max_element() == 1.0 {
            n
        } else {
            -n
        }
    };
    check_shape(&Shape {
        name: "cube",
        mesh: m.clone(),
        outward: &outward,
        vertex_outward: Some(&vertex_outward),
        area: 24.0,
        area_tol: 1e-6,
        closed: true,
    });
    // Each face: 4 vertices with the uv corners of [0, 1]².
    for face in m.vertices.chunks(4) {
        let mut uvs: Vec<(u32, u32)> = face.iter().map(|v| (v.uv.x as u32, v.uv.y as u32)).collect();
        uvs.sort();
        assert_eq!(uvs, vec![(0, 0), (0, 1), (1, 0), (1, 1)]);
        assert!(face.iter().all(|v| v.normal == face[0].normal));
    }
    // Side faces are upright: v grows downwards (-y).
    for v in m.vertices.iter().filter(|v| v.normal.y == 0.0) {
        assert_eq!(v.uv.y == 0.0, v.position.y > 0.0);
    }
}

#[test]
fn sphere_parameterisation() {
    let m = mesh::uv_sphere(1.5, 64, 32).unwrap();
    let area = 4.0 * PI * 2.25;
    check_shape(&Shape {
        name: "uv_sphere",
        mesh: m.clone(),
        vertex_outward: None,
        outward: &|p| p,
        area,
        area_tol: 3e-3,
        closed: true,
    });
    check_parametric("uv_sphere", &m.vertices, &|u, v| sphere_point(1.5, u, v), 1e-5);
    // u = longitude / 2π from +x towards +z, v from the north pole (0) to the south (1).
    for v in &m.vertices {
        let n = d3(v.normal);
        assert!((n - d3(v.position) / 1.5).length() < 1e-6);
        assert!((f64::from(v.uv.y) - n.y.clamp(-1.0, 1.0).acos() / PI).abs() < 1e-5);
    }
    let north: Vec<_> = m.vertices.iter().filter(|v| v.uv.y == 0.0).collect();
    assert_eq!(north.len(), 64);
    assert!(north.iter().all(|v| v.position == Vec3::new(0.0, 1.5, 0.0)));
    // A finer sphere is closer to the analytic area.
    let fine = mesh::uv_sphere(1.0, 256, 128).unwrap();
    assert!((fine.surface_area() - 4.0 * PI).abs() / (4.0 * PI) < 2e-4);
}

#[test]
fn cylinder_parameterisation() {
    let (r, h) = (0.5f64, 2.0f64);
    let m = mesh::cylinder(r as f32, h as f32, 128).unwrap();
    let outward = |p: DVec3| {
        if p.y > 2.0 - 1e-6 {
            DVec3::Y
        } else if p.y < 1e-6 {
            DVec3::NEG_Y
        } else {
            DVec3::new(p.x, 0.0, p.z)
        }
    };
    // Rim vertices belong to the side (radial normal) or to a cap (+y at the
    // top, -y at the bottom).
    let vertex_outward = |v: &Vertex| {
        if v.normal.y == 0.0 {
            DVec3::new(f64::from(v.position.x), 0.0, f64::from(v.position.z))
        } else {
            outward(d3(v.position))
        }
    };
    let side_area = TAU * r * h;
    let cap_area = PI * r * r;
    check_shape(&Shape {
        name: "cylinder",
        mesh: m.clone(),
        outward: &outward,
        vertex_outward: Some(&vertex_outward),
        area: side_area + 2.0 * cap_area,
        area_tol: 1e-3,
        closed: true,
    });
    // The lecture's F(u, v) = (cos u, v, sin u), ū = u/2π, v̄ = v/h, on the side.
    let side: Vec<Vertex> = m.vertices.iter().filter(|v| v.normal.y == 0.0).copied().collect();
    assert_eq!(side.len(), 2 * 129);
    check_parametric(
        "cylinder side",
        &side,
        &|u, v| DVec3::new(0.5 * (TAU * u).cos(), 2.0 * v, 0.5 * (TAU * u).sin()),
        1e-6,
    );
    // The caps: planar uv (0.5 + x/2r, 0.5 + z/2r), tangent +x.
    let caps: Vec<Vertex> = m.vertices.iter().filter(|v| v.normal.y != 0.0).copied().collect();
    assert_eq!(caps.len(), 2 * 129);
    for v in &caps {
        assert!((v.uv - (Vec2::splat(0.5) + Vec2::new(v.position.x, v.position.z))).length() < 1e-6);
        assert_eq!(v.tangent, Vec3::X);
        assert_eq!(v.normal.y > 0.0, v.position.y == 2.0);
    }
}

#[test]
fn torus_parameterisation() {
    let (big, small) = (1.0f64, 0.25f64);
    let m = mesh::torus(big as f32, small as f32, 96, 48).unwrap();
    let outward = move |p: DVec3| p - DVec3::new(p.x, 0.0, p.z).normalize() * 1.0;
    let area = 4.0 * PI * PI * big * small;
    check_shape(&Shape {
        name: "torus",
        mesh: m.clone(),
        vertex_outward: None,
        outward: &outward,
        area,
        area_tol: 2e-3,
        closed: true,
    });
    check_parametric(
        "torus",
        &m.vertices,
        &|u, v| {
            let (phi, theta) = (TAU * u, TAU * v);
            let ring = 1.0 + 0.25 * theta.cos();
            DVec3::new(ring * phi.cos(), 0.25 * theta.sin(), ring * phi.sin())
        },
        1e-6,
    );
}

#[test]
fn shape_limits_are_errors() {
    for (what, r) in [
        ("segments 2", mesh::uv_sphere(1.0, 2, 8)),
        ("segments 1025", mesh::uv_sphere(1.0, 1025, 8)),
        ("rings 2", mesh::uv_sphere(1.0, 8, 2)),
        ("radius 0", mesh::uv_sphere(0.0, 8, 8)),
        ("radius NaN", mesh::uv_sphere(f32::NAN, 8, 8)),
        ("radius inf", mesh::uv_sphere(f32::INFINITY, 8, 8)),
        ("cylinder segments", mesh::cylinder(1.0, 1.0, 0)),
        ("cylinder height", mesh::cylinder(1.0, -1.0, 8)),
        ("torus minor ≥ major", mesh::torus(1.0, 1.0, 8, 8)),
        ("torus sides", mesh::torus(1.0, 0.5, 8, 2000)),
        ("plane subdivisions", mesh::try_plane(1.0, 1.0, 0)),
        ("plane width", mesh::try_plane(-1.0, 1.0, 1)),
        ("cube size", mesh::try_cube(f32::NAN)),
    ] {
        let e = r.expect_err(what);
        assert!(!e.is_empty(), "{what}");
    }
    let e = mesh::uv_sphere(1.0, 2, 8).unwrap_err();
    assert!(e.contains("uv_sphere") && e.contains("segments") && e.contains("3..=1024") && e.contains('2'), "{e}");
    assert_eq!(mesh::plane(1.0, 1.0, 0), Mesh::default());
    assert_eq!(mesh::cube(0.0), Mesh::default());
    // The limits themselves are fine.
    for m in [
        mesh::uv_sphere(1.0, 3, 3).unwrap(),
        mesh::cylinder(1.0, 1.0, 3).unwrap(),
        mesh::torus(1.0, 0.5, 3, 3).unwrap(),
        mesh::plane(1.0, 1.0, 1),
    ] {
        m.validate().unwrap();
    }
}

#[test]
fn transformed_uses_the_inverse_transpose() {
    let m = mesh::uv_sphere(1.0, 16, 8).unwrap();
    let model = Mat4::from_scale_rotation_translation(
        Vec3::new(3.0, 0.5, 1.0),
        Quat::from_rotation_y(0.7),
        Vec3::new(1.0, 2.0, 3.0),
    );
    let t = m.transformed(model);
    assert_eq!(t.indices, m.indices);
    for (a, b) in m.vertices.iter().zip(&t.vertices) {
        assert!((model.transform_point3(a.position) - b.position).length() < 1e-5);
        assert!((b.normal.length() - 1.0).abs() < 1e-5 && (b.tangent.length() - 1.0).abs() < 1e-5);
        assert!(b.normal.dot(b.tangent).abs() < 1e-5, "transformed tangent stays ⟂ normal");
        assert_eq!(b.uv, a.uv);
    }
    // Normals stay outward of the ellipsoid: n ∝ M^{-T} n₀.
    let inv_t = Mat4::from_scale_rotation_translation(Vec3::new(3.0, 0.5, 1.0), Quat::from_rotation_y(0.7), Vec3::ZERO)
        .inverse()
        .transpose();
    for (a, b) in m.vertices.iter().zip(&t.vertices) {
        let expect = inv_t.transform_vector3(a.normal).normalize();
        assert!((expect - b.normal).length() < 1e-5);
    }
    // A mirror keeps the triangles counter-clockwise seen from outside.
    let mirrored = m.transformed(Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0)));
    check_shape(&Shape {
        name: "mirrored sphere",
        mesh: Mesh { vertices: mirrored.vertices.clone(), indices: mirrored.indices.clone() },
        vertex_outward: None,
        outward: &|p| p,
        area: m.surface_area(),
        area_tol: 1e-5,
        closed: true,
    });
    // A singular matrix gives finite values.
    let flat = m.transformed(Mat4::from_scale(Vec3::new(1.0, 0.0, 1.0)));
    flat.validate().unwrap();
}

#[test]
fn validate_reports_problems() {
    let mut m = mesh::cube(1.0);
    m.validate().unwrap();
    m.indices.push(0);
    assert!(m.validate().unwrap_err().contains("multiple of 3"));
    m.indices.truncate(36);
    m.indices[7] = 24;
    let e = m.validate().unwrap_err();
    assert!(e.contains("out of range") && e.contains("24"), "{e}");
    m.indices[7] = 0;
    m.vertices[5].uv.x = f32::NAN;
    let e = m.validate().unwrap_err();
    assert!(e.contains("vertex 5") && e.contains("uv") && e.contains("NaN"), "{e}");
    // Each field is named with its value, the first bad one of a vertex first.
    type Spoil = fn(&mut Vertex);
    let fields: [(&str, Spoil); 4] = [
        ("position", |v| v.position.y = f32::INFINITY),
        ("normal", |v| v.normal.z = f32::NEG_INFINITY),
        ("uv", |v| v.uv.y = f32::NAN),
        ("tangent", |v| v.tangent.x = f32::NAN),
    ];
    for (k, (name, spoil)) in fields.iter().enumerate() {
        let mut m = mesh::cube(1.0);
        spoil(&mut m.vertices[9]);
        for (_, later) in &fields[k + 1..] {
            later(&mut m.vertices[9]);
        }
        let e = m.validate().unwrap_err();
        assert!(e.starts_with(&format!("mesh: vertex 9 has a non-finite {name} [")), "{e}");
    }
}

#[test]
fn compute_tangents_is_perpendicular_when_degenerate() {
    let v = |p: Vec3| Vertex::new(p, Vec3::Z, Vec2::ZERO, Vec3::ZERO);
    let mut m = Mesh { vertices: vec![v(Vec3::ZERO), v(Vec3::X), v(Vec3::Y)], indices: vec![0, 1, 2] };
    m.compute_tangents();
    for v in &m.vertices {
        assert!((v.tangent.length() - 1.0).abs() < 1e-6 && v.tangent.dot(v.normal).abs() < 1e-6);
    }
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

#[test]
fn obj_with_uvs_and_normals() {
    let m = mesh::load_obj(&data("quad.obj")).unwrap();
    assert_eq!(m.indices.len(), 6);
    assert_eq!(m.vertices.len(), 4);
    for v in &m.vertices {
        assert_eq!(v.normal, Vec3::Z, "normalized");
        assert!((v.tangent - Vec3::X).length() < 1e-6, "u grows along +x: {}", v.tangent);
        assert_eq!(v.uv, Vec2::new(v.position.x / 2.0, v.position.y), "uvs as stored");
    }
    check_shape(&Shape {
        name: "quad.obj",
        mesh: m,
        vertex_outward: None,
        outward: &|_| DVec3::Z,
        area: 2.0,
        area_tol: 1e-6,
        closed: false,
    });
}

#[test]
fn obj_without_normals_gets_face_normals() {
    let m = mesh::load_obj(&data("cube_positions.obj")).unwrap();
    assert_eq!(m.indices.len(), 36);
    assert_eq!(m.vertices.len(), 36, "flat shading: three vertices per triangle");
    for t in 0..12 {
        let tri = m.triangle(t).unwrap();
        let g = (tri[1].position - tri[0].position).cross(tri[2].position - tri[0].position).normalize();
        for v in &tri {
            assert_eq!(v.uv, Vec2::ZERO);
            assert!((v.normal - g).length() < 1e-6);
            assert!((v.tangent.length() - 1.0).abs() < 1e-6 && v.tangent.dot(v.normal).abs() < 1e-6);
            // Outward: the face normal is the dominant axis of the face centre.
            assert!(v.normal.dot((tri[0].position + tri[1].position + tri[2].position) / 3.0) > 0.9);
        }
    }
    check_closed("cube_positions.obj", &m);
    assert!((m.surface_area() - 24.0).abs() < 1e-5);
}

#[test]
fn obj_objects_are_merged() {
    let m = mesh::load_obj(&data("two_objects.obj")).unwrap();
    assert_eq!(m.indices.len(), 6);
    assert_eq!(m.vertices.len(), 6);
    m.validate().unwrap();
    assert_eq!(m.vertices[m.indices[3] as usize].position, Vec3::new(0.0, 0.0, 1.0));
    for v in &m.vertices {
        assert!((v.tangent - Vec3::X).length() < 1e-6);
        assert!((v.normal - Vec3::Z).length() < 1e-6);
    }
}

#[test]
fn obj_errors_name_the_file_and_the_problem() {
    let cases = [
        ("missing.obj", "cannot open"),
        ("bad_index.obj", "out of bounds"),
        ("mixed_normals.obj", "normals"),
        ("no_faces.obj", "no faces"),
        ("nan.obj", "position is not finite"),
        ("garbage.obj", "parse error"),
        ("zero_normal.obj", "zero-length normal"),
    ];
    for (file, what) in cases {
        let e = mesh::load_obj(&data(file)).expect_err(file);
        assert!(e.contains(file), "{file}: the message names the file: {e}");
        assert!(e.contains(what), "{file}: the message says '{what}': {e}");
    }
}
