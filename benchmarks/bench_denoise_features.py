"""What `--denoise` does to sharp light-map features, on a synthetic chart with a known
field (no GPU): a hard shadow edge and thin dark lines (1, 2 and 4 texels wide, 20 % of
the light around them, as a contact shadow under a thin rail), under independent
Gaussian texel noise of a few relative levels, through rbvk.bake.denoise.denoise_map.

Per noise level: the chart's relative RMS error before and after, the shadow edge's
10-90 % rise in texels after denoising (the field's is 0), and how much of each line's
depth (1 - 0.2) the denoised map keeps (mean over the line's texels; 1 = all of it).

    python benchmarks/bench_denoise_features.py
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
import tests.conftest  # noqa: E402,F401  (maps usd_io/ and cli/ into rbvk in a plain checkout)
from rbvk.bake.denoise import denoise_map  # noqa: E402

SIZE, EDGE, SHADOW = 128, 40, 0.2
LINES = {1: 70, 2: 86, 4: 104}  # width in texels: first column
NOISE = (0.01, 0.03, 0.1)


def field() -> np.ndarray:
    f = np.ones((SIZE, SIZE))
    f[:, :EDGE] = SHADOW  # a hard shadow edge between columns EDGE - 1 and EDGE
    for width, x in LINES.items():
        f[:, x:x + width] = SHADOW
    return np.repeat(f[..., None], 3, axis=2)


def rise(profile: np.ndarray) -> float:
    """Texels between 10 % and 90 % of the way from shadow to light, left of the lines."""
    p = (profile[:LINES[1] - 8] - SHADOW) / (1 - SHADOW)
    return float(np.argmax(p >= 0.9) - np.argmax(p >= 0.1))


def main() -> int:
    truth = field()
    covered = np.ones((SIZE, SIZE), bool)
    rng = np.random.default_rng(0)
    print("| texel noise | rmse before | rmse after | edge 10-90 % (texels) | "
          + " | ".join(f"{w}-texel line depth kept" for w in LINES) + " |")
    print("|---:|---:|---:|---:|" + "---:|" * len(LINES))
    for sigma in NOISE:
        noisy = truth * (1 + sigma * rng.standard_normal(truth.shape))
        out = denoise_map(noisy, covered)
        rms = [float(np.sqrt(np.mean(((x - truth) / truth) ** 2))) for x in (noisy, out)]
        profile = out[8:-8, :, 0].mean(axis=0)
        kept = [(1 - out[8:-8, x:x + w, 0].mean()) / (1 - SHADOW) for w, x in LINES.items()]
        print(f"| {sigma:.2f} | {rms[0]:.4f} | {rms[1]:.4f} | {rise(profile):.0f} | "
              + " | ".join(f"{k:.2f}" for k in kept) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
