#!/usr/bin/env bash
# The GPU rows of BENCHMARKS.md that are not measured yet on the code as it is, one
# command each, in the order of their sections. Run from the checkout on a machine with
# a Vulkan GPU (RBVK_DEVICE picks it; default: the first NVIDIA device); each command's
# output goes to benchmarks/out/gpu_rows/NN-name.txt. Section 8 needs the Mitsuba
# reference made once by bench_references.py on a machine with Mitsuba (carry
# benchmarks/out/references/), section 17 its three cached Mitsuba renders
# (benchmarks/out/reference_mode/).
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export RBVK_VALIDATION=0 RBVK_DEVICE="${RBVK_DEVICE:-nvidia}"
out=benchmarks/out/gpu_rows
mkdir -p "$out"
row() {  # row NAME COMMAND...: run one benchmark, keep its output, go on if it fails
    local name=$1; shift
    echo "== $name: $*" >&2
    "$@" > "$out/$name.txt" 2>&1 || echo "   failed (rc $?), see $out/$name.txt" >&2
}
d=(--device "$RBVK_DEVICE")
row 01-bundle python3 benchmarks/bench_bundle.py --triangles 10000 100000 --resolutions 262 512 1024 2048 \
    --error-samples 0 "${d[@]}"
row 03-chain-step python3 benchmarks/bench_chain_step.py --directions 4096 --repeat 3 "${d[@]}"
row 05-sh-orders python3 benchmarks/bench_sh_orders.py --orders 0 1 2 --directions 4096 --bounces 3 "${d[@]}"
row 06-tessellation-small python3 benchmarks/bench_tessellation.py --quads 8 --texel-size 0.05 --directions 128 "${d[@]}"
row 06-tessellation-large python3 benchmarks/bench_tessellation.py --quads 16 --texel-size 0.00625 --directions 512 "${d[@]}"
row 07-sectors python3 benchmarks/bench_sectors.py --segments 8 --max-texels 0 8000 4000 "${d[@]}"
row 04-directions python3 benchmarks/bench_bake_scaling.py --boxes 64 --texel-sizes 0.1 --directions 64 256 1024 "${d[@]}"
row 08-references python3 benchmarks/bench_references.py --skip-mitsuba --skip-cycles \
    --targets 0.08 0.04 0.02 0.01 0.005 --out-dir "$out/references" \
    --reference benchmarks/out/references/cornell_box.128x128.reference.npz "${d[@]}"
row 09-interactive python3 benchmarks/bench_interactive.py --width 1920 --height 1080 --frames 20 "${d[@]}"
row 09-temporal python3 benchmarks/bench_interactive.py --width 1920 --height 1080 --frames 20 --temporal "${d[@]}"
row 10-gi-passes python3 benchmarks/bench_gi_passes.py --width 1920 --height 1080 --frames 32 "${d[@]}"
row 11-bidir python3 benchmarks/bench_bidir.py --width 1920 --height 1080 "${d[@]}"
row 12-gbuffer-tessellation python3 benchmarks/bench_gbuffer_tessellation.py --width 1920 --height 1080 \
    --estimator bidir "${d[@]}"
row 13-multibounce python3 benchmarks/bench_multibounce.py --width 1920 --height 1080 "${d[@]}"
row 13-multibounce-points python3 benchmarks/bench_multibounce.py --width 1920 --height 1080 --bounces 3 \
    --bundle-geometry points --reference-frames 8 "${d[@]}"
row 14-splats python3 benchmarks/bench_splats.py --width 1920 --height 1080 --eye-bundle-res 256 \
    --eye-directions 64 --max-split 6 "${d[@]}"
row 15-textured-opacity python3 benchmarks/bench_textured_opacity.py --directions 1024 --repeat 3 "${d[@]}"
row 16-ies python3 benchmarks/bench_ies.py --repeats 5 "${d[@]}"
row 17-reference-mode python3 benchmarks/bench_reference_mode.py --skip-mitsuba --reference-frames 256 \
    --bidir-mean-frames 256 "${d[@]}"
