"""Builds Kiln's Cycles benchmark scenes in Blender and exports each as a Kiln level.

Run: blender -b --factory-startup -P scripts/cycles/scenes.py -- OUTDIR

For each scene NAME it writes
  OUTDIR/NAME/NAME.blend       the Blender scene the references are baked from,
  OUTDIR/NAME/NAME.gltf (+.bin) the same scene for Kiln: TEXCOORD_0 = Blender's "UVMap",
                                TEXCOORD_1 = "Lightmap" (smart UV project, a margin of about
                                3 texels at the node's resolution), node extras.kiln.resolution,
  OUTDIR/NAME/NAME.kiln.toml   the sky (and the sun's mode, "baked", and its disc),
  OUTDIR/NAME/scene.json       what was built: albedo, emission, sky, sun (strength, direction
                                in glTF axes), resolutions.

The scenes (Blender is Z up; glTF Y up, x_gltf = x, y_gltf = z, z_gltf = -y):
  boxes_sky   open ground (10 x 10 m) with three boxes under a uniform sky of radiance 1.
  sun_room    a 4 x 4 x 3 m room, a 1.6 x 1.2 m window in its +Y wall, a sun of strength 3
              (W/m^2, Kiln's intensity 3) at 35 degrees elevation through it and a dim uniform
              sky (radiance 0.2) seen through the window.
  panel_room  a closed 4 x 3 x 2.6 m room with a box, lit only by a 1 x 1 m emissive panel
              (radiance 10) filling a hole in the ceiling; black world.
Every surface is Lambertian of albedo 0.7 (Kiln: baseColorFactor 0.7, metallic 0), single
sided (Kiln absorbs back-face hits; the Blender material is black on back faces). Boxes have
no bottom face (it would lie on the ground).

The exporter's material and light values are replaced in the glTF JSON by the exact values
above, so Kiln reads what Cycles renders whatever the exporter's conversions are.
"""

import json
import math
import os
import sys

import bmesh
import bpy
from mathutils import Vector

sys.path.insert(0, os.path.dirname(__file__))
import kiln_cycles as kc  # noqa: E402

ALBEDO = 0.7
MARGIN_TEXELS = 3.0


def mesh_object(name, verts, faces, resolution, front, albedo=ALBEDO, emission=0.0):
    """A flat-shaded mesh object with a UVMap and a smart-projected Lightmap UV layer; every
    face is turned so that its normal agrees with `front(face_centre)`."""
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(v) for v in verts], [], faces)
    bm = bmesh.new()
    bm.from_mesh(me)
    for f in bm.faces:
        if f.normal.dot(front(f.calc_center_median())) < 0.0:
            f.normal_flip()
    bm.to_mesh(me)
    bm.free()
    me.update()
    obj = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(obj)
    me.uv_layers.new(name="UVMap")
    me.uv_layers.new(name="Lightmap")
    me.materials.append(kc.material(f"mat_{name}", albedo, emission))
    bpy.ops.object.select_all(action="DESELECT")
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    for layer in ("UVMap", "Lightmap"):
        me.uv_layers.active = me.uv_layers[layer]
        bpy.ops.object.mode_set(mode="EDIT")
        bpy.ops.mesh.select_all(action="SELECT")
        bpy.ops.uv.smart_project(
            angle_limit=math.radians(60.0),
            island_margin=MARGIN_TEXELS / resolution,
            area_weight=0.0,
            correct_aspect=True,
            scale_to_bounds=False,
        )
        bpy.ops.object.mode_set(mode="OBJECT")
    obj["kiln_resolution"] = resolution
    obj["kiln_albedo"] = albedo
    obj["kiln_emission"] = emission
    return obj


def box(name, center, size, resolution, albedo=ALBEDO, bottom=False, inward=False):
    """An axis-aligned box (outward faces, or inward for a room)."""
    cx, cy, cz = center
    sx, sy, sz = (s / 2 for s in size)
    v = [
        (cx + x * sx, cy + y * sy, cz + z * sz)
        for z in (-1, 1)
        for y in (-1, 1)
        for x in (-1, 1)
    ]
    # vertex index = x_bit + 2 y_bit + 4 z_bit
    faces = [
        (4, 5, 7, 6),  # top (+z)
        (0, 1, 5, 4),  # -y
        (3, 2, 6, 7),  # +y
        (2, 0, 4, 6),  # -x
        (1, 3, 7, 5),  # +x
    ]
    if bottom:
        faces.append((0, 2, 3, 1))
    c = Vector(center)
    sign = -1.0 if inward else 1.0
    return mesh_object(name, v, faces, resolution, lambda p: sign * (p - c), albedo)


def quad_with_hole(name, origin, u, v, hole, resolution, albedo=ALBEDO):
    """A planar rectangle origin + s u + t v (s, t in [0, 1]) with a rectangular hole
    `hole = (s0, s1, t0, t1)`, as 8 quads; its front side is along u x v."""
    s = [0.0, hole[0], hole[1], 1.0]
    t = [0.0, hole[2], hole[3], 1.0]
    o, u, v = Vector(origin), Vector(u), Vector(v)
    verts = [o + si * u + tj * v for tj in t for si in s]
    faces = []
    for j in range(3):
        for i in range(3):
            if (i, j) == (1, 1):
                continue
            a = j * 4 + i
            faces.append((a, a + 1, a + 5, a + 4))
    n = u.cross(v)
    return mesh_object(name, verts, faces, resolution, lambda p: n, albedo)


def quad(name, origin, u, v, resolution, albedo=ALBEDO, emission=0.0):
    """The rectangle origin + s u + t v; front side along u x v."""
    o, u, v = Vector(origin), Vector(u), Vector(v)
    n = u.cross(v)
    verts = [o, o + u, o + u + v, o + v]
    return mesh_object(name, verts, [(0, 1, 2, 3)], resolution, lambda p: n, albedo, emission)


def sun_light(scene, strength, direction_to_sun_blender, angle_deg=0.54):
    """A sun of `strength` (W/m^2) shining from `direction_to_sun_blender`; Blender's `angle`
    is the disc's angular diameter, twice Kiln's angular_radius_degrees."""
    data = bpy.data.lights.new("Sun", type="SUN")
    data.energy = strength
    data.angle = math.radians(angle_deg)
    obj = bpy.data.objects.new("Sun", data)
    scene.collection.objects.link(obj)
    d = Vector(direction_to_sun_blender).normalized()
    # A sun shines along its local -Z: point local +Z at the sun.
    obj.rotation_euler = d.to_track_quat("Z", "Y").to_euler()
    return obj, d


def boxes_sky(scene):
    kc.world(scene, 1.0)
    quad("ground", (-5, -5, 0), (10, 0, 0), (0, 10, 0), 128)
    box("cube", (0.0, 0.0, 0.5), (1.0, 1.0, 1.0), 48)
    box("slab", (2.4, 1.2, 0.3), (2.0, 1.0, 0.6), 48)
    box("tower", (-2.0, -1.6, 1.0), (0.8, 0.8, 2.0), 48)
    return {"sky": 1.0, "sun": None}


def sun_room(scene):
    kc.world(scene, 0.2)
    w, d, h = 4.0, 4.0, 3.0
    x0, y0 = -w / 2, -d / 2
    quad("floor", (x0, y0, 0), (w, 0, 0), (0, d, 0), 64)
    quad("ceiling", (x0, y0, h), (0, d, 0), (w, 0, 0), 64)
    quad("wall_south", (x0, y0, 0), (0, 0, h), (w, 0, 0), 64)  # y = -2, faces +y
    quad("wall_west", (x0, y0, 0), (0, d, 0), (0, 0, h), 64)  # x = -2, faces +x
    quad("wall_east", (-x0, y0, 0), (0, 0, h), (0, d, 0), 64)  # x = +2, faces -x
    # y = +2, faces -y; window 1.6 m wide (x -0.8..0.8), z 1.0..2.2
    quad_with_hole(
        "wall_north",
        (x0, -y0, 0),
        (w, 0, 0),
        (0, 0, h),
        (0.3, 0.7, 1.0 / 3.0, 2.2 / 3.0),
        64,
    )
    elevation = math.radians(35.0)
    azimuth = math.radians(15.0)
    to_sun = (
        math.cos(elevation) * math.sin(azimuth),
        math.cos(elevation) * math.cos(azimuth),
        math.sin(elevation),
    )
    _, dsun = sun_light(scene, 3.0, to_sun)
    return {"sky": 0.2, "sun": {"strength": 3.0, "to_sun_blender": list(dsun)}}


def panel_room(scene):
    kc.world(scene, 0.0)
    w, d, h = 4.0, 3.0, 2.6
    x0, y0 = -w / 2, -d / 2
    quad("floor", (x0, y0, 0), (w, 0, 0), (0, d, 0), 64)
    # ceiling faces down, with a 1 x 1 m hole at its centre for the panel
    quad_with_hole(
        "ceiling",
        (x0, y0, h),
        (0, d, 0),
        (w, 0, 0),
        (1.0 / 3.0, 2.0 / 3.0, 1.5 / 4.0, 2.5 / 4.0),
        64,
    )
    quad("panel", (-0.5, -0.5, h), (0, 1, 0), (1, 0, 0), 16, emission=10.0)
    quad("wall_south", (x0, y0, 0), (0, 0, h), (w, 0, 0), 64)
    quad("wall_north", (x0, -y0, 0), (w, 0, 0), (0, 0, h), 64)
    quad("wall_west", (x0, y0, 0), (0, d, 0), (0, 0, h), 48)
    quad("wall_east", (-x0, y0, 0), (0, 0, h), (0, d, 0), 48)
    box("crate", (0.9, -0.3, 0.4), (0.8, 0.8, 0.8), 48)
    return {"sky": 0.0, "sun": None}


SCENES = {"boxes_sky": boxes_sky, "sun_room": sun_room, "panel_room": panel_room}


def blender_to_gltf(v):
    return [v[0], v[2], -v[1]]


def patch_gltf(path, objects, info):
    """Sets the exact material, light and node values Kiln must read."""
    with open(path) as f:
        g = json.load(f)
    by_name = {o.name: o for o in objects}
    for node in g.get("nodes", []):
        obj = by_name.get(node.get("name"))
        if obj is None or "mesh" not in node:
            continue
        node.setdefault("extras", {})["kiln"] = {"resolution": int(obj["kiln_resolution"])}
        mesh = g["meshes"][node["mesh"]]
        for prim in mesh["primitives"]:
            attrs = prim["attributes"]
            assert "TEXCOORD_1" in attrs, f"{obj.name}: no TEXCOORD_1 exported"
    for mat in g.get("materials", []):
        name = mat["name"]
        m = bpy.data.materials[name]
        a, e = float(m["kiln_albedo"]), float(m["kiln_emission"])
        for k in list(mat):
            if k != "name":
                del mat[k]
        mat["pbrMetallicRoughness"] = {
            "baseColorFactor": [a, a, a, 1.0],
            "metallicFactor": 0.0,
            "roughnessFactor": 1.0,
        }
        if e > 0.0:
            mat["emissiveFactor"] = [1.0, 1.0, 1.0]
            mat["extensions"] = {"KHR_materials_emissive_strength": {"emissiveStrength": e}}
    used = set(g.get("extensionsUsed", []))
    if any("extensions" in m for m in g.get("materials", [])):
        used.add("KHR_materials_emissive_strength")
    lights = g.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    if info["sun"] is not None:
        assert len(lights) == 1 and lights[0]["type"] == "directional", lights
        lights[0]["intensity"] = info["sun"]["strength"]
        lights[0]["color"] = [1.0, 1.0, 1.0]
        lights[0]["name"] = "Sun"
    else:
        assert not lights, lights
    if used:
        g["extensionsUsed"] = sorted(used)
    with open(path, "w") as f:
        json.dump(g, f, indent=1)


def export(name, out):
    scene = kc.reset()
    info = SCENES[name](scene)
    folder = os.path.join(out, name)
    os.makedirs(folder, exist_ok=True)
    objects = [o for o in scene.objects if o.type == "MESH"]
    gltf = os.path.join(folder, f"{name}.gltf")
    bpy.ops.export_scene.gltf(
        filepath=gltf,
        export_format="GLTF_SEPARATE",
        export_texcoords=True,
        export_normals=True,
        export_materials="EXPORT",
        export_lights=True,
        export_apply=True,
        export_yup=True,
        export_extras=False,
        export_cameras=False,
    )
    patch_gltf(gltf, objects, info)
    sidecar = [f"[sky]\nradiance = [{info['sky']}, {info['sky']}, {info['sky']}]\n"]
    if info["sun"] is not None:
        info["sun"]["to_sun_gltf"] = blender_to_gltf(info["sun"]["to_sun_blender"])
        sidecar.append('\n[lights."Sun"]\nmode = "baked"\nangular_radius_degrees = 0.27\n')
    with open(os.path.join(folder, f"{name}.kiln.toml"), "w") as f:
        f.write("".join(sidecar))
    info["objects"] = {
        o.name: {
            "resolution": int(o["kiln_resolution"]),
            "albedo": float(o["kiln_albedo"]),
            "emission": float(o["kiln_emission"]),
        }
        for o in objects
    }
    info["albedo"] = ALBEDO
    with open(os.path.join(folder, "scene.json"), "w") as f:
        json.dump(info, f, indent=1, sort_keys=True)
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(folder, f"{name}.blend"))
    print(f"SCENE {name}: {len(objects)} objects -> {gltf}")


def main():
    args = kc.args_after_dashes(sys.argv)
    out = args[0]
    names = args[1:] or list(SCENES)
    for name in names:
        export(name, out)


main()
