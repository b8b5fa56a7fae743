#!/usr/bin/env python3
"""Measures the inputs of the farm simulation (`simulate.py`) with real processes on loopback and
writes them to `inputs.json` beside this script.

Usage: scripts/farm-bench/measure.py KILN [NATS_SERVER] [-o INPUTS.json]

KILN is a release `kiln` binary; NATS_SERVER a nats-server 2.x binary (default
`target/nats/nats-server-2.15.1`). Needs the `zstd` command (to read blobs of a cache folder).
Every bake and job runs on one thread (`--threads 1`), so a job's seconds are one core's.

The test level (written here, [`make_level`]): 126 unit spheres of 960 triangles (120,960 in
all), smooth and without lightmap UVs, so Kiln unwraps each into charts with seams between
them (11 charts and 119 seam edges a sphere); 125 in a 5x5x5 grid 2.5 units apart, one above
the grid flagged for an occlusion volume; a white sky. At 16 texels per unit it fills one
1024x1024 page (440,000 covered texels, 42%), at 32 one 2048x2048 page (40%).

What it measures (each entry of the JSON says the command that gave it):

1. `runs`: local bakes (`kiln bake --json`, fresh cache each) at 8, 16 and 32 texels per unit
   (pages of 512, 1024 and 2048 texels square) with 4 samples and 1 bounce and
   `tile_texels = 256`, which cuts the pages exactly as the default does at `final` (a tile
   holds about `tile_texels * 256 / max_samples` texels of regions); the non-tile stages cost
   the same at any sample count and the tiles are costed per ray. And one bake at the full
   `final` preset (256 to 1024 samples, 5 bounces) at 2 texels per unit, for the rays a covered
   texel takes at `final` and the seconds per ray. Every job of a run is read back from the
   cache folder: kind, parameters, inputs and outputs (from the job description the runner
   stores), their uncompressed bytes (blob header), seconds and stats (action record).
2. `cold`: the last bake tile of a run rerun alone in a fresh process (`kiln job run KEY`),
   against its seconds inside the bake: what a farm worker pays the first time it meets a
   level (decoding the scene, building the BVH) and a page (decoding the raster).
3. `cas`: `PUT`, `GET` and `HEAD /v1/cas/{digest}` against `kiln serve` (loopback, its token
   file), real blobs of the 1024x1024 bake from 1 KB to 121 MB, one and two clients at once;
   `GET` both as the farm's client asks (no `Accept-Encoding`: the daemon decompresses and
   verifies) and with `Accept-Encoding: zstd` (the stored file as is).
4. `farm`: `kiln bake --farm` with one `kiln worker` (and the same level baked locally): a
   level of many tiny jobs and one of a few large ones; the coordinator's CPU seconds (from
   `wait4`), the worker's runner seconds (its own store's action records) and its time per job
   between its `start` and `done` lines (timestamped as they arrive), and the wall time.
"""

import argparse
import json
import math
import os
import platform
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
import http.client
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def load_average():
    return round(os.getloadavg()[0], 2)


# ---------------------------------------------------------------------------------------------
# Processes


def timed(cmd, **kw):
    """Runs `cmd` to its end: (stdout, stderr, wall seconds, CPU seconds of the process)."""
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)
    out, err = [], []
    ts = [threading.Thread(target=lambda s, b: b.append(s.read()), args=(s, b))
          for s, b in ((p.stdout, out), (p.stderr, err))]
    for t in ts:
        t.start()
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.monotonic() - t0
    for t in ts:
        t.join()
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} exited {p.returncode}: {err[0].decode()[-2000:]}")
    return out[0].decode(), err[0].decode(), wall, ru.ru_utime + ru.ru_stime


class Lines:
    """A child process whose stdout lines are kept with the monotonic time they arrived."""

    def __init__(self, cmd):
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True, bufsize=1)
        self.lines = []
        self.cv = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            with self.cv:
                self.lines.append((time.monotonic(), line.rstrip("\n")))
                self.cv.notify_all()

    def wait_for(self, text, timeout=30):
        end = time.monotonic() + timeout
        with self.cv:
            while True:
                for _, line in self.lines:
                    if text in line:
                        return line
                left = end - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    raise RuntimeError(f"no line with {text!r} from {self.proc.args}")
                self.cv.wait(left)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


# ---------------------------------------------------------------------------------------------
# The test level and a cache folder's jobs


def sphere(rings=16, segments=32):
    """A unit UV sphere with smooth normals: positions, normals (the same) and triangles."""
    pts, tris = [], []
    for i in range(rings + 1):
        th = math.pi * i / rings
        for k in range(segments + 1):
            ph = 2 * math.pi * k / segments
            pts.append((math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)))
    for i in range(rings):
        for k in range(segments):
            a, b = i * (segments + 1) + k, (i + 1) * (segments + 1) + k
            if i > 0:
                tris.append((a, a + 1, b))
            if i < rings - 1:
                tris.append((a + 1, b + 1, b))
    return pts, tris


def make_level(d, tpu, page, bake=""):
    """The test level: 125 unit spheres (960 triangles each, smooth, no lightmap UVs, so Kiln
    unwraps them into charts with seams) in a 5x5x5 grid 2.5 units apart, under a white sky,
    and a 126th above the grid flagged for an occlusion volume; `tpu` texels per unit."""
    d.mkdir(parents=True)
    pts, tris = sphere()
    data = b"".join(struct.pack("<3f", *p) for p in pts)
    idx = b"".join(struct.pack("<3I", *t) for t in tris)
    buf = data + idx
    lo = [min(p[i] for p in pts) for i in range(3)]
    hi = [max(p[i] for p in pts) for i in range(3)]
    nodes = [{"mesh": 0, "translation": [2.5 * x, 2.5 * y, 2.5 * z]}
             for x in range(5) for y in range(5) for z in range(5)]
    nodes.append({"mesh": 0, "translation": [5.0, 14.0, 5.0],
                  "extras": {"kiln": {"occlusion_volume": True}}})
    g = {
        "asset": {"version": "2.0", "generator": "scripts/farm-bench/measure.py"},
        "buffers": [{"uri": "spheres.bin", "byteLength": len(buf)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(data), "target": 34962},
                        {"buffer": 0, "byteOffset": len(data), "byteLength": len(idx),
                         "target": 34963}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": len(pts), "type": "VEC3",
                       "min": lo, "max": hi},
                      {"bufferView": 1, "componentType": 5125, "count": 3 * len(tris),
                       "type": "SCALAR"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 0}, "indices": 1}]}],
        "nodes": nodes,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "scene": 0,
    }
    (d / "spheres.bin").write_bytes(buf)
    (d / "level.gltf").write_text(json.dumps(g))
    (d / "level.kiln.toml").write_text(
        f"[layout]\ntexels_per_unit = {tpu}\npage_size = {page}\n"
        f"[sky]\nradiance = [1.0, 1.0, 1.0]\n{bake}")
    return d / "level.gltf"


def blob_len(cache, digest):
    with open(cache / "objects" / digest[:2] / digest, "rb") as f:
        h = f.read(24)
    assert h[8:12] == b"kcas", digest
    return int.from_bytes(h[16:24], "little")


def blob(cache, digest):
    return subprocess.run(["zstd", "-dcq", str(cache / "objects" / digest[:2] / digest)],
                          check=True, stdout=subprocess.PIPE).stdout


def jobs_in(cache):
    """Every job of a cache folder with its stored description: kind, label, parameters, inputs
    and outputs with their uncompressed bytes, seconds, stats."""
    records = {}
    for f in (cache / "actions").glob("*/*.json"):
        j = json.loads(f.read_text())
        records[j["key"]] = j["record"]
    jobs = []
    for rec in records.values():
        if list(rec["outputs"]) != ["description"] or rec["stats"] is not None:
            continue
        d = json.loads(blob(cache, rec["outputs"]["description"]))
        r = records.get(d["key"])
        if r is None:
            continue
        jobs.append({
            "key": d["key"],
            "kind": d["kind"],
            "label": d["label"],
            "params": {k: v for k, v in d["params"].items()
                       if not isinstance(v, str) or len(v) < 40},
            "inputs": {i["name"]: [i["digest"], blob_len(cache, i["digest"])] for i in d["inputs"]},
            "outputs": {n: [dg, blob_len(cache, dg)] for n, dg in r["outputs"].items()},
            "stored_outputs": {n: (cache / "objects" / dg[:2] / dg).stat().st_size
                               for n, dg in r["outputs"].items()},
            "seconds": r["duration_ms"] / 1000.0,
            "stats": {k: v for k, v in (r["stats"] or {}).items()
                      if isinstance(v, (int, float)) and not isinstance(v, bool)},
            "description_bytes": blob_len(cache, rec["outputs"]["description"]),
            "finished_unix_ms": r["created_unix_ms"],
        })
    jobs.sort(key=lambda j: j["finished_unix_ms"])
    return jobs


def seam_texels(cache, manifest):
    """Per page: the texels its stitching reads (the `seam_texels` layer)."""
    out = []
    for page in manifest["lightmaps"]:
        layer = page["layers"].get("seam_texels")
        if layer is None:
            out.append(0)
            continue
        j = json.loads(blob(cache, layer["blake3"]))
        texels = j.get("texels", j.get("seam_texels", []))
        out.append(len(texels) if isinstance(texels, list) else int(texels))
    return out


def page_summary(manifest):
    return [{"id": p["id"], "width": p["width"], "height": p["height"],
             "covered_texels": p["stats"].get("covered_texels"),
             "layers": {n: f["bytes"] for n, f in p["layers"].items()}}
            for p in manifest["lightmaps"]]


def bake_run(kiln, work, name, tpu, page, args, bake=""):
    d = work / name
    level = make_level(d, tpu, page, bake)
    cmd = [kiln, "bake", level, "-o", d / "out", "--cache", d / "cache", "--threads", "1",
           "--json"] + args
    la = load_average()
    out, _, wall, cpu = timed([str(c) for c in cmd])
    manifest = json.loads(out)
    jobs = jobs_in(d / "cache")
    log(f"  {name}: {wall:.1f} s wall, {cpu:.1f} CPU-s, {len(jobs)} jobs")
    return {
        "name": name,
        "command": f"kiln bake level.gltf -o OUT --cache FRESH --threads 1 --json {' '.join(args)}"
                   f"  # the 126 spheres, [layout] texels_per_unit = {tpu}, page_size = {page}"
                   + (f", {bake.strip()!r}" if bake else ""),
        "texels_per_unit": tpu,
        "page_size": page,
        "wall_s": wall,
        "cpu_s": cpu,
        "load_average_before": la,
        "timings": manifest["timings"],
        "pages": page_summary(manifest),
        "seam_texels": seam_texels(d / "cache", manifest),
        "jobs": jobs,
    }, d


# ---------------------------------------------------------------------------------------------
# The first time a worker meets a level and a page


def cold_tile(kiln, work, run, d):
    """Reruns the last tile of the last page in a fresh process."""
    tiles = [j for j in run["jobs"] if j["kind"] == "bake_tile"]
    tile = tiles[-1]
    copy = work / (d.name + "-cold")
    shutil.copytree(d / "cache", copy)
    (copy / "actions" / tile["key"][:2] / (tile["key"] + ".json")).unlink()
    out, _, wall, cpu = timed([str(kiln), "job", "run", tile["key"], "--cache", str(copy),
                               "--threads", "1", "--json"])
    ran = json.loads(out)
    seconds = ran.get("seconds", wall)
    shutil.rmtree(copy)
    log(f"  cold tile of {d.name}: {seconds:.3f} s alone against {tile['seconds']:.3f} s in the bake")
    return {
        "command": f"kiln job run KEY --cache COPY --threads 1 --json  # the last bake_tile of "
                   f"run {d.name}, its action record removed",
        "run": d.name,
        "in_bake_s": tile["seconds"],
        "alone_s": seconds,
        "alone_process_wall_s": wall,
        "scene_bytes": tile["inputs"]["scene"][1],
        "raster_bytes": tile["inputs"]["raster"][1],
        "covered_texels": tile["stats"].get("covered_texels"),
    }


# ---------------------------------------------------------------------------------------------
# The CAS daemon and the farm


class Daemon:
    def __init__(self, kiln, work):
        (work / "project").mkdir()
        self.token = work / "token"
        self.token.write_text("farm-bench-token\n")
        self.proc = Lines([str(kiln), "serve", str(work / "project"), "--addr", "127.0.0.1:0",
                           "--cache", str(work / "cas"), "--token-file", str(self.token),
                           "--threads", "1"])
        line = self.proc.wait_for("listening on")
        self.addr = line.split("listening on", 1)[1].strip().removeprefix("http://")
        self.url = "http://" + self.addr

    def conn(self):
        host, port = self.addr.rsplit(":", 1)
        return http.client.HTTPConnection(host, int(port), timeout=120)


def request(conn, method, digest, body=None):
    headers = {"Host": conn.host + ":" + str(conn.port)}
    if method == "GET+zstd":
        method, headers["Accept-Encoding"] = "GET", "zstd"
    if body is not None:
        headers["Authorization"] = "Bearer farm-bench-token"
        headers["Content-Type"] = "application/octet-stream"
    conn.request(method, "/v1/cas/" + digest, body=body, headers=headers)
    r = conn.getresponse()
    data = r.read()
    if r.status >= 300:
        raise RuntimeError(f"{method} {digest}: {r.status} {data[:200]!r}")
    return len(data)


def cas_throughput(daemon, blobs, seconds=2.0):
    """Requests per second and bytes per second of PUT, GET (decompressed by the daemon, as the
    farm's client asks today; and as stored, `Accept-Encoding: zstd`) and HEAD for each blob,
    one and two clients at once (each its own keep-alive connection)."""
    rows = []
    for digest, data in blobs:
        wire = {}
        for op in ("PUT", "GET", "GET+zstd", "HEAD"):
            if op == "HEAD" and len(data) > 100_000:
                continue
            for clients in (1, 2):
                counts = [0] * clients
                stop = time.monotonic() + seconds

                def client(i):
                    c = daemon.conn()
                    while time.monotonic() < stop or counts[i] < 3:
                        wire[op] = request(c, op, digest, data if op == "PUT" else None)
                        counts[i] += 1
                    c.close()

                t0 = time.monotonic()
                ts = [threading.Thread(target=client, args=(i,)) for i in range(clients)]
                for t in ts:
                    t.start()
                for t in ts:
                    t.join()
                elapsed = time.monotonic() - t0
                n = sum(counts)
                rows.append({"op": op, "bytes": len(data), "wire_bytes": wire.get(op, 0),
                             "clients": clients, "requests": n,
                             "seconds": elapsed, "per_request_s": elapsed * clients / n,
                             "requests_per_s": n / elapsed,
                             "mb_per_s": n * (len(data) if op != "HEAD" else 0) / elapsed / 1e6,
                             "wire_mb_per_s": n * wire.get(op, 0) / elapsed / 1e6})
                log(f"  {op} {len(data):>10} B x{clients}: {n / elapsed:8.1f} req/s "
                    f"{rows[-1]['mb_per_s']:7.1f} MB/s")
    return rows


def start_nats(nats, work):
    d = Path(tempfile.mkdtemp(dir=work))
    proc = subprocess.Popen([nats, "-js", "-a", "127.0.0.1", "-p", "-1", "--ports_file_dir", str(d),
                             "-sd", str(d / "store")], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    for _ in range(500):
        ports = list(d.glob(f"*_{proc.pid}.ports"))
        if ports and ports[0].stat().st_size > 0:
            url = json.loads(ports[0].read_text())["nats"][0]
            return proc, url
        time.sleep(0.02)
    raise RuntimeError("nats-server did not start")


def farm_run(kiln, nats, work, daemon, name, tpu, page, args, bake=""):
    """One level baked by `kiln bake --farm` with one worker, and the same level locally."""
    local, _ = bake_run(kiln, work, name + "-local", tpu, page, args, bake)
    d = work / name
    level = make_level(d, tpu, page, bake)
    nproc, url = start_nats(nats, work)
    worker = Lines([str(kiln), "worker", "--nats", url, "--cas", daemon.url, "--threads", "1",
                    "--name", "w1", "--token-file", str(daemon.token), "--cache",
                    str(work / (name + "-worker"))])
    try:
        worker.wait_for("ready")
        la = load_average()
        cmd = [str(c) for c in [kiln, "bake", level, "-o", d / "out", "--cache", d / "cache",
                                "--threads", "1", "--json", "--farm", url, "--cas", daemon.url,
                                "--token-file", daemon.token] + args]
        out, err, wall, cpu = timed(cmd)
    finally:
        worker.stop()
        nproc.terminate()
        nproc.wait()
    manifest = json.loads(out)
    summary = [line for line in err.splitlines() if line.startswith("farm:")]
    published = int(summary[0].split("(")[1].split()[0]) if summary else None
    # The coordinator's records hold each job's wait (publish to fetched outputs); the
    # worker's own store holds its runner seconds.
    jobs = {j["key"]: j for j in jobs_in(d / "cache")}
    runner = {}
    for f in (work / (name + "-worker") / "actions").glob("*/*.json"):
        rec = json.loads(f.read_text())
        runner[rec["key"]] = rec["record"]["duration_ms"] / 1000.0
    for key, j in jobs.items():
        j["coordinator_wait_s"] = j["seconds"]
        if j["kind"] not in ("import", "layout", "seams"):
            j["seconds"] = runner.get(key)
    # The worker's time per job: `start KIND KEY` to `done KIND KEY SECONDS`.
    starts, handled, gaps, last_done = {}, [], [], None
    for t, line in worker.lines:
        parts = line.split()
        if parts[:1] == ["start"]:
            starts[parts[2]] = t
            if last_done is not None:
                gaps.append(t - last_done)
        elif parts[:1] == ["done"]:
            key = parts[2]
            j = jobs.get(key)
            handled.append({"kind": parts[1], "handle_s": t - starts[key],
                            "runner_s": j["seconds"] if j else None,
                            "in_bytes": sum(b for _, b in j["inputs"].values()) if j else None,
                            "out_bytes": sum(b for _, b in j["outputs"].values()) if j else None})
            last_done = t
    front = sum(j["seconds"] for j in jobs.values() if j["kind"] in ("import", "layout", "seams"))
    fetched = sum(b for j in jobs.values() if j["kind"] not in ("import", "layout", "seams")
                  for _, b in j["outputs"].values())
    log(f"  {name}: farm {wall:.2f} s wall, coordinator {cpu:.2f} CPU-s, {published} published; "
        f"local {local['wall_s']:.2f} s")
    return {
        "name": name,
        "command": f"kiln bake level.gltf -o OUT --cache FRESH --threads 1 --json {' '.join(args)} "
                   f"--farm NATS --cas DAEMON --token-file TOKEN  # one `kiln worker --threads 1`, "
                   f"texels_per_unit = {tpu}, page_size = {page}" + (f", {bake.strip()!r}" if bake else ""),
        "texels_per_unit": tpu,
        "load_average_before": la,
        "wall_s": wall,
        "coordinator_cpu_s": cpu,
        "published": published,
        "timings": manifest["timings"],
        "front_s": front,
        "fetched_output_bytes": fetched,
        "worker_jobs": handled,
        "worker_gaps_s": gaps,
        "local_wall_s": local["wall_s"],
        "local_cpu_s": local["cpu_s"],
        "jobs": list(jobs.values()),
    }


# ---------------------------------------------------------------------------------------------


def save(path, result):
    path.write_text(json.dumps(result, indent=1) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("kiln", type=Path)
    ap.add_argument("nats", type=Path, nargs="?", default=ROOT / "target/nats/nats-server-2.15.1")
    ap.add_argument("-o", "--out", type=Path, default=HERE / "inputs.json")
    ap.add_argument("--keep", action="store_true", help="keep the work folder")
    a = ap.parse_args()
    kiln, nats = a.kiln.resolve(), a.nats.resolve()
    for tool in ("zstd",):
        if shutil.which(tool) is None:
            sys.exit(f"measure.py needs the `{tool}` command")
    work = Path(tempfile.mkdtemp(prefix="kiln-farm-measure-"))
    version = subprocess.run([str(kiln), "--version"], stdout=subprocess.PIPE, text=True).stdout
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                            stdout=subprocess.PIPE, text=True).stdout.strip()
    result = {
        "generated_by": "scripts/farm-bench/measure.py KILN NATS_SERVER",
        "kiln": version.strip(),
        "commit": commit,
        "machine": f"{platform.machine()}, {os.cpu_count()} logical cores, load average "
                   f"{load_average()} at the start",
        "model": "126 unit spheres (120,960 triangles, generated lightmap UVs, seams), one "
                 "flagged for an occlusion volume, white sky (measure.py make_level)",
    }
    daemon = None
    try:
        log("local bakes")
        # `tile_texels = 256` at 4 samples cuts the pages as the default 65536 does at `final`'s
        # 1024 samples (a tile holds about tile_texels * 256 / samples texels of regions).
        cheap = ["--preset", "final", "--samples", "4", "--bounces", "1"]
        runs, dirs = [], {}
        for tpu, page in ((8, 512), (16, 1024), (32, 2048)):
            r, d = bake_run(kiln, work, f"sweep{tpu}", tpu, page, cheap,
                            "[bake]\ntile_texels = 256\n")
            runs.append(r)
            dirs[tpu] = d
        r, d = bake_run(kiln, work, "final2", 2, 256, ["--preset", "final"],
                        "[bake]\ntile_texels = 4096\n")
        runs.append(r)
        result["runs"] = runs
        save(a.out, result)
        log("cold tiles")
        result["cold"] = [cold_tile(kiln, work, runs[i], dirs[tpu]) for i, tpu in ((0, 8), (1, 16))]
        log("CAS")
        daemon = Daemon(kiln, work)
        big = runs[1]["jobs"]
        picks = {}
        for j in big:
            for _, (dg, n) in j["outputs"].items():
                picks.setdefault(n, dg)
        sizes = sorted(picks)
        wanted = [2_000, 60_000, 1_000_000, 10_000_000, 40_000_000, 120_000_000]
        chosen = []
        for w in wanted:
            n = min(sizes, key=lambda s: abs(s - w) / w)
            if n not in [c[0] for c in chosen]:
                chosen.append((n, picks[n]))
        blobs = [(dg, blob(dirs[16] / "cache", dg)) for _, dg in chosen]
        result["cas"] = {
            "command": "PUT, GET and HEAD /v1/cas/{digest} from measure.py (http.client, keep-alive, "
                       "no Accept-Encoding, as the farm's reqwest client) against `kiln serve EMPTY "
                       "--addr 127.0.0.1:0 --token-file T --threads 1`, 2 s per row",
            "load_average_before": load_average(),
            "rows": cas_throughput(daemon, blobs),
        }
        save(a.out, result)
        log("farm")
        result["farm"] = [
            farm_run(kiln, nats, work, daemon, "tiny", 4, 256,
                     ["--preset", "final", "--samples", "1", "--bounces", "0"],
                     "[bake]\ntile_texels = 4\n[compress]\nrestitch = false\n"),
            farm_run(kiln, nats, work, daemon, "large", 16, 1024,
                     ["--preset", "final", "--samples", "1", "--bounces", "0"],
                     "[compress]\nrestitch = false\n"),
        ]
        result["load_average_end"] = load_average()
    finally:
        if daemon is not None:
            daemon.proc.stop()
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)
        else:
            log(f"kept {work}")
    save(a.out, result)
    log(f"wrote {a.out}")


if __name__ == "__main__":
    main()
