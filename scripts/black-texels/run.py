#!/usr/bin/env python3
"""Black texels: a bake with and without `[bake] stop_black_texels`, side by side
(crates/bake/QUALITY.md, "Black texels").

Usage: scripts/black-texels/run.py [--kiln target/release/kiln] [--level DIR] [--rounds N]
                                   [--preset preview|draft|final] [--summary OUT]

Copies the level (default: the 2CylinderEngine assembly of `../shared/data/gltf/large/`, no
lights, in millimetres) twice with the sidecar of `crates/atlas/PACKING.md` (one texel per
millimetre, a uniform sky of 1), one with `stop_black_texels = true`, one with `false`, and
bakes both at `--preset` (default `preview`) with one `kiln` binary, alternately, a fresh cache
every run. Prints per run the wall and CPU seconds, the peak memory, the bake tiles' seconds
and rays, and then, from the last pair, per page: covered texels, the texels that stopped black
at `min_samples`, those of them that the bake without the rule found lit, and the light those
hold (the sum of their `E_N` luminance over the page's, in the bake without the rule); then
per page of each bake its mean samples, the texels at the preset's maximum, and those black at
its minimum with their share of the samples, and over the whole level the same by bands of
`E_N` relative to the open sky's irradiance (with their median errors). `--summary OUT` prints
only that, for an existing output folder.

Reads the EXR layers with the OpenEXR Python bindings (PyPI `OpenEXR`, installed here into
`target/black-texels-venv` on first use: an independent reader, not Kiln's).
"""
import argparse
import json
import math
import pathlib
import shutil
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent.parent
VENV = ROOT / "target" / "black-texels-venv"
SIDECAR = "[layout]\ntexels_per_unit = 1.0\n\n[sky]\nradiance = [1.0, 1.0, 1.0]\n"


def python_with_openexr():
    """A Python with OpenEXR and numpy: this one, or the script's own venv."""
    try:
        import OpenEXR  # noqa: F401
        import numpy  # noqa: F401
        return sys.executable
    except ImportError:
        pass
    py = VENV / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "OpenEXR", "numpy"], check=True)
    return str(py)


def bake(kiln, level_dir, gltf, out, cache, preset):
    """One `kiln bake --preset PRESET` under `/usr/bin/time`: wall and CPU seconds, peak RSS
    in GB, and the manifest."""
    r = subprocess.run(
        ["/usr/bin/time", "-f", "%e %U %S %M", kiln, "bake", str(level_dir / gltf), "-o",
         str(out), "--cache", str(cache), "--preset", preset],
        check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall, user, sys_, kb = r.stderr.strip().splitlines()[-1].split()
    manifest = json.loads((out / "manifest.json").read_text())
    return float(wall), float(user) + float(sys_), int(kb) / 1024 / 1024, manifest


# The embedded scripts' common start: the layer reader and Rec. 709 luminance.
PRELUDE = r'''
import sys, OpenEXR, numpy as np
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
def layer(d, p, name, ch):
    return OpenEXR.File(f"{d}/lm{p}/{name}.exr").channels()[ch].pixels
'''

COMPARE = PRELUDE + r'''
on, off, pages = sys.argv[1], sys.argv[2], int(sys.argv[3])
print("| page | covered texels | stopped black at min_samples | of them lit without the rule | their share of the page's light |")
print("|---|---:|---:|---:|---:|")
tot = [0, 0, 0, 0.0, 0.0]
for p in range(pages):
    s_on, s_off = layer(on, p, "samples", "samples"), layer(off, p, "samples", "samples")
    e_off = layer(off, p, "irradiance", "RGBA")[..., :3] @ LUMINANCE
    covered = s_off > 0
    stopped = covered & (s_on < s_off)
    lit = stopped & (e_off > 0)
    share = e_off[lit].sum() / max(e_off[covered].sum(), 1e-30)
    tot[0] += covered.sum(); tot[1] += stopped.sum(); tot[2] += lit.sum()
    tot[3] += e_off[lit].sum(); tot[4] += e_off[covered].sum()
    print(f"| lm{p} | {covered.sum()} | {stopped.sum()} ({stopped.sum() / covered.sum():.1%}) | {lit.sum()} | {share:.3%} |")
print(f"| all | {tot[0]} | {tot[1]} ({tot[1] / tot[0]:.1%}) | {tot[2]} | {tot[3] / tot[4]:.3%} |")
'''

# One bake's output, each layer read once. Per page: covered texels, mean samples, the
# texels that took the preset's maximum, and those black (`E_N` 0) at exactly its minimum:
# with the rule, the texels it stopped (a texel lit within its first samples never ends
# black). Then over all pages, by the texel's `E_N` luminance over OPEN (the irradiance of an
# unoccluded surface under the sidecar's sky of 1: pi): the share of texels and of samples,
# those at the maximum, and the median relative and absolute (over OPEN) standard error of
# `E_N` (`samples.exr`). Whether a target that lets dim texels stop sooner would save
# samples: only if their absolute error at the maximum is below the bright texels'.
SUMMARY = PRELUDE + r'''
out, pages, lo, hi = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
open_e = float(sys.argv[5])
print(f"{out}:")
print()
print(f"| page | covered texels | mean samples | at {hi} | black at {lo} | their share of the samples |")
print("|---|---:|---:|---:|---:|---:|")
tot = [0, 0, 0, 0, 0]
n, q, rel, se = [], [], [], []
for p in range(pages):
    samples = OpenEXR.File(f"{out}/lm{p}/samples.exr").channels()
    s = samples["samples"].pixels.astype(np.int64)
    rgb = layer(out, p, "irradiance", "RGBA")[..., :3]
    covered = s > 0
    top = covered & (s >= hi)
    black = covered & (rgb.sum(-1) == 0) & (s == lo)
    count, taken = covered.sum(), s[covered].sum()
    tot[0] += count; tot[1] += taken; tot[2] += top.sum(); tot[3] += black.sum(); tot[4] += s[black].sum()
    print(f"| lm{p} | {count} | {taken / count:.1f} | {top.sum() / count:.1%} | {black.sum() / count:.1%} | {s[black].sum() / taken:.1%} |")
    n.append(s[covered]); q.append((rgb @ LUMINANCE)[covered] / open_e)
    rel.append(samples["relative_error"].pixels[covered])
    se.append(samples["std_error"].pixels[covered] / open_e)
print(f"| all | {tot[0]} | {tot[1] / tot[0]:.1f} | {tot[2] / tot[0]:.1%} | {tot[3] / tot[0]:.1%} | {tot[4] / tot[1]:.1%} |")
print()
n, q, rel, se = (np.concatenate(x) for x in (n, q, rel, se))
print("| E_N / open sky | texels | samples | at the maximum | median relative error | median error / open sky |")
print("|---|---:|---:|---:|---:|---:|")
edges = [0.0, 1e-9, 0.01, 0.03, 0.1, 0.3, 1.0, np.inf]
for lo, up in zip(edges, edges[1:]):
    b = (q >= lo) & (q < up)
    if b.sum() == 0:
        continue
    name = "0 (black)" if up == 1e-9 else f"{lo:g} to {up:g}"
    print(f"| {name} | {b.mean():.1%} | {n[b].sum() / n.sum():.1%} | {(n[b] >= hi).mean():.1%} | "
          f"{np.median(rel[b]):.4f} | {np.median(se[b]):.5f} |")
print()
'''

# (min_samples, max_samples) of each preset (`bake::BakeSettings`).
PRESET_SAMPLES = {"preview": (32, 64), "draft": (64, 256), "final": (256, 1024)}


def summary(py, out, preset):
    """Prints SUMMARY of the bake output folder `out`."""
    pages = len(json.loads((pathlib.Path(out) / "manifest.json").read_text())["lightmaps"])
    lo, hi = PRESET_SAMPLES[preset]
    subprocess.run([py, "-c", SUMMARY, str(out), str(pages), str(lo), str(hi), str(math.pi)],
                   check=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kiln", default=str(ROOT / "target" / "release" / "kiln"))
    ap.add_argument("--level", default=str(ROOT.parent / "shared" / "data" / "gltf" / "large"
                                           / "2CylinderEngine"))
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--preset", default="preview", choices=sorted(PRESET_SAMPLES))
    ap.add_argument("--summary", metavar="OUT",
                    help="only print the summary (per page, and by brightness) of an existing "
                         "bake output OUT (baked at --preset)")
    a = ap.parse_args()
    if a.summary:
        summary(python_with_openexr(), a.summary, a.preset)
        return
    src = pathlib.Path(a.level)
    gltf = next(src.glob("*.gltf")).name
    py = python_with_openexr()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        dirs = {}
        for name, extra in [("on", "\n[bake]\nstop_black_texels = true\n"),
                            ("off", "\n[bake]\nstop_black_texels = false\n")]:
            d = tmp / name / "level"
            shutil.copytree(src, d)
            sidecar = d / gltf.replace(".gltf", ".kiln.toml")
            sidecar.write_text(SIDECAR + extra)
            dirs[name] = d
        print("| run | stop_black_texels | wall s | CPU s | peak GB | bake_tile s | rays (M) | mean samples |")
        print("|---|---|---:|---:|---:|---:|---:|---:|")
        last = {}
        for r in range(a.rounds):
            for name in ["off", "on"]:
                out, cache = tmp / name / f"out{r}", tmp / name / f"cache{r}"
                wall, cpu, rss, m = bake(a.kiln, dirs[name], gltf, out, cache, a.preset)
                pages = m["lightmaps"]
                rays = sum(p["stats"]["rays_traced"] for p in pages) / 1e6
                texels = sum(p["stats"]["covered_texels"] for p in pages)
                mean = sum(p["stats"]["samples_mean"] * p["stats"]["covered_texels"]
                           for p in pages) / max(texels, 1)
                print(f"| {r + 1} | {name == 'on'} | {wall:.1f} | {cpu:.1f} | {rss:.2f} | "
                      f"{m['timings'].get('bake_tile', 0):.1f} | {rays:.1f} | {mean:.1f} |",
                      flush=True)
                if r > 0:
                    shutil.rmtree(tmp / name / f"out{r - 1}")
                shutil.rmtree(cache)
                last[name] = (out, len(pages))
        print()
        subprocess.run([py, "-c", COMPARE, str(last["on"][0]), str(last["off"][0]),
                        str(last["off"][1])], check=True)
        print()
        for name in ["off", "on"]:
            summary(py, last[name][0], a.preset)


if __name__ == "__main__":
    main()
