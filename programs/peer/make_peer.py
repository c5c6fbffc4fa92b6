#!/usr/bin/env python3
"""Regenerates the inputs of the Mesa peer comparison (issue 7; needs only Python 3):

* textures/sinusoid.png: bench.c's make_texture(), the 256x256 RGBA8 texture of
  tex_fn at texel centres ((i + 0.5) / 256, (j + 0.5) / 256), each channel
  lround(v * 255); PNG row j is texture row j (v grows with j, as glTexImage2D's
  rows do). The mips are the simulator's own 2x2 box filter, like glGenerateMipmap.
* <shader>.screen.json for `shadercore screen`: bench.c's full-screen quad at
  1024x1024 with its per-vertex attributes (vWorld -> v0..v2, vNormal -> v3..v5,
  vUV -> v6..v7, each rounded to f32 as bench.c's vertex buffer holds them) and
  its uniforms as set_uniforms() sets them (rounded to f32 as glUniform*f does).

Usage: make_peer.py [SIZE]   (SIZE defaults to 1024; other sizes only for experiments)
"""
import json, math, struct, sys, zlib, pathlib

here = pathlib.Path(__file__).parent
W = H = int(sys.argv[1]) if len(sys.argv) > 1 else 1024
TEX = 256
UVX, UVY = 2.5 * W / TEX, 2.5 * H / TEX


def f32(x):
    """The double nearest to (float)x, written so that parsing gives that float back."""
    return struct.unpack("f", struct.pack("f", x))[0]


def png(path, w, h, rgba):
    raw = b"".join(b"\x00" + bytes(rgba[y * w * 4:(y + 1) * w * 4]) for y in range(h))
    def chunk(t, d):
        c = struct.pack(">I", len(d)) + t + d
        return c + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
    data += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    path.write_bytes(data)


def lround(x):  # C's lround for the non-negative values here: halves away from zero
    return int(math.floor(x + 0.5))


def tex_fn(u, v):
    tp = 2.0 * math.pi
    return (0.5 + 0.45 * math.sin(tp * u), 0.5 + 0.45 * math.cos(tp * v), 0.5 + 0.45 * math.sin(tp * (u + v)))


texels = []
for j in range(TEX):
    for i in range(TEX):
        rgb = tex_fn((i + 0.5) / TEX, (j + 0.5) / TEX)
        texels += [lround(c * 255.0) for c in rgb] + [255]
(here / "textures").mkdir(exist_ok=True)
png(here / "textures" / "sinusoid.png", TEX, TEX, texels)


def norm(v):
    l = math.sqrt(sum(c * c for c in v))
    return [c / l for c in v]


LIGHT_DIR_RAW = [0.3, 0.4, 0.866]
SPOT_POS = [0.3, -0.2, 2.0]
SPOT_DIR_RAW = [-0.15, 0.1, -1.0]
EYE_POS = [0.0, 0.0, 3.0]
LIGHT_COLOR = [1.0, 0.95, 0.9]
AMBIENT = [0.10, 0.10, 0.12]
KD = [0.8, 0.6, 0.4]
KS = [0.5, 0.5, 0.5]
COS_INNER = 0.9063077870366499
COS_OUTER = 0.8191520442889918
BR_E, BR_KS, BR_KA = 1.7, 1.2, 0.1


def branchy(cell):
    return [W / (UVX * cell), H / (UVY * cell), BR_E, BR_KS, BR_KA]


SHADERS = {
    "diffuse_tex": norm(LIGHT_DIR_RAW),
    "blinn_phong_spot": SPOT_POS + norm(SPOT_DIR_RAW) + EYE_POS + LIGHT_COLOR + AMBIENT + KD + KS
    + [COS_INNER, COS_OUTER],
    "branchy_block4": branchy(4),
    "branchy_pixel": branchy(1),
    "branchy_heavy_block4": branchy(4),
    "branchy_heavy_pixel": branchy(1),
    "passthrough": [],
}

corners = [[-1, -1], [1, -1], [1, 1], [-1, 1]]
inputs = {f"v{k}": [] for k in range(8)}
for x, y in corners:
    attrs = [2.0 * x, 2.0 * y, 0.25 * x, 0.4 * x, 0.3 * y, 1.0, (x + 1.0) * 0.5 * UVX, (y + 1.0) * 0.5 * UVY]
    for k, a in enumerate(attrs):
        inputs[f"v{k}"].append(f32(a))

for name, cb0 in SHADERS.items():
    screen = {"width": W, "height": H, "positions": corners, "triangles": [[0, 1, 2], [0, 2, 3]], "inputs": inputs}
    if cb0:
        screen["constants"] = {"cb0": [f32(c) for c in cb0]}
    if name == "diffuse_tex":
        screen["textures"] = {"t0": {"file": "textures/sinusoid.png"}}
        screen["samplers"] = {"s0": {"filter": "trilinear", "wrap": "repeat"}}
    suffix = "" if W == 1024 else f".{W}"
    (here / f"{name}{suffix}.screen.json").write_text(json.dumps(screen, indent=1) + "\n")
