#!/usr/bin/python3
"""Write the bottom plate of the reference silo as an ASCII STL.

The plate lies in the plane z = 0: an annulus from the aperture radius R
(the hole, centred on the silo axis) out to R_OUT, a little beyond the
cylinder wall at H, so no particle can reach its outer edge.  The hole is a
regular polygon with NSEG vertices on the circle of radius R (inscribed; the
mid-edge radius is R cos(pi/NSEG)).  Between the hole and the outer edge the
annulus is cut into rings (radii RINGS) of NSEG quads, two triangles each.
Normals point up (+z), towards the particles.

Units: metres (the LIGGGHTS input reads it without `scale`).

With --closed the hole is capped by a fan of NSEG triangles from the axis
(same rim vertices): the closed plate used while the silo is filled.

Usage: /usr/bin/python3 gen_plate.py [OUT.stl] [--R 0.003] [--rout 0.0105] [--nseg 48] [--closed]
"""
import argparse
import numpy as np


def plate_triangles(R, r_out, nseg, rings=None, closed=False):
    if rings is None:
        # ring radii grow roughly geometrically so the quads stay near square
        # close to the hole and coarsen outwards (few triangles in all)
        rings = [R]
        while rings[-1] < r_out - 1e-12:
            step = max(rings[-1] * 2 * np.pi / nseg * 2.5, 0.3 * R)
            rings.append(min(rings[-1] + step, r_out))
    rings = np.asarray(rings)
    phi = 2 * np.pi * np.arange(nseg) / nseg
    tris = []
    for k in range(len(rings) - 1):
        r0, r1 = rings[k], rings[k + 1]
        for i in range(nseg):
            j = (i + 1) % nseg
            a = (r0 * np.cos(phi[i]), r0 * np.sin(phi[i]), 0.0)
            b = (r1 * np.cos(phi[i]), r1 * np.sin(phi[i]), 0.0)
            c = (r1 * np.cos(phi[j]), r1 * np.sin(phi[j]), 0.0)
            e = (r0 * np.cos(phi[j]), r0 * np.sin(phi[j]), 0.0)
            # counter-clockwise seen from +z -> normal +z
            tris.append((a, b, c))
            tris.append((a, c, e))
    if closed:
        # cap the hole with a fan from the axis: same rim vertices, so the
        # closed plate is the open one plus the hole
        for i in range(nseg):
            j = (i + 1) % nseg
            a = (R * np.cos(phi[i]), R * np.sin(phi[i]), 0.0)
            e = (R * np.cos(phi[j]), R * np.sin(phi[j]), 0.0)
            tris.append(((0.0, 0.0, 0.0), a, e))
    return np.asarray(tris), rings


def write_stl(path, tris, name="plate"):
    with open(path, "w") as f:
        f.write(f"solid {name}\n")
        for t in tris:
            n = np.cross(t[1] - t[0], t[2] - t[0])
            n = n / np.linalg.norm(n)
            f.write(f"  facet normal {n[0]:.6e} {n[1]:.6e} {n[2]:.6e}\n    outer loop\n")
            for v in t:
                f.write(f"      vertex {v[0]:.9e} {v[1]:.9e} {v[2]:.9e}\n")
            f.write("    endloop\n  endfacet\n")
        f.write(f"endsolid {name}\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", default="plate.stl")
    ap.add_argument("--R", type=float, default=0.003, help="aperture radius [m] (3 d)")
    ap.add_argument("--rout", type=float, default=0.0105, help="outer radius [m] (> H = 0.010)")
    ap.add_argument("--nseg", type=int, default=48, help="polygon segments of the hole")
    ap.add_argument("--closed", action="store_true",
                    help="also cap the hole (the closed plate used while filling)")
    a = ap.parse_args()
    tris, rings = plate_triangles(a.R, a.rout, a.nseg, closed=a.closed)
    write_stl(a.out, tris)
    print(f"{a.out}: {len(tris)} triangles{' (hole capped)' if a.closed else ''}, hole radius {a.R} m "
          f"(mid-edge {a.R*np.cos(np.pi/a.nseg):.6g} m), ring radii {np.round(rings, 6).tolist()}")


if __name__ == "__main__":
    main()
