#!/usr/bin/python3
"""Interleaved pairs: siloflow against LIGGGHTS 3.8 on the reference silo, per core.

    /usr/bin/python3 bench/pairs.py [--pairs 5] [--steps 3000] [--threads 1 2] [--json FILE] [--siloflow BINARY]
                                    [--scalar-too] [--ceiling] [--baseline BINARY]

The reference silo (3D, H = 10 d, R = 3 d, ~20,000 grains, paper material, dt = 5e-7 s,
steadily discharging), both codes from the same grains: LIGGGHTS's cached steady state
(bench/liggghts/cache/flowing.restart, made by bench/liggghts/run.sh), which siloflow reads
as `bench --state` after in.state and dump2state.py have written it out at full
precision (made here once). With --own-state siloflow times its own prepared state
instead (`siloflow bench`'s cache), as the figures before 2026-12-17 evening did: that
state has fewer contacts (1.76 per grain against LIGGGHTS's 2.58), so less work per step.
Each pair runs, back to back, siloflow (`bench --threads T`), LIGGGHTS's bare loop
(`in.bare`: pair, cylinder, STL plate, nve/sphere; no insertion, no diagnostics) and
LIGGGHTS with re-insertion (`in.bench`), on T threads / MPI ranks, the same number of
steps; the order of the three rotates from pair to pair so that the host's drift
(2x between minutes on these machines) falls on each code alike. A figure is the ratio
within one pair; the table gives every ratio and the median. Particle-steps per second
count the timed loop only (LIGGGHTS: "Loop time"; siloflow: the timed steps), with the
grain count at the end of the loop (LIGGGHTS's bare run loses the grains that leave).

With --ceiling each one-thread pair also times the ceiling (`bench --contact-kernel`: the
pair loop with the law in SIMD lanes over a cluster in cache where every list entry
touches, contacts/s on one core) and prints, per pair, the contacts/s the whole step
resolves and the contacts/s that 3x LIGGGHTS's bare loop would need, each as a share of
that ceiling.

With --baseline each pair also times another siloflow binary (the engine before a change)
on the same grains, in the same rotation: the change's speed-up as the median of ratios
within pairs, beside both binaries' ratios to LIGGGHTS.
"""
import argparse
import json
import pathlib
import re
import statistics
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
LIG = ROOT / "bench" / "liggghts"


SILOFLOW = str(ROOT / "build" / "siloflow")


STATE = LIG / "cache" / "flowing_state.csv"


def shared_state():
    """LIGGGHTS's steady state as a siloflow state file (once)."""
    if STATE.exists() and STATE.stat().st_mtime >= (LIG / "cache" / "flowing.restart").stat().st_mtime:
        return
    r = subprocess.run(["liggghts", "-in", "in.state", "-log", "none", "-var", "in", "cache/flowing.restart",
                        "-var", "out", "cache/flowing.dump"], cwd=LIG, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit("pairs.py: LIGGGHTS in.state failed: " + (r.stdout + r.stderr).strip()[-300:])
    print(next((l for l in r.stdout.splitlines() if l.startswith("STATE")), ""), file=sys.stderr)
    subprocess.run([sys.executable, str(LIG / "dump2state.py"), str(LIG / "cache" / "flowing.dump"), str(STATE)],
                   check=True)


LAST = {}  # the last siloflow bench's whole report


def siloflow(threads, steps, own_state=False, scalar=False, binary=None):
    cmd = [binary or SILOFLOW, "bench", "--dim", "3", "--particles", "20000", "--steps", str(steps), "--threads", str(threads)]
    if scalar:
        cmd += ["--scalar"]
    if not own_state:
        cmd += ["--state", str(STATE)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit("pairs.py: siloflow bench failed: " + r.stderr.strip()[-300:])
    LAST.clear()
    LAST.update(json.loads(r.stdout.strip().splitlines()[-1]))
    return LAST["particle_steps_per_second"]


def ceiling():
    """contacts/s of the batched pair loop over a cluster in cache, one thread"""
    r = subprocess.run([SILOFLOW, "bench", "--contact-kernel"], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit("pairs.py: siloflow bench --contact-kernel failed: " + r.stderr.strip()[-300:])
    return json.loads(r.stdout.strip().splitlines()[-1])["simd_pair_loop_contacts_per_second"]


def liggghts(inp, ranks, steps):
    W = (LIG / "cache" / "flow_rate.txt").read_text().strip()
    cmd = ["liggghts", "-in", inp, "-log", "none", "-var", "in", "cache/flowing.restart", "-var", "steps", str(steps),
           "-var", "plate", "cache/plate.stl", "-var", "W0", W]
    if ranks > 1:
        cmd = ["mpirun", "--allow-run-as-root", "-np", str(ranks)] + cmd
    r = subprocess.run(cmd, cwd=LIG, capture_output=True, text=True)
    m = re.search(r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps with (\d+) atoms", r.stdout)
    if r.returncode != 0 or not m:
        sys.exit(f"pairs.py: LIGGGHTS {inp} failed: " + (r.stdout + r.stderr).strip()[-300:])
    secs, n_steps, atoms = float(m.group(1)), int(m.group(2)), int(m.group(3))
    return atoms * n_steps / secs


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--json", help="write every run here")
    ap.add_argument("--siloflow", default=SILOFLOW, help="the siloflow binary (default: build/siloflow)")
    ap.add_argument("--own-state", action="store_true",
                    help="siloflow times its own prepared state, not LIGGGHTS's grains")
    ap.add_argument("--ceiling", action="store_true",
                    help="each one-thread pair also times the contact kernel's ceiling (bench --contact-kernel)")
    ap.add_argument("--scalar-too", action="store_true",
                    help="each pair also times siloflow's scalar pair loop (bench --scalar): the SIMD law's gain")
    ap.add_argument("--baseline", help="each pair also times this siloflow binary: the change's speed-up")
    a = ap.parse_args()
    globals()["SILOFLOW"] = a.siloflow
    if not (LIG / "cache" / "flowing.restart").exists():
        sys.exit("pairs.py: no LIGGGHTS state: run `STEPS=0 REPS=0 NP_LIST= bash bench/liggghts/run.sh` first")
    if not a.own_state:
        shared_state()
    runs = []
    for t in a.threads:
        for k in range(a.pairs):
            contacts = {}

            def ours():
                v = siloflow(t, a.steps, a.own_state)
                contacts["siloflow-contacts-per-grain"] = LAST["contacts_per_grain"]
                return v
            jobs = [("siloflow", ours),
                    ("liggghts-bare", lambda: liggghts("in.bare", t, a.steps)),
                    ("liggghts-reinsert", lambda: liggghts("in.bench", t, a.steps))]
            if a.scalar_too:
                jobs.append(("siloflow-scalar", lambda: siloflow(t, a.steps, a.own_state, scalar=True)))
            if a.baseline:
                jobs.append(("siloflow-baseline", lambda: siloflow(t, a.steps, a.own_state, binary=a.baseline)))
            if a.ceiling and t == 1:
                jobs.append(("ceiling", ceiling))
            jobs = jobs[k % len(jobs):] + jobs[:k % len(jobs)]
            got = {}
            for name, f in jobs:
                got[name] = f()
                print(f"  threads {t} pair {k + 1}: {name:18s} {got[name]:.3e} particle-steps/s "
                      f"({time.strftime('%H:%M:%S')})", file=sys.stderr, flush=True)
            runs.append(dict(threads=t, pair=k + 1, **got, **contacts))
    print("| threads / ranks | siloflow / LIGGGHTS bare (each pair) | median | siloflow / LIGGGHTS with re-insertion | median | siloflow particle-steps/s (median) |")
    print("|---|---|---|---|---|---|")
    for t in a.threads:
        rs = [r for r in runs if r["threads"] == t]
        bare = [r["siloflow"] / r["liggghts-bare"] for r in rs]
        rein = [r["siloflow"] / r["liggghts-reinsert"] for r in rs]
        print(f"| {t} | {', '.join(f'{x:.2f}' for x in bare)} | **{statistics.median(bare):.2f}** | "
              f"{', '.join(f'{x:.2f}' for x in rein)} | **{statistics.median(rein):.2f}** | "
              f"{statistics.median(r['siloflow'] for r in rs):.3g} |")
    def against(t, other, what):
        """siloflow / `other` and `other` / LIGGGHTS bare, pair by pair, on t threads"""
        rs = [r for r in runs if r["threads"] == t]
        up = [r["siloflow"] / r[other] for r in rs]
        bl = [r[other] / r["liggghts-bare"] for r in rs]
        print(f"\nthreads {t}: siloflow / {what} {', '.join(f'{x:.3f}' for x in up)}, median "
              f"{statistics.median(up):.3f}; {what} / LIGGGHTS bare {', '.join(f'{x:.2f}' for x in bl)}, median "
              f"{statistics.median(bl):.2f}")
    for t in a.threads:
        if a.scalar_too:
            against(t, "siloflow-scalar", "the scalar pair loop")
        if a.baseline:
            against(t, "siloflow-baseline", f"baseline {a.baseline}")
    if a.ceiling and 1 in a.threads:
        print("\nthe ceiling, one thread (contacts/s: the batched pair loop in cache; the step: half the contacts per "
              "grain x particle-steps/s; 3x: the same for 3x LIGGGHTS's bare loop):")
        step_f, need_f = [], []
        for r in (r for r in runs if r["threads"] == 1):
            c = 0.5 * r["siloflow-contacts-per-grain"]
            step, need = c * r["siloflow"], c * 3 * r["liggghts-bare"]
            step_f.append(step / r["ceiling"])
            need_f.append(need / r["ceiling"])
            print(f"  pair {r['pair']}: ceiling {r['ceiling']:.3g}, the step {step:.3g} ({step_f[-1]:.0%}), "
                  f"3x would need {need:.3g} ({need_f[-1]:.0%})")
        print(f"  median: the step at {statistics.median(step_f):.0%} of the ceiling, 3x at "
              f"{statistics.median(need_f):.0%}")
    if len(a.threads) >= 2 and 1 in a.threads:
        one = {r["pair"]: r["siloflow"] for r in runs if r["threads"] == 1}
        for t in a.threads:
            if t == 1:
                continue
            sc = [r["siloflow"] / one[r["pair"]] for r in runs if r["threads"] == t and r["pair"] in one]
            print(f"\nsiloflow 1 -> {t} threads (pairs matched by number, minutes apart): "
                  f"{', '.join(f'{x:.2f}' for x in sc)}; median {statistics.median(sc):.2f}")
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(runs, indent=1))


if __name__ == "__main__":
    main()
