#!/usr/bin/python3
"""The cost of a particle-step against N, back to back (docs/BENCHMARKS.md, "Scale").

    /usr/bin/python3 bench/scale.py [--dim 3] [--sizes 20000 100000 1000000] [--rounds 5]
                                    [--threads 1 2] [--json FILE] [--siloflow BINARY]
                                    [--variants " " " --fuse-from 0"]   (a leading space: argparse)

Each round runs `siloflow bench --dim D --particles N` for every N, back to back, in
rotating order (the host drifts by up to 2x between minutes, so only ratios within a
round are figures), on each thread count. Every N times its own prepared state (the
bench's cache; the first run of an N prepares it from a deposited packing: 18 s at 2e4
and ~40 min at 1e6 in 3D on two threads, with progress) and about the same wall time
(the steps are chosen per N). Printed per round: particle-steps/s, contacts per grain,
peak memory per grain, and the cost of a particle-step (and of a resolved contact)
relative to the smallest N; at the end the median of each ratio and its spread.
With --variants every N also runs once per variant (extra bench arguments, e.g.
"--fuse-from 0"), interleaved in the same round, and each variant's speed is given
relative to the first at the same N.
"""
import argparse
import json
import pathlib
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def bench(binary, dim, n, threads, extra=""):
    steps = max(100, int(6e7 / n))  # ~4-8 s of timed steps at 1e7 particle-steps/s
    cmd = [binary, "bench", "--dim", str(dim), "--particles", str(n), "--steps", str(steps), "--threads", str(threads)]
    cmd += extra.split()
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"scale.py: {' '.join(cmd)} failed: {(r.stdout + r.stderr).strip()[-300:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dim", type=int, default=3, choices=[2, 3])
    ap.add_argument("--sizes", type=int, nargs="+", help="grain counts (default: 2e4 1e5 1e6 in 3D, 1e4 1e5 1e6 in 2D)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--json", help="write every run's figures here")
    ap.add_argument("--siloflow", default=str(ROOT / "build" / "siloflow"))
    ap.add_argument("--variants", nargs="+", default=[""], help="extra bench arguments, one string per variant")
    a = ap.parse_args()
    sizes = sorted(a.sizes or ([20000, 100000, 1000000] if a.dim == 3 else [10000, 100000, 1000000]))
    runs = []
    V = a.variants
    for T in a.threads:
        ratios = {(v, n): ([], []) for v in V for n in sizes[1:]}
        against = {(v, n): [] for v in V[1:] for n in sizes}
        for rnd in range(a.rounds):
            order = sizes[rnd % len(sizes):] + sizes[:rnd % len(sizes)]
            got = {}
            for n in order:
                vs = V[rnd % len(V):] + V[:rnd % len(V)]
                for v in vs:
                    got[v, n] = bench(a.siloflow, a.dim, n, T, v)
            for v in V:
                base = got[v, sizes[0]]
                line = [f"T={T} round {rnd + 1}{' [' + v.strip() + ']' if v.strip() else ''}:"]
                for n in sizes:
                    g = got[v, n]
                    runs.append({"threads": T, "round": rnd + 1, "variant": v, **g})
                    line.append(f"N={n} {g['particle_steps_per_second']:.3g}/s c/g {g['contacts_per_grain']:.2f} "
                                f"{g.get('peak_bytes_per_grain', 0):.0f} B/grain")
                    if n != sizes[0]:
                        per_step = base["particle_steps_per_second"] / g["particle_steps_per_second"]
                        per_contact = per_step * base["contacts_per_grain"] / g["contacts_per_grain"]
                        ratios[v, n][0].append(per_step)
                        ratios[v, n][1].append(per_contact)
                        line.append(f"(cost x{per_step:.2f}, per contact x{per_contact:.2f})")
                    if v != V[0]:
                        against[v, n].append(g["particle_steps_per_second"] / got[V[0], n]["particle_steps_per_second"])
                print(" ".join(line), flush=True)
        for (v, n), (ps, pc) in ratios.items():
            print(f"T={T}{' [' + v.strip() + ']' if v.strip() else ''} N={n} against N={sizes[0]}: cost of a particle-step median "
                  f"x{statistics.median(ps):.2f} ({min(ps):.2f}-{max(ps):.2f}), of a resolved contact "
                  f"x{statistics.median(pc):.2f} ({min(pc):.2f}-{max(pc):.2f})", flush=True)
        for (v, n), r in against.items():
            print(f"T={T} N={n}: [{v.strip()}] / [{V[0].strip() or 'as given'}] speed {', '.join(f'{x:.2f}' for x in r)}, median "
                  f"{statistics.median(r):.2f}", flush=True)
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(runs, indent=1))


if __name__ == "__main__":
    main()
