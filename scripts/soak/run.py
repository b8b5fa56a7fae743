#!/usr/bin/env python3
"""Soak test for `kiln serve` (issue 17, item 7).

A daemon on a generated project is put through a bounded random mix of saves, reads, SSE
clients, forced bakes, SIGKILLs and SIGTERMs for a stated time; then it is stopped, restarted
and settled (every level `ready` at final quality) and the end state is checked:

- `kiln cache verify --project DIR` exits 0 and reports `"clean": true`;
- every published manifest, and every layer it names, fetched from `/v1/cas/{blake3}`, hashes
  true with BLAKE3 (the `blake3` package from PyPI, installed into a venv in the temp folder;
  only if pip fails does the check fall back to `kiln cache verify` alone, and the table says so);
- no HTTP 5xx was ever answered, and no request failed while the daemon was up;
- RSS stayed under `--rss-limit-mib` (sampled every second from /proc/PID/status);
- the open fd count did not grow over the longest daemon life: the fd count of a settled
  daemon (no bakes, no clients) at the start and at the end of that life differ by at most
  `--fd-slack`;
- no temp file is left in the cache after a clean shutdown (files left by SIGKILLed lives are
  counted and reported: the cache's writes are atomic, so those are garbage `kiln cache gc`
  removes after its grace period, never torn entries);
- every SIGTERM exits 0 within `--term-limit-s`, and no daemon log holds a panic.

The results table is written to scripts/soak/RESULTS.md (or `--results`); the exit status is
non-zero when any check fails. The seed fixes the sequence of operations and the schedule of
kills; what the daemon is doing when each lands still depends on timing.

Python 3 standard library only (the venv is for `blake3`).

    scripts/soak/run.py [--seconds 300] [--seed S] [--kiln PATH] [--keep]
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import random
import re
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
LEVEL_STATUSES_BUSY = {"pending", "queued", "baking"}


def log(msg: str) -> None:
    print(f"[soak {time.strftime('%H:%M:%S')}] {msg}", flush=True)


# --------------------------------------------------------------------------------------------
# Bookkeeping shared by every thread.


class Stats:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.ops: Counter[str] = Counter()
        self.statuses: Counter[str] = Counter()  # "op status" -> count
        self.server_errors: list[str] = []  # every 5xx, with what was asked
        self.unexpected: list[str] = []  # failures while the daemon was up
        self.expected_conn_errors = 0  # requests that met a kill or restart
        self.notes: list[str] = []
        self.healthz_ms: list[float] = []
        self.sse_events: Counter[str] = Counter()
        self.sse_bad: list[str] = []

    def op(self, name: str) -> None:
        with self.lock:
            self.ops[name] += 1

    def status(self, name: str, status: int, what: str, body: bytes) -> None:
        with self.lock:
            self.statuses[f"{name} {status}"] += 1
            if status >= 500:
                self.server_errors.append(f"{what} -> {status}: {body[:300]!r}")

    def fail(self, msg: str) -> None:
        with self.lock:
            self.unexpected.append(msg)
        log(f"UNEXPECTED: {msg}")


STATS = Stats()


class Down(Exception):
    """The daemon is not running (between a kill and the restart)."""


# --------------------------------------------------------------------------------------------
# The daemon's lives.


class Life:
    def __init__(self, number: int, pid: int, addr: str, spawned: float) -> None:
        self.number = number
        self.pid = pid
        self.addr = addr
        self.spawned = spawned  # before the process existed: its files are newer
        self.started = time.time()
        self.ended: float | None = None
        self.how = ""
        self.exit_code: int | None = None
        self.shutdown_s: float | None = None
        self.samples: list[tuple[float, int, int]] = []  # (t, rss KiB, fds)
        self.settled_fds: dict[str, int] = {}  # "start"/"end" -> fd count when settled

    @property
    def uptime(self) -> float:
        return (self.ended or time.time()) - self.started


class Daemon:
    def __init__(self, kiln: Path, project: Path, logs: Path, threads: int) -> None:
        self.kiln, self.project, self.logs, self.threads = kiln, project, logs, threads
        self.lock = threading.Lock()
        self.proc: subprocess.Popen | None = None
        self.life: Life | None = None
        self.lives: list[Life] = []
        self.gen = 0  # changes on every stop and start

    def start(self) -> Life:
        for attempt in range(20):
            n = len(self.lives) + 1
            err = open(self.logs / f"life-{n:03}.log", "ab")
            spawned = time.time()
            proc = subprocess.Popen(
                [str(self.kiln), "serve", str(self.project), "--addr", "127.0.0.1:0",
                 "--threads", str(self.threads)],
                stdout=subprocess.PIPE, stderr=err, stdin=subprocess.DEVNULL,
            )
            err.close()
            line = read_line(proc.stdout, 60.0)
            m = re.match(rb"listening on (\S+)", line or b"")
            if m:
                threading.Thread(target=drain, args=(proc.stdout,), daemon=True).start()
                life = Life(n, proc.pid, m.group(1).decode(), spawned)
                with self.lock:
                    self.proc, self.life = proc, life
                    self.lives.append(life)
                    self.gen += 1
                log(f"life {n}: pid {proc.pid} on {life.addr}")
                return life
            proc.kill()
            proc.wait()
            text = (self.logs / f"life-{n:03}.log").read_text(errors="replace")
            STATS.notes.append(f"start attempt {attempt + 1} failed: {text[-300:]!r}")
            time.sleep(0.25)
        raise SystemExit("the daemon did not start 20 times in a row")

    def current(self) -> tuple[str, int]:
        with self.lock:
            if self.life is None:
                raise Down()
            return self.life.addr, self.gen

    def up_and(self, gen: int) -> bool:
        """Whether the daemon is still the life `gen` named (so a failure is its fault)."""
        with self.lock:
            return self.life is not None and self.gen == gen and self.proc.poll() is None

    def stop(self, how: str) -> Life:
        sig = signal.SIGKILL if how == "kill" else signal.SIGTERM
        with self.lock:
            proc, life = self.proc, self.life
            self.life = None
            self.gen += 1
        t0 = time.time()
        proc.send_signal(sig)
        try:
            code = proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            STATS.fail(f"life {life.number}: pid {proc.pid} still running 60 s after {how}")
            proc.kill()
            code = proc.wait()
        life.ended = time.time()
        life.shutdown_s = life.ended - t0
        life.exit_code = code
        life.how = how
        STATS.op(f"daemon_{how}")
        log(f"life {life.number}: {how} after {life.uptime:.1f} s, exit {code}, "
            f"{life.shutdown_s:.2f} s to exit")
        return life


def read_line(pipe, timeout: float) -> bytes | None:
    out: list[bytes] = []
    t = threading.Thread(target=lambda: out.append(pipe.readline()), daemon=True)
    t.start()
    t.join(timeout)
    return out[0] if out else None


def drain(pipe) -> None:
    try:
        while pipe.read(4096):
            pass
    except (OSError, ValueError):
        pass


def proc_sample(pid: int) -> tuple[int, int] | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            rss = next(int(l.split()[1]) for l in f if l.startswith("VmRSS:"))
        fds = len(os.listdir(f"/proc/{pid}/fd"))
        return rss, fds
    except (OSError, StopIteration, ValueError):
        return None


# --------------------------------------------------------------------------------------------
# HTTP.


def http_request(daemon: Daemon, name: str, method: str, path: str,
                 headers: dict | None = None, body: bytes | None = None,
                 timeout: float = 60.0):
    """One request on a fresh connection: (status, headers, body), or None when it met a kill
    or restart. Every status is counted; a 5xx is recorded; a failure while the daemon stayed
    up is an unexpected error."""
    addr, gen = daemon.current()
    host, port = addr.rsplit(":", 1)
    conn = http.client.HTTPConnection(host, int(port), timeout=timeout)
    t0 = time.perf_counter()
    try:
        conn.request(method, path, body=body, headers=headers or {})
        resp = conn.getresponse()
        data = resp.read()
        status, hdrs = resp.status, {k.lower(): v for k, v in resp.getheaders()}
    except (OSError, http.client.HTTPException) as e:
        if daemon.up_and(gen):
            STATS.fail(f"{method} {path}: {type(e).__name__}: {e}")
        else:
            with STATS.lock:
                STATS.expected_conn_errors += 1
        return None
    finally:
        conn.close()
    STATS.status(name, status, f"{method} {path}", data)
    return status, hdrs, data, (time.perf_counter() - t0) * 1000.0


def get_json(daemon: Daemon, name: str, path: str):
    r = http_request(daemon, name, "GET", path)
    if r is None or r[0] != 200:
        return None
    try:
        return json.loads(r[2])
    except ValueError:
        STATS.fail(f"GET {path}: 200 but not JSON: {r[2][:200]!r}")
        return None


# --------------------------------------------------------------------------------------------
# The project.


class LevelFile:
    """A level of the generated project and what the soak has last written to it."""

    def __init__(self, project: Path, rel: str, gltf: dict, sidecar: str) -> None:
        self.rel = rel
        self.id = level_id(rel)
        self.path = project / rel
        self.sidecar = self.path.with_name(self.path.name[: -len(".gltf")] + ".kiln.toml")
        self.gltf = gltf
        self.sidecar_text = sidecar
        self.broken: str | None = None  # "gltf" or "sidecar" while a broken file is on disk
        self.revert_at = 0.0
        self.revert_atomic = True

    def gltf_bytes(self) -> bytes:
        return json.dumps(self.gltf, indent=1).encode()


def level_id(rel: str) -> str:
    out = []
    for ch in rel.encode():
        c = chr(ch)
        if c == "/":
            out.append("~")
        elif c.isascii() and (c.isalnum() or c in "._-"):
            out.append(c)
        else:
            out.append(f"!{ch:02X}")
    return "".join(out)


def write_file(path: Path, data: bytes, atomic: bool) -> None:
    if atomic:
        # An editor's save: a temp file beside it (a name the watcher ignores), then rename.
        tmp = path.with_name(path.name + ".soak.tmp")
        tmp.write_bytes(data)
        os.replace(tmp, path)
    else:
        # A plain write: truncate then write in two parts, so a reader can see it half done.
        with open(path, "wb") as f:
            half = len(data) // 2
            f.write(data[:half])
            f.flush()
            f.write(data[half:])


def sidecar_text(base: str, samples: int, seed: int) -> str:
    """The example's sidecar with its `[bake]` section replaced by `samples` and `seed`."""
    kept, skip = [], False
    for line in base.splitlines():
        if line.strip().startswith("["):
            skip = line.strip() == "[bake]"
        if not skip:
            kept.append(line)
    body = "\n".join(kept).rstrip()
    return f"{body}\n\n[bake]\nsamples = {samples}\nseed = {seed}\n"


def make_project(kiln: Path, root: Path, rng: random.Random) -> list[LevelFile]:
    project = root / "project"
    subprocess.run([str(kiln), "example", str(project)], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    gltf = json.loads((project / "cornell.gltf").read_text())
    base_sidecar = (project / "cornell.kiln.toml").read_text()
    rels = ["cornell.gltf", "halls/hall_a.gltf", "halls/deep/hall_b.gltf", "room b.gltf"]
    levels = []
    for rel in rels:
        lf = LevelFile(project, rel, json.loads(json.dumps(gltf)),
                       sidecar_text(base_sidecar, rng.randint(4, 16), rng.randint(0, 999)))
        lf.path.parent.mkdir(parents=True, exist_ok=True)
        lf.path.write_bytes(lf.gltf_bytes())
        lf.sidecar.write_text(lf.sidecar_text)
        levels.append(lf)
    return levels


def mutate_gltf(gltf: dict, rng: random.Random) -> str:
    """Changes a value the bake reads (a colour or the light's strength); never the layout."""
    mats = gltf.get("materials", [])
    light = [m for m in mats if "KHR_materials_emissive_strength" in m.get("extensions", {})]
    if light and rng.random() < 0.3:
        light[0]["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] = \
            round(rng.uniform(6.0, 18.0), 3)
        return "light strength"
    m = rng.choice([m for m in mats if m not in light] or mats)
    pbr = m.setdefault("pbrMetallicRoughness", {})
    pbr["baseColorFactor"] = [round(rng.uniform(0.05, 0.9), 3) for _ in range(3)] + [1.0]
    return f"colour of {m.get('name', '?')}"


# --------------------------------------------------------------------------------------------
# SSE clients.


class SseClient(threading.Thread):
    """Connects to /v1/events, reads and checks events for `lifetime` seconds (reconnecting
    after a restart), then disconnects."""

    def __init__(self, daemon: Daemon, lifetime: float, stop: threading.Event) -> None:
        super().__init__(daemon=True)
        self.d, self.lifetime, self.stop_flag = daemon, lifetime, stop

    def run(self) -> None:
        end = time.time() + self.lifetime
        while time.time() < end and not self.stop_flag.is_set():
            try:
                addr, gen = self.d.current()
            except Down:
                time.sleep(0.2)
                continue
            STATS.op("sse_connect")
            try:
                self.stream(addr, gen, end)
            except (OSError, ValueError) as e:
                if self.d.up_and(gen):
                    STATS.fail(f"SSE stream: {type(e).__name__}: {e}")
                else:
                    with STATS.lock:
                        STATS.expected_conn_errors += 1

    def stream(self, addr: str, gen: int, end: float) -> None:
        host, port = addr.rsplit(":", 1)
        s = socket.create_connection((host, int(port)), timeout=10)
        try:
            s.sendall(f"GET /v1/events HTTP/1.1\r\nHost: {addr}\r\n"
                      "Accept: text/event-stream\r\n\r\n".encode())
            s.settimeout(0.5)
            buf, head, chunked, text, last_id = b"", None, False, b"", None
            while time.time() < end and not self.stop_flag.is_set():
                try:
                    got = s.recv(65536)
                except socket.timeout:
                    continue
                if not got:
                    if self.d.up_and(gen) and time.time() < end - 0.5:
                        # The daemon closes streams only when it stops.
                        time.sleep(0.3)
                        if self.d.up_and(gen):
                            STATS.fail("SSE stream closed while the daemon was up")
                    return
                buf += got
                if head is None:
                    if b"\r\n\r\n" not in buf:
                        continue
                    head, buf = buf.split(b"\r\n\r\n", 1)
                    status = int(head.split(b" ", 2)[1])
                    STATS.status("sse", status, "GET /v1/events", head)
                    if status != 200:
                        return
                    chunked = b"transfer-encoding: chunked" in head.lower()
                if chunked:
                    while True:
                        if b"\r\n" not in buf:
                            break
                        size_line, rest = buf.split(b"\r\n", 1)
                        size = int(size_line.split(b";")[0], 16)
                        if len(rest) < size + 2:
                            break
                        text += rest[:size]
                        buf = rest[size + 2:]
                        if size == 0:
                            return
                else:
                    text, buf = text + buf, b""
                while b"\n\n" in text:
                    block, text = text.split(b"\n\n", 1)
                    last_id = self.event(block, last_id)
        finally:
            s.close()
            STATS.op("sse_disconnect")

    def event(self, block: bytes, last_id):
        fields: dict[str, str] = {}
        for line in block.decode("utf-8", "replace").split("\n"):
            if not line or line.startswith(":"):
                continue
            k, _, v = line.partition(":")
            fields[k] = fields.get(k, "") + v.lstrip(" ")
        if "data" not in fields:
            return last_id
        try:
            data = json.loads(fields["data"])
        except ValueError:
            STATS.sse_bad.append(f"not JSON: {fields['data'][:200]}")
            return last_id
        kind = data.get("type", "?")
        with STATS.lock:
            STATS.sse_events[kind] += 1
        if fields.get("event") != kind:
            STATS.sse_bad.append(f"event: {fields.get('event')} but type {kind}")
        if "id" in fields:
            i = int(fields["id"])
            if last_id is not None and i <= last_id:
                STATS.sse_bad.append(f"id {i} after {last_id}")
            return i
        return last_id


# --------------------------------------------------------------------------------------------
# The soak.


class Soak:
    def __init__(self, args, kiln: Path, root: Path) -> None:
        self.args = args
        self.kiln = kiln
        self.root = root
        self.rng = random.Random(args.seed)
        self.levels = make_project(kiln, root, self.rng)
        self.project = root / "project"
        self.cache = self.project / ".kiln" / "cache"
        (root / "logs").mkdir()
        self.d = Daemon(kiln, self.project, root / "logs", args.threads)
        self.manifests: dict[str, dict] = {}  # level id -> last manifest seen
        self.mlock = threading.Lock()
        self.sse_stop = threading.Event()
        self.sse: list[SseClient] = []
        self.readers_pause = threading.Event()
        self.done = threading.Event()
        self.term_temp_leftovers: list[str] = []

    # -- reads ----------------------------------------------------------------------------

    def read_op(self, rng: random.Random, name: str) -> None:
        STATS.op(name)
        d = self.d
        with self.mlock:
            known = list(self.manifests.items())
        if name == "get_levels":
            body = get_json(d, name, "/v1/levels")
            if body is not None:
                for lv in body.get("levels", []):
                    for k in ("id", "path", "status", "manifest_digest", "quality",
                              "inputs_digest"):
                        if k not in lv:
                            STATS.fail(f"/v1/levels: {lv.get('id')} has no {k}")
        elif name == "get_manifest":
            lf = rng.choice(self.levels)
            r = http_request(d, name, "GET", f"/v1/levels/{lf.id}")
            if r and r[0] == 200:
                digest = r[1].get("x-kiln-manifest-digest", "")
                if r[1].get("etag") != f'"{digest}"':
                    STATS.fail(f"manifest {lf.id}: ETag {r[1].get('etag')} vs {digest}")
                try:
                    m = json.loads(r[2])
                except ValueError:
                    STATS.fail(f"manifest {lf.id}: not JSON")
                    return
                with self.mlock:
                    self.manifests[lf.id] = m
            elif r and r[0] != 404:
                STATS.fail(f"GET /v1/levels/{lf.id}: {r[0]} {r[2][:200]!r}")
        elif name.startswith("cas_"):
            if not known:
                return
            _, m = rng.choice(known)
            layers = [l for p in m.get("lightmaps", []) for l in p.get("layers", {}).values()]
            if not layers:
                return
            layer = rng.choice(layers)
            dg, size = layer["blake3"], int(layer["bytes"])
            path = f"/v1/cas/{dg}"
            if name == "cas_full":
                r = http_request(d, name, "GET", path)
                if r and r[0] == 200 and len(r[2]) != size:
                    STATS.fail(f"{path}: {len(r[2])} bytes, manifest says {size}")
            elif name == "cas_range":
                if rng.random() < 0.3:
                    n = rng.randint(1, max(1, size))
                    rh, want = f"bytes=-{n}", (max(0, size - n), size - 1)
                else:
                    a = rng.randrange(0, max(1, size))
                    b = rng.randrange(a, size) if rng.random() < 0.7 else None
                    rh = f"bytes={a}-" + ("" if b is None else str(b))
                    want = (a, size - 1 if b is None else b)
                r = http_request(d, name, "GET", path, {"Range": rh})
                if r and r[0] == 206:
                    cr = r[1].get("content-range", "")
                    if cr != f"bytes {want[0]}-{want[1]}/{size}" or \
                            len(r[2]) != want[1] - want[0] + 1:
                        STATS.fail(f"{path} Range {rh}: {cr}, {len(r[2])} bytes")
                elif r and r[0] not in (404,):
                    STATS.fail(f"{path} Range {rh}: {r[0]}")
            elif name == "cas_inm":
                tag = f'"{dg}"' if rng.random() < 0.8 else '"0000"'
                r = http_request(d, name, "GET", path, {"If-None-Match": tag})
                want = 304 if tag != '"0000"' else 200
                if r and r[0] not in (want, 404):
                    STATS.fail(f"{path} If-None-Match {tag}: {r[0]}")
        elif name == "texel":
            if not known:
                return
            lid, m = rng.choice(known)
            pages = m.get("lightmaps", [])
            if not pages:
                return
            p = rng.choice(pages)
            x, y = rng.randrange(p["width"]), rng.randrange(p["height"])
            r = http_request(d, name, "GET",
                             f"/v1/levels/{lid}/texel?lightmap={p['id']}&x={x}&y={y}")
            if r and r[0] not in (200, 404):
                STATS.fail(f"texel {lid} {p['id']} ({x},{y}): {r[0]} {r[2][:200]!r}")
        elif name == "metrics":
            r = http_request(d, name, "GET", "/metrics")
            if r and (r[0] != 200 or b"kiln_jobs" not in r[2]):
                STATS.fail(f"/metrics: {r[0]} {r[2][:200]!r}")
        elif name == "healthz":
            r = http_request(d, name, "GET", "/healthz")
            if r and r[0] != 200:
                STATS.fail(f"/healthz: {r[0]}")
        elif name == "jobs":
            get_json(d, name, "/v1/jobs")

    READS = [("get_levels", 8), ("get_manifest", 10), ("cas_full", 5), ("cas_range", 6),
             ("cas_inm", 4), ("texel", 3), ("metrics", 3), ("healthz", 3), ("jobs", 2)]

    def reader(self, i: int) -> None:
        rng = random.Random(f"{self.args.seed}-reader-{i}")
        names, weights = zip(*self.READS)
        while not self.done.is_set():
            if self.readers_pause.is_set():
                time.sleep(0.1)
                continue
            try:
                self.read_op(rng, rng.choices(names, weights)[0])
            except Down:
                time.sleep(0.1)
            time.sleep(rng.uniform(0.02, 0.2))

    # -- the sampler -----------------------------------------------------------------------

    def sampler(self) -> None:
        while not self.done.is_set():
            t0 = time.time()
            with self.d.lock:
                life = self.d.life
            if life is not None:
                s = proc_sample(life.pid)
                if s is not None:
                    life.samples.append((t0, s[0], s[1]))
                try:
                    r = http_request(self.d, "healthz_probe", "GET", "/healthz", timeout=10)
                    if r is not None:
                        if r[0] == 200:
                            with STATS.lock:
                                STATS.healthz_ms.append(r[3])
                        else:
                            STATS.fail(f"/healthz probe: {r[0]}")
                except Down:
                    pass
            self.done.wait(max(0.0, 1.0 - (time.time() - t0)))

    # -- writes ----------------------------------------------------------------------------

    def save(self, kind: str) -> None:
        STATS.op(kind)
        candidates = [l for l in self.levels if l.broken is None]
        if not candidates:
            return
        lf = self.rng.choice(candidates)
        atomic = kind.endswith("atomic")
        if kind.startswith("save_level"):
            mutate_gltf(lf.gltf, self.rng)
            write_file(lf.path, lf.gltf_bytes(), atomic)
        else:
            base = lf.sidecar_text
            lf.sidecar_text = sidecar_text(base, self.rng.randint(4, 16), self.rng.randint(0, 999))
            write_file(lf.sidecar, lf.sidecar_text.encode(), atomic)

    def break_file(self) -> None:
        candidates = [l for l in self.levels if l.broken is None]
        if not candidates or any(l.broken for l in self.levels):
            return
        STATS.op("break_file")
        lf = self.rng.choice(candidates)
        lf.broken = self.rng.choice(["gltf", "sidecar"])
        lf.revert_at = time.time() + self.rng.uniform(0.5, 4.0)
        lf.revert_atomic = self.rng.random() < 0.5
        if lf.broken == "gltf":
            good = lf.gltf_bytes()
            write_file(lf.path, good[: len(good) // 3], self.rng.random() < 0.5)
        else:
            write_file(lf.sidecar, b"[bake\nsamples = \"many\"\n", self.rng.random() < 0.5)

    def revert(self, lf: LevelFile) -> None:
        STATS.op("revert_file")
        if lf.broken == "gltf":
            write_file(lf.path, lf.gltf_bytes(), lf.revert_atomic)
        else:
            write_file(lf.sidecar, lf.sidecar_text.encode(), lf.revert_atomic)
        lf.broken = None

    def revert_due(self, force: bool = False) -> None:
        for lf in self.levels:
            if lf.broken and (force or time.time() >= lf.revert_at):
                self.revert(lf)

    def forced_bake(self) -> None:
        STATS.op("forced_bake")
        lf = self.rng.choice(self.levels)
        body = b"{}" if self.rng.random() < 0.8 else b'{"force": true}'
        r = http_request(self.d, "forced_bake", "POST", f"/v1/levels/{lf.id}/bake",
                         {"Content-Type": "application/json"}, body)
        if r and r[0] not in (202, 404, 409):
            STATS.fail(f"POST /v1/levels/{lf.id}/bake: {r[0]} {r[2][:200]!r}")

    def open_sse(self) -> None:
        self.sse = [c for c in self.sse if c.is_alive()]
        if len(self.sse) >= 4:
            return
        STATS.op("sse_client")
        c = SseClient(self.d, self.rng.uniform(2.0, 40.0), self.sse_stop)
        c.start()
        self.sse.append(c)

    # -- settling --------------------------------------------------------------------------

    def wait_ready(self, timeout: float, stable: float = 3.0) -> tuple[bool, str]:
        """Waits until every level is `ready` at final quality with a manifest and no job is
        queued or running, the same levels and digests for `stable` seconds (a restarted
        daemon serves its last published manifests at once, before its rescan has looked at
        the files)."""
        want = {lf.id for lf in self.levels}
        end, last = time.time() + timeout, "no answer"
        since, seen = None, None
        while time.time() < end:
            body = get_json(self.d, "settle_levels", "/v1/levels")
            jobs = get_json(self.d, "settle_jobs", "/v1/jobs")
            if body is not None and jobs is not None:
                got = {lv["id"]: lv for lv in body["levels"]}
                bad = [f"{i}: {got[i]['status']}/{got[i]['quality']}" if i in got else
                       f"{i}: absent" for i in sorted(want)
                       if i not in got or got[i]["status"] != "ready"
                       or got[i]["quality"] != "final" or not got[i]["manifest_digest"]]
                busy = [j["key"][:12] for j in jobs["jobs"] if j["state"] in ("queued", "running")]
                snapshot = sorted((i, lv["manifest_digest"], lv["inputs_digest"])
                                  for i, lv in got.items())
                if not bad and not busy:
                    if snapshot != seen:
                        since, seen = time.time(), snapshot
                    elif time.time() - since >= stable:
                        return True, ""
                else:
                    since, seen = None, None
                    last = ", ".join(bad + [f"{len(busy)} jobs busy"] * bool(busy))
            time.sleep(0.5)
        return False, last

    def settle_fds(self, life: Life, which: str) -> None:
        """The fd count of a settled daemon: files reverted, SSE clients and readers stopped,
        every level ready, then the lowest of three samples."""
        self.revert_due(force=True)
        self.readers_pause.set()
        self.sse_stop.set()
        for c in self.sse:
            c.join(5)
        self.sse = []
        ok, why = self.wait_ready(240)
        if not ok:
            STATS.fail(f"life {life.number}: levels did not settle ({why})")
        time.sleep(2.0)
        fds = []
        for _ in range(3):
            s = proc_sample(life.pid)
            if s:
                fds.append(s[1])
            time.sleep(0.3)
        life.settled_fds[which] = min(fds) if fds else -1
        log(f"life {life.number}: settled ({which}), {life.settled_fds[which]} fds")
        self.sse_stop.clear()
        self.readers_pause.clear()

    # -- the schedule of kills -------------------------------------------------------------

    def schedule(self, total: float) -> list[tuple[float, str]]:
        """Kill and term times: a long quiet window (40% of the run) for the fd comparison,
        the rest spread at random at least 8 s apart."""
        rng = self.rng
        window = 0.4 * total
        w0 = rng.uniform(0.1 * total, 0.5 * total)
        w1 = w0 + window
        events = [(w0, "long_begin"), (w1, "long_end")]
        kills = max(3, round(total / 40))
        terms = max(2, round(total / 100))
        kinds = ["kill"] * (kills - 1) + ["term"] * (terms - 1)
        rng.shuffle(kinds)
        for kind in kinds:
            for _ in range(200):
                t = rng.uniform(5.0, total - 5.0)
                if w0 - 8 < t < w1 + 8:
                    continue
                if all(abs(t - u) >= 8 for u, _ in events):
                    events.append((t, kind))
                    break
        return sorted(events)

    # -- the run ---------------------------------------------------------------------------

    def run(self) -> dict:
        args = self.args
        total = float(args.seconds)
        events = self.schedule(total)
        log(f"schedule: {', '.join(f'{k}@{t:.0f}s' for t, k in events)}")
        self.d.start()
        threads = [threading.Thread(target=self.sampler, daemon=True)]
        threads += [threading.Thread(target=self.reader, args=(i,), daemon=True)
                    for i in range(args.readers)]
        for t in threads:
            t.start()
        ops = [("save_level_atomic", 1.2), ("save_level_plain", 0.8),
               ("save_sidecar_atomic", 0.8), ("save_sidecar_plain", 0.6),
               ("break_file", 0.3), ("forced_bake", 1.0), ("sse_client", 1.0), ("read", 20)]
        names, weights = zip(*ops)
        t_start = time.time()
        long_life: Life | None = None
        while True:
            now = time.time() - t_start
            if now >= total:
                break
            if events and now >= events[0][0]:
                _, kind = events.pop(0)
                life = self.d.life
                if kind == "long_end":
                    self.settle_fds(life, "end")
                    kind = "kill"
                if kind == "kill" and self.rng.random() < 0.5:
                    # A kill in the middle of a bake.
                    self.save(self.rng.choice(["save_level_atomic", "save_sidecar_atomic"]))
                    time.sleep(self.rng.uniform(0.3, 2.0))
                stopped = self.d.stop("term" if kind in ("term", "long_begin") else "kill")
                if stopped.how == "term":
                    self.check_temps(stopped, strict=False)
                new = self.d.start()
                if kind == "long_begin":
                    long_life = new
                    self.settle_fds(new, "start")
                continue
            self.revert_due()
            op = self.rng.choices(names, weights)[0]
            try:
                if op == "read":
                    names_r, weights_r = zip(*self.READS)
                    self.read_op(self.rng, self.rng.choices(names_r, weights_r)[0])
                elif op.startswith("save"):
                    self.save(op)
                elif op == "break_file":
                    self.break_file()
                elif op == "forced_bake":
                    self.forced_bake()
                elif op == "sse_client":
                    self.open_sse()
            except Down:
                pass
            time.sleep(self.rng.uniform(0.05, 0.25))
        soak_s = time.time() - t_start
        log("mix over; final shutdown, restart and settle")
        return self.finish(soak_s, long_life)

    def check_temps(self, life: Life, strict: bool) -> list[str]:
        """Temp files in the cache and the pointer folder written during `life`."""
        found = []
        for base in (self.cache, self.project / ".kiln" / "levels"):
            for p in base.rglob("*"):
                if not p.is_file():
                    continue
                in_tmp = p.parent == self.cache / "tmp"
                if in_tmp or p.name.startswith(".tmp") or p.name.endswith(".tmp"):
                    try:
                        mtime = p.stat().st_mtime
                    except OSError:
                        continue
                    if mtime >= life.spawned:
                        found.append(f"{p.relative_to(self.project)} ({p.stat().st_size} "
                                     f"bytes, written {mtime - life.spawned:.2f} s into the "
                                     f"life, {life.ended - mtime:.2f} s before it exited)")
        if found and not strict:
            self.term_temp_leftovers += [f"life {life.number}: {f}" for f in found]
        return found

    def finish(self, soak_s: float, long_life: Life | None) -> dict:
        self.revert_due(force=True)
        self.readers_pause.set()
        self.sse_stop.set()
        for c in self.sse:
            c.join(5)
        last = self.d.stop("term")
        self.check_temps(last, strict=False)
        final = self.d.start()
        ok, why = self.wait_ready(300)
        checks: list[tuple[str, bool, str]] = []
        checks.append(("every level ready (final) after restart", ok, why or "all ready"))
        hashes = self.verify_artifacts()
        time.sleep(2.0)
        self.done.set()
        stopped = self.d.stop("term")
        leftovers = self.check_temps(stopped, strict=True)
        all_temps = sorted(str(p.relative_to(self.project))
                           for p in (self.cache / "tmp").glob("*") if p.is_file())
        # kiln cache verify, with the daemon stopped.
        v = subprocess.run([str(self.kiln), "cache", "verify", "--project", str(self.project)],
                           capture_output=True, text=True)
        try:
            report = json.loads(v.stdout)
        except ValueError:
            report = {}
        verify_ok = v.returncode == 0 and report.get("clean") is True
        verify_text = (f"exit {v.returncode}, clean {report.get('clean')}, "
                       f"{report.get('blobs_checked')} blobs, "
                       f"{report.get('actions_checked')} actions")
        checks.append(("kiln cache verify clean", verify_ok, verify_text))
        same = self.compare_with_cli(hashes[2])
        checks.append(("published final = a fresh `kiln bake --preset final` of the files",
                       same[0], same[1]))
        checks.append(("published manifests and layers hash true (BLAKE3)", hashes[0], hashes[1]))
        checks.append(("no HTTP 5xx", not STATS.server_errors,
                       f"{len(STATS.server_errors)} 5xx"))
        checks.append(("no request failed while the daemon was up", not STATS.unexpected,
                       f"{len(STATS.unexpected)} unexpected failures"))
        checks.append(("SSE streams well formed", not STATS.sse_bad,
                       f"{len(STATS.sse_bad)} bad events"))
        lives = self.d.lives
        max_rss = max((s[1] for l in lives for s in l.samples), default=0)
        limit_kib = self.args.rss_limit_mib * 1024
        checks.append((f"RSS under {self.args.rss_limit_mib} MiB", 0 < max_rss < limit_kib,
                       f"max {max_rss / 1024:.1f} MiB"))
        if long_life is not None and {"start", "end"} <= long_life.settled_fds.keys():
            a, b = long_life.settled_fds["start"], long_life.settled_fds["end"]
            fd_ok = b - a <= self.args.fd_slack
            fd_text = (f"life {long_life.number} ({long_life.uptime:.0f} s): settled {a} at "
                       f"start, {b} at end (slack {self.args.fd_slack})")
        else:
            fd_ok, fd_text, a, b = False, "no long life measured", -1, -1
        checks.append(("fd count does not grow with uptime", fd_ok, fd_text))
        checks.append(("no temp files after the final clean shutdown", not leftovers,
                       f"{len(leftovers)} from the last life; {len(all_temps)} in tmp/ in "
                       f"all (left by SIGKILLed lives or SIGTERMs mid-bake)"))
        terms = [l for l in lives if l.how == "term"]
        slow = [l for l in terms if l.exit_code != 0 or l.shutdown_s > self.args.term_limit_s]
        checks.append((f"every SIGTERM exits 0 within {self.args.term_limit_s} s", not slow,
                       f"{len(terms)} SIGTERMs, slowest "
                       f"{max((l.shutdown_s for l in terms), default=0):.2f} s" +
                       "".join(f"; life {l.number}: exit {l.exit_code} in "
                               f"{l.shutdown_s:.2f} s" for l in slow)))
        panics = [p.name for p in sorted((self.root / "logs").glob("*.log"))
                  if "panicked" in p.read_text(errors="replace")]
        checks.append(("no panic in any daemon log", not panics, ", ".join(panics) or "none"))
        hz = sorted(STATS.healthz_ms)
        checks.append((f"/healthz p99 under {self.args.healthz_p99_ms:g} ms",
                       bool(hz) and pct(hz, 0.99) < self.args.healthz_p99_ms,
                       f"p99 {pct(hz, 0.99):.1f} ms over {len(hz)} probes"))
        return {
            "checks": checks, "soak_s": soak_s, "lives": lives, "max_rss_kib": max_rss,
            "fd": (a, b), "healthz": hz, "verify": verify_text, "hash": hashes[1],
            "all_temps": all_temps, "leftovers": leftovers, "final_life": final,
            "term_leftovers": self.term_temp_leftovers,
        }

    def compare_with_cli(self, published: dict[str, dict]) -> tuple[bool, str]:
        """Bakes every level's files as they are on disk with the CLI (same cache, so mostly
        hits) and compares the layer digests with what the daemon published: the published
        manifests are those of the files' final contents, not of an earlier save."""
        problems, reused = [], 0
        for rel in sorted(lf.rel for lf in self.levels):
            out_dir = self.root / "cli" / level_id(rel)
            r = subprocess.run([str(self.kiln), "bake", str(self.project / rel), "-o",
                                str(out_dir), "--preset", "final", "--cache", str(self.cache),
                                "--threads", str(self.args.threads), "--json"],
                               capture_output=True, text=True)
            if r.returncode != 0:
                problems.append(f"{rel}: kiln bake exit {r.returncode}: {r.stderr[-200:]}")
                continue
            m = json.loads(r.stdout)
            mine = {(p["id"], n): l["blake3"] for p in m["lightmaps"]
                    for n, l in p["layers"].items()}
            reused += all(p.get("stats", {}).get("bake_reused") for p in m["lightmaps"])
            if rel not in published:
                problems.append(f"{rel}: nothing published")
            elif mine != published[rel]:
                diff = sorted(f"{p}/{n}" for (p, n) in set(mine) | set(published[rel])
                              if mine.get((p, n)) != published[rel].get((p, n)))
                problems.append(f"{rel}: layers differ: {', '.join(diff[:6])}")
        n = len(self.levels)
        text = f"{n - len(problems)} of {n} levels identical ({reused} bakes were cache hits)"
        return not problems, text + "".join("; " + p for p in problems)

    def verify_artifacts(self) -> tuple[bool, str, dict]:
        """Fetches every published manifest and its layers into a folder and hashes them."""
        blobs = self.root / "blobs"
        blobs.mkdir(exist_ok=True)
        want: dict[str, int | None] = {}
        layers_of: dict[str, dict] = {}  # level path -> {(page, layer): digest}
        problems = []
        body = get_json(self.d, "final_levels", "/v1/levels")
        for lv in (body or {}).get("levels", []):
            r = http_request(self.d, "final_manifest", "GET", f"/v1/levels/{lv['id']}")
            if r is None or r[0] != 200:
                problems.append(f"{lv['id']}: manifest {r and r[0]}")
                continue
            mdg = r[1].get("x-kiln-manifest-digest")
            if mdg != lv["manifest_digest"]:
                problems.append(f"{lv['id']}: served {mdg}, listed {lv['manifest_digest']}")
            want[mdg] = None
            m = json.loads(r[2])
            layers_of[lv["path"]] = {(p["id"], n): l["blake3"] for p in m["lightmaps"]
                                     for n, l in p["layers"].items()}
            for page in m["lightmaps"]:
                for layer in page["layers"].values():
                    want[layer["blake3"]] = int(layer["bytes"])
        for dg, size in want.items():
            r = http_request(self.d, "final_cas", "GET", f"/v1/cas/{dg}")
            if r is None or r[0] != 200:
                problems.append(f"{dg}: {r and r[0]}")
                continue
            if size is not None and len(r[2]) != size:
                problems.append(f"{dg}: {len(r[2])} bytes, manifest says {size}")
            (blobs / dg).write_bytes(r[2])
        py = self.root / "venv" / "bin" / "python"
        if not py.exists():
            ok = not problems
            return ok, (f"{len(want)} blobs fetched; blake3 package unavailable (pip failed): "
                        f"checked by kiln cache verify only" + "".join("; " + p for p in problems),
                        layers_of)
        code = ("import blake3, os, sys\n"
                "d = sys.argv[1]\n"
                "for n in sorted(os.listdir(d)):\n"
                "    h = blake3.blake3(open(os.path.join(d, n), 'rb').read()).hexdigest()\n"
                "    print(n, h)\n")
        out = subprocess.run([str(py), "-c", code, str(blobs)], capture_output=True, text=True)
        checked = 0
        for line in out.stdout.splitlines():
            name, h = line.split()
            checked += 1
            if name != h:
                problems.append(f"{name} hashes to {h}")
        if out.returncode != 0:
            problems.append(f"hashing failed: {out.stderr[-300:]}")
        n_manifests = sum(1 for v in want.values() if v is None)
        text = (f"{checked} blobs ({n_manifests} manifests, {checked - n_manifests} layers) "
                f"hashed with blake3 {self.blake3_version}")
        return (not problems and checked == len(want),
                text + "".join("; " + p for p in problems), layers_of)


# --------------------------------------------------------------------------------------------


def make_venv(root: Path) -> str | None:
    venv = root / "venv"
    try:
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True,
                       capture_output=True, timeout=120)
        subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", "blake3"], check=True,
                       capture_output=True, timeout=300)
        out = subprocess.run([str(venv / "bin" / "python"), "-c",
                              "import blake3; print(blake3.__version__)"],
                             check=True, capture_output=True, text=True)
        return out.stdout.strip()
    except (subprocess.SubprocessError, OSError) as e:
        log(f"pip install blake3 failed ({e}); hashes will be checked by kiln cache verify only")
        shutil.rmtree(venv, ignore_errors=True)
        return None


def pct(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def write_results(path: Path, args, res: dict, command: str) -> None:
    lives = res["lives"]
    hz = res["healthz"]
    ops = STATS.ops
    statuses = STATS.statuses
    rows = [
        ("command", f"`{command}`"),
        ("seed", str(args.seed)),
        ("run time", f"{res['soak_s']:.0f} s of mix, {res['total_s']:.0f} s in all "
                     "(with the final restart, settle and checks)"),
        ("machine", f"{os.cpu_count()} cores, `kiln serve --threads {args.threads}`, "
                    f"{args.readers} reader threads besides the main loop"),
        ("daemon lives", f"{len(lives)} (SIGKILL {ops['daemon_kill']}, SIGTERM "
                         f"{ops['daemon_term']}); longest {max(l.uptime for l in lives):.0f} s"),
        ("saves", f"level atomic {ops['save_level_atomic']}, level plain "
                  f"{ops['save_level_plain']}, sidecar atomic {ops['save_sidecar_atomic']}, "
                  f"sidecar plain {ops['save_sidecar_plain']}"),
        ("broken files then reverts", f"{ops['break_file']} / {ops['revert_file']}"),
        ("forced bakes", f"{ops['forced_bake']} ("
                         + ", ".join(f"{k.split()[1]}: {v}" for k, v in sorted(statuses.items())
                                     if k.startswith("forced_bake ")) + ")"),
        ("reads", ", ".join(f"{n} {ops[n]}" for n, _ in Soak.READS)),
        ("read statuses", ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())
                                    if not k.startswith(("forced_bake", "settle", "final")))),
        ("SSE", f"{ops['sse_client']} clients, {ops['sse_connect']} connections, "
                f"{sum(STATS.sse_events.values())} events ("
                + ", ".join(f"{k} {v}" for k, v in sorted(STATS.sse_events.items())) + ")"),
        ("requests that met a kill or restart", str(STATS.expected_conn_errors)),
        ("HTTP 5xx", str(len(STATS.server_errors))),
        ("unexpected failures", str(len(STATS.unexpected))),
        ("max RSS", f"{res['max_rss_kib'] / 1024:.1f} MiB (bound {args.rss_limit_mib} MiB)"),
        ("fd, settled, longest life", f"{res['fd'][0]} at start, {res['fd'][1]} at end"),
        ("fd at end of each life", ", ".join(f"{l.samples[-1][2]}" if l.samples else "-"
                                             for l in lives)),
        ("/healthz latency", f"p50 {pct(hz, 0.5):.1f} ms, p99 {pct(hz, 0.99):.1f} ms, "
                             f"max {max(hz, default=float('nan')):.1f} ms ({len(hz)} probes)"),
        ("SIGTERM to exit", ", ".join(f"{l.shutdown_s:.2f} s" for l in lives if l.how == "term")),
        ("kiln cache verify", res["verify"]),
        ("artifact hashes", res["hash"]),
        ("temp files in cache/tmp at the end", f"{len(res['all_temps'])} (from the last, clean "
                                               f"life: {len(res['leftovers'])})"),
    ]
    failed = [c for c in res["checks"] if not c[1]]
    lines = [
        "# Soak test results (issue 17, item 7)",
        "",
        "Generated by `scripts/soak/run.py` (see its docstring for what it does and checks).",
        "",
        "| | |",
        "|---|---|",
        *(f"| {k} | {v.replace('|', '/')} |" for k, v in rows),
        "",
        "## Checks",
        "",
        "| check | result | detail |",
        "|---|---|---|",
        *(f"| {n} | {'pass' if ok else '**FAIL**'} | {d.replace('|', '/')} |"
          for n, ok, d in res["checks"]),
        "",
        f"**{'PASS' if not failed else 'FAIL'}**: {len(res['checks']) - len(failed)} of "
        f"{len(res['checks'])} checks passed.",
        "",
    ]
    lines += ["## Daemon lives", "",
              "| life | ended by | uptime | max RSS | fds first / max / last sample | settled fds |",
              "|---|---|---|---|---|---|"]
    for l in lives:
        fds = [x[2] for x in l.samples]
        lines.append(
            f"| {l.number} | {l.how or '-'} (exit {l.exit_code}, {l.shutdown_s or 0:.2f} s) | "
            f"{l.uptime:.0f} s | {max((x[1] for x in l.samples), default=0) / 1024:.0f} MiB | "
            + (f"{fds[0]} / {max(fds)} / {fds[-1]}" if fds else "-") + " | "
            + (", ".join(f"{k} {v}" for k, v in l.settled_fds.items()) or "-") + " |")
    lines.append("")
    if res["term_leftovers"]:
        lines += ["Temp files found after a SIGTERM during the mix (a bake abandoned at the 2 s "
                  "shutdown bound):", ""] + [f"- `{t}`" for t in res["term_leftovers"][:20]] + [""]
    if STATS.server_errors or STATS.unexpected or STATS.sse_bad:
        lines += ["## Failures", ""]
        lines += [f"- 5xx: `{e}`" for e in STATS.server_errors[:20]]
        lines += [f"- unexpected: `{e}`" for e in STATS.unexpected[:20]]
        lines += [f"- SSE: `{e}`" for e in STATS.sse_bad[:20]]
        lines.append("")
    if STATS.notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in STATS.notes[:20]] + [""]
    path.write_text("\n".join(lines))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=300, help="length of the mix (300)")
    ap.add_argument("--seed", type=int, default=None, help="random seed (default: from time)")
    ap.add_argument("--kiln", type=Path, help="the kiln binary (default: cargo build --release)")
    ap.add_argument("--threads", type=int, default=2, help="kiln serve --threads (2)")
    ap.add_argument("--readers", type=int, default=2, help="reader threads besides the main")
    ap.add_argument("--rss-limit-mib", type=int, default=1024, help="RSS bound (1024 MiB)")
    ap.add_argument("--fd-slack", type=int, default=4, help="fd growth allowed (4)")
    ap.add_argument("--term-limit-s", type=float, default=3.0,
                    help="SIGTERM to exit bound (3 s: the daemon's 2 s plus slack)")
    ap.add_argument("--healthz-p99-ms", type=float, default=1000,
                    help="bound on the p99 of the once-a-second /healthz probe (1000 ms)")
    ap.add_argument("--results", type=Path, default=REPO / "scripts" / "soak" / "RESULTS.md")
    ap.add_argument("--keep", action="store_true", help="keep the temp folder")
    args = ap.parse_args()
    if args.seed is None:
        args.seed = int(time.time()) % 100000
    command = f"scripts/soak/run.py --seconds {args.seconds:g} --seed {args.seed}"
    t0 = time.time()
    if args.kiln is None:
        log("cargo build --release -p kiln")
        subprocess.run(["cargo", "build", "--release", "-p", "kiln"], cwd=REPO, check=True)
        target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
        args.kiln = target / "release" / "kiln"
    kiln = args.kiln.resolve()
    root = Path(tempfile.mkdtemp(prefix="kiln-soak-"))
    log(f"seed {args.seed}, temp folder {root}")
    version = make_venv(root)
    soak = Soak(args, kiln, root)
    soak.blake3_version = version
    t_mix = time.time()
    try:
        res = soak.run()
    finally:
        soak.done.set()
        with soak.d.lock:
            proc = soak.d.proc
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
    res["total_s"] = time.time() - t_mix
    write_results(args.results, args, res, command)
    failed = [c for c in res["checks"] if not c[1]]
    for name, ok, detail in res["checks"]:
        log(f"{'pass' if ok else 'FAIL'}: {name}: {detail}")
    log(f"results in {args.results} ({time.time() - t0:.0f} s in all)")
    if failed or args.keep:
        log(f"temp folder kept: {root}")
    else:
        shutil.rmtree(root, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
