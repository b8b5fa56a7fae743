#!/usr/bin/env bash
# Populates fuzz/corpus/<target>/ for every fuzz target: the committed seeds (fuzz/seeds/) and
# regression inputs (fuzz/regressions/), plus files copied from ../shared/data at run time (kept
# out of git: see its README.md for sources and licences). Existing corpus entries are kept, so
# what earlier runs found stays in the corpus. Usage: fuzz/seed.sh [DATA_DIR]
set -euo pipefail
fuzz=$(cd "$(dirname "$0")" && pwd)
data=${1:-$fuzz/../../shared/data}
corpus=$fuzz/corpus
# Seeds above this size are skipped: libFuzzer's speed falls with input size, and the large
# files add nothing the small ones do not reach.
max_bytes=262144

targets=(gltf_import gltf_dependencies exr_sky dds ktx2 sidecar bc6h_block http_range_etag)
for t in "${targets[@]}"; do
  mkdir -p "$corpus/$t"
  for dir in "$fuzz/seeds/$t" "$fuzz/regressions/$t"; do
    if [ -d "$dir" ]; then
      find "$dir" -maxdepth 1 -type f -exec cp -t "$corpus/$t" {} +
    fi
  done
done

if [ ! -d "$data" ]; then
  echo "seed.sh: no shared data at $data; only the committed seeds were copied" >&2
  exit 0
fi

# Copies files under $1 matching the find expression in the rest to the corpus $2, named by
# their path (slashes and spaces made underscores), up to $limit bytes each.
limit=$max_bytes
copy() {
  local from=$1 to=$2
  shift 2
  [ -d "$from" ] || return 0
  find "$from" -type f -size -"$((limit + 1))"c \( "$@" \) -print0 |
    while IFS= read -r -d '' f; do
      local name=${f#"$data"/}
      cp "$f" "$corpus/$to/${name//[\/ ]/_}"
    done
}

for t in gltf_import gltf_dependencies; do
  copy "$data/gltf/validator" "$t" -name '*.gltf' -o -name '*.glb'
  copy "$data/gltf/khronos" "$t" -name '*.gltf' -o -name '*.glb'
done
# The five skies (512x256, up to 480 KiB) are all kept: they are the only ZIP and DWAB data.
limit=$((512 * 1024)) # .gltf seeds whose buffers and images are files beside them, made self-contained (data: URIs).
if command -v python3 >/dev/null; then
  for t in gltf_import gltf_dependencies; do
    (cd "$data" && find gltf/validator gltf/khronos -name '*.gltf' -print0 |
      MAX_BYTES=$max_bytes xargs -0 python3 "$fuzz/inline_uris.py" "$corpus/$t")
  done
fi
copy "$data/hdri" exr_sky -name '*.exr'
copy "$data/dds" dds -name '*.dds'
# ktx2: no KTX2 files in the shared data; the generated seeds cover every format.

# bc6h_block: blocks taken from the BC6H DDS files (after the 148-byte DX10 header), every
# 61st block (distinct modes and partitions; the room uses nearly every mode), at most 400.
for f in "$data/dds/pillow/bc6h.dds" "$data/dds/pillow/bc6h_sf.dds" \
  "$data/dds/bcdec/test_images/lythwood_room_1k_bc6h_signed.dds"; do
  [ -f "$f" ] || continue
  base=$(basename "$f" .dds)
  size=$(stat -c %s "$f")
  blocks=$(((size - 148) / 16))
  n=0
  for ((b = 0; b < blocks && n < 400; b += 61)); do
    dd if="$f" of="$corpus/bc6h_block/${base}_$b" iflag=skip_bytes,count_bytes \
      skip=$((148 + b * 16)) count=16 status=none
    n=$((n + 1))
  done
done

chmod -R u+w "$corpus"
for t in "${targets[@]}"; do
  printf '%-18s %5d files\n' "$t" "$(find "$corpus/$t" -type f | wc -l)"
done
