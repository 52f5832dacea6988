"""Independent references for the Cornell box benchmark (benchmarks/bench_references.py).

``usd_to_mitsuba`` turns a USD stage into a Mitsuba 3 scene (the converter belongs to the
benchmark, not to rbvk); ``mitsuba_render`` and ``cycles_bake`` are scripts run by the
Python of a separate virtual environment that has ``mitsuba`` or ``bpy``.
"""
