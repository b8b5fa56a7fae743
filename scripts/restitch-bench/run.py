#!/usr/bin/env python3
"""Re-stitch time against the bake, two `kiln` binaries side by side (crates/restitch/BENCH.md).

Usage: scripts/restitch-bench/run.py BEFORE_KILN AFTER_KILN [--rounds N] [--threads 1,2]
       [--levels pillared,spheres]

Bakes each level with each binary in turn (before, after, before, after, ...), a fresh cache
every run, and prints one markdown row per run: the manifest's `timings` (wall seconds of each
stage's jobs: `bake` is `bake_tile` plus the merge, `compress` and `restitch` as they are), the
re-stitch's share of bake plus compress (issue 13's bound is 20%), the process CPU seconds
(user + sys), the first page's seam errors from `stats.restitch` (both levels have one page),
and an MD5 of every page's two BC6H DDS files, so that rows with the same digest wrote the
same bytes.

The levels, written here:
- `pillared`: `fixtures::pillared_courtyard()` (`cargo run --release -p fixtures --example
  write_level`), one 1024x64 page, 245 seam blocks a layer, at `--samples 256` and the default
  (`final`) preset;
- `spheres`: the farm benchmark's 126 spheres at 16 texels per unit (`scripts/farm-bench/
  measure.py`'s `make_level`), one 1024x1024 page, 24,192 seam blocks a layer, at `--preset
  preview --samples 4 --bounces 1`.
"""
import argparse
import hashlib
import json
import os
import pathlib
import resource
import shutil
import subprocess
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE.parent / "farm-bench"))


def write_level(name, work):
    """Writes level `name` under `work`: its glTF path and the `kiln bake` flags it runs at."""
    if name == "pillared":
        subprocess.run(["cargo", "run", "-q", "--release", "-p", "fixtures", "--example",
                        "write_level", "--", "pillared_courtyard", str(work / name)],
                       check=True, cwd=ROOT)
        return work / name / "pillared_courtyard.gltf", ["--samples", "256"]
    if name == "spheres":
        import measure
        return (measure.make_level(work / name, 16, 1024),
                ["--preset", "preview", "--samples", "4", "--bounces", "1"])
    sys.exit(f"unknown level {name!r}: pillared or spheres")


def bake(kiln, level, flags, threads, work):
    out, cache = work / "out", work / "cache"
    for d in (out, cache):
        shutil.rmtree(d, ignore_errors=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    run = subprocess.run([kiln, "bake", str(level), "-o", str(out), "--cache", str(cache),
                          "--threads", str(threads), "--json", *flags],
                         check=True, capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    timings = json.loads(run.stdout)["timings"]
    manifest = json.loads((out / "manifest.json").read_text())
    layers = manifest["lightmaps"][0]["stats"]["restitch"]["layers"]
    digest = hashlib.md5()
    for page in manifest["lightmaps"]:
        for name in ("ambient_bc6h.dds", "directional_bc6h.dds"):
            digest.update((out / page["id"] / name).read_bytes())
    return timings, cpu, layers, digest.hexdigest()[:12]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--levels", default="pillared,spheres")
    args = ap.parse_args()
    work = pathlib.Path(tempfile.mkdtemp(prefix="restitch-bench-"))
    levels = {name: write_level(name, work) for name in args.levels.split(",")}
    print(f"load average at start: {os.getloadavg()[0]:.2f}\n")
    print("| level | round | threads | binary | bake s | compress s | restitch s | "
          "restitch / (bake + compress) | total s | CPU s | seam error ambient / directional "
          "(plain -> re-stitched) | DDS digest |")
    print("|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---|---|")
    for name, (level, flags) in levels.items():
        for rnd in range(1, args.rounds + 1):
            for threads in args.threads.split(","):
                for label, kiln in (("before", args.before), ("after", args.after)):
                    t, cpu, layers, digest = bake(kiln, level, flags, threads, work)
                    b = t.get("bake_tile", 0.0) + t.get("bake", 0.0)
                    c, r = t.get("compress", 0.0), t.get("restitch", 0.0)
                    seams = " / ".join(
                        f"{layers[l]['seam_error_compressed']:.5f} -> "
                        f"{layers[l]['seam_error_restitched']:.5f}"
                        for l in ("ambient", "directional"))
                    print(f"| {name} | {rnd} | {threads} | {label} | {b:.2f} | {c:.2f} | {r:.2f} "
                          f"| {100 * r / (b + c):.0f}% | {t['total']:.2f} | {cpu:.2f} | {seams} "
                          f"| `{digest}` |", flush=True)
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
