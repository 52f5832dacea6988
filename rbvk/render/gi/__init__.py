"""Indirect light of the interactive renderer (issue 4, section 2), pass by pass.

- `rsm_light.py` turns a UsdLux light into the projection and power of its reflective
  shadow map (`rbvk/passes/rsm.py` renders it);
- `vpl.py` samples virtual point lights from a read-back RSM in proportion to flux;
- `points.py` samples the scene points that imperfect shadow maps splat
  (`rbvk/passes/ism.py`);
- `rbvk/passes/vpl_gather.py` splits the G-buffer, gathers the VPLs interleaved and
  filters the interleave pattern away;
- `mis.py` the multiple-importance weights of the bidirectional estimator.

Positions throughout are centre-relative metres (the scene's bounding-sphere centre, as
the G-buffer's), so float32 keeps its precision far from the origin.
"""
