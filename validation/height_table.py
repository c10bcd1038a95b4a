#!/usr/bin/python3
"""The fill-height series (validation/height-series.sh): per variant, the packing's
height and v_z(0,0) and W in windows of time after the opening, each window analysed
from the recording by `siloflow analyze` (binning.transient_time / binning.end_time).

    /usr/bin/python3 validation/height_table.py OUT [--windows 0.2,0.6 0.6,1.0 1.0,1.5]
        [--siloflow build/siloflow] [--json FILE]

OUT holds one finished one-run study per variant (OUT/NAME/recording.h5). The height
printed is that of the packing at the opening: the 99th percentile of the grains' z in
the first snapshot, in mean diameters. A drift of v_z(0,0) or W from window to window
says the flow had not yet reached its steady state; a difference between variants
within one window says the fill height changes the steady flow.
"""
import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import tomllib

import h5py
import numpy as np


def analyse(siloflow, recording, t0, t1):
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [siloflow, "analyze", "--from", str(recording), "--out", tmp, "--set", "analyze.plots=false",
               "--set", f"binning.transient_time={t0}", "--set", f"binning.end_time={t1}",
               "--set", "binning.min_batch_time=0.1"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"height_table.py: {' '.join(cmd)} failed: {r.stderr.strip().splitlines()[-1:]}")
        return json.loads((pathlib.Path(tmp) / "report.json").read_text())["runs"][0]


def packing(recording):
    with h5py.File(recording, "r", swmr=True) as f:
        run = next(iter(f["runs"].values()))
        d = float(run.attrs["d"])
        off, n = int(run["offset"][0]), int(run["count"][0])
        z = np.asarray(run["z"][off:off + n]).reshape(-1)
        cfg = run["config_toml"][()]
        cfg = cfg.decode() if isinstance(cfg, bytes) else str(cfg)
        mu_wall = tomllib.loads(cfg).get("wall", {}).get("friction")
        return int(run.attrs["particles"]), float(np.percentile(z, 99)) / d, mu_wall


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--windows", nargs="+", default=["0.2,0.6", "0.6,1.0", "1.0,1.5"])
    ap.add_argument("--siloflow", default=str(pathlib.Path(__file__).resolve().parent.parent / "build/siloflow"))
    ap.add_argument("--json")
    a = ap.parse_args()
    windows = [tuple(float(x) for x in w.split(",")) for w in a.windows]
    rows = []
    for rec in sorted(pathlib.Path(a.out).glob("*/recording.h5")):
        n, height, mu = packing(rec)
        row = {"variant": rec.parent.name, "grains": n, "height_d": height, "wall_friction": mu, "windows": []}
        for t0, t1 in windows:
            r = analyse(a.siloflow, rec, t0, t1)
            row["windows"].append({"t0": t0, "t1": t1, "v0": r["v0"], "v0_err": r["v0_err"], "W": r["W"],
                                   "W_err": r["W_err"], "averaged_time": r["averaged_time"]})
        rows.append(row)
    rows.sort(key=lambda r: (r["wall_friction"] or 0, r["height_d"]))
    head = "| variant | walls mu | grains | height [d] | " + " | ".join(
        f"v_z(0,0) {t0:g}-{t1:g} s | W {t0:g}-{t1:g} s [g/s]" for t0, t1 in windows) + " |"
    print(head)
    print("|" + "---|" * (4 + 2 * len(windows)))
    for r in rows:
        cells = [r["variant"], f"{r['wall_friction']:g}" if r["wall_friction"] is not None else "?", str(r["grains"]),
                 f"{r['height_d']:.0f}"]
        for w in r["windows"]:
            if w["v0"] is None or w["W"] is None:  # a window the run has not reached (still running)
                cells += ["n/a", "n/a"]
                continue
            short = (w["averaged_time"] or 0) < 0.9 * (w["t1"] - w["t0"])
            cells.append(f"{w['v0']:.4f} ± {w['v0_err']:.4f}" + (" (short)" if short else ""))
            cells.append(f"{1e3 * w['W']:.3f} ± {1e3 * w['W_err']:.3f}")
        print("| " + " | ".join(cells) + " |")
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
