"""GPU cost of an IES profile in the bake's explicit light sampling.

A floor (2 x 2 m) under a downward DiskLight, baked twice with the same seed: without a
profile and with a flat 1 cd profile on a fine table (91 vertical x 73 horizontal angles,
not normalized, so every factor is 1 and both bakes draw the same samples). Reports the
area-light pass's GPU milliseconds (timestamps) and samples of each, the bake's
estimated error, and the relative RMS difference of the two light maps (float32 only).

    python benchmarks/bench_ies.py [--texel 0.02] [--repeats 3]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import tests.conftest  # noqa: E402,F401  (maps usd_io/ and cli/ into rbvk in a plain checkout)
from tests.bake.test_lights_bake import FLOOR  # noqa: E402  (the floor the IES bake test uses)
from tests.usd.ies_files import write_ies  # noqa: E402

DISK = """def DiskLight "light" (
    prepend apiSchemas = ["ShapingAPI"]
)
{{
    float inputs:intensity = 20
    float inputs:radius = 0.1
    float inputs:shaping:cone:angle = 180
    {ies}
    float3 xformOp:rotateXYZ = (-90, 0, 0)
    double3 xformOp:translate = (0, 0.5, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}}"""


def main(argv=None) -> int:
    os.environ.setdefault("RBVK_VALIDATION", "0")
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.pipeline import load_scene
    from rbvk.bake.loop import bake_of
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--texel", type=float, default=0.02)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)
    device = Device(args.device, features=("shaderBufferFloat32AtomicAdd",))
    commands = CommandPool(device, "bench_ies")
    tmp = Path(tempfile.mkdtemp())
    write_ies(tmp / "flat.ies", np.linspace(0, 90, 91), np.linspace(0, 360, 73), np.ones((73, 91)))
    maps = {}
    print(f"device: {device.record.name}; floor texel {args.texel} m")
    try:
        for name, ies in (("no profile", ""), ("IES profile", "asset inputs:shaping:ies:file = @flat.ies@")):
            path = tmp / "floor.usda"
            path.write_text(FLOOR.format(h=1.0, light=DISK.format(ies=ies)))
            scene = load_scene(path, None)
            atlas = build_atlas(scene.triangles, scene.groups, args.texel)
            ms = []
            for _ in range(args.repeats):
                r = bake_of(device, commands, scene.triangles, scene.albedo, scene.emission, atlas, 2, 0, 64, 0,
                         scene.dome, tuple(scene.distant), tuple(scene.area), target_error=0.004)
                ms.append(r.gpu_ms.get("area_light", 0.0))
            maps[name] = r.irradiance[atlas.covered]
            _, samples, error = r.light_errors[0]
            print(f"{name:12s}: area-light GPU {min(ms):8.1f} ms (best of {args.repeats}), {samples} samples, "
                  f"{int(atlas.covered.sum())} texels, estimated error {error:.4f}")
        a, b = maps["no profile"], maps["IES profile"]
        print(f"relative RMS difference of the two maps: {np.sqrt(np.mean((a - b) ** 2) / np.mean(a ** 2)):.2e}")
    finally:
        commands.destroy()
        device.destroy()
    return 0


if __name__ == "__main__":
    sys.exit(main())
