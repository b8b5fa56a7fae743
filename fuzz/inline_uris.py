#!/usr/bin/env python3
"""Rewrites .gltf files so that their external buffers and images are data: URIs.

Usage: [MAX_BYTES=N] inline_uris.py OUT_DIR FILE.gltf...  For fuzz/seed.sh: the glTF fuzz targets import from
an empty folder (an input must be self-contained to be a reproducer), so a seed whose buffers
are files beside it would stop at the first buffer. Files whose JSON does not parse, or that
name no existing file, or would grow past MAX_BYTES (default 262144), are skipped; URIs that escape the file's folder are left alone.
"""

import base64
import json
import os
import sys
import urllib.parse


def main() -> None:
    out_dir, files = sys.argv[1], sys.argv[2:]
    max_bytes = int(os.environ.get("MAX_BYTES", "262144"))
    for path in files:
        try:
            with open(path, "rb") as f:
                doc = json.loads(f.read())
        except (OSError, ValueError):
            continue
        if not isinstance(doc, dict):
            continue
        folder = os.path.dirname(path)
        changed = False
        for key in ("buffers", "images"):
            items = doc.get(key)
            if not isinstance(items, list):
                continue
            for item in items:
                uri = item.get("uri") if isinstance(item, dict) else None
                if not isinstance(uri, str) or uri.startswith("data:") or "://" in uri:
                    continue
                name = urllib.parse.unquote(uri)
                if name.startswith("/") or ".." in name.split("/"):
                    continue
                target = os.path.join(folder, name)
                if not os.path.isfile(target):
                    continue
                with open(target, "rb") as f:
                    payload = base64.b64encode(f.read()).decode()
                mime = item.get("mimeType") or "application/octet-stream"
                item["uri"] = f"data:{mime};base64,{payload}"
                changed = True
        text = json.dumps(doc, separators=(",", ":"))
        if changed and len(text) <= max_bytes:
            name = path.replace("/", "_").replace(" ", "_")
            with open(os.path.join(out_dir, "inlined_" + name), "w") as f:
                f.write(text)


if __name__ == "__main__":
    main()
