#!/usr/bin/env bash
# Issue 7: how the cost of `shadercore screen` grows with the fragment count.
#
# Renders one peer shader (default blinn_phong_spot; SHADER to change) over
# square framebuffers of 256² (64 K fragments) to 4096² (16 M), one thread,
# functional mode at 64 lanes (MODE, LANES, THREADS to change), and prints for
# each size the time per frame, fragments/s and the peak RSS, then the
# least-squares exponent b of time ∝ fragments^b (1 = linear) and the peak
# RSS beside the framebuffer's own size (width·height·4 bytes, twice over
# while the PNG is not written: only the u32 framebuffer is held).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
SHADER="${SHADER:-blinn_phong_spot}"
MODE="${MODE:-functional}"
LANES="${LANES:-64}"
THREADS="${THREADS:-1}"
SIZES="${SIZES:-256 512 1024 2048 4096}"
SC="${SHADERCORE:-$ROOT/target/release/shadercore}"
[ -n "${SHADERCORE:-}" ] || (cd "$ROOT" && cargo build --release --quiet --bin shadercore)
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
printf "%-6s %12s %12s %14s %12s %12s\n" side fragments s/frame fragments/s peak_RSS_MiB fb_MiB
for n in $SIZES; do
  python3 - "$ROOT/programs/peer/$SHADER.screen.json" "$TMP/s$n.json" "$n" "$ROOT/programs/peer" <<'PY'
import json, sys, os
src, dst, n, base = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
d = json.load(open(src))
d["width"] = d["height"] = n
for t in d.get("textures", {}).values():
    if isinstance(t, dict) and "file" in t:
        t["file"] = os.path.join(base, t["file"])
json.dump(d, open(dst, "w"))
PY
  # Enough frames for about a second of shading at the larger sizes.
  frames=$(( 4 * 1024 * 1024 / (n * n) )); [ "$frames" -ge 1 ] || frames=1
  /usr/bin/time -f "%M" -o "$TMP/rss" "$SC" screen "$ROOT/programs/peer/$SHADER.sasm" "$TMP/s$n.json" \
    --mode "$MODE" --lanes "$LANES" --threads "$THREADS" --frames "$frames" --stats "$TMP/st.json" >/dev/null
  python3 - "$TMP/st.json" "$TMP/rss" "$n" <<'PY' | tee -a "$TMP/rows"
import json, sys
t = json.load(open(sys.argv[1]))["timing"]
rss = int(open(sys.argv[2]).read().split()[-1]) / 1024
n = int(sys.argv[3])
f = t["fragments_per_frame"]
print(f"{n:<6} {f:>12} {t['seconds'] / t['frames']:>12.5f} {t['fragments_per_second']:>14.0f} {rss:>12.1f} {n * n * 4 / 2**20:>12.1f}")
PY
done
python3 - "$TMP/rows" <<'PY'
import math, sys
rows = [l.split() for l in open(sys.argv[1])]
xs = [math.log(float(r[1])) for r in rows]
ys = [math.log(float(r[2])) for r in rows]
n = len(xs); mx = sum(xs) / n; my = sum(ys) / n
b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
print(f"time per frame ∝ fragments^{b:.3f} over {rows[0][1]}..{rows[-1][1]} fragments (1 = linear)")
over = [float(r[4]) - float(r[5]) for r in rows]
print("peak RSS minus the framebuffer (MiB): " + ", ".join(f"{r[0]}²: {o:.1f}" for r, o in zip(rows, over)))
PY
