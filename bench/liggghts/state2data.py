#!/usr/bin/python3
"""Write a siloflow state (HDF5: `bench`'s cache, a checkpoint) as a LIGGGHTS data file.

    /usr/bin/python3 bench/liggghts/state2data.py STATE.h5 OUT.data [--plate OUT.stl]

The grains (id, diameter, density, positions, velocities, spins) at full precision
(%.17g: the contacts' overlaps are ~1e-5 d), in a box of the silo's width (cylinder
radius + 0.6 d) from z = -5 d (LIGGGHTS loses what falls below it, as in.bare) to 2 d
above the highest grain. Printed on stdout: the `-var` settings of in.large for this
state (cylinder radius, data and plate files). With --plate it also writes the bottom
plate for this silo's radius (gen_plate.py: the aperture of the spec, out to 0.5 d
beyond the cylinder). LIGGGHTS starts the contacts' tangential histories at zero: the
same grains and contacts, not the same histories (for timing, not for physics).
Only 3D silos (LIGGGHTS's cylinder and plate).
"""
import argparse
import pathlib
import re
import sys

import h5py
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import gen_plate  # noqa: E402


def spec_value(toml, key):
    m = re.search(rf"^{key}\s*=\s*([-0-9.eE+]+)", toml, re.M)
    if not m:
        sys.exit(f"state2data.py: the state's spec has no {key}")
    return float(m.group(1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("state")
    ap.add_argument("out")
    ap.add_argument("--plate", help="also write the silo's bottom plate (STL) here")
    a = ap.parse_args()
    with h5py.File(a.state, "r") as f:
        raw = f["spec_toml"][0]
        toml = raw.decode() if isinstance(raw, bytes) else str(raw)
        g = {k: f["grains/" + k][:] for k in ("id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "radius", "mass")}
    if spec_value(toml, "dim") != 3:
        sys.exit("state2data.py: only 3D silos (geometry.dim = 3) have a LIGGGHTS counterpart here")
    d = spec_value(toml, "diameter")
    cyl = spec_value(toml, "silo_radius_d") * d  # the side wall's radius
    R = spec_value(toml, "aperture_radius_d") * d
    n = len(g["id"])
    rho = np.full(n, spec_value(toml, "density"))
    half = cyl + 0.6 * d
    top = float(g["z"].max()) + 2 * d
    with open(a.out, "w") as o:
        o.write(f"LIGGGHTS data file from {a.state}\n\n{n} atoms\n1 atom types\n\n")
        o.write(f"{-half:.9g} {half:.9g} xlo xhi\n{-half:.9g} {half:.9g} ylo yhi\n{-5 * d:.9g} {top:.9g} zlo zhi\n")
        o.write("\nAtoms\n\n")
        ids = g["id"].astype(np.int64) + 1  # LIGGGHTS ids start at 1
        cols = np.column_stack([2 * g["radius"], rho, g["x"], g["y"], g["z"]])
        for i, c in zip(ids, cols):
            o.write(f"{i} 1 {c[0]:.17g} {c[1]:.17g} {c[2]:.17g} {c[3]:.17g} {c[4]:.17g}\n")
        o.write("\nVelocities\n\n")
        vel = np.column_stack([g[k] for k in ("vx", "vy", "vz", "wx", "wy", "wz")])
        for i, v in zip(ids, vel):
            o.write(f"{i} " + " ".join(f"{x:.17g}" for x in v) + "\n")
    line = f"-var data {a.out} -var cyl {cyl:.9g}"
    if a.plate:
        tris, _ = gen_plate.plate_triangles(R, cyl + 0.5 * d, 48)
        gen_plate.write_stl(a.plate, tris)
        line += f" -var plate {a.plate}"
    print(f"{n} grains, cylinder radius {cyl:.6g} m, aperture {R:.6g} m, top {top:.6g} m")
    print(line)


if __name__ == "__main__":
    main()
