"""The dashboard in a real browser (issue 18).

Starts `kiln serve` on the bundled example (`kiln example DIR`) on a free loopback port with a
token, opens `GET /` in Debian's headless chromium through Playwright, and checks, in order:

1. the page loads without a script error or a Content-Security-Policy violation, and `/` carries
   the strict CSP header;
2. the level shows as ready at final quality;
3. the viewer's canvas holds the page's pixels: canvas pixels at texel centres equal the EXR
   layer (fetched from /v1/cas and decoded by OpenEXR, not by the daemon) after the viewer's tone
   map (services/daemon/dashboard/tonemap.js, mirrored in `tone_map` below);
4. a click on a texel shows what GET /v1/levels/{id}/texel answers;
5. the overlays for seam texels and BC6H error draw, screenshots at two window sizes;
6. a save of the sidecar shows the rebake live (new manifest, new pixels, same document); the
   save also stitches the box's hard edges (`[stitch] normal_angle_degrees = 100`), so the
   rebake has seams, and the seam error overlays draw each stage's `seam_error` channel (canvas
   pixels at seam texels equal the EXR channel after the same log heat ramp), lower after
   stitching than before;
7. the rebake button asks for the token: a wrong one is refused, the right one schedules;
8. every request the page made is a route documented in proto/openapi.yaml.

Prints timings (page load, pixel route size and time) and writes them with the screenshots to
--out. Ends with the plain line `N passed, M failed`; exit status 1 on any failure.
"""

import argparse
import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import OpenEXR
from playwright.sync_api import sync_playwright

LEVEL = "cornell.gltf"
BAKE_TIMEOUT_S = 600


# ---- the viewer's colour pipeline (tonemap.js), in numpy ------------------------------------


def to_half(a):
    """What GET /v1/pixels does to an EXR sample: round to the nearest binary16."""
    return np.asarray(a, dtype=np.float32).astype(np.float16).astype(np.float64)


def tone_map(v, op="aces", exposure=0.0):
    """tonemap.js `toneMapper(op, exposure)` applied to half-rounded values: 8-bit codes."""
    v = np.where(np.isfinite(v) & (v > 0), v, 0.0) * (2.0**exposure)
    if op == "aces":
        t = (v * (2.51 * v + 0.03)) / (v * (2.43 * v + 0.59) + 0.14)
    elif op == "reinhard":
        t = v / (1 + v)
    else:
        t = v
    s = np.where(t <= 0.0031308, 12.92 * t, 1.055 * np.power(np.maximum(t, 0), 1 / 2.4) - 0.055)
    s = np.clip(s, 0, 1)
    return np.floor(255 * s + 0.5).astype(np.int64)


RAMP = np.array([[13, 8, 135], [126, 3, 168], [204, 71, 120], [248, 149, 64], [240, 249, 33]], dtype=np.float64)
SEAM_RAMP = (1e-3, 1.0)


def seam_heat(v):
    """tonemap.js `heat(seamHeat(v))` for seam errors v > 0: 8-bit RGB codes."""
    lo, hi = SEAM_RAMP
    t = np.clip(np.log10(v / lo) / np.log10(hi / lo), 0, 1)
    x = t * (len(RAMP) - 1)
    i = np.minimum(len(RAMP) - 2, np.floor(x)).astype(np.int64)
    f = (x - i)[:, None]
    return np.floor(RAMP[i] + (RAMP[i + 1] - RAMP[i]) * f + 0.5).astype(np.int64)


# ---- helpers --------------------------------------------------------------------------------


class Checks:
    def __init__(self):
        self.passed = 0
        self.failed = []

    def check(self, name, ok, detail=""):
        if ok:
            self.passed += 1
            print(f"ok   {name}" + (f" ({detail})" if detail else ""), flush=True)
        else:
            self.failed.append(name)
            print(f"FAIL {name}: {detail}", flush=True)
        return ok


def http(base, path, data=None, headers=None, method=None):
    req = urllib.request.Request(base + path, data=data, headers=headers or {}, method=method)
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, {k.lower(): v for k, v in r.headers.items()}, r.read()
    except urllib.error.HTTPError as e:
        return e.code, {k.lower(): v for k, v in e.headers.items()}, e.read()


def get_json(base, path):
    status, _, body = http(base, path)
    if status != 200:
        raise RuntimeError(f"GET {path}: {status} {body[:200]!r}")
    return json.loads(body)


def read_exr(data):
    """Channel name -> float32 array (H, W), decoded by OpenEXR from the layer's bytes."""
    with tempfile.NamedTemporaryFile(suffix=".exr") as f:
        f.write(data)
        f.flush()
        with OpenEXR.File(f.name, separate_channels=True) as exr:
            return {n: np.array(c.pixels, dtype=np.float32) for n, c in exr.channels().items()}


def documented_routes(openapi):
    """The path templates of proto/openapi.yaml as regular expressions."""
    text = Path(openapi).read_text()
    paths = text[text.index("\npaths:\n") :]
    out = []
    for line in paths.splitlines():
        m = re.match(r"^  (/[^\s:]*):\s*$", line)
        if m:
            template = m.group(1)
            rx = "^" + re.sub(r"\\\{[^}]+\\\}", "[^/]+", re.escape(template)) + "$"
            out.append((template, re.compile(rx)))
    return out


class Daemon:
    """`kiln serve` on a free port, its output kept, stopped by SIGTERM (then SIGKILL)."""

    def __init__(self, kiln, project, token_file):
        self.proc = subprocess.Popen(
            [kiln, "serve", str(project), "--addr", "127.0.0.1:0", "--token-file", str(token_file)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self.lines = []
        self.addr = None
        ready = threading.Event()

        def pump():
            for line in self.proc.stdout:
                self.lines.append(line.rstrip())
                m = re.match(r"listening on (\S+)", line)
                if m and not self.addr:
                    self.addr = m.group(1)
                    ready.set()
            ready.set()

        threading.Thread(target=pump, daemon=True).start()
        ready.wait(60)
        if not self.addr:
            self.stop()
            raise RuntimeError("kiln serve did not start:\n" + "\n".join(self.lines[-30:]))
        self.base = f"http://{self.addr}"

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)


def wait_for(what, fn, timeout):
    start = time.monotonic()
    while True:
        value = fn()
        if value:
            return value
        if time.monotonic() - start > timeout:
            raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.25)


# ---- the page -------------------------------------------------------------------------------

READ_TEXELS = """([texels]) => {
  const c = document.querySelector('canvas.view');
  const v = JSON.parse(c.dataset.view);
  const ctx = c.getContext('2d');
  return texels.map(([x, y]) => {
    const px = Math.floor((v.ox + (x + 0.5) * v.scale) * v.dpr);
    const py = Math.floor((v.oy + (y + 0.5) * v.scale) * v.dpr);
    const d = ctx.getImageData(px, py, 1, 1).data;
    return [d[0], d[1], d[2]];
  });
}"""


def texel_point(page, x, y):
    """Page (CSS pixel) coordinates of texel (x, y)'s centre in the viewer."""
    v = json.loads(page.get_attribute("canvas.view", "data-view"))
    box = page.locator("canvas.view").bounding_box()
    return box["x"] + v["ox"] + (x + 0.5) * v["scale"], box["y"] + v["oy"] + (y + 0.5) * v["scale"]


def wait_rendered(page, digest, layer):
    page.wait_for_function(
        """([d, l]) => { const r = document.querySelector('#viewer').dataset.rendered || '';
             return r.startsWith(d + ':') && r.split(':')[2] === l; }""",
        arg=[digest, layer],
        timeout=60_000,
    )


def compare_canvas(checks, page, base, manifest, digest, label):
    """Canvas pixels at sampled covered texels against the EXR irradiance layer, tone-mapped."""
    entry = manifest["lightmaps"][0]
    layers = entry["layers"]
    page.select_option("#page-select", "0")
    page.select_option("#layer-select", "irradiance")
    page.select_option("#tonemap", "aces")
    wait_rendered(page, digest, "irradiance")
    exr = read_exr(http(base, f"/v1/cas/{layers['irradiance']['blake3']}")[2])
    cov = read_exr(http(base, f"/v1/cas/{layers['coverage']['blake3']}")[2])["Y"]
    h, w = cov.shape
    ys, xs = np.nonzero(cov > 0.5)
    rng = np.random.default_rng(18)
    pick = rng.choice(len(xs), size=min(400, len(xs)), replace=False)
    texels = [[int(xs[i]), int(ys[i])] for i in pick]
    got = np.array(page.evaluate(READ_TEXELS, [texels]), dtype=np.int64)
    want = np.stack(
        [tone_map(to_half(exr[c][[t[1] for t in texels], [t[0] for t in texels]])) for c in "RGB"],
        axis=1,
    )
    diff = np.abs(got - want)
    exact = float(np.mean(np.all(diff == 0, axis=1)))
    checks.check(
        f"{label}: canvas pixels are the EXR layer after the same tone map",
        diff.max() <= 1 and exact >= 0.99 and want.max() > 40,
        f"{len(texels)} texels of {w}x{h}, {exact:.1%} exact, max diff {int(diff.max())}, "
        f"mean code {want.mean():.1f}",
    )
    return got


def seam_error_overlays(checks, page, base, manifest, digest, out):
    """Each stage's seam error overlay against the `seam_error` layer's channel (step 6)."""
    entry = manifest["lightmaps"][0]
    layers = entry["layers"]
    if not checks.check("the rebake with seams publishes the seam_error layer", "seam_error" in layers, sorted(layers)):
        return
    errors = read_exr(http(base, f"/v1/cas/{layers['seam_error']['blake3']}")[2])
    page.select_option("#layer-select", "ambient")
    wait_rendered(page, digest, "ambient")
    # The selected texel's outline is drawn over the overlay: leave its neighbourhood out.
    sel = (page.get_attribute("#texel", "data-texel") or "::").split(":")
    sx, sy = (int(sel[1]), int(sel[2])) if sel[1] else (-99, -99)
    rms = {}
    for stage in ["projected", "stitched", "compressed", "restitched"]:
        channel = errors.get(f"ambient.{stage}")
        if channel is None:
            checks.check(f"the seam_error layer has ambient.{stage}", False, sorted(errors))
            continue
        v = to_half(channel)
        ys, xs = np.nonzero(v > 0)
        far = (np.abs(xs - sx) > 4) | (np.abs(ys - sy) > 4)
        ys, xs = ys[far], xs[far]
        page.check(f'input[data-overlay="seam_error_{stage}"]')
        page.wait_for_function(
            "s => [...document.querySelectorAll('#legend > div')].some(d => d.textContent.includes(s))",
            arg="(ambient): RMS",
            timeout=30_000,
        )
        legend = page.text_content("#legend") or ""
        if stage in ("projected", "stitched"):
            page.screenshot(path=str(out / f"dashboard-seam-error-{stage}-1440x900.png"))
        rng = np.random.default_rng(6)
        pick = rng.choice(len(xs), size=min(300, len(xs)), replace=False)
        texels = [[int(xs[i]), int(ys[i])] for i in pick]
        got = np.array(page.evaluate(READ_TEXELS, [texels]), dtype=np.int64)
        want = seam_heat(v[[t[1] for t in texels], [t[0] for t in texels]])
        diff = np.abs(got - want)
        m = re.search(r"RMS ([0-9.e+-]+), max ([0-9.e+-]+) over (\d+) seam texels", legend)
        nz = v[v > 0]
        rms[stage] = float(np.sqrt(np.mean(nz**2)))
        checks.check(
            f"the seam error overlay ({stage}) draws the seam_error layer's ambient.{stage}",
            len(texels) > 20
            and diff.max() <= 1
            and m is not None
            and int(m.group(3)) == nz.size
            and abs(float(m.group(1)) - rms[stage]) <= 0.01 * rms[stage],
            f"{len(texels)} of {nz.size} seam texels, max diff {int(diff.max()) if texels else None}, {legend!r}",
        )
        page.uncheck(f'input[data-overlay="seam_error_{stage}"]')
    checks.check(
        "the seam error overlays show stitching closing the seams",
        rms.get("stitched", 1) < 0.1 * rms.get("projected", 0),
        ", ".join(f"{k} RMS {v:.3e}" for k, v in rms.items()),
    )
    # A click on a covered seam texel: the panel lists its seam error at every stage.
    cov = read_exr(http(base, f"/v1/cas/{layers['coverage']['blake3']}")[2])["Y"]
    v = errors["ambient.stitched"]
    ys, xs = np.nonzero((v > 0) & (cov > 0.5))
    tx, ty = int(xs[len(xs) // 2]), int(ys[len(ys) // 2])
    page.mouse.click(*texel_point(page, tx, ty))
    page.wait_for_selector(f'#texel[data-state="ready"][data-texel="{entry["id"]}:{tx}:{ty}"]', timeout=30_000)
    answer = get_json(base, f"/v1/levels/{LEVEL}/texel?lightmap={entry['id']}&x={tx}&y={ty}")
    text = page.text_content('#texel .texel-seam-error[data-layer="ambient"]') or ""
    shown = dict(re.findall(r"(projected|stitched|compressed|restitched) ([0-9.e+-]+)", text))
    want = (answer.get("seam") or {}).get("error") or {}
    checks.check(
        "a click on a seam texel shows its seam error at each stage (the texel query's seam.error)",
        len(shown) == 4
        and all(abs(float(shown[s]) - want[f"ambient.{s}"]) <= 0.01 * abs(want[f"ambient.{s}"]) for s in shown),
        f"texel ({tx}, {ty}): {text!r}, query {want}",
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kiln", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--openapi", required=True)
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    checks = Checks()
    report = {}
    routes = documented_routes(args.openapi)
    work = Path(tempfile.mkdtemp(prefix="kiln-dashboard-"))
    daemon = None
    try:
        project = work / "demo"
        subprocess.run([args.kiln, "example", str(project)], check=True)
        token = secrets.token_hex(16)
        (work / "token").write_text(token + "\n")
        started = time.monotonic()
        daemon = Daemon(args.kiln, project, work / "token")
        base = daemon.base
        print(f"kiln serve on {base}", flush=True)

        status, headers, body = http(base, "/")
        csp = headers.get("content-security-policy", "")
        checks.check(
            "GET / serves the page with a strict CSP",
            status == 200
            and b'type="module"' in body
            and "default-src 'none'" in csp
            and "script-src 'self'" in csp
            and "unsafe" not in csp,
            csp,
        )

        with sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=args.chromium,
                headless=True,
                args=["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"],
            )
            context = browser.new_context(viewport={"width": 1440, "height": 900})
            page = context.new_page()
            requests, problems = [], []
            page.on("request", lambda r: requests.append((r.method, r.url)))
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            # The wrong token's 401 (step 7) is logged by chromium as a failed load; any other
            # console error (a CSP violation, a failed module) counts.
            page.on(
                "console",
                lambda m: problems.append(f"console {m.type}: {m.text}")
                if m.type == "error" and "status of 401" not in m.text
                else None,
            )

            t0 = time.monotonic()
            page.goto(base + "/", wait_until="load")
            nav = page.evaluate(
                "() => { const n = performance.getEntriesByType('navigation')[0];"
                " return {dcl: n.domContentLoadedEventEnd, load: n.loadEventEnd}; }"
            )
            page.wait_for_selector(f'[data-level="{LEVEL}"]', timeout=30_000)
            page.evaluate("() => { window.__kilnNoReload = 'same document'; }")
            report["page_load_ms"] = {
                "dom_content_loaded": round(nav["dcl"], 1),
                "load": round(nav["load"], 1),
                "level_listed": round((time.monotonic() - t0) * 1000, 1),
            }

            # 2. Ready at final quality.
            page.wait_for_selector(
                f'[data-level="{LEVEL}"][data-status="ready"] [data-key="quality"] .v:text-is("final")',
                timeout=BAKE_TIMEOUT_S * 1000,
            )
            report["bake_to_final_s"] = round(time.monotonic() - started, 1)
            summary = next(l for l in get_json(base, "/v1/levels")["levels"] if l["id"] == LEVEL)
            checks.check(
                "the level shows as ready at final quality",
                summary["status"] == "ready" and summary["quality"] == "final",
                f"after {report['bake_to_final_s']} s",
            )
            digest = summary["manifest_digest"]
            manifest = get_json(base, f"/v1/levels/{LEVEL}")
            page.wait_for_function(
                "d => document.querySelector('#viewer').dataset.manifest === d",
                arg=digest,
                timeout=60_000,
            )
            rendered_at = page.evaluate("() => performance.now()")
            report["page_load_ms"]["final_bake_shown_after_navigation"] = round(rendered_at, 1)

            # 3. Pixels.
            before = compare_canvas(checks, page, base, manifest, digest, "final bake")

            # Page load on a daemon that is not baking: a second tab, to the first drawn page.
            fresh = context.new_page()
            fresh.on("request", lambda r: requests.append((r.method, r.url)))
            fresh.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            t = time.monotonic()
            fresh.goto(base + "/", wait_until="load")
            fresh.wait_for_function(
                "d => (document.querySelector('#viewer').dataset.rendered || '').startsWith(d)",
                arg=digest,
                timeout=60_000,
            )
            drawn = (time.monotonic() - t) * 1000
            timing = fresh.evaluate(
                "() => { const n = performance.getEntriesByType('navigation')[0];"
                " const r = performance.getEntriesByType('resource');"
                " return {dcl: n.domContentLoadedEventEnd, load: n.loadEventEnd,"
                " bytes: r.reduce((s, e) => s + (e.encodedBodySize || 0), n.encodedBodySize || 0),"
                " resources: r.length}; }"
            )
            report["page_load_idle_ms"] = {
                "dom_content_loaded": round(timing["dcl"], 1),
                "load": round(timing["load"], 1),
                "first_page_drawn": round(drawn, 1),
                "bytes_fetched": timing["bytes"],
                "resources": timing["resources"],
            }
            fresh.close()

            # The pixel route, measured: size and time of each image layer, cold then cached.
            entry = manifest["lightmaps"][0]
            sizes = {}
            for name, f in sorted(entry["layers"].items()):
                if not f["file"].endswith(".exr") and name != "seam_texels":
                    continue
                t = time.monotonic()
                status, hdr, data = http(base, f"/v1/pixels/{f['blake3']}")
                ms = (time.monotonic() - t) * 1000
                t = time.monotonic()
                status304, _, _ = http(
                    base, f"/v1/pixels/{f['blake3']}", headers={"If-None-Match": hdr.get("etag", "")}
                )
                sizes[name] = {
                    "status": status,
                    "bytes": len(data),
                    "source_bytes": f["bytes"],
                    "ms": round(ms, 1),
                    "revalidate_status": status304,
                    "cache_control": hdr.get("cache-control"),
                }
            report["pixel_route"] = {"page": f"{entry['id']} {entry['width']}x{entry['height']}", "layers": sizes}
            checks.check(
                "the pixel route serves every image layer, immutable, 304 on revalidation",
                all(
                    s["status"] == 200 and s["revalidate_status"] == 304 and "immutable" in (s["cache_control"] or "")
                    for s in sizes.values()
                ),
                ", ".join(f"{k} {v['bytes']} B {v['ms']} ms" for k, v in sizes.items()),
            )

            # 4. Texel click.
            cov = read_exr(http(base, f"/v1/cas/{entry['layers']['coverage']['blake3']}")[2])["Y"]
            seams = json.loads(http(base, f"/v1/cas/{entry['layers']['seam_texels']['blake3']}")[2])
            on_seam = [i for i, _ in seams["texels"] if cov.flat[i] > 0.5]
            index = on_seam[len(on_seam) // 2] if on_seam else int(np.flatnonzero(cov > 0.5)[0])
            tx, ty = index % entry["width"], index // entry["width"]
            x, y = texel_point(page, tx, ty)
            page.mouse.click(x, y)
            page.wait_for_selector(f'#texel[data-state="ready"][data-texel="{entry["id"]}:{tx}:{ty}"]', timeout=30_000)
            answer = get_json(base, f"/v1/levels/{LEVEL}/texel?lightmap={entry['id']}&x={tx}&y={ty}")
            cells = page.eval_on_selector_all(
                "#texel [data-key]", "els => els.map(e => [e.dataset.key, e.dataset.value])"
            )
            shown = {k: float(v) for k, v in cells}
            expected = {
                f"{stage}.{c}": v
                for stage, values in answer["stages"].items()
                for c, v in values.items()
                if f"{stage}.{c}" in shown or stage != "sh"
            }
            seam_text = page.text_content("#texel .texel-seam")
            position_text = page.text_content("#texel .texel-position") or ""
            checks.check(
                "the texel panel shows the texel's position and normal (the frame layer)",
                answer.get("position") is not None
                and answer.get("normal") is not None
                and position_text.startswith("position (")
                and "not published" not in position_text,
                f"{position_text!r}, query position {answer.get('position')}, normal {answer.get('normal')}",
            )
            checks.check(
                "a texel click shows the texel query's values",
                expected
                and all(abs(shown.get(k, float("nan")) - v) <= 1e-6 * max(1, abs(v)) for k, v in expected.items())
                and seam_text.startswith("on a seam") == bool(answer["seam"] and answer["seam"]["member"]),
                f"texel ({tx}, {ty}), {len(expected)} values, {seam_text!r}",
            )

            # 5. Overlays and screenshots.
            page.mouse.move(5, 5)
            page.screenshot(path=str(out / "dashboard-1440x900.png"))
            for o in ["seams", "bc6h_ambient"]:
                page.check(f'input[data-overlay="{o}"]')
            page.wait_for_function("() => document.querySelectorAll('#legend > div').length === 2", timeout=30_000)
            legend = page.text_content("#legend")
            checks.check("the seam and BC6H error overlays draw", "seam texels" in legend and "RMSLE" in legend, legend)
            page.screenshot(path=str(out / "dashboard-overlays-1440x900.png"))
            page.set_viewport_size({"width": 1024, "height": 768})
            page.wait_for_timeout(400)
            page.screenshot(path=str(out / "dashboard-1024x768.png"), full_page=True)
            for o in ["seams", "bc6h_ambient"]:
                page.uncheck(f'input[data-overlay="{o}"]')
            # The bake's samples layer as a heat map: its mean is the page's samples_mean.
            page.check('input[data-overlay="samples"]')
            page.wait_for_function("() => document.querySelectorAll('#legend > div').length === 1", timeout=30_000)
            legend = page.text_content("#legend")
            m = re.search(r"samples per texel: mean (\d+)", legend or "")
            layers = manifest["lightmaps"][0]["layers"]
            samples = read_exr(http(base, f"/v1/cas/{layers['samples']['blake3']}")[2])["samples"]
            cov = read_exr(http(base, f"/v1/cas/{layers['coverage']['blake3']}")[2])["Y"]
            want = float(samples[cov > 0.5].mean())
            checks.check(
                "the samples overlay draws the bake's samples per texel (the EXR layer's mean)",
                m is not None and abs(int(m.group(1)) - want) <= 0.5,
                f"{legend!r}, the layer's mean over covered texels {want:.2f}",
            )
            page.uncheck('input[data-overlay="samples"]')
            page.set_viewport_size({"width": 1440, "height": 900})
            page.click("#fit")

            # 6. A sidecar save, seen live.
            sidecar = project / "cornell.kiln.toml"
            text = sidecar.read_text()
            sidecar.write_text(
                text.replace("radiance = [0.0, 0.0, 0.0]", "radiance = [0.25, 0.3, 0.4]")
                + "\n[stitch]\nnormal_angle_degrees = 100\n"
            )
            saved = time.monotonic()
            page.wait_for_selector(f'[data-level="{LEVEL}"][data-status="baking"], [data-level="{LEVEL}"][data-status="queued"]', timeout=60_000)
            seen_baking = round(time.monotonic() - saved, 2)
            # While it bakes: a progress bar and an ETA from the jobs' measured costs.
            page.wait_for_function(
                "() => /\\d+ %, about .* left/.test(document.querySelector('#jobs .eta')?.textContent || '')",
                timeout=BAKE_TIMEOUT_S * 1000,
            )
            eta = page.text_content("#jobs .eta") or ""
            page.screenshot(path=str(out / "dashboard-baking-1440x900.png"))
            new = wait_for(
                "the rebake at final quality",
                lambda: next(
                    (
                        l
                        for l in get_json(base, "/v1/levels")["levels"]
                        if l["id"] == LEVEL and l["manifest_digest"] != digest and l["quality"] == "final" and l["status"] == "ready"
                    ),
                    None,
                ),
                BAKE_TIMEOUT_S,
            )
            page.wait_for_function(
                "d => document.querySelector('#viewer').dataset.manifest === d",
                arg=new["manifest_digest"],
                timeout=60_000,
            )
            same = page.evaluate("() => window.__kilnNoReload")
            new_manifest = get_json(base, f"/v1/levels/{LEVEL}")
            after = compare_canvas(checks, page, base, new_manifest, new["manifest_digest"], "after the sidecar save")
            checks.check(
                "the sidecar save shows the rebake live without a reload",
                same == "same document" and not np.array_equal(before, after),
                f"baking shown {seen_baking} s after the save, final in {time.monotonic() - saved:.1f} s, "
                f"mean code {before.mean():.1f} -> {after.mean():.1f}",
            )
            report["rebake_after_save_s"] = round(time.monotonic() - saved, 1)
            checks.check("the bake panel showed progress and an ETA while baking", "left" in eta, eta)
            page.screenshot(path=str(out / "dashboard-after-save-1440x900.png"))
            seam_error_overlays(checks, page, base, new_manifest, new["manifest_digest"], out)

            # 7. Rebake asks for the token.
            page.click("#rebake")
            page.fill("#token", "not-the-token")
            page.click("#token-send")
            page.wait_for_function("() => document.querySelector('#token-error').textContent.length > 0", timeout=30_000)
            refused = page.text_content("#token-error")
            page.fill("#token", token)
            page.click("#token-send")
            page.wait_for_function("() => !document.querySelector('#token-dialog').open", timeout=30_000)
            status_line = page.text_content("#action-status")
            posts = [u for m, u in requests if m == "POST"]
            checks.check(
                "rebake asks for the token and sends it as a bearer header, not in the URL",
                "refused" in refused and "scheduled" in status_line and token not in " ".join(u for _, u in requests) and len(posts) == 2,
                f"{refused!r}, {status_line!r}",
            )

            # 8. Documented routes only.
            undocumented = []
            for method, url in requests:
                path = urllib.parse.urlsplit(url).path
                if not url.startswith(base) or not any(rx.match(path) for _, rx in routes):
                    undocumented.append(f"{method} {url}")
            used = sorted({t for _, u in requests for t, rx in routes if rx.match(urllib.parse.urlsplit(u).path)})
            checks.check(
                "every request the page made is a route of proto/openapi.yaml",
                not undocumented and len(requests) > 5,
                f"{len(requests)} requests to {used}" if not undocumented else f"undocumented: {undocumented[:10]}",
            )
            checks.check("no script error or CSP violation on the page", not problems, "; ".join(problems[:5]))
            context.close()
            browser.close()
    except Exception as e:  # noqa: BLE001 - any failure is reported as one
        checks.check("the browser test ran to its end", False, f"{type(e).__name__}: {e}")
        if daemon:
            print("\n".join(daemon.lines[-40:]))
    finally:
        if daemon:
            daemon.stop()
        shutil.rmtree(work, ignore_errors=True)
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    print(f"screenshots in {out}")
    print(f"{checks.passed} passed, {len(checks.failed)} failed")
    return 1 if checks.failed else 0


if __name__ == "__main__":
    import urllib.parse

    sys.exit(main())
