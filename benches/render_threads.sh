#!/usr/bin/env bash
# Two threads against one for `shadercore render`: a SIZE×SIZE copy of
# programs/scenes/shadow.scene.json in functional mode, ROUNDS alternating
# whole-process runs of each, medians and the ratio of the medians; the
# images are checked byte-identical. Each run also prints its phases.
#   ROUNDS=9 SIZE=1536 bash benches/render_threads.sh
set -euo pipefail
cd "$(dirname "$0")/.."
ROUNDS=${ROUNDS:-9}
SIZE=${SIZE:-1536}
cargo build --release --locked -q
bin=$PWD/target/release/shadercore
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The copy names its program by absolute path, so it can live outside programs/.
python3 - "$PWD" "$SIZE" "$work/scene.json" <<'EOF'
import json, sys
root, size, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
scene = json.load(open(f"{root}/programs/scenes/shadow.scene.json"))
scene["camera"]["width"] = scene["camera"]["height"] = size
for m in scene["materials"]:
    m["program"] = f"{root}/programs/{m['program'].removeprefix('../')}"
json.dump(scene, open(out, "w"))
EOF
python3 - "$bin" "$work" "$ROUNDS" <<'EOF'
import filecmp, statistics, subprocess, sys, time
bin, work, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
times = {1: [], 2: []}
for r in range(1, rounds + 1):
    for t in (1, 2):
        start = time.monotonic()
        out = subprocess.run([bin, "render", f"{work}/scene.json", "--mode", "functional", "--threads", str(t),
                              "--image", f"{work}/t{t}.png"], check=True, capture_output=True, text=True).stdout
        times[t].append(time.monotonic() - start)
        for line in out.splitlines():
            if line.startswith(("shading:", "other work:")):
                print(f"  round {r}, {t} thread(s): {line}")
    if not filecmp.cmp(f"{work}/t1.png", f"{work}/t2.png", shallow=False):
        sys.exit("images differ between 1 and 2 threads")
m1, m2 = statistics.median(times[1]), statistics.median(times[2])
print(f"1 thread:  median {m1:.3f} s ({min(times[1]):.3f}-{max(times[1]):.3f})")
print(f"2 threads: median {m2:.3f} s ({min(times[2]):.3f}-{max(times[2]):.3f})")
print(f"ratio of medians: {m1 / m2:.2f}x")
print("per round:", " ".join(f"{a / b:.2f}" for a, b in zip(times[1], times[2])))
EOF
