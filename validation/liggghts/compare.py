#!/usr/bin/python3
"""siloflow against LIGGGHTS on the 3D reference silo: one markdown table per R.

Reads two analyzer reports (docs/report.md): the siloflow study's report.json
(validation/liggghts/siloflow-ref3d.toml) and the LIGGGHTS analysis
(validation/liggghts/run.sh: OUT/liggghts-report/report.json). Runs are matched
by R/d. For v_z(0,0), W and a_eff(0,0)/g it prints both codes' values with their
standard errors, the difference siloflow - LIGGGHTS (also relative to LIGGGHTS)
and that difference in combined standard errors, sqrt(err_s^2 + err_l^2); then
the same for the fits over R (g lambda, k2, Beverloo C and k, C1).

Usage:
  /usr/bin/python3 validation/liggghts/compare.py SILOFLOW_REPORT LIGGGHTS_REPORT [--json OUT.json]
"""
import argparse
import json
import math
import sys

QUANTITIES = [  # key in report.json runs[], label
    ("v0", "v_z(0,0) [m/s]"),
    ("W", "W [kg/s]"),
    ("a_eff00_over_g", "a_eff(0,0)/g"),
]


def fmt(v, e):
    """v +- e, to the second significant digit of e."""
    if v is None:
        return "n/a"
    if e is None or not math.isfinite(e) or e <= 0:
        return f"{v:.4g} (no error)"
    digits = max(0, 1 - int(math.floor(math.log10(e))))
    return f"{v:.{digits}f} ± {e:.{digits}f}"


def runs_by_R(report):
    out = {}
    for r in report.get("runs", []):
        key = round(r["R_over_d"], 3)
        if key in out:
            sys.exit(f"compare.py: two runs at R = {key} d ({out[key]['run_id']}, {r['run_id']}) in one report")
        out[key] = r
    return out


def compare(s, l, key):
    vs, es, vl, el = s.get(key), s.get(f"{key}_err"), l.get(key), l.get(f"{key}_err")
    row = {"siloflow": vs, "siloflow_err": es, "liggghts": vl, "liggghts_err": el,
           "diff": None, "diff_err": None, "rel_diff": None, "pull": None}
    if vs is None or vl is None:
        return row
    row["diff"] = vs - vl
    if vl != 0:
        row["rel_diff"] = (vs - vl) / abs(vl)
    if es is not None and el is not None and (es > 0 or el > 0):
        row["diff_err"] = math.hypot(es, el)
        row["pull"] = row["diff"] / row["diff_err"]
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("siloflow", help="the siloflow study's report.json")
    ap.add_argument("liggghts", help="the LIGGGHTS analysis' report.json")
    ap.add_argument("--json", help="also write the comparison as JSON here")
    a = ap.parse_args()
    rs, rl = (json.load(open(p)) for p in (a.siloflow, a.liggghts))
    S, L = runs_by_R(rs), runs_by_R(rl)
    common = sorted(set(S) & set(L))
    for name, only in (("siloflow", set(S) - set(L)), ("LIGGGHTS", set(L) - set(S))):
        if only:
            print(f"(only in the {name} report: R = {', '.join(f'{r:g}' for r in sorted(only))} d)\n")
    if not common:
        sys.exit("compare.py: no radius in both reports")
    result = []
    for R in common:
        s, l = S[R], L[R]
        print(f"### R = {R:g} d\n")
        for name, r in (("siloflow", s), ("LIGGGHTS", l)):
            t = r.get("averaged_time")
            line = f"- {name}: run `{r['run_id']}`, {r.get('snapshots_used')} snapshots used"
            if t is not None:
                line += f" ({t:.2f} s averaged)"
            if not r.get("ended"):
                line += " (**not ended**)"
            print(line)
        print()
        print("| quantity | siloflow | LIGGGHTS | siloflow - LIGGGHTS | relative | in combined errors |")
        print("|---|---|---|---|---|---|")
        rows = {}
        for key, label in QUANTITIES:
            c = compare(s, l, key)
            rows[key] = c
            rel = f"{100 * c['rel_diff']:+.1f} %" if c["rel_diff"] is not None else "n/a"
            pull = f"{c['pull']:+.2f}" if c["pull"] is not None else "n/a"
            print(f"| {label} | {fmt(c['siloflow'], c['siloflow_err'])} | {fmt(c['liggghts'], c['liggghts_err'])} "
                  f"| {fmt(c['diff'], c['diff_err'])} | {rel} | {pull} |")
        print()
        result.append({"R_over_d": R, "siloflow_run": s["run_id"], "liggghts_run": l["run_id"], **rows})
    # the study-level fits (v_z(0,0)^2 = g lambda (R + k2 d); Beverloo), when both have them
    study = {}
    print("### the fits over R\n")
    print("| quantity | siloflow | LIGGGHTS | siloflow - LIGGGHTS | relative | in combined errors |")
    print("|---|---|---|---|---|---|")
    for key, label in (("g_lambda", "g lambda [m/s^2]"), ("k2", "k2"), ("beverloo_C", "Beverloo C"),
                       ("beverloo_k", "Beverloo k"), ("C1", "C1")):
        c = compare(rs, rl, key)
        study[key] = c
        rel = f"{100 * c['rel_diff']:+.1f} %" if c["rel_diff"] is not None else "n/a"
        pull = f"{c['pull']:+.2f}" if c["pull"] is not None else "n/a"
        print(f"| {label} | {fmt(c['siloflow'], c['siloflow_err'])} | {fmt(c['liggghts'], c['liggghts_err'])} "
              f"| {fmt(c['diff'], c['diff_err'])} | {rel} | {pull} |")
    print("\n(the fits use each report's own radii; compare them only when both have the same)")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"siloflow_report": a.siloflow, "liggghts_report": a.liggghts, "radii": result, "study": study}, f, indent=1)


if __name__ == "__main__":
    main()
