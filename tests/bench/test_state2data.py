#!/usr/bin/python3
"""bench/liggghts/state2data.py + in.large against real LIGGGHTS (Debian's liggghts 3.8).

A small 3D bench state from `siloflow bench` (2,000 grains, its own preparation) is
written as a LIGGGHTS data file and set up (`run 0`) with in.large, which it includes;
LIGGGHTS then dumps its atoms. Each grain as LIGGGHTS holds it (by id) must be the
state's, exactly: radius, density, position, velocity and spin (the file is written at
%.17g, which reads back to the same doubles). The cylinder radius state2data.py gives
in.large must be the spec's, and LIGGGHTS's neighbour list, built from the file, must
hold exactly the pairs the positions give (|x_i - x_j| < r_i + r_j + skin, skin 0.2 d),
counted here by brute force. Skips (exit 77) where LIGGGHTS is not installed.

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
    dump = work / "atoms.dump"
    (work / "test.in").write_text(
        "include in.large\n"
        f"write_dump all custom {dump} id radius density x y z vx vy vz omegax omegay omegaz "
        'modify format "%d' + " %.17g" * 11 + '"\n')
    r = subprocess.run(["liggghts", "-in", str(work / "test.in"), "-log", "none", *settings, "-var", "steps", "0"],
                       capture_output=True, text=True, cwd=LIG)
    assert r.returncode == 0, (r.stdout + r.stderr)[-800:]
    with h5py.File(state, "r") as f:
        raw = f["spec_toml"][0]
        toml = raw.decode() if isinstance(raw, bytes) else str(raw)
        g = {k: f["grains/" + k][:] for k in ("id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "radius")}
    n = len(g["id"])
    spec = {k: float(re.search(rf"^{k}\s*=\s*(\S+)", toml, re.M).group(1)) for k in ("diameter", "silo_radius_d",
                                                                                  "density")}
    cyl = float(settings[settings.index("cyl") + 1])
    want = spec["silo_radius_d"] * spec["diameter"]
    assert abs(cyl - want) < 1e-8 * want, f"in.large's cylinder radius {cyl} m, the spec's {want} m"
    # the grains as LIGGGHTS holds them, by id (LIGGGHTS's ids are siloflow's + 1)
    lines = dump.read_text().splitlines()
    at = lines.index(next(t for t in lines if t.startswith("ITEM: ATOMS")))
    held = np.array([[float(v) for v in t.split()] for t in lines[at + 1:]])
    assert len(held) == n, f"LIGGGHTS holds {len(held)} grains, the state {n}"
    held = held[np.argsort(held[:, 0])]
    order = np.argsort(g["id"])
    assert np.array_equal(held[:, 0], g["id"][order] + 1), "LIGGGHTS's ids are not the state's + 1"
    cols = {"radius": 1, "x": 3, "y": 4, "z": 5, "vx": 6, "vy": 7, "vz": 8, "wx": 9, "wy": 10, "wz": 11}
    for k, c in cols.items():
        assert np.array_equal(held[:, c], g[k][order]), f"{k} differs between LIGGGHTS and the state"
    assert np.all(held[:, 2] == spec["density"]), "LIGGGHTS's densities are not the spec's"
    assert np.any(held[:, 6:12] != 0.0), "the state's grains are all at rest: velocities not tested"
    x = np.column_stack([g[c] for c in "xyz"])
    rad = g["radius"]
    skin = 0.2 * spec["diameter"]  # LIGGGHTS's `neighbor 0.0002 bin` (setup.liggghts)
    pairs = 0
    for i in range(n - 1):
        d = np.linalg.norm(x[i + 1:] - x[i], axis=1)
        pairs += int(np.sum(d < rad[i] + rad[i + 1:] + skin))
    got = int(re.search(r"Total # of neighbors = (\d+)", r.stdout).group(1))
    assert got == pairs, f"LIGGGHTS lists {got} pairs, the positions give {pairs}"
    print(f"{n} grains read as in the state (radius, density, position, velocity, spin); "
          f"LIGGGHTS lists {got} neighbour pairs, as the positions give")
    return 0


if __name__ == "__main__":
    sys.exit(main())
