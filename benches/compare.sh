#!/usr/bin/env bash
# Issue 7: shadercore against Mesa's CPU rasterizers (the peer benchmark in
# /work/shared/peers/mesa), fragments/s side by side in one run.
#
# Both sides render bench.c's full-screen quad at 1024x1024 end to end:
# rasterize, interpolate, shade, write the RGBA8 framebuffer. Ours runs
# `shadercore screen programs/peer/<shader>.sasm programs/peer/<shader>.screen.json`
# and reports the rate measured inside (parsing and PNG encoding excluded); the
# peer's `bench` times glDrawArrays + glFinish per frame (see its README). Both
# render one untimed warm-up frame first (ours: --warmup 1) and keep one
# framebuffer for every frame.
# Configurations, interleaved per shader and round to spread the machine's drift:
#   llvmpipe LP_NUM_THREADS=1 and default threads (1024x1024), softpipe (SP_SIZE,
#   256x256 as run.sh), ours functional at --lanes 8 and 64 with --threads 1 and
#   all cores, ours cycle mode at 64 lanes (one simulated core: one thread).
# Every cell is the median over ROUNDS rounds. Ratios are ours / llvmpipe at
# the same thread count. Then our 1024x1024 framebuffer (functional, 64 lanes,
# all cores) is checked pixel by pixel against the f64 reference
# (examples/peer_verify.rs), failing above 1/255, and the framebuffers of every
# configuration of ours must be byte-identical.
#
# Environment: SHADERS (comma list; default the issue's four; EXTRAS=1 adds
# branchy_block4, branchy_pixel, passthrough), ROUNDS (3), SECONDS_PER_REP
# (peer window per round, 0.5), FRAMES (ours per functional run, 4),
# CYCLE_FRAMES (1), SIZE (1024x1024, the screen files' size; other sizes need
# regenerated screen files), SP_SIZE (256x256), SKIP_PEER=1, SKIP_OURS=1, NO_CYCLE=1,
# SHADERCORE (the binary; default target/release/shadercore).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
PEER="${PEER_DIR:-/work/shared/peers/mesa}"
ROUNDS="${ROUNDS:-3}"
SECONDS_PER_REP="${SECONDS_PER_REP:-0.5}"
FRAMES="${FRAMES:-4}"
CYCLE_FRAMES="${CYCLE_FRAMES:-1}"
SP_SIZE="${SP_SIZE:-256x256}"
LP_SIZE="${SIZE:-1024x1024}"
SHADERS="${SHADERS:-diffuse_tex,blinn_phong_spot,branchy_heavy_block4,branchy_heavy_pixel}"
if [ "${EXTRAS:-0}" = 1 ]; then SHADERS="$SHADERS,branchy_block4,branchy_pixel,passthrough"; fi
NPROC="$(nproc)"
IFS=, read -r -a SH <<<"$SHADERS"

TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
mkdir -p "$TMP/res" "$TMP/fb"

# ---- build both sides (never into the peer's read-only directory) ----------
if [ "${SKIP_PEER:-0}" != 1 ]; then
  echo "building the peer's bench.c into $TMP" >&2
  gcc -O2 -Wall -Wextra -o "$TMP/bench" "$PEER/bench.c" -lEGL -lGLESv2 -lm
fi
if [ "${SKIP_OURS:-0}" != 1 ]; then
  echo "building shadercore --release" >&2
  (cd "$ROOT" && cargo build --release --quiet --bin shadercore --example peer_verify)
  SC="${SHADERCORE:-$ROOT/target/release/shadercore}"
  VERIFY="$ROOT/target/release/examples/peer_verify"
  if ! "$SC" screen --help >/dev/null 2>&1; then
    echo "compare.sh: this shadercore has no 'screen' command (issue 7's rasterizing runner); run with SKIP_OURS=1 for the peer alone" >&2
    exit 1
  fi
fi

export LIBGL_ALWAYS_SOFTWARE=1 EGL_PLATFORM=surfaceless
unset LP_NUM_THREADS GALLIUM_DRIVER MESA_LOADER_DRIVER_OVERRIDE

status=0
# shader config fragments/s
record() {
  if [ -n "$3" ]; then echo "$3" >>"$TMP/res/$1.$2"; else echo "!!! no rate for $1 $2" >&2; status=1; fi
}

# peer: driver threads(- = default) size label shader
peer_run() {
  local driver=$1 threads=$2 size=$3 label=$4 s=$5 envs out rc
  envs=(GALLIUM_DRIVER="$driver")
  [ "$threads" != "-" ] && envs+=(LP_NUM_THREADS="$threads")
  set +e
  out="$(env "${envs[@]}" "$TMP/bench" --size "$size" --seconds "$SECONDS_PER_REP" --reps 1 \
        --expect "$driver" --shader "$s" --label "$label" 2>&1)"
  rc=$?
  set -e
  if [ $rc -ne 0 ]; then
    echo "!!! peer $label $s failed (exit $rc; 3 = its pixel check failed):" >&2
    echo "$out" >&2
    status=1
    return
  fi
  local m
  m="$(awk '/^RESULT/ { for (i = 5; i <= NF; i++) if ($i ~ /^mfrag_s=/) { sub("mfrag_s=", "", $i); print $i * 1e6 } }' <<<"$out")"
  record "$s" "$label" "$m"
}

# ours: mode lanes threads frames label shader [fb.png]
ours_run() {
  local mode=$1 lanes=$2 threads=$3 frames=$4 label=$5 s=$6 png=${7:-} args
  # One untimed warm-up frame, as bench.c renders one before its timed windows.
  args=(screen "$ROOT/programs/peer/$s.sasm" "$ROOT/programs/peer/$s.screen.json" --frames "$frames" --warmup 1
        --threads "$threads" --lanes "$lanes" --mode "$mode" --stats "$TMP/stats.json")
  [ -n "$png" ] && args+=(--image "$png")
  if ! "$SC" "${args[@]}" >"$TMP/ours.txt" 2>&1; then
    echo "!!! shadercore $label $s failed:" >&2
    cat "$TMP/ours.txt" >&2
    status=1
    return
  fi
  record "$s" "$label" "$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["timing"]["fragments_per_second"])' "$TMP/stats.json")"
}

OURS_CONFIGS=("functional 8 1 ours_f8_1t" "functional 64 1 ours_f64_1t"
              "functional 8 $NPROC ours_f8_all" "functional 64 $NPROC ours_f64_all")
# Cycle mode simulates one core, so it runs on one thread (`screen` ignores --threads there).
[ "${NO_CYCLE:-0}" = 1 ] || OURS_CONFIGS+=("cycle 64 1 ours_c64_1t")

for round in $(seq 1 "$ROUNDS"); do
  echo "round $round/$ROUNDS" >&2
  for s in "${SH[@]}"; do
    if [ "${SKIP_PEER:-0}" != 1 ]; then
      peer_run llvmpipe 1 "$LP_SIZE" llvmpipe_1t "$s"
    fi
    if [ "${SKIP_OURS:-0}" != 1 ]; then
      for cfg in "${OURS_CONFIGS[@]}"; do
        read -r mode lanes threads label <<<"$cfg"
        frames=$FRAMES
        [ "$mode" = cycle ] && frames=$CYCLE_FRAMES
        png=""
        [ "$round" = 1 ] && png="$TMP/fb/$s.$label.png"
        ours_run "$mode" "$lanes" "$threads" "$frames" "$label" "$s" "$png"
      done
    fi
    if [ "${SKIP_PEER:-0}" != 1 ]; then
      peer_run llvmpipe - "$LP_SIZE" llvmpipe_all "$s"
      peer_run softpipe - "$SP_SIZE" softpipe "$s"
    fi
  done
done

# ---- table ----------------------------------------------------------------
median() { [ -s "$1" ] && sort -g "$1" | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }' || echo ""; }
COLS=(softpipe llvmpipe_1t llvmpipe_all ours_f8_1t ours_f64_1t ours_f8_all ours_f64_all ours_c64_1t)
echo
echo "Fragments per second, M = 1e6 (median of $ROUNDS interleaved rounds; $NPROC cores; softpipe at $SP_SIZE, the rest at $LP_SIZE)"
echo "ours = shadercore screen (f = functional, c = cycle mode; 8/64 = lanes; 1t = --threads 1, all = --threads $NPROC)"
printf "%-22s" shader; for c in "${COLS[@]}"; do printf " %12s" "$c"; done; echo
for s in "${SH[@]}"; do
  printf "%-22s" "$s"
  for c in "${COLS[@]}"; do
    m="$(median "$TMP/res/$s.$c")"
    if [ -n "$m" ]; then printf " %12.2f" "$(awk -v m="$m" 'BEGIN { print m / 1e6 }')"; else printf " %12s" -; fi
  done
  echo
done
echo
echo "Ratios: ours / llvmpipe at the same thread count (1t: LP_NUM_THREADS=1; all: default = $NPROC threads), and ours / softpipe"
RCOLS=("ours_f8_1t llvmpipe_1t" "ours_f64_1t llvmpipe_1t" "ours_c64_1t llvmpipe_1t"
       "ours_f8_all llvmpipe_all" "ours_f64_all llvmpipe_all"
       "ours_f64_1t softpipe" "ours_c64_1t ours_f64_1t" "ours_f64_all ours_f64_1t")
printf "%-22s" shader; for rc in "${RCOLS[@]}"; do read -r a b <<<"$rc"; printf " %24s" "$a/$b"; done; echo
for s in "${SH[@]}"; do
  printf "%-22s" "$s"
  for rc in "${RCOLS[@]}"; do
    read -r a b <<<"$rc"
    ma="$(median "$TMP/res/$s.$a")"; mb="$(median "$TMP/res/$s.$b")"
    if [ -n "$ma" ] && [ -n "$mb" ]; then printf " %24.3f" "$(awk -v a="$ma" -v b="$mb" 'BEGIN { print a / b }')"; else printf " %24s" -; fi
  done
  echo
done

# ---- verification -----------------------------------------------------------
if [ "${SKIP_OURS:-0}" != 1 ]; then
  echo
  echo "Verification of our ${LP_SIZE} framebuffers against the f64 reference (bench.c's ref_pixel), every pixel:"
  for s in "${SH[@]}"; do
    fb="$TMP/fb/$s.ours_f64_all.png"
    if [ ! -s "$fb" ]; then echo "$s: no framebuffer" >&2; status=1; continue; fi
    if ! "$VERIFY" "$s" "$fb" 1; then status=1; fi
    for other in "$TMP/fb/$s".*.png; do
      if ! cmp -s "$fb" "$other"; then
        echo "!!! $s: $(basename "$other") differs from the functional 64-lane framebuffer (determinism)" >&2
        status=1
      fi
    done
  done
fi
[ $status -eq 0 ] && echo "all checks passed" || echo "SOME CHECKS FAILED" >&2
exit $status
