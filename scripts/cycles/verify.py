"""Analytic checks of what a Cycles DIFFUSE bake (direct + indirect, no colour) measures.

Run: blender -b --factory-startup -t 2 -P scripts/cycles/verify.py -- OUT.json

Each case bakes an upward-facing 1 x 1 plane (16 x 16 texels, its own lightmap UV) and reads
pi * bake, which must equal the irradiance E at the plane:
  1. uniform world of radiance 1, nothing else:               E = pi
  2. black world, sun of strength 3 straight down:            E = 3      (Blender's sun strength is
                                                                           irradiance, W/m^2)
  3. the same sun 60 degrees from the normal:                 E = 1.5
  4. black world, the plane inside a closed cube whose inner faces emit radiance 0.5 and reflect
     nothing (albedo 0):                                       E = pi * 0.5
Case 1 fixes the bake's scale (E / pi) and the world's units (radiance); cases 2-3 that a sun of
strength E is Kiln's directional light of intensity E (illuminance at normal incidence, times
the cosine); case 4 that an Emission of strength S is radiance S, Kiln's emissive factor.
"""

import json
import math
import sys

import bmesh
import bpy

sys.path.insert(0, __import__("os").path.dirname(__file__))
import kiln_cycles as kc  # noqa: E402

SAMPLES = 256


def plane(name, albedo=0.8):
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0, 0, 0))
    obj = bpy.context.active_object
    obj.name = name
    obj.data.uv_layers[0].name = "UVMap"
    obj.data.uv_layers.new(name="Lightmap")
    obj.data.materials.append(kc.material(f"mat_{name}", albedo))
    return obj


def inward_cube(size, emission):
    bpy.ops.mesh.primitive_cube_add(size=size, location=(0, 0, 0))
    cube = bpy.context.active_object
    cube.name = "emitter_cube"
    bm = bmesh.new()
    bm.from_mesh(cube.data)
    bmesh.ops.reverse_faces(bm, faces=bm.faces[:])
    bm.to_mesh(cube.data)
    bm.free()
    cube.data.materials.append(kc.material("mat_emitter", 0.0, emission))
    return cube


def case(name, expected, build):
    scene = kc.reset()
    kc.set_cycles(scene, SAMPLES, seed=1)
    build(scene)
    obj = bpy.data.objects["receiver"]
    images, seconds, _ = kc.bake_images(scene, [obj], {"receiver": 16})
    values = images["receiver"][:, :, 0].ravel() * math.pi
    mean = float(values.mean())
    row = {
        "case": name,
        "expected_E": expected,
        "mean_pi_bake": mean,
        "min": float(values.min()),
        "max": float(values.max()),
        "relative_error_of_mean": mean / expected - 1.0,
        "samples": SAMPLES,
        "seconds": seconds,
    }
    print(
        f"VERIFY {name}: pi * bake = {mean:.5f} (min {row['min']:.5f}, max {row['max']:.5f}),"
        f" expected {expected:.5f}, {100 * row['relative_error_of_mean']:+.3f}%"
    )
    return row


def uniform_world(scene):
    kc.world(scene, 1.0)
    plane("receiver")


def sun(angle_deg):
    def build(scene):
        kc.world(scene, 0.0)
        plane("receiver")
        data = bpy.data.lights.new("Sun", type="SUN")
        data.energy = 3.0
        data.angle = math.radians(0.54)
        s = bpy.data.objects.new("Sun", data)
        scene.collection.objects.link(s)
        # A sun shines along its local -Z; tilt about X.
        s.rotation_euler = (math.radians(angle_deg), 0.0, 0.0)

    return build


def emitter_box(scene):
    kc.world(scene, 0.0)
    inward_cube(6.0, 0.5)
    plane("receiver")


def main():
    out = kc.args_after_dashes(sys.argv)
    rows = [
        case("uniform world radiance 1", math.pi, uniform_world),
        case("sun strength 3 at normal incidence", 3.0, sun(0.0)),
        case("sun strength 3 at 60 degrees", 1.5, sun(60.0)),
        case("inside a cube emitting radiance 0.5", math.pi * 0.5, emitter_box),
    ]
    if out:
        with open(out[0], "w") as f:
            json.dump(rows, f, indent=1)


main()
