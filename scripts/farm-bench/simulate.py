#!/usr/bin/env python3
"""The build farm at 8, 32 and 128 workers: a discrete-event simulation from measured costs.

Usage: python3 scripts/farm-bench/simulate.py [INPUTS.json]   (default: inputs.json beside it)

Prints markdown: the inputs the model derives from the measurements (`measure.py` writes them),
a check of the model against the measured one-worker farm runs, the table of makespan and
utilizations for each workload at 8, 32 and 128 workers (and at 256 and 512), the CAS bytes by
client and what they are, and each workload's critical path. Standard library only;
deterministic (about 20 s).

# The model

```text
 coordinator (1 serial CPU)           CAS (1 FIFO server)                 W workers (1 job each)
 level start: front jobs (import,     every GET, PUT and HEAD:            FIFO queue (the stream)
   layout, seams), PUT their outputs  service = latency(op)               fetch gap, GET description,
 job ready: c_job CPU, PUT desc,        + bytes / bandwidth(op)           GET inputs it lacks,
   HEAD each input, publish ─────────────────────────────────────────►   first time per level:
                                                                          scene + BVH; per page:
 completion: GET each output, ◄──────────────────────────────────────    raster decode; run;
   c_byte CPU per byte                                                    HEAD + PUT outputs,
 level done: write the layers                                             fixed cost (KV, ack)
```

- **The graph** is the real one: the jobs a measured bake ran, read back from its cache (each
  job's description names its inputs by digest, so every edge is the one `plan.rs` made). A
  workload level is `copies` copies of a measured level: its per-page and per-node jobs (raster,
  bake tiles, bake, project, compress, package, node_mesh, occlusion_volume) repeated per copy,
  its level-wide jobs (import, layout, seams, stitch, restitch) once, with `copies` times the
  measured seconds and bytes (the seams of a copy touch only its own pages).
- **Job seconds** are the measured one-thread seconds, except bake tiles, which are costed at
  the `final` preset: a fixed part plus seconds per ray times the rays a covered texel took at
  `final`, both from the measured `final` bake.
- **Workers** run one job at a time on one thread, as `kiln worker --threads 1` measured. A
  worker keeps every blob it fetched or made (its store) and every level's BVH and page's raster
  it decoded (its memo; the real memo is bounded, so this is the favourable case).
- **The coordinator** is one serial CPU for every level in flight, with the measured CPU
  seconds per published job and per byte it uploads or fetches (two farm runs, solved), and the
  front jobs and the final write of each level at their measured seconds. Each level is its own
  build (`kiln bake --farm LEVEL`), all of them started at once on that one coordinator, each
  with at most `IN_FLIGHT` (256) jobs published and not yet fetched, as its executor allows.
- **The queue** is one FIFO (the JetStream work queue): a worker takes the oldest job, so the
  tiles of a page spread over every free worker.
- **The CAS** is one daemon serving one request at a time, each taking the measured latency
  plus bytes over the measured bandwidth (two clients at once, on loopback).

Left out: the network between machines (the CAS figures are loopback, on a 2-core machine
whose client shares the cores), NATS itself (its round trips are in the workers' fixed cost),
the coordinator's and workers' disk writes (fsync per blob and record), memory (the 64-page
stitch and restitch read every page of the level on one worker), retries, a ray's cost in a
larger scene (the copies' BVH is deeper than the measured level's), and any speed-up of a job
from threads (`kiln worker` uses every core by default; the model's worker is one core).
"""

import heapq
import json
import statistics
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
FRONT = ("import", "layout", "seams")
LEVEL_WIDE = FRONT + ("stitch", "restitch")
READS_RASTER = ("bake_tile", "bake", "project", "package")
WORKERS = (8, 32, 128)
BEYOND = (256, 512)
# Jobs in flight per build: the coordinator's executor threads (`coordinator::IN_FLIGHT`).
IN_FLIGHT = 256


# ---------------------------------------------------------------------------------------------
# Fits


def linfit(xs, ys):
    """Least squares `y = a + b x`."""
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx else 0.0
    return my - b * mx, b


class Cas:
    """Service time of a request: `lat[op] + bytes / bw[op]`. The latency is the best time per
    request of the blobs under 100 KB; the bandwidth is what the rows of 1 MB and more move in
    the time left after their latency. `lat` and `bw` are from the two-client rows (the
    daemon's capacity: both cores busy), `client_lat` from the one-client rows (what one
    request waits on an idle daemon)."""

    def __init__(self, rows):
        self.lat, self.bw, self.client_lat = {}, {}, {}
        for op, size in (("GET", "bytes"), ("PUT", "bytes"), ("GET+zstd", "wire_bytes"),
                         ("HEAD", "bytes")):
            for clients in (2, 1):
                r = [x for x in rows if x["op"] == op and x["clients"] == clients]
                if not r:
                    continue
                per = {x[size]: x["seconds"] / x["requests"] for x in r}
                lat = min(t for n, t in per.items() if n < 100_000 or n == min(per))
                (self.lat if clients == 2 else self.client_lat)[op] = lat
                big = [(n, t) for n, t in per.items() if n >= 1e6 and t > lat]
                if clients == 2 and op != "HEAD":
                    self.bw[op] = (sum(n for n, _ in big) / sum(t - lat for _, t in big)
                                   if big else float("inf"))

    def service(self, op, nbytes):
        return self.lat[op] + (nbytes / self.bw[op] if op != "HEAD" else 0.0)

    def zstd_get(self, nbytes, wire):
        """A GET with `Accept-Encoding: zstd`: the CAS's service on `wire` bytes, and the
        decompression and BLAKE3 check the client then does itself (taken as what the daemon
        spends on them: a plain GET's service less the zstd GET's)."""
        served = self.service("GET+zstd", wire)
        return served, max(self.service("GET", nbytes) - served, 0.0)


class Model:
    """Every number the simulation uses, derived from the measured inputs."""

    def __init__(self, inp):
        self.inp = inp
        self.cas = Cas(inp["cas"]["rows"])
        self.runs = {r["name"]: r for r in inp["runs"]}
        # Bake tiles at `final`: seconds = fixed + rays * per_ray, from the final bake's tiles
        # (the first one it ran also built the BVH, so it is left out).
        fin = self.runs["final2"]
        tiles = [j for j in fin["jobs"] if j["kind"] == "bake_tile"][1:]
        self.tile_fixed, self.tile_per_ray = linfit([j["stats"]["rays_traced"] for j in tiles],
                                                    [j["seconds"] for j in tiles])
        self.tile_fixed = max(self.tile_fixed, 0.0)
        self.rays_per_texel = (sum(j["stats"]["rays_traced"] for j in tiles)
                               / sum(j["stats"]["covered_texels"] for j in tiles))
        self.samples_per_texel = (sum(j["stats"]["samples"] for j in tiles)
                                  / sum(j["stats"]["covered_texels"] for j in tiles))
        # A worker's first tile of a level (scene decode + BVH) and of a page (raster decode):
        # alone in a fresh process minus inside the bake, at two raster sizes.
        cold = inp["cold"]
        a, b = linfit([c["raster_bytes"] for c in cold],
                      [max(c["alone_s"] - c["in_bake_s"], 0.0) for c in cold])
        self.cold_scene_s, self.cold_raster_s_per_byte = max(a, 0.0), max(b, 0.0)
        # The coordinator: CPU seconds of the farm path = c_job * published + c_byte * bytes.
        rows = []
        for f in inp["farm"]:
            farm_cpu = f["coordinator_cpu_s"] - f["timings"].get("load", 0) - f["timings"].get("write", 0)
            front_out = sum(b for j in f["jobs"] if j["kind"] in FRONT for _, b in j["outputs"].values())
            rows.append((f["published"], f["fetched_output_bytes"] + front_out, farm_cpu))
        (n1, b1, y1), (n2, b2, y2) = rows[:2]
        det = n1 * b2 - n2 * b1
        self.c_job = (y1 * b2 - y2 * b1) / det if det else y1 / n1
        self.c_byte = (n1 * y2 - n2 * y1) / det if det else 0.0
        if self.c_byte < 0 or self.c_job < 0:
            self.c_byte, self.c_job = 0.0, max(y1 / n1, y2 / n2)
        # A worker's cost per job outside the runner and the CAS (fetch, KV get and put, acks):
        # the tiny farm run's handle time minus runner seconds minus the CAS requests it made.
        tiny = inp["farm"][0]
        extra = []
        for w in tiny["worker_jobs"]:
            if w["runner_s"] is None:
                continue
            cas_s = (self.cas.client_lat["GET"] * 2 + self.cas.client_lat["HEAD"] * 2
                     + self.cas.client_lat["PUT"])
            extra.append(w["handle_s"] - w["runner_s"] - cas_s)
        self.worker_fixed = max(statistics.median(extra), 0.0)
        self.fetch_gap = statistics.median(tiny["worker_gaps_s"]) if tiny["worker_gaps_s"] else 0.0

    def tile_seconds(self, covered):
        return self.tile_fixed + covered * self.rays_per_texel * self.tile_per_ray


# ---------------------------------------------------------------------------------------------
# The graph of a workload level


class Job:
    __slots__ = ("id", "level", "kind", "copy", "seconds", "inputs", "outputs", "deps",
                 "succ", "waiting", "done_at", "label", "desc", "started")

    def __init__(self, jid, level, kind, copy, seconds, label):
        self.id, self.level, self.kind, self.copy, self.seconds = jid, level, kind, copy, seconds
        self.inputs, self.outputs, self.deps, self.succ = [], [], set(), []
        self.waiting, self.done_at, self.label, self.desc = 0, None, label, 1500
        self.started = None


def level_jobs(model, run, level, copies, jobs, tile_model=True):
    """Appends to `jobs` the jobs of one workload level: `copies` copies of measured run `run`.
    Returns (front jobs, graph jobs, seconds of the level's final write)."""
    measured = run["jobs"]
    producers = {}
    for j in measured:
        for name, (d, _) in j["outputs"].items():
            producers.setdefault(d, (j, name))

    def per_copy_output(j, name):
        return j["kind"] not in LEVEL_WIDE or name[-1:].isdigit()

    def scale(j, name):
        return copies if j["kind"] in FRONT and name != "sky" else 1

    def blob(d, copy):
        """The workload blob id of measured digest `d` as copy `copy` reads it."""
        if d not in producers:
            return (level, "file", d)
        j, name = producers[d]
        return (level, copy if per_copy_output(j, name) else "L", d)

    made = {}  # (measured key, copy or "L") -> Job
    for j in measured:
        wide = j["kind"] in LEVEL_WIDE
        for c in (["L"] if wide else range(copies)):
            if j["kind"] == "bake_tile" and tile_model:
                seconds = model.tile_seconds(j["stats"]["covered_texels"])
            else:
                seconds = (j["seconds"] or 0.0) * (copies if wide else 1)
            job = Job(len(jobs), level, j["kind"], c, seconds, j["label"])
            job.desc = j.get("description_bytes", 1500)
            for name, (d, n) in j["outputs"].items():
                if wide and per_copy_output(j, name):
                    job.outputs += [((level, k, d), n) for k in range(copies)]
                else:
                    job.outputs.append(((level, c if not wide else "L", d), n * scale(j, name)))
            for name, (d, n) in j["inputs"].items():
                if wide:
                    ids = {blob(d, k) for k in range(copies)}
                    sz = n * (copies if d not in producers else 1)
                    if d in producers:
                        pj, pn = producers[d]
                        sz = n * scale(pj, pn)
                    job.inputs += [(i, sz) for i in sorted(ids, key=str)]
                else:
                    i = blob(d, c)
                    if d in producers:
                        pj, pn = producers[d]
                        n = n * scale(pj, pn)
                    job.inputs.append((i, n))
            jobs.append(job)
            made[(j["key"], c)] = job
    # Dependencies: the producer of each input blob.
    by_blob = {}
    for job in made.values():
        for i, _ in job.outputs:
            by_blob.setdefault(i, job)
    front, graph = [], []
    for job in made.values():
        for i, _ in job.inputs:
            p = by_blob.get(i)
            if p is not None and p is not job:
                job.deps.add(p.id)
        (front if job.kind in FRONT else graph).append(job)
    write = run["timings"].get("write", 0.0) * copies
    return front, graph, write


# ---------------------------------------------------------------------------------------------
# The simulation


class Server:
    """A FIFO server: requests arrive in time order, each waits for the ones before it."""

    def __init__(self):
        self.free_at, self.busy = 0.0, 0.0

    def serve(self, now, seconds):
        start = max(now, self.free_at)
        self.free_at = start + seconds
        self.busy += seconds
        return self.free_at


class Sim:
    def __init__(self, model, workers, cold=True, zstd=False):
        self.m, self.w, self.cold, self.zstd = model, workers, cold, zstd
        self.ratio = {}
        self.now, self.seq, self.events = 0.0, 0, []
        self.cas, self.coord = Server(), Server()
        self.queue, self.idle = [], list(range(workers))
        self.worker_busy = [0.0] * workers
        self.worker_run = 0.0
        self.blobs = [set() for _ in range(workers)]
        self.memo = [set() for _ in range(workers)]
        self.cas_bytes = 0
        self.pending, self.headed = {}, set()
        self.cas_by = {}

    def at(self, t, gen):
        self.seq += 1
        heapq.heappush(self.events, (t, self.seq, gen))

    def start(self, gen):
        self.at(self.now, gen)

    def run(self):
        while self.events:
            self.now, _, gen = heapq.heappop(self.events)
            try:
                step = next(gen)
            except StopIteration:
                continue
            kind, arg = step[0], step[1:]
            if kind == "get":
                # A GET that may go compressed: ("get", bytes, digest, tag, client is coordinator).
                n, digest, tag, coord = arg
                if self.zstd:
                    wire = n * self.ratio.get(digest, 1.0)
                    served, client = self.m.cas.zstd_get(n, wire)
                    self.cas_bytes += wire
                    self.cas_by[tag] = self.cas_by.get(tag, 0) + wire
                    done = self.cas.serve(self.now, served)
                    if coord:
                        done = self.coord.serve(done, client)
                    else:
                        done += client
                    self.at(done, gen)
                    continue
                kind, arg = "cas", ("GET", n, tag)
            if kind == "cas":
                op, n = arg[:2]
                if op != "HEAD":
                    self.cas_bytes += n
                    tag = arg[2] if len(arg) > 2 else op
                    self.cas_by[tag] = self.cas_by.get(tag, 0) + n
                self.at(self.cas.serve(self.now, self.m.cas.service(op, n)), gen)
            elif kind == "cpu":
                self.at(self.coord.serve(self.now, arg[0]), gen)
            elif kind == "delay":
                self.at(self.now + arg[0], gen)
        return self.now

    # The coordinator's side.

    def level(self, front, graph, write, jobs, on_done):
        """A build: its front jobs on the coordinator, their outputs uploaded (the level's
        files are inputs of the import alone, which runs here), then its graph."""
        yield ("cpu", sum(j.seconds for j in front))
        for j in front:
            j.done_at = self.now
        for n in [n for j in front for _, n in j.outputs]:
            yield ("cas", "HEAD", 0)
            yield ("cas", "PUT", n, "coordinator PUT")
        state = {"left": len(graph), "write": write, "on_done": on_done, "running": 0,
                 "ready": []}
        for j in graph:
            j.waiting = sum(1 for d in j.deps if jobs[d].done_at is None)
            self.pending[j.id] = state
        for j in graph:
            if j.waiting == 0:
                self.ready(j)

    def ready(self, j):
        """A job whose inputs are complete takes one of its build's IN_FLIGHT executor threads."""
        state = self.pending[j.id]
        if state["running"] < IN_FLIGHT:
            state["running"] += 1
            self.start(self.submit(j))
        else:
            state["ready"].append(j)

    def submit(self, j):
        m = self.m
        yield ("cpu", m.c_job)
        yield ("cas", "HEAD", 0)
        yield ("cas", "PUT", j.desc, "coordinator PUT")
        for i, _ in j.inputs:
            if i not in self.headed:
                self.headed.add(i)
                yield ("cas", "HEAD", 0)
        self.queue.append(j)
        self.dispatch()

    def complete(self, j, jobs):
        m = self.m
        out = 0
        for i, n in j.outputs:
            yield ("get", n, i[2], "coordinator GET", True)
            out += n
        yield ("cpu", m.c_byte * out)
        j.done_at = self.now
        state = self.pending[j.id]
        state["running"] -= 1
        if state["ready"]:
            state["running"] += 1
            self.start(self.submit(state["ready"].pop(0)))
        for s in j.succ:
            sj = jobs[s]
            sj.waiting -= 1
            if sj.waiting == 0:
                self.ready(sj)
        state["left"] -= 1
        if state["left"] == 0:
            self.start(self.finish_level(state))

    def finish_level(self, state):
        yield ("cpu", state["write"])
        state["on_done"](self.now)

    # A worker's side.

    def dispatch(self):
        while self.queue and self.idle:
            w = self.idle.pop(0)
            self.start(self.work(w, self.queue.pop(0)))

    def work(self, w, j):
        m, t0 = self.m, self.now
        j.started = t0
        yield ("delay", m.fetch_gap)
        yield ("cas", "GET", j.desc, "worker GET")
        for i, n in j.inputs:
            if i not in self.blobs[w]:
                yield ("get", n, i[2], "worker GET raster" if i[2] in self.rasters else "worker GET",
                       False)
                self.blobs[w].add(i)
        cold = 0.0
        if not self.cold:
            pass
        elif j.kind == "bake_tile" and ("scene", j.level) not in self.memo[w]:
            self.memo[w].add(("scene", j.level))
            cold += m.cold_scene_s * self.copies[j.level]
        if self.cold and j.kind in READS_RASTER:
            for i, n in j.inputs:
                if i[2] in self.rasters and i not in self.memo[w]:
                    self.memo[w].add(i)
                    cold += m.cold_raster_s_per_byte * n
        yield ("delay", j.seconds + cold)
        self.worker_run += j.seconds + cold
        for i, n in j.outputs:
            yield ("cas", "HEAD", 0)
            yield ("cas", "PUT", n, "worker PUT")
            self.blobs[w].add(i)
        yield ("delay", m.worker_fixed)
        self.worker_busy[w] += self.now - t0
        self.start(self.complete(j, self.jobs))
        self.idle.append(w)
        self.dispatch()


def simulate(model, workload, workers, tile_model=True, zstd=False):
    """Runs `workload` (levels, copies, run name) on `workers` workers: the makespan, the
    utilizations and the bounds."""
    levels, copies, run_name = workload["levels"], workload["copies"], workload["run"]
    run = model.runs[run_name] if isinstance(run_name, str) else run_name
    sim = Sim(model, workers, cold=tile_model, zstd=zstd)
    for j in run["jobs"]:
        for name, (d, n) in j["outputs"].items():
            stored = j.get("stored_outputs", {}).get(name)
            if stored and n:
                sim.ratio[d] = min(stored / n, 1.0)
    jobs, per_level = [], []
    for lv in range(levels):
        per_level.append(level_jobs(model, run, lv, copies, jobs, tile_model))
    for j in jobs:
        for d in j.deps:
            jobs[d].succ.append(j.id)
    sim.jobs = jobs
    sim.copies = [copies] * levels
    sim.rasters = {d for j in run["jobs"] if j["kind"] == "raster" for d, _ in j["outputs"].values()}
    finished, todo = [], list(per_level)
    in_flight = workload.get("in_flight", levels)

    def next_level(_t=None):
        if _t is not None:
            finished.append(_t)
        if todo:
            front, graph, write = todo.pop(0)
            sim.start(sim.level(front, graph, write, jobs, next_level))

    for _ in range(min(in_flight, levels)):
        next_level()
    end = sim.run()
    assert len(finished) == levels, "a level never finished"
    # Bounds: the longest chain of runner seconds (front jobs on the coordinator included),
    # the workers' total over W, the coordinator's and the CAS's total busy time.
    longest = {}
    for j in sorted(jobs, key=lambda j: j.done_at):
        longest[j.id] = j.seconds + max((longest[d] for d in j.deps), default=0.0)
    path = max(longest.values())
    chain, j = [], max(jobs, key=lambda j: longest[j.id])
    while j is not None:
        chain.append(j)
        j = max((jobs[d] for d in j.deps), key=lambda p: longest[p.id], default=None)
    # When the level-wide chain starts (the first stitch taken by a worker), for one level.
    wide = [j for j in jobs if j.kind in ("stitch", "restitch")]
    timeline = {j.kind: (j.started, j.done_at) for j in wide} if levels == 1 else {}
    tail = [j.seconds for j in jobs if j.level == 0 and j.kind in ("stitch", "restitch", "compress")]
    return {
        "levels": levels,
        "in_flight": min(in_flight, levels),
        "level_tail": sum(tail),
        "timeline": timeline,
        "makespan": end,
        "jobs": len(jobs),
        "worker_util": sum(sim.worker_busy) / (workers * end),
        "worker_run_util": sim.worker_run / (workers * end),
        "coord_util": sim.coord.busy / end,
        "cas_util": sim.cas.busy / end,
        "cas_bytes": sim.cas_bytes,
        "cas_by": sim.cas_by,
        "bounds": {"critical path": path, "workers": sum(sim.worker_busy) / workers,
                   "coordinator": sim.coord.busy, "CAS": sim.cas.busy},
        "chain": [(j.kind, j.seconds) for j in reversed(chain)],
    }


# ---------------------------------------------------------------------------------------------
# Report


def hms(s):
    s = round(s)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


def pct(x):
    return f"{100 * x:.0f}%"


def saturated(r):
    """The resource that bounds the makespan: a server near full (CAS, coordinator), else the
    workers when they are near full, else the chain of level-wide jobs."""
    path = r["bounds"]["critical path"] / r["makespan"]
    if r["cas_util"] >= 0.85:
        return f"CAS ({pct(r['cas_util'])} busy; workers wait on it)"
    if r["coord_util"] >= 0.85:
        return f"coordinator ({pct(r['coord_util'])} busy)"
    if r["worker_util"] >= 0.85:
        wait = r["worker_util"] - r["worker_run_util"]
        return "workers" + (f" ({pct(wait)} of their time waiting on the CAS)" if wait >= 0.05 else "")
    if "stitch" in r["timeline"]:
        tail = r["makespan"] - r["timeline"]["stitch"][0]
        if tail >= 0.25 * r["makespan"]:
            return (("workers, then " if r["worker_util"] >= 0.5 else "")
                    + f"stitch → restitch on one worker (the last {hms(tail)})")
    if path >= 0.5:
        return f"critical path ({pct(path)} of the makespan)"
    if r["in_flight"] < r["levels"]:
        return (f"{r['in_flight']} builds in flight: each level ends in {hms(r['level_tail'])} "
                f"of stitch → compress → restitch, one to four jobs wide")
    return "nothing near full"


def page_of(run):
    p = run["pages"][0]
    return p["width"], p["height"], p["covered_texels"]


WORKLOADS = [
    {"name": "200 levels of 4 pages of 1024²", "levels": 200, "copies": 4, "run": "sweep16"},
    {"name": "the same 200 levels, 8 builds at a time", "levels": 200, "copies": 4,
     "run": "sweep16", "in_flight": 8, "main_only": True},
    {"name": "1 level of 64 pages of 2048²", "levels": 1, "copies": 64, "run": "sweep32"},
]


def main():
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "inputs.json"
    inp = json.loads(path.read_text())
    m = Model(inp)
    c = m.cas
    out = []
    p = out.append
    p(f"Inputs: `{path.name}` ({inp['generated_by']}; {inp['kiln']}, commit {inp['commit']}; "
      f"{inp['machine']}, {inp.get('load_average_end', '?')} at the end).")
    p("")
    p("| model input | value | from |")
    p("|---|---|---|")
    p(f"| bake tile at `final` | {m.tile_fixed * 1e3:.1f} ms + {m.tile_per_ray * 1e9:.0f} ns per ray, "
      f"{m.rays_per_texel:.0f} rays ({m.samples_per_texel:.0f} samples) per covered texel | run `final2` |")
    for name in ("sweep16", "sweep32"):
        r = m.runs[name]
        w, h, cov = page_of(r)
        by = {}
        for j in r["jobs"]:
            s = by.setdefault(j["kind"], [0, 0.0, 0, 0])
            s[0] += 1
            s[1] += j["seconds"]
            s[2] += sum(n for _, n in j["inputs"].values())
            s[3] += sum(n for _, n in j["outputs"].values())
        cells = ", ".join(f"{k} {s[1]:.2f} s" + (f" ({s[0]})" if s[0] > 1 else "")
                          for k, s in by.items() if k != "bake_tile")
        p(f"| one {w}x{h} page ({cov} covered texels, {by['bake_tile'][0]} tiles), one thread | "
          f"{cells} | run `{name}` |")
        outb = ", ".join(f"{k} {s[3] / 1e6:.1f}" for k, s in by.items())
        p(f"| its outputs (MB, uncompressed) | {outb} | run `{name}` |")
        stored = {}
        for j in r["jobs"]:
            for o, (_, n) in j["outputs"].items():
                if j.get("stored_outputs") and n > 1e6:
                    a = stored.setdefault(j["kind"], [0, 0])
                    a[0] += j["stored_outputs"][o]
                    a[1] += n
        if stored:
            p("| stored (zstd) over uncompressed, outputs over 1 MB | "
              + ", ".join(f"{k} {pct(a / b)}" for k, (a, b) in stored.items()) + f" | run `{name}` |")
    p(f"| worker's first tile of a level, of a page | +{m.cold_scene_s * 1e3:.0f} ms (scene, BVH), "
      f"+{m.cold_raster_s_per_byte * 1e9:.2f} ms per MB of raster | `cold` |")
    p(f"| worker per job besides runner and CAS | {m.worker_fixed * 1e3:.1f} ms, plus "
      f"{m.fetch_gap * 1e3:.1f} ms fetch gap | farm run `tiny` |")
    p(f"| coordinator CPU | {m.c_job * 1e3:.1f} ms per job + {m.c_byte * 1e9:.2f} s per GB "
      f"fetched or uploaded | farm runs `tiny`, `large` |")
    zs = (f", GET with zstd {c.lat['GET+zstd'] * 1e3:.2f} ms + {c.bw['GET+zstd'] / 1e6:.0f} MB/s "
          f"on the wire" if "GET+zstd" in c.lat else "")
    p(f"| CAS service (2 clients) | GET {c.lat['GET'] * 1e3:.2f} ms + {c.bw['GET'] / 1e6:.0f} MB/s, "
      f"PUT {c.lat['PUT'] * 1e3:.2f} ms + {c.bw['PUT'] / 1e6:.0f} MB/s, HEAD {c.lat['HEAD'] * 1e3:.2f} ms"
      f"{zs} | `cas` |")
    p("")
    # The check: the measured one-worker farm runs, replayed with their own job seconds.
    p("Check against the measured one-worker farm runs (their own graphs and job seconds):")
    p("")
    p("| farm run | jobs | measured wall | simulated |")
    p("|---|---|---|---|")
    for f in inp["farm"]:
        run = {"jobs": f["jobs"], "timings": f["timings"], "pages": []}
        r = simulate(m, {"levels": 1, "copies": 1, "run": run}, 1, tile_model=False)
        p(f"| `{f['name']}` | {f['published']} | {f['wall_s']:.2f} s | {r['makespan']:.2f} s |")
    p("")
    results = {}
    for wl in WORKLOADS:
        for w in WORKERS + (() if wl.get("main_only") else BEYOND):
            results[(wl["name"], w)] = simulate(m, wl, w)
    for title, counts in (("", WORKERS), ("Past the brief, the same workloads on more workers:", BEYOND)):
        if title:
            p(title)
            p("")
        p("| workload | workers | makespan | workers busy (running jobs) | coordinator busy | "
          "CAS busy (TB moved) | critical path | what saturates |")
        p("|---|---|---|---|---|---|---|---|")
        for wl in WORKLOADS:
            for w in counts:
                if (wl["name"], w) not in results:
                    continue
                r = results[(wl["name"], w)]
                p(f"| {wl['name']} ({r['jobs']} jobs) | {w} | {hms(r['makespan'])} | "
                  f"{pct(r['worker_util'])} ({pct(r['worker_run_util'])}) | {pct(r['coord_util'])} | "
                  f"{pct(r['cas_util'])} ({r['cas_bytes'] / 1e12:.2f}) | "
                  f"{hms(r['bounds']['critical path'])} | {saturated(r)} |")
        p("")
    if "GET+zstd" in m.cas.lat:
        p("What if the farm's client asked for `Accept-Encoding: zstd` (the daemon sends the stored "
          "file; the client decompresses and checks the digest itself, at the daemon's measured "
          "cost):")
        p("")
        p("| workload | workers | makespan | workers busy (running jobs) | coordinator busy | "
          "CAS busy (TB moved) | critical path | what saturates |")
        p("|---|---|---|---|---|---|---|---|")
        for wl in WORKLOADS:
            if wl.get("main_only"):
                continue
            for w in (128, 512):
                r = simulate(m, wl, w, zstd=True)
                p(f"| {wl['name']} ({r['jobs']} jobs) | {w} | {hms(r['makespan'])} | "
                  f"{pct(r['worker_util'])} ({pct(r['worker_run_util'])}) | {pct(r['coord_util'])} | "
                  f"{pct(r['cas_util'])} ({r['cas_bytes'] / 1e12:.2f}) | "
                  f"{hms(r['bounds']['critical path'])} | {saturated(r)} |")
        p("")
    for wl in WORKLOADS:
        if wl.get("main_only"):
            continue
        r = results[(wl["name"], 128)]
        if r["timeline"]:
            p(f"{wl['name']} at 128 workers: "
              + "; ".join(f"{k} runs {hms(a)} to {hms(b)}" for k, (a, b) in r["timeline"].items())
              + f"; the level is done at {hms(r['makespan'])}.")
            p("")
        by = sorted(r["cas_by"].items(), key=lambda kv: -kv[1])
        p(f"CAS bytes of {wl['name']} at 128 workers: "
          + ", ".join(f"{k} {v / 1e9:.0f} GB" for k, v in by) + ".")
        p("")
        merged = []
        for kind, sec in r["chain"]:
            if merged and merged[-1][0] == kind:
                merged[-1][1] += sec
            else:
                merged.append([kind, sec])
        p(f"Critical path of {wl['name']} (one chain of runner seconds): "
          + " → ".join(f"{k} {hms(sec)}" for k, sec in merged) + ".")
        p("")
    print("\n".join(out).rstrip())


if __name__ == "__main__":
    main()
