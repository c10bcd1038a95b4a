#!/usr/bin/python3
"""Where does a silo's weight go? The vertical force the packing carries across
horizontal planes, against the weight of the grains above them (Janssen's test), and the
normal force on the side walls and the floor, from a recording's snapshots.

    /usr/bin/python3 validation/stress_profile.py RECORDING.h5 [--run ID] [--from 0.6] [--snapshots 20]
        [--step-d 10] [--json FILE]

Forces are recomputed from the grains' overlaps with the engine's normal law, the
elastic part only: F_n = 4/3 Y* sqrt(R*) delta^(3/2), Y* = E / (2 (1 - nu^2)) for two
grains of the run's material ([material] and [wall] of its config), R* = r_i r_j /
(r_i + r_j) (a wall: R* = r). Tangential (friction) forces depend on each contact's
history, which a snapshot does not hold, so the force carried across a plane is the
sum of |n_z| F_n over the contacts whose branch crosses it: its normal part, exact for
frictionless grains (the tangential part can add or take away; near the top of a
packing under the rain of re-inserted grains the normal part exceeds the weight above). Averaged over SNAPSHOTS snapshots from FROM seconds after the
opening. Printed per plane z (in d): the force carried, the weight above, their ratio
(about 1: the walls carry nothing; falling with depth: Janssen screening), the wall's normal
force per unit height, and at the bottom the floor's force. Quasi-2D runs only.
"""
import argparse
import json
import math
import sys
import tomllib

import h5py
import numpy as np
from scipy.spatial import cKDTree


def column(run, name, off, n):
    return np.asarray(run[name][off:off + n]).reshape(-1)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("recording")
    ap.add_argument("--run")
    ap.add_argument("--from", dest="t_from", type=float, default=0.6)
    ap.add_argument("--snapshots", type=int, default=20)
    ap.add_argument("--step-d", type=float, default=10.0)
    ap.add_argument("--json")
    a = ap.parse_args()
    with h5py.File(a.recording, "r", swmr=True) as f:
        runs = f["runs"]
        run = runs[a.run] if a.run else next(iter(runs.values()))
        run_id = str(run.attrs["run_id"])
        if int(run.attrs["dim"]) != 2:
            sys.exit("stress_profile.py: quasi-2D runs only")
        cfg = run["config_toml"][()]
        cfg = cfg.decode() if isinstance(cfg, bytes) else str(cfg)
        d, H, rho, g = (float(run.attrs[k]) for k in ("d", "silo_radius", "density", "gravity"))
        conf = tomllib.loads(cfg)
        E, nu = float(conf["material"]["youngs_modulus"]), float(conf["material"]["poisson"])
        Ew = float(conf.get("wall", {}).get("youngs_modulus", E))
        nuw = float(conf.get("wall", {}).get("poisson", nu))
        Y = 1.0 / (2 * (1 - nu * nu) / E)
        Yw = 1.0 / ((1 - nu * nu) / E + (1 - nuw * nuw) / Ew)
        seq = np.asarray(run["seq"][:]).reshape(-1)
        n_rec = int((seq != np.iinfo(np.uint64).max).sum())
        t = np.asarray(run["discharge_time"][:n_rec]).reshape(-1)
        picks = [i for i in range(n_rec) if t[i] >= a.t_from][: a.snapshots]
        if not picks:
            sys.exit(f"stress_profile.py: no snapshot at or after {a.t_from} s (the run has {t[-1]:.3f} s)")
        top = 0.0
        acc = None
        for i in picks:
            off, n = int(run["offset"][i]), int(run["count"][i])
            x, z = column(run, "x", off, n), column(run, "z", off, n)
            r = column(run, "radius", off, n) if "radius" in run else np.full(n, d / 2)
            m = rho * math.pi / 6 * (2 * r) ** 3
            inside = z > 0
            top = max(top, float(np.percentile(z[inside], 99)))
            planes = np.arange(a.step_d, np.percentile(z[inside], 99) / d, a.step_d) * d
            pts = np.column_stack([x, z])
            pairs = cKDTree(pts).query_pairs(2 * r.max(), output_type="ndarray")
            i0, i1 = pairs[:, 0], pairs[:, 1]
            dx, dz = x[i1] - x[i0], z[i1] - z[i0]
            dist = np.hypot(dx, dz)
            delta = r[i0] + r[i1] - dist
            c = delta > 0
            i0, i1, dz, dist, delta = i0[c], i1[c], dz[c], dist[c], delta[c]
            Rs = r[i0] * r[i1] / (r[i0] + r[i1])
            Fn = 4.0 / 3.0 * Y * np.sqrt(Rs) * delta ** 1.5
            fz = Fn * np.abs(dz) / dist
            lo, hi = np.minimum(z[i0], z[i1]), np.maximum(z[i0], z[i1])
            carried = np.array([fz[(lo < p) & (hi > p)].sum() for p in planes])
            weight = np.array([(m[z > p]).sum() * g for p in planes])
            # side walls: x = +-H; normal force per plane band (between consecutive planes)
            dw = r - (H - np.abs(x))
            w = dw > 0
            Fw = 4.0 / 3.0 * Yw * np.sqrt(r[w]) * dw[w] ** 1.5
            edges = np.concatenate([[0.0], planes])
            wall = np.array([Fw[(z[w] >= lo_) & (z[w] < hi_)].sum() / (hi_ - lo_)
                             for lo_, hi_ in zip(edges[:-1], edges[1:])])
            # floor: grains over the plate touching z = 0
            df = r - z
            fl = (df > 0) & (z > 0) & (np.abs(x) >= float(run.attrs["aperture_radius"]))  # not the grains leaving below
            floor = (4.0 / 3.0 * Yw * np.sqrt(r[fl]) * df[fl] ** 1.5).sum()
            cur = {"planes": planes, "carried": carried, "weight": weight, "wall": wall, "floor": floor,
                   "total_weight": m[inside].sum() * g}
            if acc is None:
                acc = {k: [] for k in cur}
            for key, v in cur.items():
                acc[key].append(v)
        k = min(len(p) for p in acc["planes"])
        mean = {key: np.mean([np.atleast_1d(v)[:k] if np.ndim(v) else v for v in vals], axis=0)
                for key, vals in acc.items()}
    print(f"# {a.recording}: run {run_id}, {len(picks)} snapshots from {t[picks[0]]:.3f} s, "
          f"packing top ~{top / d:.0f} d, width {2 * H / d:.0f} d")
    print(f"# floor (outside the aperture): {mean['floor']:.4g} N against the weight of all grains in the silo "
          f"{mean['total_weight']:.4g} N (ratio {mean['floor'] / mean['total_weight']:.3f})")
    print("| z [d] | force carried across z [N] | weight above z [N] | ratio | side-wall normal force per height below z [N/m] |")
    print("|---|---|---|---|---|")
    for p, c_, w_, wall in zip(mean["planes"], mean["carried"], mean["weight"], mean["wall"]):
        print(f"| {p / d:.0f} | {c_:.4g} | {w_:.4g} | {c_ / w_ if w_ > 0 else float('nan'):.3f} | {wall:.4g} |")
    if a.json:
        with open(a.json, "w") as out:
            json.dump({k: (v.tolist() if isinstance(v, np.ndarray) else float(v)) for k, v in mean.items()}, out,
                      indent=1)


if __name__ == "__main__":
    main()
