#!/usr/bin/env python3
"""A copy of a glTF level whose meshes carry, as `TEXCOORD_1`, the lightmap UVs Kiln generated
for it: a level of the same size with artist lightmap UVs (issue 16, item 6).

Usage: scripts/artist-uvs/apply.py LEVEL.gltf OUT/lightmap_uvs.json DEST_DIR

`OUT` is a `kiln bake` (or `kiln inspect`) output of LEVEL.gltf; `lightmap_uvs.json` is its
`kiln.lightmap_uvs.v1` file (`scene::unwrap`'s module doc). For every listed mesh primitive the
copy gets new accessors: each vertex attribute gathered through `xref`, `TEXCOORD_1` = `uvs`
(also `TEXCOORD_0` where the primitive has none, as glTF's set numbering asks), and `indices`
(uint32, the re-indexed triangle list). They go into a second buffer,
`DEST_DIR/<name>_uv1.bin`; the original buffer is copied as it is (accessors no primitive uses
any more stay, which glTF allows). Other files of LEVEL's folder (the sidecar) are copied too.
Handles the attribute layouts of the CAD assemblies of `../shared/data/gltf/large/` (float or
integer accessors, strided or tight, no sparse accessors); anything else is an error.
"""
import json
import pathlib
import shutil
import struct
import sys

COMPONENTS = {5120: "b", 5121: "B", 5122: "h", 5123: "H", 5125: "I", 5126: "f"}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def read_accessor(gltf, buffers, index):
    """The accessor's elements as a list of tuples."""
    acc = gltf["accessors"][index]
    if "sparse" in acc or "bufferView" not in acc:
        sys.exit(f"accessor {index}: sparse or view-less accessors are not handled")
    view = gltf["bufferViews"][acc["bufferView"]]
    fmt = COMPONENTS[acc["componentType"]]
    n = WIDTH[acc["type"]]
    size = struct.calcsize("<" + fmt) * n
    stride = view.get("byteStride") or size
    data = buffers[view["buffer"]]
    base = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    return [struct.unpack_from(f"<{n}{fmt}", data, base + i * stride) for i in range(acc["count"])]


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    level, uvs_path, dest = map(pathlib.Path, sys.argv[1:])
    gltf = json.loads(level.read_text())
    buffers = [(level.parent / b["uri"]).read_bytes() for b in gltf["buffers"]]
    uvs = json.loads(uvs_path.read_text())
    if uvs.get("format") != "kiln.lightmap_uvs.v1":
        sys.exit(f"{uvs_path}: not a kiln.lightmap_uvs.v1 file")
    dest.mkdir(parents=True, exist_ok=True)
    for f in level.parent.iterdir():
        if f.is_file() and f.name != level.name:
            shutil.copy(f, dest / f.name)
    extra = bytearray()
    new_buffer = len(gltf["buffers"])

    def add(values, fmt, type_, component, target):
        """Appends `values` (tuples) as a tight accessor in the new buffer; its index."""
        while len(extra) % 4:
            extra.append(0)
        offset = len(extra)
        for v in values:
            extra.extend(struct.pack(f"<{len(v)}{fmt}", *v))
        gltf["bufferViews"].append({"buffer": new_buffer, "byteOffset": offset,
                                    "byteLength": len(extra) - offset, "target": target})
        acc = {"bufferView": len(gltf["bufferViews"]) - 1, "componentType": component,
               "count": len(values), "type": type_}
        if type_ != "SCALAR" or fmt == "f":
            cols = list(zip(*values))
            acc["min"] = [min(c) for c in cols]
            acc["max"] = [max(c) for c in cols]
        gltf["accessors"].append(acc)
        return len(gltf["accessors"]) - 1

    done = set()
    for node in uvs["nodes"]:
        mesh = node["gltf_mesh"]
        for prim in node["primitives"]:
            key = (mesh, prim["primitive"])
            if key in done:  # instances of one mesh list the same UVs
                continue
            done.add(key)
            p = gltf["meshes"][mesh]["primitives"][prim["primitive"]]
            # The new index list is a triangle list whatever the file's mode was (strips and
            # fans come as lists): the default mode.
            p.pop("mode", None)
            xref = prim["xref"]
            for name, index in list(p["attributes"].items()):
                acc = gltf["accessors"][index]
                values = read_accessor(gltf, buffers, index)
                fmt = COMPONENTS[acc["componentType"]]
                gathered = [values[i] for i in xref]
                p["attributes"][name] = add(gathered, fmt, acc["type"], acc["componentType"],
                                            34962)
                if acc.get("normalized"):
                    gltf["accessors"][-1]["normalized"] = True
            uv1 = add([tuple(uv) for uv in prim["uvs"]], "f", "VEC2", 5126, 34962)
            p["attributes"]["TEXCOORD_1"] = uv1
            # glTF numbers a semantic's sets from 0: a primitive without material UVs gets
            # the same accessor as its TEXCOORD_0 (nothing samples it: no textures).
            p["attributes"].setdefault("TEXCOORD_0", uv1)
            tris = prim["indices"]
            p["indices"] = add([(i,) for i in tris], "I", "SCALAR", 5125, 34963)
    bin_name = level.stem + "_uv1.bin"
    (dest / bin_name).write_bytes(bytes(extra))
    gltf["buffers"].append({"uri": bin_name, "byteLength": len(extra)})
    (dest / level.name).write_text(json.dumps(gltf))
    print(f"{dest / level.name}: TEXCOORD_1 on {len(done)} mesh primitives, "
          f"{len(extra)} bytes in {bin_name}")


if __name__ == "__main__":
    main()
