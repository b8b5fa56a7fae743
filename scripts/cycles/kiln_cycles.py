"""Shared Blender helpers for Kiln's Cycles references (run inside `blender -b`).

What a bake measures: `bake_type='DIFFUSE'` with `pass_filter={'DIRECT', 'INDIRECT'}` (no
COLOR) on a "Diffuse BSDF" gives the incoming irradiance at the shading normal divided by pi,
E / pi, whatever the albedo (the albedo only shapes the light other surfaces receive). So
every texel is read back as E = pi * bake. `verify.py` checks that on analytic cases.

Materials match Kiln's: a Lambertian "Diffuse BSDF" of roughness 0 with the glTF base colour as
its colour; an emitter adds an "Emission" of strength S (radiance S per unit colour, Kiln's
`emissiveFactor * emissive_strength`); a back face is black (Kiln absorbs rays that hit the
back of single-sided geometry), so the material is mixed by Geometry.Backfacing with a black
Diffuse BSDF (which still blocks light, as Kiln's back faces do).

Texel order of the files written here: row-major, row 0 is glTF `v = 0` (Kiln's row 0),
which is Blender's top image row (Blender stores rows bottom-up and its UV `v` is `1 - v_gltf`),
so rows are flipped on the way out. The benchmark checks the mapping with a POSITION bake.
"""

import json
import math
import os
import time

import bpy
import numpy as np

# Kiln's `final` preset bakes 5 diffuse bounces (crates/bake/src/settings.rs); the references
# use the same path depth, so the table compares integrators, not truncations.
BOUNCES = 5


def reset():
    """An empty scene with Cycles on the CPU."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    return scene


def set_cycles(scene, samples, seed, threads=2, bounces=BOUNCES):
    """Fixed-sample, unclamped, unbiased-as-possible Cycles settings for a bake."""
    c = scene.cycles
    c.samples = samples
    c.seed = seed
    c.use_animated_seed = False
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.max_bounces = bounces
    c.diffuse_bounces = bounces
    c.glossy_bounces = 0
    c.transmission_bounces = 0
    c.volume_bounces = 0
    c.transparent_max_bounces = 0
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    c.caustics_reflective = False
    c.caustics_refractive = False
    c.blur_glossy = 0.0
    c.light_sampling_threshold = 0.0
    # Cycles' default min_light_bounces / min_transparent_bounces = 0: Russian roulette starts
    # at once, unbiased.
    scene.render.threads_mode = "FIXED"
    scene.render.threads = threads


def world(scene, radiance):
    """A uniform world of `radiance` (RGB), or black when `radiance` is 0."""
    w = bpy.data.worlds.new("World")
    scene.world = w
    w.use_nodes = True
    bg = w.node_tree.nodes["Background"]
    r = radiance if isinstance(radiance, (list, tuple)) else [radiance] * 3
    bg.inputs["Color"].default_value = (r[0], r[1], r[2], 1.0)
    bg.inputs["Strength"].default_value = 1.0
    return w


def material(name, albedo, emission=0.0):
    """Kiln's Lambertian material: Diffuse BSDF of `albedo`, plus Emission of radiance
    `emission` (both grey scalars), black on back faces."""
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nt = m.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    diffuse = nt.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (albedo, albedo, albedo, 1.0)
    diffuse.inputs["Roughness"].default_value = 0.0
    front = diffuse.outputs["BSDF"]
    if emission > 0.0:
        em = nt.nodes.new("ShaderNodeEmission")
        em.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        em.inputs["Strength"].default_value = emission
        add = nt.nodes.new("ShaderNodeAddShader")
        nt.links.new(diffuse.outputs["BSDF"], add.inputs[0])
        nt.links.new(em.outputs["Emission"], add.inputs[1])
        front = add.outputs["Shader"]
    black = nt.nodes.new("ShaderNodeBsdfDiffuse")
    black.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    mix = nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(geo.outputs["Backfacing"], mix.inputs["Fac"])
    nt.links.new(front, mix.inputs[1])
    nt.links.new(black.outputs["BSDF"], mix.inputs[2])
    nt.links.new(mix.outputs["Shader"], out.inputs["Surface"])
    m["kiln_albedo"] = albedo
    m["kiln_emission"] = emission
    return m


def bake_images(scene, objects, sizes, kind="DIFFUSE", uv_layer="Lightmap"):
    """Bakes every object of `objects` into its own float image of `sizes[name]` texels
    square, in one bake call; returns ({name: array [size, size, 3] in Kiln's row order},
    wall seconds of the bake call alone, CPU seconds of Blender's process over it)."""
    images = {}
    for obj in objects:
        size = sizes[obj.name]
        img = bpy.data.images.new(
            f"bake_{obj.name}", size, size, alpha=False, float_buffer=True
        )
        images[obj.name] = img
        obj.data.uv_layers.active = obj.data.uv_layers[uv_layer]
        for slot in obj.material_slots:
            nt = slot.material.node_tree
            node = nt.nodes.get("kiln_bake")
            if node is None:
                node = nt.nodes.new("ShaderNodeTexImage")
                node.name = "kiln_bake"
            node.image = img
            nt.nodes.active = node
    bpy.ops.object.select_all(action="DESELECT")
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]
    bake = scene.render.bake
    bake.margin = 0
    bake.use_clear = True
    bake.target = "IMAGE_TEXTURES"
    t0, c0 = time.perf_counter(), time.process_time()
    if kind == "DIFFUSE":
        bpy.ops.object.bake(
            type="DIFFUSE", pass_filter={"DIRECT", "INDIRECT"}, use_clear=True, margin=0
        )
    else:
        bpy.ops.object.bake(type=kind, use_clear=True, margin=0)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    out = {}
    for name, img in images.items():
        w, h = img.size
        buf = np.empty(w * h * 4, dtype=np.float32)
        img.pixels.foreach_get(buf)
        # Blender rows are bottom-up (row 0 = Blender v = 0 = glTF v = 1): flip to Kiln's order.
        out[name] = buf.reshape(h, w, 4)[::-1, :, :3].copy()
    return out, seconds, cpu


def write_bake(path, arrays, meta):
    """Writes `arrays` ({name: [h, w, 3] f32}) as `path/<name>.f32` (little-endian, row-major,
    RGB) and `path/bake.json` (`meta` plus each object's size)."""
    os.makedirs(path, exist_ok=True)
    objects = {}
    for name, a in arrays.items():
        a.astype("<f4").tofile(os.path.join(path, f"{name}.f32"))
        objects[name] = {"width": int(a.shape[1]), "height": int(a.shape[0])}
    meta = dict(meta, objects=objects)
    with open(os.path.join(path, "bake.json"), "w") as f:
        json.dump(meta, f, indent=1, sort_keys=True)


def args_after_dashes(argv):
    """The script's own arguments (after Blender's `--`)."""
    return argv[argv.index("--") + 1 :] if "--" in argv else []


PI = math.pi
