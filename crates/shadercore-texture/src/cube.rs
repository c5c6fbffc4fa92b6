//! Cube maps: face selection and face coordinates as in OpenGL (the table of
//! §8.13 "Cube Map Texture Selection").

/// The faces in their storage order.
pub const FACE_NAMES: [&str; 6] = ["+x", "-x", "+y", "-y", "+z", "-z"];

/// The face a direction points at, and (s, t) in [0, 1] on it.
///
/// The major axis is the coordinate of largest magnitude; ties go to x, then
/// y. A zero, NaN or infinite direction gives face +x at its centre.
#[inline]
pub fn face_coords(x: f32, y: f32, z: f32) -> (usize, f32, f32) {
    let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
    if !(ax.is_finite() && ay.is_finite() && az.is_finite()) || (ax == 0.0 && ay == 0.0 && az == 0.0) {
        return (0, 0.5, 0.5);
    }
    let (face, sc, tc, ma) = if ax >= ay && ax >= az {
        if x > 0.0 {
            (0, -z, -y, ax)
        } else {
            (1, z, -y, ax)
        }
    } else if ay >= az {
        if y > 0.0 {
            (2, x, z, ay)
        } else {
            (3, x, -z, ay)
        }
    } else if z > 0.0 {
        (4, x, -y, az)
    } else {
        (5, -x, -y, az)
    };
    (face, (sc / ma + 1.0) * 0.5, (tc / ma + 1.0) * 0.5)
}

/// (s, t) of a direction projected onto a given face (its major axis need not
/// be that face's): what a quad's derivatives use, so that a quad straddling
/// two faces still gets one continuous footprint.
#[inline]
pub fn coords_on_face(face: usize, x: f32, y: f32, z: f32) -> (f32, f32) {
    let (sc, tc, ma) = match face {
        0 => (-z, -y, x),
        1 => (z, -y, -x),
        2 => (x, z, y),
        3 => (x, -z, -y),
        4 => (x, -y, z),
        _ => (-x, -y, -z),
    };
    if ma.is_finite() && ma > 0.0 && sc.is_finite() && tc.is_finite() {
        ((sc / ma + 1.0) * 0.5, (tc / ma + 1.0) * 0.5)
    } else {
        (0.5, 0.5)
    }
}
