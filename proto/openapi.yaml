openapi: 3.1.0
info:
  title: Kiln daemon API (`kiln serve`)
  version: "1"
  description: |
    The HTTP contract of the Kiln daemon (crate `services/daemon`). JSON bodies are the serde
    types of `proto::api` (and `proto::Manifest`). Every error is
    `{"error": {"code": "...", "message": "..."}}` (`ApiError`).

    Levels are the `.gltf`/`.glb` files found recursively in the project folder (hidden folders
    such as `.kiln/` skipped). A level id is its relative path with `/` written `~` and every
    byte outside `[A-Za-z0-9._-]` written `!XX` (two uppercase hex digits): `halls/Main Hall.gltf`
    is `halls~Main!20Hall.gltf`. Ids are looked up, never turned into paths; an id with other
    characters (for example a decoded `../`) is a 400.

    Colour grades are the `*.grade.toml` files found the same way (format: the module docs of
    `services/kiln/src/grade_file.rs`); a grade id is made like a level id
    (`looks/warm.grade.toml` is `looks~warm.grade.toml`). The daemon fits each grade when the
    file or one of its images changes and serves the LUT's files (`.cube`, strip PNG, 3D DDS
    and KTX2, JSON report) by digest through `/v1/cas/{blake3}`.

    The daemon listens on loopback by default. With a token configured (`--token-file`), every
    `POST`, `PUT` and `DELETE` needs `Authorization: Bearer <token>` (scheme in any case); reads
    are open.

    Against web pages (module docs of `services/daemon/src/http/auth.rs`): every request's `Host` must
    name the daemon (`localhost`, `127.0.0.1` or `[::1]` with the bound port, the bound address,
    or a name given to `kiln serve --allow-host`), else `403 host_not_allowed`. Without a token,
    `POST`, `PUT` and `DELETE` are refused with `403 cross_site` when `Origin` names another
    host (or is `null`), when `Content-Type` is one an HTML form can send (`text/plain`,
    `multipart/form-data`, `application/x-www-form-urlencoded`), and for `POST` unless
    `Content-Type` is `application/json` (even with an empty body).

    Limits (all configurable in `daemon::Config`): at most 1024 connections (one more is answered
    `503 too_many_connections` and closed); a request head must arrive within 10 s, which is also
    the idle keep-alive time; a request body that stalls for 60 s is `408 timeout`; texel queries,
    pixel decodes and manual bakes run 2 at a time with 16 more waiting, past that `503 busy` with
    `Retry-After: 1`. Error messages echo ids at most 64 characters long.
servers:
  - url: http://127.0.0.1:7777
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
  parameters:
    LevelId:
      name: id
      in: path
      required: true
      schema: { type: string, pattern: "^[A-Za-z0-9._~!-]{1,1024}$" }
      example: cornell.gltf
    Digest:
      name: blake3
      in: path
      required: true
      description: BLAKE3 of the uncompressed bytes, 64 lowercase hex digits.
      schema: { type: string, pattern: "^[0-9a-f]{64}$" }
  headers:
    ETag:
      description: The digest in quotes (strong validator; the content never changes).
      schema: { type: string }
    CacheControl:
      description: "`public, max-age=31536000, immutable`"
      schema: { type: string }
  responses:
    Error:
      description: An error.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/ApiError" }
    Forbidden:
      description: "`Host` is not this daemon (`host_not_allowed`), or, without a token, a state change a web page could send (`cross_site`)."
      content:
        application/json:
          schema: { $ref: "#/components/schemas/ApiError" }
    Busy:
      description: "Too many expensive requests in flight (`busy`; `Retry-After: 1`)."
      headers: { Retry-After: { schema: { type: integer } } }
      content:
        application/json:
          schema: { $ref: "#/components/schemas/ApiError" }
    Timeout:
      description: The request body stalled past the daemon's body read timeout (`timeout`).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/ApiError" }
  schemas:
    ApiError:
      type: object
      required: [error]
      properties:
        error:
          type: object
          required: [code, message]
          properties:
            code:
              type: string
              description: |
                `bad_digest` (400), `bad_level_id` (400), `bad_request` (400), `bad_body` (400),
                `unauthorized` (401), `host_not_allowed` (403), `cross_site` (403),
                `not_found` (404), `not_published` (404), `corrupt` (404), `timeout` (408),
                `already_done` (409), `not_hashable` (409), `too_large` (413),
                `bad_range` (416), `digest_mismatch` (422), `invalid_level` (422),
                `not_an_image` (422),
                `internal` (500), `busy` (503), `too_many_connections` (503),
                `insufficient_storage` (507).
            message: { type: string, description: "What went wrong and what to fix." }
    Quality:
      type: string
      enum: [preview, final]
    LevelStatus:
      type: string
      enum: [pending, queued, baking, ready, failed, cancelled]
    LevelSummary:
      type: object
      required: [id, path, status, manifest_digest, quality, inputs_digest]
      properties:
        id: { type: string }
        path: { type: string, description: "Relative to the project, `/` separators." }
        status: { $ref: "#/components/schemas/LevelStatus" }
        manifest_digest: { type: [string, "null"], description: "BLAKE3 of the published manifest JSON (a CAS blob)." }
        quality: { oneOf: [{ $ref: "#/components/schemas/Quality" }, { type: "null" }] }
        inputs_digest: { type: [string, "null"], description: "BLAKE3 over the level and its dependencies." }
        error: { type: string, description: "Present when the latest bake failed." }
    LevelList:
      type: object
      required: [levels]
      properties:
        levels: { type: array, items: { $ref: "#/components/schemas/LevelSummary" } }
    GradePair:
      type: object
      required: [source, target, fit]
      properties:
        source: { type: string, description: "Relative to the project." }
        target: { type: string, description: "Relative to the project." }
        fit: { type: object, description: "The fitted LUT's error on the pair: `mean_codes`, `max_codes`, `off_by_more_than_one`, `exact`, `mean_de2000`, `max_de2000`." }
        extraction: { type: [object, "null"], description: "The same for straight extraction from the strip, when `strip` is set." }
    GradeManifest:
      type: object
      description: A fitted colour grade (`proto::GradeManifest`).
      required: [grade, size, storage, smoothness, pairs, files, job_key]
      properties:
        grade: { type: string, description: "The `.grade.toml` file, relative to the project." }
        size: { type: integer, minimum: 2, maximum: 65 }
        storage: { type: string, enum: [rgba8, rgb10a2, rgba16f] }
        smoothness: { type: number }
        strip: { type: [array, "null"], items: { type: integer }, minItems: 2, maxItems: 2 }
        pairs: { type: array, items: { $ref: "#/components/schemas/GradePair" } }
        files:
          type: object
          description: "`cube` (Adobe Cube LUT 1.0), `strip` (PNG), `dds`, `ktx2` (3D textures in the storage format), `report` (JSON); fetch each from /v1/cas/{blake3}."
          additionalProperties: { $ref: "#/components/schemas/LayerFile" }
        job_key: { type: string, description: "Key of the pipeline's `grade` job (cached by decoded pixels and settings)." }
    GradeSummary:
      type: object
      required: [id, path, status, manifest_digest, inputs_digest, published]
      properties:
        id: { type: string }
        path: { type: string, description: "Relative to the project, `/` separators." }
        status: { $ref: "#/components/schemas/LevelStatus" }
        manifest_digest: { type: [string, "null"], description: "BLAKE3 of the published GradeManifest JSON (a CAS blob)." }
        inputs_digest: { type: [string, "null"], description: "BLAKE3 over the grade file and its images." }
        error: { type: string, description: "Present when the latest fit failed: names the file and the TOML key (a missing image, a path outside the project, a bad setting)." }
        published: { oneOf: [{ $ref: "#/components/schemas/GradeManifest" }, { type: "null" }], description: "The grade being served (a failed refit leaves the previous one)." }
    GradeList:
      type: object
      required: [grades]
      properties:
        grades: { type: array, items: { $ref: "#/components/schemas/GradeSummary" } }
    LayerFile:
      type: object
      required: [file, blake3, bytes]
      properties:
        file: { type: string }
        blake3: { type: string, description: "Digest of the layer; fetch it from /v1/cas/{blake3}." }
        bytes: { type: integer }
    Manifest:
      type: object
      description: Same shape as `kiln bake`'s `manifest.json` (`proto::Manifest`).
      required: [scene, scene_digest, lightmaps, nodes_layout, timings]
      properties:
        scene: { type: string }
        scene_digest: { type: string }
        lightmaps:
          type: array
          items:
            type: object
            required: [id, width, height, layers, stats]
            properties:
              id: { type: string }
              width: { type: integer }
              height: { type: integer }
              layers: { type: object, additionalProperties: { $ref: "#/components/schemas/LayerFile" } }
              stats: { type: object }
        nodes_layout: { type: array, items: { type: object } }
        timings: { type: object, additionalProperties: { type: number }, description: "Seconds per job kind, summed over the jobs that ran (`bake_tile`: a page's tiles, which may run side by side; `bake`: their merge), and `run`, `load`, `write`, `total`." }
        occlusion_volumes: { type: array, items: { type: object } }
        lightmap_uvs: { $ref: "#/components/schemas/LayerFile", description: "The lightmap UVs Kiln generated (`lightmap_uvs.json`, `kiln.lightmap_uvs.v1`); absent when every baked node has its own." }
    BakeRequest:
      type: object
      properties:
        quality:
          oneOf: [{ $ref: "#/components/schemas/Quality" }, { type: "null" }]
          description: "Only this quality; absent or null: preview then final."
        force: { type: boolean, default: false, description: "Bake even on an action-cache hit." }
    BakeAccepted:
      type: object
      required: [level, qualities, jobs]
      properties:
        level: { type: string }
        qualities: { type: array, items: { $ref: "#/components/schemas/Quality" } }
        jobs: { type: array, items: { type: string }, description: "Job keys, same order." }
    JobState:
      type: string
      enum: [queued, running, finished, failed, cancelled]
    JobInfo:
      type: object
      required: [key, level, kind, label, state, progress, cache_hit]
      properties:
        key: { type: string }
        level: { type: string }
        kind: { type: string, description: "`level` for the daemon's whole-level bakes, `grade_file` for its grade fits; otherwise the pipeline job's kind (`import`, `bake_tile`: one tile of a page, labelled `LEVEL/PAGE tile I/N`, so counting them is the bake's progress in tiles; `bake`: the merge of a page's tiles; `project`, `stitch`, `compress`, `restitch`, `package`, `occlusion_volume`, `grade`)." }
        label: { type: string }
        state: { $ref: "#/components/schemas/JobState" }
        progress: { type: number, minimum: 0, maximum: 1 }
        cache_hit: { type: boolean }
        error: { type: string }
        worker: { type: string, description: "The build-farm worker that runs (or ran) the job, when the daemon bakes on a farm (`kiln serve --farm`); absent for jobs the daemon runs itself." }
        elapsed_s: { type: number, minimum: 0, description: "Seconds the job has been running, measured by the daemon from its start to this update; a finished job's whole run time (the measured cost the dashboard's ETA uses). Absent for a job that never started (queued, or a cache hit without a start)." }
    JobList:
      type: object
      required: [jobs]
      properties:
        jobs: { type: array, items: { $ref: "#/components/schemas/JobInfo" } }
    Event:
      description: The `data` of a server-sent event; the SSE `event:` field equals `type`.
      oneOf:
        - type: object
          required: [type, job]
          properties:
            type: { enum: [job_started, job_assigned, job_progress, job_finished, job_failed, job_cancelled] }
            job: { $ref: "#/components/schemas/JobInfo" }
        - type: object
          required: [type, level, manifest_digest, quality]
          properties:
            type: { const: level_published }
            level: { type: string }
            manifest_digest: { type: string }
            quality: { $ref: "#/components/schemas/Quality" }
        - type: object
          required: [type, level]
          description: A level's status or error changed (queued, baking, ready, failed, cancelled, recovered).
          properties:
            type: { const: level_changed }
            level: { $ref: "#/components/schemas/LevelSummary" }
        - type: object
          required: [type, level]
          description: A level's file was removed, or is no longer a level.
          properties:
            type: { const: level_removed }
            level: { type: string }
        - type: object
          required: [type, grade, manifest_digest]
          description: A colour grade was published.
          properties:
            type: { const: grade_published }
            grade: { type: string }
            manifest_digest: { type: string }
        - type: object
          required: [type, grade]
          description: A grade's status or error changed.
          properties:
            type: { const: grade_changed }
            grade: { $ref: "#/components/schemas/GradeSummary" }
        - type: object
          required: [type, grade]
          description: A grade file was removed.
          properties:
            type: { const: grade_removed }
            grade: { type: string }
        - type: object
          required: [type, oldest_retained]
          description: Sent (without an id) when events after Last-Event-ID were lost; re-read /v1/levels and /v1/jobs.
          properties:
            type: { const: lagged }
            oldest_retained: { type: integer }
    BlobStored:
      type: object
      required: [digest, bytes]
      properties:
        digest: { type: string }
        bytes: { type: integer }
    Health:
      type: object
      required: [status, levels]
      properties:
        status: { const: ok }
        levels: { type: integer }
paths:
  /:
    get:
      summary: The lighting dashboard (HTML; its files are embedded in the binary).
      description: |
        Plain HTML, CSS and ES modules (module docs of `services/daemon/src/dashboard.rs`), the
        same bytes in every build, loading nothing from elsewhere. Headers: a strict
        `Content-Security-Policy` (`default-src 'none'; script-src 'self'; style-src 'self';
        img-src 'self' data:; connect-src 'self'; base-uri 'none'; form-action 'none';
        frame-ancestors 'none'`), `X-Content-Type-Options: nosniff`, `Referrer-Policy:
        no-referrer`, `X-Frame-Options: DENY`, `Cache-Control: no-cache` with a strong `ETag`
        (BLAKE3 of the bytes; `If-None-Match` gives 304). The page only reads, through the
        routes below; its one action, rebake, asks for the token and sends it as
        `Authorization: Bearer`.
      responses:
        "200": { description: "The page.", content: { text/html: { schema: { type: string } } } }
        "304": { description: "Not modified." }
  /ui/{file}:
    parameters: [{ name: file, in: path, required: true, schema: { type: string }, example: app.js }]
    get:
      summary: One of the dashboard's files (`style.css`, `favicon.svg`, `app.js`, `api.js`, `levels.js`, `jobs.js`, `viewer.js`, `tonemap.js`, `texel.js`, `health.js`).
      description: The headers of `GET /`.
      responses:
        "200": { description: "The file (CSS, SVG or JavaScript module).", content: { text/javascript: { schema: { type: string } }, text/css: { schema: { type: string } } } }
        "304": { description: "Not modified." }
        "404": { $ref: "#/components/responses/Error" }
  /v1/pixels/{blake3}:
    parameters: [{ $ref: "#/components/parameters/Digest" }]
    get:
      summary: A published image layer's texels as half floats (`kiln.pixels/1`), for the dashboard's viewer.
      description: |
        `{blake3}` is a layer digest of a published manifest (`lightmaps[].layers.*.blake3`):
        an EXR layer gives its channels as they are, rounded to IEEE binary16; the
        `seam_texels` layer gives one channel `points` (stitching points per texel, 0 off the
        seams). Body, little-endian: magic `KILNPIX1`, u32 width, u32 height, u32 channel count
        C, u32 data offset D (a multiple of 8); the C channel names, each followed by a NUL,
        padded with NULs to D; then width x height x C binary16 samples, channels interleaved,
        row 0 first (row 0 is v = 0). A browser decodes it with a `Uint16Array` view and a
        lookup table (module docs of `proto/src/pixels.rs`: why this form). Named by the
        source's digest, it never changes: strong `ETag` `"kiln.pixels/1:<digest>"`,
        `Cache-Control: public, max-age=31536000, immutable`, `X-Kiln-Pixels: kiln.pixels/1`;
        `If-None-Match` gives 304. With `Accept-Encoding` including `zstd` (q > 0) the body is
        zstd-compressed (`Content-Encoding: zstd`, level 3: two to three times fewer bytes for
        smooth lightmaps) under its own ETag `"kiln.pixels/1:<digest>:zstd"`; `Vary:
        Accept-Encoding` on both. Decoding shares the texel queries' bounded queue.
      responses:
        "200":
          description: The texels.
          headers: { ETag: { schema: { type: string } }, Cache-Control: { $ref: "#/components/headers/CacheControl" } }
          content: { application/octet-stream: { schema: { type: string, format: binary } } }
        "304": { description: "Not modified." }
        "400": { description: "Malformed digest (`bad_digest`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
        "404": { description: "No published layer has this digest (`not_found`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
        "422": { description: "The layer is no image (PNG, DDS, KTX2: fetch those from /v1/cas) (`not_an_image`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
        "503": { $ref: "#/components/responses/Busy" }
  /healthz:
    get:
      summary: Liveness.
      responses:
        "200": { description: "Up.", content: { application/json: { schema: { $ref: "#/components/schemas/Health" } } } }
  /metrics:
    get:
      summary: Prometheus text exposition.
      description: |
        `kiln_jobs_executed_total{kind}` (counter; jobs actually run, cache hits excluded),
        `kiln_cache_hits_total`, `kiln_cache_misses_total` (counters), `kiln_jobs{state}` (gauge,
        every state listed), `kiln_cache_bytes` (gauge; compressed bytes of blobs on disk),
        `kiln_queue_depth` (gauge; bakes waiting for a worker), `kiln_cache_blobs` and
        `kiln_cache_uncompressed_bytes` (gauges), `kiln_cache_evictions_total`,
        `kiln_cache_evicted_blobs_total`, `kiln_cache_evicted_bytes_total` (counters; background
        eviction passes, the blobs they removed and the on-disk bytes they freed).
      responses:
        "200": { description: "Metrics.", content: { text/plain: { schema: { type: string } } } }
  /v1/levels:
    get:
      summary: Every level, sorted by id.
      responses:
        "200": { description: "The levels.", content: { application/json: { schema: { $ref: "#/components/schemas/LevelList" } } } }
  /v1/levels/{id}:
    parameters: [{ $ref: "#/components/parameters/LevelId" }]
    get:
      summary: The level's published manifest.
      description: |
        Publication is atomic: the previous manifest is served until a new one is complete.
        Headers `ETag` (the manifest digest in quotes), `X-Kiln-Manifest-Digest`, `X-Kiln-Quality`
        (`preview` or `final`), `Cache-Control: no-cache`.
      responses:
        "200": { description: "The manifest.", content: { application/json: { schema: { $ref: "#/components/schemas/Manifest" } } } }
        "400": { $ref: "#/components/responses/Error" }
        "404": { description: "Unknown level (`not_found`) or nothing published yet (`not_published`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
  /v1/levels/{id}/bake:
    parameters: [{ $ref: "#/components/parameters/LevelId" }]
    post:
      summary: Schedule a bake of the level as its files are now.
      description: |
        Cancels the level's running work. Without a body (or without `quality`): preview then
        final. Unless `force`, a bake whose job key is in the action cache is a cache hit.
        Without a token, `Content-Type: application/json` is required even for an empty body.
      security: [{ bearer: [] }]
      requestBody:
        required: false
        content: { application/json: { schema: { $ref: "#/components/schemas/BakeRequest" } } }
      responses:
        "202": { description: "Scheduled.", content: { application/json: { schema: { $ref: "#/components/schemas/BakeAccepted" } } } }
        "400": { $ref: "#/components/responses/Error" }
        "401": { $ref: "#/components/responses/Error" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/Error" }
        "408": { $ref: "#/components/responses/Timeout" }
        "409": { description: "The level cannot be hashed (`not_hashable`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
        "413": { $ref: "#/components/responses/Error" }
        "503": { $ref: "#/components/responses/Busy" }
  /v1/levels/{id}/texel:
    parameters:
      - { $ref: "#/components/parameters/LevelId" }
      - { name: lightmap, in: query, required: true, schema: { type: string } }
      - { name: x, in: query, required: true, schema: { type: integer, minimum: 0, maximum: 4294967295 } }
      - { name: y, in: query, required: true, schema: { type: integer, minimum: 0, maximum: 4294967295 } }
    get:
      summary: What one texel holds in the published manifest (values per stage, samples, seams).
      description: >-
        Read from the published layers alone (the level is not imported): `stages` has the
        texel's value in every EXR layer, `seam` comes from the page's `seam_texels` layer
        (`{stitching_points, member, error}`, null for a manifest published without one;
        `error` is the texel's seam error per layer and stage from the `seam_error` layer,
        `{"ambient.projected": ..., "ambient.stitched": ..., "ambient.compressed": ...,
        "ambient.restitched": ..., "directional.…": ...}`, null for a level without seams), and
        `samples` has the page's `page_mean` and `page_max` and, from the page's `samples`
        layer, this texel's count (`texel`) and the relative standard error of its E_N
        (`relative_error`; both null for a manifest published without that layer). Decoded
        layers stay in a bounded memory cache by digest, so repeated queries on a page answer
        in microseconds.
      responses:
        "200": { description: "A JSON object defined by the pipeline.", content: { application/json: { schema: { type: object } } } }
        "400": { $ref: "#/components/responses/Error" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { description: "Unknown level, nothing published, unknown page or texel outside it.", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
        "422": { $ref: "#/components/responses/Error" }
        "503": { $ref: "#/components/responses/Busy" }
  /v1/grades:
    get:
      summary: Every colour grade file, sorted by id, with its status, error and published LUT files.
      responses:
        "200": { description: "The grades.", content: { application/json: { schema: { $ref: "#/components/schemas/GradeList" } } } }
  /v1/grades/{id}:
    parameters: [{ $ref: "#/components/parameters/LevelId" }]
    get:
      summary: The grade's published manifest (settings, pairs with their errors, files by digest).
      description: |
        Publication is atomic: the previous grade is served until a new fit is complete.
        Headers `ETag` (the manifest digest in quotes), `X-Kiln-Manifest-Digest`,
        `Cache-Control: no-cache`.
      responses:
        "200": { description: "The grade.", content: { application/json: { schema: { $ref: "#/components/schemas/GradeManifest" } } } }
        "400": { $ref: "#/components/responses/Error" }
        "404": { description: "Unknown grade (`not_found`) or nothing published yet (`not_published`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
  /v1/cas/{blake3}:
    parameters: [{ $ref: "#/components/parameters/Digest" }]
    get:
      summary: A blob's bytes.
      description: |
        Strong `ETag` (the digest in quotes), `Cache-Control: public, max-age=31536000,
        immutable`, `Accept-Ranges: bytes`, `Vary: Accept-Encoding`.
        `If-None-Match` with the ETag or `*`: 304. One `Range` (`bytes=a-b`, `a-`, `-n`): 206
        with `Content-Range: bytes a-b/len`; a range starting at or past the end: 416 with
        `Content-Range: bytes */len`. Several ranges or an unparsable `Range`: ignored, 200 with
        the whole blob. Without a range and with `Accept-Encoding` naming `zstd`: the stored
        zstd stream with `Content-Encoding: zstd`. Identity bodies are verified while streaming;
        a corrupt blob is quarantined and the connection cut before the end.
      parameters:
        - { name: Range, in: header, schema: { type: string } }
        - { name: If-None-Match, in: header, schema: { type: string } }
        - { name: Accept-Encoding, in: header, schema: { type: string } }
      responses:
        "200":
          description: The whole blob.
          headers: { ETag: { $ref: "#/components/headers/ETag" }, Cache-Control: { $ref: "#/components/headers/CacheControl" } }
          content: { application/octet-stream: { schema: { type: string, format: binary } } }
        "206":
          description: One range.
          headers: { Content-Range: { schema: { type: string } }, ETag: { $ref: "#/components/headers/ETag" } }
          content: { application/octet-stream: { schema: { type: string, format: binary } } }
        "304": { description: "Not modified (If-None-Match matched)." }
        "400": { description: "Malformed digest (`bad_digest`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
        "404": { description: "Not in the cache (`not_found`) or found corrupt (`corrupt`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
        "416": { description: "Unsatisfiable range (`bad_range`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
    head:
      summary: Same headers as GET (Content-Length is the uncompressed length), no body.
      responses:
        "200": { description: "Present." }
        "304": { description: "Not modified." }
        "400": { description: "Malformed digest." }
        "404": { description: "Not in the cache." }
    put:
      summary: Store a blob under its digest (farm workers).
      description: |
        The body is spooled to disk and hashed before anything is stored; bytes that do not hash
        to `{blake3}` are refused and nothing is stored. Among concurrent uploads of one digest
        exactly one gets `201`.
      security: [{ bearer: [] }]
      requestBody:
        required: true
        content: { application/octet-stream: { schema: { type: string, format: binary } } }
      responses:
        "201": { description: "Stored.", content: { application/json: { schema: { $ref: "#/components/schemas/BlobStored" } } } }
        "200": { description: "Verified; it was already stored.", content: { application/json: { schema: { $ref: "#/components/schemas/BlobStored" } } } }
        "400": { description: "Malformed digest.", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
        "401": { description: "Missing or wrong bearer token (`WWW-Authenticate: Bearer`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/Timeout" }
        "413": { description: "Body over the daemon's upload limit (`too_large`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
        "422": { description: "The bytes hash to another digest (`digest_mismatch`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
        "507": { description: "The daemon's disk (or quota) is full (`insufficient_storage`); nothing was stored.", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
  /v1/jobs:
    get:
      summary: Jobs (queued, running and the last 1024 finished), sorted by key.
      responses:
        "200": { description: "The jobs.", content: { application/json: { schema: { $ref: "#/components/schemas/JobList" } } } }
  /v1/jobs/{key}:
    parameters: [{ name: key, in: path, required: true, schema: { type: string } }]
    delete:
      summary: Cancel a job (and the level bake it belongs to).
      security: [{ bearer: [] }]
      responses:
        "202": { description: "Cancellation requested; the job as it was.", content: { application/json: { schema: { $ref: "#/components/schemas/JobInfo" } } } }
        "401": { $ref: "#/components/responses/Error" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/Error" }
        "409": { description: "Already finished, failed or cancelled (`already_done`).", content: { application/json: { schema: { $ref: "#/components/schemas/ApiError" } } } }
  /v1/events:
    get:
      summary: Server-sent events.
      description: |
        `event:` is the `type` of the JSON `data`; `id:` increases by one per event. With
        `Last-Event-ID: N` the stream first replays the retained events after N (the daemon
        keeps the last 1024 by default), then continues live; if some were lost a `lagged` event
        (without an id) comes first. Keep-alive comments every 15 s.
      parameters:
        - { name: Last-Event-ID, in: header, description: "The `id` of the last event received. A value that is no event id is ignored (the stream starts live), so that a reconnecting EventSource is never refused.", schema: { type: string } }
      responses:
        "200":
          description: The stream.
          content:
            text/event-stream:
              schema:
                description: One event; keep-alive comments carry no event.
                type: object
                required: [event, data]
                properties:
                  event: { type: string, description: "The `type` of `data`." }
                  id: { type: string, pattern: "^[0-9]+$", description: "Absent on `lagged`." }
                  data:
                    type: string
                    contentMediaType: application/json
                    contentSchema: { $ref: "#/components/schemas/Event" }
