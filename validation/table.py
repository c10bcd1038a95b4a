#!/usr/bin/python3
"""Tabulates siloflow study reports (report.json) as markdown, one row per run.

    /usr/bin/python3 validation/table.py DIR/*/report.json [--ref NAME] [--json OUT.json]

Each row: the study (the report's directory name), the settings that vary between the
validation variants (H, grains, E, dt, polydispersity, read from the study file NAME.toml
that the validation scripts write beside the directory NAME), then
v_z(0,0), W and a_eff(0,0)/g with their errors. With --ref NAME, also each variant's
shift from that one's run at the same R in v_z(0,0) and W, in percent and in combined
standard errors.
"""
import argparse
import json
import math
import pathlib
import sys
import tomllib


def settings(report_path):
    """The variant's sim settings from DIR.toml beside DIR (validation scripts write it)."""
    d = pathlib.Path(report_path).parent
    toml_file = d.parent / (d.name + ".toml")
    out = {}
    if toml_file.exists():
        t = tomllib.loads(toml_file.read_text())
        sim = t.get("sim", {})
        out["H"] = sim.get("geometry", {}).get("silo_radius_d")
        out["N"] = sim.get("particles", {}).get("count")
        out["p"] = sim.get("particles", {}).get("polydispersity")
        out["E"] = sim.get("material", {}).get("youngs_modulus")
        out["dt"] = sim.get("run", {}).get("dt")
    return out


def pm(v, e, fmt="{:.4f}"):
    if v is None:
        return "n/a"
    return (fmt + " ± " + fmt).format(v, e) if e is not None else fmt.format(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("reports", nargs="+")
    ap.add_argument("--ref", help="variant (directory name) the shifts are taken from")
    ap.add_argument("--json", help="also write the rows as JSON here")
    a = ap.parse_args()
    rows = []
    for path in a.reports:
        p = pathlib.Path(path)
        if not p.exists():
            print(f"table.py: {path}: no such report (has that study finished?)", file=sys.stderr)
            continue
        r = json.loads(p.read_text())
        s = settings(p)
        for run in r["runs"]:
            rows.append(dict(variant=p.parent.name, R_d=run["R_over_d"], snapshots=run["snapshots_used"],
                             time=run["averaged_time"], v0=run["v0"], v0_err=run["v0_err"], W=run["W"],
                             W_err=run["W_err"], aeff=run["a_eff00_over_g"], aeff_err=run["a_eff00_over_g_err"],
                             **s))
    def ref_of(x):  # the reference variant's run at the same radius
        return next((y for y in rows if y["variant"] == a.ref and y["R_d"] == x["R_d"]), None) if a.ref else None
    ref = a.ref and any(y["variant"] == a.ref for y in rows)
    head = "| variant | R/d | H/d | grains | E [Pa] | dt [s] | poly | snapshots (s) | v_z(0,0) [m/s] | W [kg/s] | a_eff(0,0)/g |"
    if ref:
        head += f" v0 vs {a.ref} | W vs {a.ref} |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for x in rows:
        def cell(k):  # a setting the study file does not give is its preset's
            return "preset" if x.get(k) is None else f"{x[k]:g}"
        line = (f"| {x['variant']} | {x['R_d']:g} | {cell('H')} | {cell('N')} | {cell('E')} | "
                f"{cell('dt')} | {cell('p')} | {x['snapshots']} ({x['time']:.2f}) | "
                f"{pm(x['v0'], x['v0_err'])} | {pm(x['W'], x['W_err'], '{:.4e}')} | "
                f"{pm(x['aeff'], x['aeff_err'], '{:.2f}')} |")
        if ref:
            r = ref_of(x)
            for k in ("v0", "W"):
                if r is None or x is r or x[k] is None:
                    line += " - |"
                    continue
                shift = x[k] / r[k] - 1
                # in the sense of the percent shift (for v_z(0,0) < 0: of |v_z(0,0)|)
                sig = math.copysign(abs(x[k] - r[k]) / math.hypot(x[k + "_err"], r[k + "_err"]), shift)
                x[k + "_shift"] = shift
                line += f" {100 * shift:+.1f}% ({sig:+.1f} σ) |"
        print(line)
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
