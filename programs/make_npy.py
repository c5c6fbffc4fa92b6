#!/usr/bin/env python3
"""NumPy batches: how an experiment hands shadercore millions of fragments.

    python3 programs/make_npy.py
        regenerates programs/diffuse.npz and programs/diffuse.npz.json, the
        shipped diffuse batch (programs/diffuse.batch.json) as NumPy columns;
        `shadercore run programs/diffuse.sasm --batch programs/diffuse.npz.json`
        gives the same output as the JSON batch, byte for byte.

    python3 programs/make_npy.py --fragments 4000000 --out /tmp/big
        writes an experiment's batch of N lit sphere fragments: /tmp/big/batch.json
        (the constants, texture and sampler), /tmp/big/normals.npy (an (N, 3)
        array for v0..v2) and /tmp/big/uv.npz (v4 and v5); run it with
        `shadercore run programs/diffuse.sasm --batch /tmp/big/batch.json`.

Needs numpy (pip install numpy). The format is in README.md, "NumPy batches".
"""
import argparse, json, pathlib

import numpy as np

here = pathlib.Path(__file__).parent


def shipped():
    batch = json.loads((here / "diffuse.batch.json").read_text())
    inputs = batch.pop("inputs")
    # JSON numbers to f32 as the simulator reads them: to the nearest f64, then the nearest f32.
    col = lambda k: np.asarray(inputs[k], dtype=np.float64).astype(np.float32)
    normals = np.stack([col("v0"), col("v1"), col("v2")], axis=1)  # shape (4096, 3): v0..v2
    np.savez_compressed(here / "diffuse.npz", **{"v0..v2": normals, "v4": col("v4"), "v5": col("v5")})
    batch = {"width": batch.pop("width"), "height": batch.pop("height"), "inputs": {"npz": "diffuse.npz"}, **batch}
    (here / "diffuse.npz.json").write_text(json.dumps(batch) + "\n")


def experiment(n, out):
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(1)
    # Random points on the visible hemisphere of a unit sphere, their normals and uv.
    normals = rng.normal(size=(n, 3)).astype(np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    normals[:, 2] = np.abs(normals[:, 2])
    u = (0.5 + np.arctan2(normals[:, 0], normals[:, 2]) / (2 * np.pi)) * 2
    v = 0.5 - np.arcsin(normals[:, 1]) / np.pi
    np.save(out / "normals.npy", normals)  # one (N, 3) float32 array: v0, v1, v2
    np.savez(out / "uv.npz", v4=u.astype(np.float32), v5=v.astype(np.float32))  # uncompressed loads fastest
    light = np.array([-0.4, 0.5, 0.77])
    batch = {
        "fragments": n,
        "inputs": {"v0..v2": {"npy": "normals.npy"}, "npz": "uv.npz"},
        "constants": {"cb0": (light / np.linalg.norm(light)).round(6).tolist()},
        "textures": {"t0": {"procedural": "checker", "width": 64, "height": 64, "squares": 8}},
        "samplers": {"s0": {"filter": "bilinear", "wrap": "repeat"}},
    }
    (out / "batch.json").write_text(json.dumps(batch, indent=1) + "\n")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fragments", type=int, help="write an experiment batch of this many fragments")
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("npy-batch"), help="its folder")
    a = p.parse_args()
    if a.fragments:
        experiment(a.fragments, a.out)
    else:
        shipped()
