#!/usr/bin/env bash
# Two threads against one (issue 7: "at least 1.8x one thread on two cores for
# render and sweep"), in ROUNDS alternating whole-process runs of each:
#   render: a SIZE x SIZE copy of programs/scenes/shadow.scene.json, functional
#   sweep:  programs/latency.sasm over --lanes 8,16,32,64 --contexts 1..16
#           --tex-latency 25..950:25 (2432 points)
# For each it prints the median wall time and their ratio, and two figures that
# tell the code from the host on a shared machine:
#   CPUs busy  = CPU time (user + sys, getrusage) / wall time: how many cores
#                the run kept busy (1.0 for one thread; 2.0 is a perfect split);
#   CPU ratio  = CPU time on two threads / on one: above 1 when the same work
#                cost more CPU beside the other thread (a busy host's shared
#                cores, or the kernel's locks).
# Wall ratio = CPUs busy on two / on one / CPU ratio, so a low wall ratio with
# CPUs busy near 2 is the host; CPUs busy well below 2 is the code's serial part.
# Outputs (PNG, CSV) are checked byte-identical between the thread counts.
#   ROUNDS=9 SIZE=1536 WHAT=render,sweep bash benches/threads.sh
set -euo pipefail
cd "$(dirname "$0")/.."
ROUNDS=${ROUNDS:-9}
SIZE=${SIZE:-1536}
WHAT=${WHAT:-render,sweep}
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
python3 - "$bin" "$work" "$ROUNDS" "$WHAT" "$PWD" <<'EOF'
import filecmp, os, statistics, subprocess, sys, time
bin, work, rounds, what, root = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4].split(","), sys.argv[5]

def command(kind, t):
    if kind == "render":
        return [bin, "render", f"{work}/scene.json", "--mode", "functional", "--threads", str(t),
                "--image", f"{work}/render{t}.png"], f"{work}/render{t}.png"
    return [bin, "sweep", f"{root}/programs/latency.sasm", "--lanes", "8,16,32,64", "--contexts", "1..16",
            "--tex-latency", "25..950:25", "--threads", str(t), "--out", f"{work}/sweep{t}.csv"], f"{work}/sweep{t}.csv"

def run(kind, t):
    cmd, _ = command(kind, t)
    before = os.times()
    start = time.monotonic()
    subprocess.run(cmd, check=True, capture_output=True)
    wall = time.monotonic() - start
    after = os.times()
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    return wall, cpu

for kind in what:
    wall = {1: [], 2: []}
    cpu = {1: [], 2: []}
    for r in range(rounds):
        # Alternate which goes first, so a drift of the host spreads over both.
        for t in ((1, 2) if r % 2 == 0 else (2, 1)):
            w, c = run(kind, t)
            wall[t].append(w)
            cpu[t].append(c)
    if not filecmp.cmp(command(kind, 1)[1], command(kind, 2)[1], shallow=False):
        sys.exit(f"{kind}: the outputs differ between 1 and 2 threads")
    med = {t: statistics.median(wall[t]) for t in (1, 2)}
    busy = {t: statistics.median(c / w for c, w in zip(cpu[t], wall[t])) for t in (1, 2)}
    cpu_ratio = statistics.median(b / a for a, b in zip(cpu[1], cpu[2]))
    print(f"{kind}: 1 thread median {med[1]:.3f} s ({min(wall[1]):.3f}-{max(wall[1]):.3f}), "
          f"2 threads {med[2]:.3f} s ({min(wall[2]):.3f}-{max(wall[2]):.3f}): {med[1] / med[2]:.2f}x")
    print(f"{kind}: per round " + " ".join(f"{a / b:.2f}" for a, b in zip(wall[1], wall[2])))
    print(f"{kind}: CPUs busy {busy[1]:.2f} on 1 thread, {busy[2]:.2f} on 2; CPU ratio 2/1 {cpu_ratio:.2f}; "
          f"outputs byte-identical")
EOF
