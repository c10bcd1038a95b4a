#!/usr/bin/python3
"""The cost of a particle-step against N for siloflow and for LIGGGHTS, on the same grains.

    /usr/bin/python3 bench/liggghts_scale.py [--sizes 20000 100000 1000000] [--rounds 4]
                                             [--threads 1] [--json FILE] [--siloflow BINARY]

For every N, siloflow's prepared 3D bench state (its cache; `siloflow bench` prepares
one when there is none: ~40 min at 1e6) is written as a LIGGGHTS data file
(bench/liggghts/state2data.py, cached in bench/liggghts/cache/ until the state changes)
and both codes time it:
`siloflow bench --particles N` and LIGGGHTS's bare loop (bench/liggghts/in.large: the
pair loop, the cylinder of that silo's radius, the STL plate, nve/sphere; no
re-insertion, no diagnostics), the same number of steps, on T threads / MPI ranks. In
each round the runs go back to back, both codes for one N; the order of the N rotates
and each N's first code alternates from round to round, so with an even number of
rounds each code goes first equally often (the host drifts by 2x between minutes: only
ratios within a round are figures). Printed per round: both codes' particle-steps/s and their ratio; at
the end, per N, the median ratio and each code's cost of a particle-step relative to its
own at the smallest N (median of the rounds, with the spread).

LIGGGHTS starts every contact's tangential history at zero (a data file holds none):
the same grains and contacts, not the same histories, a difference of timing only.
"""
import argparse
import json
import pathlib
import re
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
LIG = ROOT / "bench" / "liggghts"


def run(cmd, cwd=None):
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if r.returncode != 0:
        sys.exit(f"liggghts_scale.py: {' '.join(map(str, cmd))} failed: {(r.stdout + r.stderr).strip()[-400:]}")
    return r


def steps_for(n):
    return max(60, int(6e7 / n))  # ~4-8 s of siloflow's timed steps at 1e7 particle-steps/s


def prepare(binary, n):
    """siloflow's cached state for N (prepared when missing) and its LIGGGHTS data file."""
    r = run([binary, "bench", "--dim", "3", "--particles", str(n), "--steps", "1", "--threads", "2"])
    m = re.search(r"(/\S+\.h5)", r.stderr)
    if not m:
        sys.exit(f"liggghts_scale.py: `siloflow bench --particles {n}` named no cached state (is --cache off?)")
    state = pathlib.Path(m.group(1))
    data, plate = LIG / "cache" / f"large_{n}.data", LIG / "cache" / f"plate_{n}.stl"
    settings = LIG / "cache" / f"large_{n}.vars"  # in.large's -var settings, as state2data.py printed them
    if not all(f.exists() and f.stat().st_mtime > state.stat().st_mtime for f in (data, plate, settings)):
        (LIG / "cache").mkdir(exist_ok=True)
        out = run(["/usr/bin/python3", str(LIG / "state2data.py"), str(state), str(data), "--plate", str(plate)])
        settings.write_text(out.stdout.strip().splitlines()[-1])
    return settings.read_text().split()


def siloflow(binary, n, threads):
    r = run([binary, "bench", "--dim", "3", "--particles", str(n), "--steps", str(steps_for(n)), "--threads",
             str(threads)])
    j = json.loads(r.stdout.strip().splitlines()[-1])
    return j["particle_steps_per_second"], j["contacts_per_grain"]


def liggghts(vars_, n, ranks):
    cmd = ["liggghts", "-in", "in.large", "-log", "none", *vars_, "-var", "steps", str(steps_for(n))]
    if ranks > 1:
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(ranks)] + cmd
    r = run(cmd, cwd=LIG)
    m = re.search(r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps with (\d+) atoms", r.stdout)
    if not m:
        sys.exit(f"liggghts_scale.py: no loop time in LIGGGHTS's output: {r.stdout[-400:]}")
    secs, steps, atoms = float(m.group(1)), int(m.group(2)), int(m.group(3))
    return atoms * steps / secs


def spread(v):
    return f"{statistics.median(v):.2f} ({min(v):.2f}-{max(v):.2f})"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20000, 100000, 1000000])
    ap.add_argument("--rounds", type=int, default=4, help="rounds (even: each code goes first equally often)")
    ap.add_argument("--threads", type=int, default=1, help="siloflow threads and LIGGGHTS MPI ranks")
    ap.add_argument("--json", help="write every run's figures here")
    ap.add_argument("--siloflow", default=str(ROOT / "build" / "siloflow"))
    a = ap.parse_args()
    sizes = sorted(a.sizes)
    vars_ = {}
    for n in sizes:
        vars_[n] = prepare(a.siloflow, n)
        print(f"N = {n}: state ready, LIGGGHTS {' '.join(vars_[n])}", flush=True)
    rounds = []
    for rnd in range(a.rounds):
        got = {}
        for n in sizes[rnd % len(sizes):] + sizes[:rnd % len(sizes)]:
            first_ours = (rnd + sizes.index(n)) % 2 == 0  # each N alternates which code goes first
            ours = lig = cpg = None
            for which in ("siloflow", "liggghts") if first_ours else ("liggghts", "siloflow"):
                if which == "siloflow":
                    ours, cpg = siloflow(a.siloflow, n, a.threads)
                else:
                    lig = liggghts(vars_[n], n, a.threads)
            got[n] = {"siloflow": ours, "liggghts": lig, "contacts_per_grain": cpg}
            print(f"round {rnd + 1} N = {n:8d}: siloflow {ours:.3e}  LIGGGHTS {lig:.3e} particle-steps/s  "
                  f"ratio {ours / lig:.2f}", flush=True)
        rounds.append(got)
    base = sizes[0]
    print(f"\n| N | siloflow / LIGGGHTS (median, spread) | siloflow's cost against N = {base} | LIGGGHTS's |")
    print("|---|---|---|---|")
    for n in sizes:
        ratio = [r[n]["siloflow"] / r[n]["liggghts"] for r in rounds]
        ours = [r[base]["siloflow"] / r[n]["siloflow"] for r in rounds]
        theirs = [r[base]["liggghts"] / r[n]["liggghts"] for r in rounds]
        print(f"| {n} | {spread(ratio)} | {spread(ours)} | {spread(theirs)} |")
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps({"threads": a.threads, "rounds": rounds}, indent=1))


if __name__ == "__main__":
    main()
