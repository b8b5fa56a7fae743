#!/bin/sh
# A/B timing of whole bakes: each binary bakes LEVEL in turn, ROUNDS times alternately (so that
# the load of this shared machine falls on both alike), each time with a fresh cache and output
# folder, and prints per run the wall, user and system seconds and peak RSS (GNU time), then a
# digest of every DDS and EXR the bake wrote (equal digests: the same output files).
#
#   scripts/ab-bake/run.sh LEVEL PRESET ROUNDS KILN_BINARY...
#
# e.g. scripts/ab-bake/run.sh /work/lv/engine/2CylinderEngine.gltf preview 3 /tmp/kiln-before \
#      target/release/kiln
# Needs /usr/bin/time (Debian's `time`). Outputs go to ${AB_DIR:-/tmp/ab-bake}/<binary name>.
set -eu
level=$1
preset=$2
rounds=$3
shift 3
work=${AB_DIR:-/tmp/ab-bake}
mkdir -p "$work"
for r in $(seq 1 "$rounds"); do
    for bin in "$@"; do
        name=$(basename "$(dirname "$bin")")-$(basename "$bin")
        out=$work/$name/out
        cache=$work/$name/cache
        rm -rf "$out" "$cache"
        /usr/bin/time -f "round $r $bin: %e s wall, %U s user, %S s sys, %M KB peak" \
            "$bin" bake "$level" -o "$out" --cache "$cache" --preset "$preset" --threads 2 \
            2>&1 >/dev/null | grep '^round '
        digest=$(cd "$out" && find . -name '*.dds' -o -name '*.exr' | sort | xargs sha256sum \
            | sha256sum | cut -c1-16)
        echo "round $r $bin: outputs $digest"
    done
done
