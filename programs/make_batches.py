#!/usr/bin/env python3
"""Regenerates diffuse.batch.json, blinn_phong_point.batch.json and textures/bricks.png
(shipped; needs only Python 3).

A 64x64 image of a unit sphere seen head-on: v0..v2 the normal, v4..v5 a
longitude/latitude uv; outside the sphere the normal faces away (black).
"""
import json, math, struct, zlib, pathlib

here = pathlib.Path(__file__).parent
W = H = 64

def png(path, w, h, rgba):
    raw = b"".join(b"\x00" + bytes(rgba[y * w * 4:(y + 1) * w * 4]) for y in range(h))
    def chunk(t, d):
        c = struct.pack(">I", len(d)) + t + d
        return c + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
    data += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    path.write_bytes(data)

# A 16x16 brick texture: mortar lines in grey, bricks in two reds.
tw = th = 16
tex = []
for y in range(th):
    for x in range(tw):
        row = y // 4
        xo = (x + (2 if row % 2 else 0)) % 8
        mortar = y % 4 == 3 or xo == 7
        c = (200, 200, 190) if mortar else ((178, 60, 40) if (x // 8 + row) % 2 else (150, 45, 30))
        tex += [*c, 255]
png(here / "textures" / "bricks.png", tw, th, tex)

inputs = {f"v{k}": [] for k in (0, 1, 2, 4, 5)}
for y in range(H):
    for x in range(W):
        sx = (x + 0.5) / (W / 2) - 1.0
        sy = 1.0 - (y + 0.5) / (H / 2)
        r2 = sx * sx + sy * sy
        if r2 < 1.0:
            n = (sx, sy, math.sqrt(1.0 - r2))
            u = 0.5 + math.atan2(n[0], n[2]) / (2 * math.pi)
            v = 0.5 - math.asin(n[1]) / math.pi
        else:
            n, u, v = (0.0, 0.0, -1.0), 0.0, 0.0
        for k, val in zip((0, 1, 2, 4, 5), (*n, 2 * u, v)):
            inputs[f"v{k}"].append(round(val, 6))

l = (-0.4, 0.5, 0.77)
norm = math.sqrt(sum(c * c for c in l))
batch = {
    "width": W,
    "height": H,
    "inputs": inputs,
    "constants": {"cb0": [round(c / norm, 6) for c in l]},
    "textures": {"t0": {"file": "textures/bricks.png"}},
    "samplers": {"s0": {"filter": "bilinear", "wrap": "repeat"}},
}
(here / "diffuse.batch.json").write_text(json.dumps(batch, separators=(",", ":")) + "\n")

# Blinn-Phong: the same sphere, world position = normal * 2 (radius 2 at the origin).
bp_inputs = {f"v{k}": [] for k in range(6)}
for i in range(W * H):
    n = [inputs[f"v{k}"][i] for k in (0, 1, 2)]
    for k in range(3):
        bp_inputs[f"v{k}"].append(n[k])
        bp_inputs[f"v{k + 3}"].append(round(2.0 * n[k], 6))
cb0 = [3.0, 4.0, 5.0,  0.0, 0.0, 6.0,  0.8, 0.3, 0.2,  1.0, 1.0, 1.0,  32.0,
       0.1, 0.1, 0.1,  0.9, 0.9, 0.9,  0.8, 0.8, 0.8]
bp = {"width": W, "height": H, "inputs": bp_inputs, "constants": {"cb0": cb0}}
(here / "blinn_phong_point.batch.json").write_text(json.dumps(bp, separators=(",", ":")) + "\n")

# The lecture's branch: x = a ripple whose sign changes every few pixels, so
# most 8-lane groups (8 consecutive pixels of a row) diverge.
xs = []
for y in range(H):
    for x in range(W):
        xs.append(round(math.sin(x * 0.45 + y * 0.3) * math.cos(y * 0.21), 6))
branchy = {"width": W, "height": H, "inputs": {"v0": xs}, "constants": {"cb0": [4.0, 0.8, 0.15]}}
(here / "branchy.batch.json").write_text(json.dumps(branchy, separators=(",", ":")) + "\n")

# Eight paths: fragment i takes path i mod 8.
eight = {"fragments": 256, "inputs": {"v0": [float(i % 8) for i in range(256)]}}
(here / "divergent8.batch.json").write_text(json.dumps(eight, separators=(",", ":")) + "\n")

# A plane y = -1 seen from the origin looking along +z, the horizon at the top
# of the image: screen y runs from -0.02 (far) to -1 (near). uv = world (x, z)/4.
PW, PH = 256, 192
pu, pv = [], []
for y in range(PH):
    sy = -0.02 - (y + 0.5) / PH * 0.98
    for x in range(PW):
        sx = ((x + 0.5) / PW * 2.0 - 1.0) * PW / PH
        t = -1.0 / sy
        pu.append(round(sx * t * 0.25, 6))
        pv.append(round(t * 0.25, 6))
plane = {
    "width": PW, "height": PH,
    "inputs": {"v0": pu, "v1": pv},
    "textures": {"t0": {"procedural": "checker", "width": 64, "height": 64, "squares": 8,
                        "colors": [[0.95, 0.95, 0.9], [0.1, 0.12, 0.2]]}},
    "samplers": {"s0": {"filter": "trilinear", "wrap": "repeat"}},
}
(here / "plane.batch.json").write_text(json.dumps(plane, separators=(",", ":")) + "\n")

# The procedural checker over the same plane, as a plain uv image.
proc_b = {"width": W, "height": H,
          "inputs": {"v0": [round((i % W + 0.5) / W, 6) for i in range(W * H)],
                     "v1": [round((i // W + 0.5) / H, 6) for i in range(W * H)]},
          "constants": {"cb0": [0.9, 0.8, 0.3, 0.15, 0.2, 0.5]}}
(here / "procedural.batch.json").write_text(json.dumps(proc_b, separators=(",", ":")) + "\n")
