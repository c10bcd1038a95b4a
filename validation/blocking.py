#!/usr/bin/python3
"""How long does a silo's flow remember? The blocking analysis of each run's flow rate.

    /usr/bin/python3 validation/blocking.py RECORDING.h5 [--skip 0.2] [--run ID ...]

For each run of a siloflow recording: the crossings of z = 0 per snapshot interval,
after the first SKIP seconds of discharge, averaged in blocks of 1, 2, 4, ... snapshots;
the standard error of the mean flow rate estimated from the scatter of the block means,
against the block length. For uncorrelated snapshots it is flat; it grows while the
blocks are shorter than the correlation time, and levels off once they are longer.
The plateau is the true error, and where it begins is the shortest batch length
(binning.min_batch_time) that gives batch-means errors that are right. Also prints the
integrated correlation time estimated from the plateau, tau = (SE_plateau / SE_1)^2 / 2
snapshot intervals.
"""
import argparse

import h5py
import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("recording")
    ap.add_argument("--skip", type=float, default=0.2, help="seconds after the opening left out")
    ap.add_argument("--run", action="append", help="only these run ids")
    a = ap.parse_args()
    with h5py.File(a.recording, "r", swmr=True) as f:
        for rid in f["runs"]:
            if a.run and rid not in a.run:
                continue
            g = f["runs"][rid]
            if "crossed" not in g:
                continue
            t = g["discharge_time"][:]
            c = g["crossed"][:].astype(float)
            keep = t > a.skip
            t, c = t[keep], c[keep]
            if len(c) < 16:
                print(f"{rid}: {len(c)} snapshots after {a.skip} s, too few")
                continue
            dt = float(np.median(np.diff(t)))
            mean = c.mean()
            cells = []
            se = []
            b = 1
            while len(c) // b >= 8:
                nb = len(c) // b
                bm = c[: nb * b].reshape(nb, b).mean(axis=1)
                se.append(bm.std(ddof=1) / np.sqrt(nb) / mean)
                cells.append(f"{b * dt:.3g} s: {100 * se[-1]:.2f}%")
                b *= 2
            tau = 0.5 * (max(se) / se[0]) ** 2 * dt
            print(f"{rid}: {len(c)} snapshots ({len(c) * dt:.2f} s), W = {mean / dt:.0f} grains/s; "
                  f"rel. error of W by block length: {', '.join(cells)}; tau_int >= {tau:.3f} s")


if __name__ == "__main__":
    main()
