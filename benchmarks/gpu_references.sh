#!/usr/bin/env bash
# GPU (Mitsuba 3, cuda_ad_rgb) reference renders for benchmarks/bench_accuracy.py, meant for a
# machine with an NVIDIA GPU and Python 3.12 (the device tool's), run from anywhere:
#
#   SECONDS_RENDER=480 bash benchmarks/gpu_references.sh [JOBS_DIR] [SITE_TARBALL] [OUT_DIR]
#
#   JOBS_DIR      folder with jobs.json (bench_accuracy.py --prepare-references DIR), default .devcarry/ref_jobs
#   SITE_TARBALL  tar.xz of an unpacked mitsuba + drjit site-packages (cp312 wheels, the variants other
#                 than cuda_ad_rgb may be stripped), default .devcarry/site.tar.xz; "" = use the installed mitsuba
#   OUT_DIR       where the batch writes refsN.npz, batch_log.json and render.log, default $OUT/refs
#                 (or ./gpu_refs_out without $OUT)
#
# Environment: SECONDS_RENDER (render seconds of all jobs together, default 480), SPP_PER_PASS (256),
# VARIANT (cuda_ad_rgb), SITE_DIR (where the tarball is unpacked, /tmp/site).
# Bring the output back and pool it with the committed reference:
#   bench_accuracy.py --scenes SCENE --import-references OUT_DIR --merge-references --reference-device "..."
#   bench_accuracy.py --scenes SCENE --export-references
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
JOBS_DIR="${1:-.devcarry/ref_jobs}"
SITE_TARBALL="${2-.devcarry/site.tar.xz}"
if [ -n "${OUT:-}" ]; then DEFAULT_OUT="$OUT/refs"; else DEFAULT_OUT="$ROOT/gpu_refs_out"; fi
OUT_DIR="${3:-$DEFAULT_OUT}"
SECONDS_RENDER="${SECONDS_RENDER:-480}"
SPP_PER_PASS="${SPP_PER_PASS:-256}"
VARIANT="${VARIANT:-cuda_ad_rgb}"
SITE_DIR="${SITE_DIR:-/tmp/site}"

if [ -n "$SITE_TARBALL" ]; then
    mkdir -p "$SITE_DIR"
    tar -xJf "$SITE_TARBALL" -C "$SITE_DIR"
    export PYTHONPATH="$SITE_DIR${PYTHONPATH:+:$PYTHONPATH}"
fi
mkdir -p "$OUT_DIR"
nvidia-smi -L
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader || true
python3 --version
python3 -c "from importlib.metadata import version as v; print('mitsuba', v('mitsuba'), 'drjit', v('drjit'))" || true
PYTHONUNBUFFERED=1 python3 benchmarks/references/mitsuba_render.py batch "$JOBS_DIR/jobs.json" "$OUT_DIR" \
    --variant "$VARIANT" --seconds "$SECONDS_RENDER" --spp-per-pass "$SPP_PER_PASS" 2>&1 | tee "$OUT_DIR/render.log"
