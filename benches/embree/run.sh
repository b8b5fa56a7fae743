#!/bin/sh
# Side-by-side tracer benchmark: Kiln's `trace` against Embree 3 on the same triangles and rays
# (issue 13). Not run in CI.
#
#   benches/embree/run.sh [BEFORE_REV]
#
# Installs Debian's libembree-dev with apt-get if it is missing, builds the C harness next to
# this script's work folder and the `side_by_side` example of crates/trace, writes the benchmark
# input (`side_by_side dump`), then runs, alternately, three rounds of: Kiln at BEFORE_REV (when
# given), Kiln at the working tree, Embree; each on 1 and 2 threads, each run the least-CPU of 3.
# Prints a Markdown table of Mrays per CPU-second and per wall-second with the ratio to Embree
# per round, and the hits that differ between the builds.
#
# BEFORE_REV is built from `git archive` of that revision with the working tree's
# examples/side_by_side.rs copied in (the example uses only trace's public API), in a target
# folder of its own under the work folder ($KILN_BENCH_DIR, default /tmp/kiln-embree-bench);
# the working tree builds in CARGO_TARGET_DIR (default target/).
set -eu
root=$(cd "$(dirname "$0")/../.." && pwd)
work=${KILN_BENCH_DIR:-/tmp/kiln-embree-bench}
before=${1:-}
rounds=3
repeats=3
mkdir -p "$work"

if ! dpkg -s libembree-dev >/dev/null 2>&1; then
    sudo=""
    [ "$(id -u)" = 0 ] || sudo=sudo
    $sudo apt-get install -y libembree-dev >&2
fi
cc -O3 -o "$work/embree_bench" "$root/benches/embree/embree_bench.c" -lembree3 -lpthread -lm

target=${CARGO_TARGET_DIR:-$root/target}
if [ -n "$before" ]; then
    rm -rf "$work/before-src"
    mkdir -p "$work/before-src"
    git -C "$root" archive "$before" | tar -x -C "$work/before-src"
    # git archive gives the files the commit's time: older than the fingerprints a previous
    # build left in target-before, which cargo (hashing paths relative to the workspace) would
    # then take as fresh. Touching them forces the rebuild of the revision's own sources.
    find "$work/before-src" -type f -exec touch {} +
    cp "$root/crates/trace/examples/side_by_side.rs" "$work/before-src/crates/trace/examples/"
    (cd "$work/before-src" && CARGO_TARGET_DIR="$work/target-before" cargo build -q --release -p trace --example side_by_side)
    cp "$work/target-before/release/examples/side_by_side" "$work/kiln-before"
fi
(cd "$root" && CARGO_TARGET_DIR="$target" cargo build -q --release -p trace --example side_by_side)
cp "$target/release/examples/side_by_side" "$work/kiln-after"
"$work/kiln-after" dump "$work/rays.bin"

: >"$work/lines"
for round in $(seq 1 $rounds); do
    for threads in 1 2; do
        if [ -n "$before" ]; then
            "$work/kiln-before" bench "$work/rays.bin" "$threads" $repeats "$work/before.res" |
                sed "s/^kiln/$round before/" >>"$work/lines"
        fi
        "$work/kiln-after" bench "$work/rays.bin" "$threads" $repeats "$work/after.res" |
            sed "s/^kiln/$round after/" >>"$work/lines"
        "$work/embree_bench" "$work/rays.bin" "$threads" $repeats "$work/embree.res" 2>/dev/null |
            sed "s/^embree/$round embree/" >>"$work/lines"
    done
done

echo "Command: \`benches/embree/run.sh${before:+ $before}\` ($(nproc) cores; $(date -u +%Y-%m-%dT%H:%MZ))."
echo
echo "| round | query | threads | kiln Mrays/CPU-s | embree Mrays/CPU-s | kiln/embree (CPU) | kiln Mrays/s wall | embree Mrays/s wall | kiln/embree (wall) |"
echo "|---|---|---|---|---|---|---|---|---|"
# lines: ROUND WHO QUERY THREADS WALL CPU HITS
awk '
    { key = $1 " " $3 " " $4; wall[key, $2] = $5; cpu[key, $2] = $6; if (!(key in seen)) { seen[key] = 1; order[n++] = key } }
    END {
        for (i = 0; i < n; i++) {
            split(order[i], k, " ");
            for (w = 0; w < 2; w++) {
                who = w ? "after" : "before";
                if (!((order[i], who) in cpu)) continue;
                printf "| %s | %s | %s | %s: %.3f | %.3f | %.2f | %.3f | %.3f | %.2f |\n", k[1], k[2], k[3], who,
                    cpu[order[i], who], cpu[order[i], "embree"], cpu[order[i], who] / cpu[order[i], "embree"],
                    wall[order[i], who], wall[order[i], "embree"], wall[order[i], who] / wall[order[i], "embree"];
            }
        }
    }' "$work/lines"
echo
echo "Hits (last round, 2 threads):"
echo
if [ -n "$before" ]; then
    echo "- after against before: $("$work/kiln-after" compare "$work/after.res" "$work/before.res" "$work/rays.bin")"
fi
echo "- after against Embree: $("$work/kiln-after" compare "$work/after.res" "$work/embree.res" "$work/rays.bin")"
