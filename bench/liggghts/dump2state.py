#!/usr/bin/env python3
"""LIGGGHTS dump (one frame, `dump custom ... id type x y z vx vy vz omegax omegay omegaz
radius`, as `write_dump` writes it) -> siloflow state CSV (x y z vx vy vz wx wy wz d id),
so `siloflow bench --state` times the very grains LIGGGHTS times.

    python3 bench/liggghts/dump2state.py DUMP OUT.csv

Errors name the file and line. Plain Python, no numpy."""
import sys

NEED = ["id", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz", "radius"]


def convert(src, dst):
    with open(src) as f:
        lines = f.read().splitlines()
    try:
        head = next(i for i, l in enumerate(lines) if l.startswith("ITEM: ATOMS"))
    except StopIteration:
        sys.exit(f"{src}: no 'ITEM: ATOMS' line: not a LIGGGHTS/LAMMPS custom dump")
    cols = lines[head].split()[2:]
    missing = [c for c in NEED if c not in cols]
    if missing:
        sys.exit(f"{src}:{head + 1}: the dump lacks the columns {' '.join(missing)} "
                 f"(write it with: write_dump all custom FILE {' '.join(NEED)})")
    at = {c: cols.index(c) for c in NEED}
    n = 0
    with open(dst, "w") as out:
        out.write("x,y,z,vx,vy,vz,wx,wy,wz,d,id\n")
        for k, l in enumerate(lines[head + 1:], start=head + 2):
            if not l.strip():
                continue
            if l.startswith("ITEM:"):
                sys.exit(f"{src}:{k}: a second frame: give a dump of one frame")
            v = l.split()
            if len(v) != len(cols):
                sys.exit(f"{src}:{k}: {len(v)} values, the header names {len(cols)}")
            g = lambda c: v[at[c]]
            out.write(",".join([g("x"), g("y"), g("z"), g("vx"), g("vy"), g("vz"), g("omegax"), g("omegay"),
                                g("omegaz"), repr(2.0 * float(g("radius"))), str(int(g("id")) - 1)]) + "\n")
            n += 1
    if n == 0:
        sys.exit(f"{src}: no atoms in the frame")
    print(f"{dst}: {n} grains")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    convert(sys.argv[1], sys.argv[2])
