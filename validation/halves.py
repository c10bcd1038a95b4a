#!/usr/bin/python3
"""Are a study's error bars right? Splits every run of a recorded study in two halves
in time, analyses each half from the recording, and compares them.

    /usr/bin/python3 validation/halves.py STUDY_DIR [--runs ID ...] [--siloflow build/siloflow] [--set KEY=VALUE ...]
        [--batch-times T ...] [--json FILE]
        [--batch-times T ...] [--json FILE]

STUDY_DIR holds recording.h5 and report.json (a finished `siloflow study`). The halves
are split at one time T after opening, the middle of the window every run averaged:
the first half is the study's own start-up (or the automatic one) to T
(binning.end_time = T), the second T to the end (binning.transient_time = T); --runs
limits both the runs and the choice of T to those runs (analyze.runs). Give the study's
own binning keys with --set (e.g. binning.transient_time=0.2, binning.min_batch_time=0.1:
the first half then starts at 0.2 s). Printed:

- per run, the pulls (half 1 - half 2) / combined error of v_z(0,0), W and a_eff(0,0)/g;
- per run, the mean squared pull of v_z over the disjoint bins of the collapse region
  (r <= 0.8 R_r, z <= 2 R; bins one window apart, so no grain is in two of them), and
  what it should be: each half's bin errors are batch means of B batches (nu = B - 1
  degrees of freedom), so with right errors a pull is a Student t variable with about
  2 nu dof and E[pull^2] = nu / (nu - 1) (1.5 for 4 batches a half, not 1; exact for two
  halves with the same true variance). Observed / expected is about 1 when the bin
  errors are right, kappa^2 when they are kappa times too small;
- with --batch-times T1 T2 ..., all of this for each binning.min_batch_time, and a last
  table of observed / expected against the batch length: a blocking curve. Batches
  shorter than the flow's correlation time give a ratio above 1 that falls toward 1 as
  the batches lengthen; the length where it reaches 1 is the shortest batch whose
  errors can be trusted;
- the collapse chi2/dof of the whole run and of each half. If the bins' errors were too
  small by a factor kappa, each would be about kappa^2. If instead the runs do not lie on
  one curve (the scaling form fails at this precision), the excess chi2/dof - 1 grows with
  the number of snapshots: each half has about half the whole's excess.
"""
import argparse
import json
import math
import pathlib
import subprocess
import sys
import tempfile


def analyse(siloflow, recording, out, sets):
    cmd = [siloflow, "analyze", "--from", str(recording), "--out", str(out), "--set", "analyze.plots=false"]
    for s in sets:
        cmd += ["--set", s]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"halves.py: {' '.join(cmd)} failed: {r.stderr.strip().splitlines()[-1:]}")
    return json.loads((out / "report.json").read_text()), json.loads((out / "fields.json").read_text())


def pull(a, b, key):
    x, y, ex, ey = a.get(key), b.get(key), a.get(key + "_err"), b.get(key + "_err")
    if None in (x, y, ex, ey) or ex == 0 and ey == 0:
        return None
    return (x - y) / math.hypot(ex, ey)


def field_pulls(f1, f2, d, dim, z_window_d):
    """Pulls of v_z over the disjoint bins of the collapse region, two halves of one run."""
    r, z = f1["r"], f1["z"]
    R = f1["R"]
    R_r = R - 0.5 * d
    sr = r[1] - r[0] if len(r) > 1 else d
    sz = z[1] - z[0] if len(z) > 1 else d
    step_r = max(1, round(1.0 * d / sr))        # r windows are 1 d wide
    step_z = max(1, round(z_window_d * d / sz))  # z windows are 1 d (3D) or 1.5 d (2D) high
    at2 = {round(zz / d, 6): k for k, zz in enumerate(f2["z"])}
    at2r = {round(rr / d, 6): i for i, rr in enumerate(f2["r"])}
    pulls = []
    for k in range(0, len(z), step_z):
        if z[k] > 2 * R + 1e-12:
            break
        for i in range(0, len(r), step_r):
            if r[i] > 0.8 * R_r + 1e-12:
                break
            k2, i2 = at2.get(round(z[k] / d, 6)), at2r.get(round(r[i] / d, 6))
            if k2 is None or i2 is None:  # the halves' fields may cover different rows (fields.json keeps
                continue                  # the rows of the a_eff field): compare the bins both have
            v1, v2, e1, e2 = f1["vz"][k][i], f2["vz"][k2][i2], f1["vz_err"][k][i], f2["vz_err"][k2][i2]
            if None in (v1, v2, e1, e2) or e1 <= 0 or e2 <= 0:
                continue
            pulls.append((v1 - v2) / math.hypot(e1, e2))
    return pulls


def expected_pull2(batches1, batches2):
    """E[pull^2] of (a1 - a2) / sqrt(s1^2 + s2^2) when s1, s2 are right batch-means errors
    from batches1 and batches2 batches: nu / (nu - 1), nu the mean of the two halves' dof
    (exact when both have nu dof and the same true variance); None when nu <= 1."""
    nu = 0.5 * ((batches1 - 1) + (batches2 - 1))
    return nu / (nu - 1) if nu > 1 else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("study")
    ap.add_argument("--siloflow", default=str(pathlib.Path(__file__).resolve().parent.parent / "build/siloflow"))
    ap.add_argument("--set", action="append", default=[], help="extra analyzer/binning key for both halves")
    ap.add_argument("--runs", nargs="+", help="only these run ids (default: every run of the report)")
    ap.add_argument("--json", help="write the figures here as JSON")
    ap.add_argument("--batch-times", type=float, nargs="+", metavar="T",
                    help="repeat for each binning.min_batch_time T [s] (a blocking curve)")
    a = ap.parse_args()
    if not a.batch_times:
        return halves(a, a.set)
    curve = []
    for t in a.batch_times:
        print(f"\n## binning.min_batch_time = {t} s\n")
        sets = [s for s in a.set if not s.startswith("binning.min_batch_time=")] + [f"binning.min_batch_time={t}"]
        curve.append((t, halves(a, sets)))
    print("\n| min_batch_time [s] | batches a half | mean pull^2 | expected (right errors) | observed / expected |")
    print("|---|---|---|---|---|")
    for t, h in curve:
        ratio = h["mean_pull2"] / h["expected_pull2"] if h["expected_pull2"] else float("nan")
        print(f"| {t:g} | {h['batches']} | {h['mean_pull2']:.2f} | {h['expected_pull2'] or float('nan'):.2f} | {ratio:.2f} |")
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps([dict(min_batch_time=t, **h) for t, h in curve], indent=1))


def halves(a, sets_given):
    study = pathlib.Path(a.study)
    whole = json.loads((study / "report.json").read_text())
    chosen = [x for x in whole["runs"] if x["discharge_time"] is not None and (not a.runs or x["run_id"] in a.runs)]
    if not chosen:
        sys.exit("halves.py: no run with averaged snapshots" + (f" among {a.runs}" if a.runs else ""))
    starts = [x["discharge_time"] - x["averaged_time"] for x in chosen]
    ends = [x["discharge_time"] for x in chosen]
    T = 0.5 * (max(starts) + min(ends))
    dim, d = whole["dim"], whole["d"]
    z_window_d = 1.0 if dim == 3 else 1.5
    print(f"halves of {study}: split at T = {T:.4f} s after opening (runs averaged from "
          f"{min(starts):.3f}-{max(starts):.3f} s to {min(ends):.3f}-{max(ends):.3f} s)")
    sets = list(sets_given)
    if a.runs:
        sets.append("analyze.runs=[" + ", ".join(json.dumps(r) for r in a.runs) + "]")
    # the second half's start replaces any transient_time given for the whole
    second = [s for s in sets if not s.startswith("binning.transient_time=")] + [f"binning.transient_time={T}"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        r1, f1 = analyse(a.siloflow, study / "recording.h5", tmp / "h1", sets + [f"binning.end_time={T}"])
        r2, f2 = analyse(a.siloflow, study / "recording.h5", tmp / "h2", second)
    rows = []
    print("| run | snapshots (half 1, half 2) | batches (half 1, half 2) | pull v_z(0,0) | pull W | pull a_eff(0,0)/g "
          "| bins | mean pull^2 of v_z bins | expected |")
    print("|---|---|---|---|---|---|---|---|---|")
    all_p, expect = [], []
    fields2 = {x["run_id"]: x for x in f2["runs"]}
    for x, y, fa in zip(r1["runs"], r2["runs"], f1["runs"]):
        p = field_pulls(fa, fields2[fa["run_id"]], d, dim, z_window_d)
        all_p += p
        m2 = sum(q * q for q in p) / len(p) if p else float("nan")
        e2 = expected_pull2(x["batches"], y["batches"])
        if p and e2:
            expect += [e2] * len(p)
        row = dict(run=x["run_id"], n1=x["snapshots_used"], n2=y["snapshots_used"], b1=x["batches"],
                   b2=y["batches"], v0=pull(x, y, "v0"), W=pull(x, y, "W"), aeff=pull(x, y, "a_eff00_over_g"),
                   bins=len(p), mean_pull2=m2, expected_pull2=e2)
        rows.append(row)
        fmt = lambda v: "n/a" if v is None else f"{v:+.2f}"
        print(f"| {row['run']} | {row['n1']}, {row['n2']} | {row['b1']}, {row['b2']} | {fmt(row['v0'])} | "
              f"{fmt(row['W'])} | {fmt(row['aeff'])} | {row['bins']} | {m2:.2f} | "
              f"{'n/a' if e2 is None else f'{e2:.2f}'} |")
    m2_all = sum(q * q for q in all_p) / len(all_p) if all_p else float("nan")
    e2_all = sum(expect) / len(expect) if expect and len(expect) == len(all_p) else None
    # the spread of a mean of n squared unit normals is sqrt(2/n) (ignoring the bins' correlation and
    # the heavier tails of t: a lower bound)
    print(f"\nall runs: {len(all_p)} bins, mean pull^2 {m2_all:.2f}; with right errors "
          + (f"{e2_all:.2f} (Student t from the halves' batches), observed / expected {m2_all / e2_all:.2f} "
             f"(+- at least {math.sqrt(2 / max(1, len(all_p))):.2f}; bins near each other are correlated)"
             if e2_all else "n/a (a half has 2 batches or fewer: give a shorter binning.min_batch_time)"))
    if a.runs:  # the whole of the same runs
        with tempfile.TemporaryDirectory() as tmp:
            whole, _ = analyse(a.siloflow, study / "recording.h5", pathlib.Path(tmp) / "w", sets)
    c = [whole.get("collapse_chi2_per_dof"), r1.get("collapse_chi2_per_dof"), r2.get("collapse_chi2_per_dof")]
    print("collapse chi2/dof: whole {}, half 1 {}, half 2 {}".format(*("n/a" if v is None else f"{v:.2f}" for v in c)))
    if None not in c:
        print(f"  excess over 1: whole {c[0] - 1:.2f}, halves {c[1] - 1:.2f} and {c[2] - 1:.2f} "
              f"(errors too small: halves ~ whole; scaling form fails: halves ~ whole / 2)")
    for k in ("g_lambda", "k2"):
        v = [r.get(k) for r in (whole, r1, r2)]
        e = [r.get(k + "_err") for r in (whole, r1, r2)]
        if None in v or None in e:
            continue
        print(f"{k}: whole {v[0]:.3f} ± {e[0]:.3f}; half 1 {v[1]:.3f} ± {e[1]:.3f}; half 2 {v[2]:.3f} ± {e[2]:.3f}")
    out = dict(T=T, runs=rows, mean_pull2=m2_all, expected_pull2=e2_all, collapse_chi2=c,
               batches=sorted({(r["b1"], r["b2"]) for r in rows}))
    if a.json and not a.batch_times:
        pathlib.Path(a.json).write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
