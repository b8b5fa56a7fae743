"""Bakes one Cycles reference (or a timing run) of a scene built by scenes.py.

Run: blender -b SCENE.blend -t 2 -P scripts/cycles/bake.py -- \
         --layout LAYOUT.json --samples N --seed S --kind DIFFUSE|POSITION --out DIR

LAYOUT.json is `cycles_compare layout` of the scene's glTF: each node's Kiln region size. Every
mesh object is baked into its own float image of exactly that size, in one bake call, through
its "Lightmap" UV layer (the glTF's TEXCOORD_1), so Blender's texels are Kiln's texels. DIFFUSE
(direct + indirect, no colour) stores E / pi; POSITION stores the world position (Blender axes),
for the mapping check. Writes DIR/<object>.f32 (RGB f32, row 0 = glTF v = 0) and DIR/bake.json
with the settings, the wall seconds of the bake call alone (`bpy.ops.object.bake`: scene sync,
BVH build and sampling; not Blender's start nor loading the file) and the CPU seconds of
Blender's process over that call (all threads; less sensitive to a busy machine).
"""

import argparse
import json
import os
import platform
import sys

import bpy

sys.path.insert(0, os.path.dirname(__file__))
import kiln_cycles as kc  # noqa: E402


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--layout", required=True)
    p.add_argument("--samples", type=int, required=True)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--kind", default="DIFFUSE", choices=["DIFFUSE", "POSITION"])
    p.add_argument("--out", required=True)
    a = p.parse_args(kc.args_after_dashes(sys.argv))
    with open(a.layout) as f:
        layout = json.load(f)
    sizes = {name: n["size"] for name, n in layout["nodes"].items()}
    scene = bpy.context.scene
    kc.set_cycles(scene, a.samples, a.seed, a.threads)
    objects = [o for o in scene.objects if o.type == "MESH" and o.name in sizes]
    missing = set(sizes) - {o.name for o in objects}
    assert not missing, f"nodes of the layout not in the .blend: {missing}"
    images, seconds, cpu = kc.bake_images(scene, objects, sizes, kind=a.kind)
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    meta = {
        "kind": a.kind,
        "samples": a.samples,
        "seed": a.seed,
        "threads": a.threads,
        "bounces": kc.BOUNCES,
        "seconds": seconds,
        "cpu_seconds": cpu,
        "loadavg_after": load,
        "blender": bpy.app.version_string,
        "cpu": platform.processor() or platform.machine(),
        "value": "E/pi" if a.kind == "DIFFUSE" else "world position, Blender axes",
    }
    kc.write_bake(a.out, images, meta)
    print(
        f"BAKE {a.kind} samples {a.samples} seed {a.seed}: {seconds:.2f} s ({cpu:.2f} s CPU),"
        f" load {load}"
    )


main()
