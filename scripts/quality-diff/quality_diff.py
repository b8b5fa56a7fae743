#!/usr/bin/env python3
"""Compares the markdown tables of two QUALITY.md files cell by cell, leaving out the columns
that are timings (headers naming ms, seconds, time, s/voxel, per second or MB), which move with
the machine's load. Prints each differing cell and the counts; exit status 1 when a cell other
than a timing differs, or the tables' headers differ.

    python3 scripts/quality-diff/quality_diff.py crates/X/QUALITY.md /tmp/new.md

Used to show that a change moved no number of a crate's generated tables: regenerate the file
into /tmp with the command at its top, then compare.
"""

import re
import sys

TIMING = re.compile(r"\bms\b|seconds|\bs\)|time|Mtexel|per s|/s|MB|us/voxel|\bs$", re.I)


def tables(path):
    out, cur = [], None
    for line in open(path, encoding="utf-8"):
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if cur is None:
                cur = {"head": cells, "rows": []}
                out.append(cur)
            elif not set("".join(cells)) <= set("-: "):
                cur["rows"].append(cells)
        else:
            cur = None
    return out


def main():
    if len(sys.argv) != 3:
        print(__doc__.strip().splitlines()[0])
        return 2
    a, b = tables(sys.argv[1]), tables(sys.argv[2])
    print(f"{len(a)} and {len(b)} tables")
    same = diff = 0
    bad = len(a) != len(b)
    for ta, tb in zip(a, b):
        if ta["head"] != tb["head"]:
            print("headers differ:", ta["head"], tb["head"])
            bad = True
            continue
        skip = {i for i, h in enumerate(ta["head"]) if TIMING.search(h)}
        if len(ta["rows"]) != len(tb["rows"]):
            print(f"row counts differ: {len(ta['rows'])} and {len(tb['rows'])}")
            bad = True
        for ra, rb in zip(ta["rows"], tb["rows"]):
            for i, (x, y) in enumerate(zip(ra, rb)):
                if i in skip:
                    continue
                if x == y:
                    same += 1
                else:
                    diff += 1
                    print(f"differs: {ta['head'][i]} (row {ra[0]}): {x} -> {y}")
    print(f"same {same}, differ {diff} (timing columns left out)")
    return 1 if bad or diff else 0


if __name__ == "__main__":
    sys.exit(main())
