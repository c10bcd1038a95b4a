#!/usr/bin/python3
"""The cost of a particle-step against N, back to back (docs/BENCHMARKS.md, "Scale").

    /usr/bin/python3 bench/scale.py [--dim 3] [--sizes 20000 100000 1000000] [--rounds 5]
                                    [--threads 1 2] [--json FILE] [--siloflow BINARY]
                                    [--variants " " " --fuse-from 0"]   (a leading space: argparse)
                                    [--ceiling]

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
With --ceiling every N also times the contact kernel alone on an FCC cluster of N grains
(`siloflow bench --contact-kernel --cluster N --prefetch-from 0`: Morton-ordered as the
step's grains, every list entry a contact, prefetched at every N so that only the size
changes from N to N), right after the step, on one thread (the variants' arguments are not
passed to it). Printed: the ceiling's contacts/s, its own cost against the smallest N
(what leaving the caches costs the kernel alone) and the step's contacts/s per thread as a
share of it; at the end the step's rise per contact against the ceiling's, the part of the
rise that is the step's own.
"""
import argparse
import json
import pathlib
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def run_json(cmd):
    """Runs `siloflow bench ...` and returns the JSON line it prints last."""
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"scale.py: {' '.join(cmd)} failed: {(r.stdout + r.stderr).strip()[-300:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def bench(binary, dim, n, threads, extra=""):
    steps = max(100, int(6e7 / n))  # ~4-8 s of timed steps at 1e7 particle-steps/s
    cmd = [binary, "bench", "--dim", str(dim), "--particles", str(n), "--steps", str(steps), "--threads", str(threads)]
    return run_json(cmd + extra.split())


def ceiling(binary, n):
    return run_json([binary, "bench", "--contact-kernel", "--cluster", str(n), "--prefetch-from", "0"])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dim", type=int, default=3, choices=[2, 3])
    ap.add_argument("--sizes", type=int, nargs="+", help="grain counts (default: 2e4 1e5 1e6 in 3D, 1e4 1e5 1e6 in 2D)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--json", help="write every run's figures here")
    ap.add_argument("--siloflow", default=str(ROOT / "build" / "siloflow"))
    ap.add_argument("--variants", nargs="+", default=[""], help="extra bench arguments, one string per variant")
    ap.add_argument("--ceiling", action="store_true",
                    help="also time the contact kernel alone on an N-grain cluster after each N's step")
    a = ap.parse_args()
    sizes = sorted(a.sizes or ([20000, 100000, 1000000] if a.dim == 3 else [10000, 100000, 1000000]))
    runs = []
    V = a.variants
    for T in a.threads:
        ratios = {(v, n): ([], []) for v in V for n in sizes[1:]}
        against = {(v, n): [] for v in V[1:] for n in sizes}
        ceil_rise = {n: [] for n in sizes[1:]}  # the ceiling's cost at N against the smallest N
        share = {n: [] for n in sizes}  # the step's contacts/s per thread / the ceiling's
        for rnd in range(a.rounds):
            order = sizes[rnd % len(sizes):] + sizes[:rnd % len(sizes)]
            got = {}
            for n in order:
                vs = V[rnd % len(V):] + V[:rnd % len(V)]
                for v in vs:
                    got[v, n] = bench(a.siloflow, a.dim, n, T, v)
                if a.ceiling:
                    got["ceiling", n] = ceiling(a.siloflow, n)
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
            if a.ceiling:
                c0 = got["ceiling", sizes[0]]["simd_pair_loop_contacts_per_second"]
                line = [f"T={T} round {rnd + 1} ceiling:"]
                for n in sizes:
                    c = got["ceiling", n]
                    runs.append({"threads": T, "round": rnd + 1, "variant": "ceiling", "n": n, **c})
                    cn = c["simd_pair_loop_contacts_per_second"]
                    sh = got[V[0], n]["contacts_per_second"] / T / cn
                    share[n].append(sh)
                    line.append(f"N={c['cluster_grains']} {cn:.3g} contacts/s (step {100 * sh:.0f} %)")
                    if n != sizes[0]:
                        ceil_rise[n].append(c0 / cn)
                        line.append(f"(cost x{c0 / cn:.2f})")
                print(" ".join(line), flush=True)
        for n, r in share.items():
            if r:
                print(f"T={T} N={n}: the step's contacts/s per thread, share of the ceiling at N: median "
                      f"{100 * statistics.median(r):.0f} % ({100 * min(r):.0f}-{100 * max(r):.0f})", flush=True)
        for n, r in ceil_rise.items():
            if r:
                pc = ratios[V[0], n][1]
                own = [x / y for x, y in zip(pc, r)]
                print(f"T={T} N={n} against N={sizes[0]}: the ceiling's cost x{statistics.median(r):.2f} "
                      f"({min(r):.2f}-{max(r):.2f}); the step's per contact over the ceiling's x{statistics.median(own):.2f} "
                      f"({min(own):.2f}-{max(own):.2f})", flush=True)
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
