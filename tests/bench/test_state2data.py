#!/usr/bin/python3
"""bench/liggghts/state2data.py + in.large against real LIGGGHTS (Debian's liggghts 3.8).

A small 3D bench state from `siloflow bench` (2,000 grains, its own preparation) is
written as a LIGGGHTS data file and run for one step with in.large. LIGGGHTS must read
every grain and, building its neighbour list from the positions and radii in the file,
find the number of pairs that these positions give directly (|x_i - x_j| < r_i + r_j +
0.2 d, LIGGGHTS's skin), counted here by brute force: a wrong unit, radius, axis or
box makes the counts differ, and grains outside the box are rejected by read_data.
Skips (exit 77) where LIGGGHTS is not installed.

    test_state2data.py SILOFLOW_BINARY WORK_DIR
"""
import pathlib
import re
import shutil
import subprocess
import sys

import h5py
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent.parent
LIG = ROOT / "bench" / "liggghts"


def main():
    binary, work = sys.argv[1], pathlib.Path(sys.argv[2])
    if shutil.which("liggghts") is None:
        print("LIGGGHTS is not installed (apt-get install -y liggghts): skipped")
        return 77
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    r = subprocess.run([binary, "bench", "--dim", "3", "--particles", "2000", "--steps", "1", "--threads", "1",
                        "--cache", str(work)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-500:]
    state = next(work.glob("*.h5"))
    data, plate = work / "s.data", work / "plate.stl"
    r = subprocess.run(["/usr/bin/python3", str(LIG / "state2data.py"), str(state), str(data), "--plate", str(plate)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-500:]
    settings = r.stdout.strip().splitlines()[-1].split()
    r = subprocess.run(["liggghts", "-in", "in.large", "-log", "none", *settings, "-var", "steps", "1"],
                       capture_output=True, text=True, cwd=LIG)
    assert r.returncode == 0, (r.stdout + r.stderr)[-800:]
    with h5py.File(state, "r") as f:
        x = np.column_stack([f["grains/" + c][:] for c in "xyz"])
        rad = f["grains/radius"][:]
    n = len(rad)
    m = re.search(r"Loop time of \S+ on \d+ procs for 1 steps with (\d+) atoms", r.stdout)
    assert m and int(m.group(1)) == n, f"LIGGGHTS holds {m and m.group(1)} grains, the state {n}"
    # LIGGGHTS builds its list before the step: the positions of the file
    skin = 0.2 * 2 * rad.max()
    pairs = 0
    for i in range(n - 1):
        d = np.linalg.norm(x[i + 1:] - x[i], axis=1)
        pairs += int(np.sum(d < rad[i] + rad[i + 1:] + skin))
    got = int(re.search(r"Total # of neighbors = (\d+)", r.stdout).group(1))
    assert got == pairs, f"LIGGGHTS lists {got} pairs, the positions give {pairs}"
    print(f"{n} grains read; LIGGGHTS lists {got} neighbour pairs, as the positions give")
    return 0


if __name__ == "__main__":
    sys.exit(main())
