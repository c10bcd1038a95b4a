#!/usr/bin/python3
"""g lambda and k2 of each study under a directory, as a markdown table.

    /usr/bin/python3 validation/k2-table.py DIR [--ref base] [--json OUT.json]

DIR holds one study directory per variant (DIR/NAME/report.json), as
validation/k2-sensitivity.sh writes them. Each row: the variant, the radii, g lambda and
k2 with their errors, the line's chi2/dof against the value right errors give on
average, the collapse's k2, a_eff(0,0)/g over the radii, and the shift of g lambda and
k2 from the --ref variant in its combined errors (the studies are independent runs).
"""
import argparse
import json
import math
import pathlib
import sys


def row(name, r):
    runs = r.get("runs", [])
    aeff = [x.get("a_eff00_over_g") for x in runs if x.get("a_eff00_over_g") is not None]
    return {
        "variant": name,
        "radii_d": [x.get("R_over_d") for x in runs],
        "g_lambda": r.get("g_lambda"),
        "g_lambda_err": r.get("g_lambda_err"),
        "k2": r.get("k2"),
        "k2_err": r.get("k2_err"),
        "fit_chi2_per_dof": r.get("fit_chi2_per_dof"),
        "fit_chi2_per_dof_expected": r.get("fit_chi2_per_dof_expected"),
        "collapse_k2": r.get("collapse_k2"),
        "aeff_min": min(aeff) if aeff else None,
        "aeff_max": max(aeff) if aeff else None,
    }


def fmt(v, e=None, p=2):
    if v is None:
        return "-"
    return f"{v:.{p}f}" if e is None else f"{v:.{p}f} ± {e:.{p}f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir")
    ap.add_argument("--ref", default="base", help="the variant the shifts are taken from")
    ap.add_argument("--json", help="also write the rows as JSON")
    a = ap.parse_args()
    rows = []
    for rep in sorted(pathlib.Path(a.dir).glob("*/report.json")):
        try:
            rows.append(row(rep.parent.name, json.loads(rep.read_text())))
        except (OSError, ValueError) as e:
            sys.exit(f"k2-table: {rep}: {e}")
    if not rows:
        sys.exit(f"k2-table: no DIR/*/report.json under {a.dir}")
    ref = next((x for x in rows if x["variant"] == a.ref), None)
    print("| variant | R [d] | g lambda [m/s^2] | k2 | line chi2/dof (expected) | collapse k2 "
          "| a_eff(0,0)/g | shift of g lambda, k2 from " + a.ref + " [sigma] |")
    print("|---|---|---|---|---|---|---|---|")
    for x in rows:
        shift = "-"
        if ref is not None and x is not ref and None not in (x["k2"], ref["k2"]):
            s_gl = (x["g_lambda"] - ref["g_lambda"]) / math.hypot(x["g_lambda_err"], ref["g_lambda_err"])
            s_k2 = (x["k2"] - ref["k2"]) / math.hypot(x["k2_err"], ref["k2_err"])
            shift = f"{s_gl:+.1f}, {s_k2:+.1f}"
        radii = ", ".join(f"{v:g}" for v in x["radii_d"] if v is not None)
        print(f"| {x['variant']} | {radii} | {fmt(x['g_lambda'], x['g_lambda_err'])} "
              f"| {fmt(x['k2'], x['k2_err'])} | {fmt(x['fit_chi2_per_dof'])} "
              f"({fmt(x['fit_chi2_per_dof_expected'])}) | {fmt(x['collapse_k2'])} "
              f"| {fmt(x['aeff_min'])} to {fmt(x['aeff_max'])} | {shift} |")
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
