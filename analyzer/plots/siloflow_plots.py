#!/usr/bin/env python3
"""siloflow_plots.py -- paper-style figures from a siloflow analysis directory.

Usage: siloflow_plots.py DIR [--formats png,svg]        (default format: png)

Reads DIR/report.json and DIR/fields.json and writes, into DIR, one file per
figure and format (printing "wrote PATH" for each):
  v0sq_vs_R  v0^2 vs R with the fit line g_lambda (R + k2 d) and the paper's line
  vz_vs_r    v_z vs r at z/R_z = 0, 0.4, 0.9 (top: raw, bottom: f = v_z/v0 vs r/R_r)
  vz_vs_z    v_z vs z at r/R_r = 0, 0.4, 0.9 (top: raw, bottom: f vs z/R_z)
  vz_maps    v_z(r, z) maps per run (top: raw, bottom: f vs (r/R_r, z/R_z))
  aeff_vs_z  a_eff(0, z)/g vs z/R_z
  W_vs_R     discharge rate vs R with Beverloo and W = C1 rho sqrt(g) R_r^(D-1) R_z^(1/2)
  k2_scan    collapse chi2/dof vs k2 (only when report.json has collapse_k2_scan)
A null number means "not estimable": that element is skipped and a note says so.
Scaled field plots use R_r = R - d/2 and R_z = R + k2_used d (fields.json).
Exit status: 0 ok, 1 an output cannot be written, 2 bad usage or input,
3 numpy/matplotlib missing.
"""
import argparse
import json
import math
import os
import sys
from types import SimpleNamespace

try:
    import numpy as np
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.backend_bases import FigureCanvasBase
    from matplotlib.lines import Line2D
except ImportError as exc:
    print(f"siloflow_plots: cannot import numpy/matplotlib ({exc}); apt-get install python3-matplotlib",
          file=sys.stderr)
    sys.exit(3)

CUTS = (0.0, 0.4, 0.9)
BOX = dict(boxstyle="round", fc="white", ec="0.7")


class InputError(Exception):
    pass


def num(x):
    """float(x), or None for null, non-numbers and non-finite values."""
    if isinstance(x, bool):
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def arr(x, shape=None):
    """A JSON (nested) list as a float array (null -> nan); None if absent, all null or misshapen."""
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError):
        return None
    if a.ndim == 0 or not np.isfinite(a).any() or (shape is not None and a.shape != shape):
        return None
    return a


def pm(v, e=None, fmt=".3g"):
    v, e = num(v), num(e)
    if v is None:
        return "n/a"
    return f"{v:{fmt}}" + (f" ± {e:{fmt}}" if e is not None else "")


def load(path):
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as exc:
        raise InputError(f"{path}: {exc.strerror or exc}")
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError
        raise InputError(f"{path}: invalid JSON: {exc}")
    if not isinstance(data, dict):
        raise InputError(f"{path}: not a JSON object")
    return data


def make_runs(doc, d, k2_used=None, fields=False):
    """Per-run namespaces; R_r falls back to R - d/2, and for fields R_z = R + k2_used d."""
    out = []
    for src in doc.get("runs") if isinstance(doc.get("runs"), list) else []:
        if not isinstance(src, dict):
            continue
        r = SimpleNamespace(**{k: num(src.get(k)) for k in (
            "R", "R_r", "R_z", "v0", "v0_err", "W", "W_err", "W_profile", "W_profile_err")})
        r.id = str(src.get("run_id", f"run {len(out)}"))
        r.label = f"R = {round(r.R / d, 1):g} d" if r.R is not None else r.id
        if r.R is not None and r.R_r is None:
            r.R_r = r.R - 0.5 * d
        if fields:
            if r.R is not None:
                r.R_z = r.R + (k2_used or 0.0) * d
            r.r, r.z = arr(src.get("r")), arr(src.get("z"))
            shape = (len(r.z), len(r.r)) if r.r is not None and r.z is not None else (-1, -1)
            for key in ("vz", "vz_err", "f", "f_err", "a_eff", "a_eff_err"):
                setattr(r, key, arr(src.get(key), shape))
            r.ok = r.vz is not None                  # raw field usable
            r.ok_s = bool(r.ok and r.R_r and r.R_z)  # scaled axes usable
        out.append(r)
    return out


def new_fig(nrows=1, ncols=1, size=(6.4, 4.6)):
    """(fig, axes array), or (fig, ax) for a single panel."""
    fig, axs = plt.subplots(nrows, ncols, figsize=size, constrained_layout=True, squeeze=False)
    return (fig, axs[0, 0]) if nrows == ncols == 1 else (fig, axs)


def footnote(fig, notes):
    if notes:
        fig.text(0.01, -0.01, "notes: " + "; ".join(dict.fromkeys(notes)), fontsize=8,
                 color="0.3", va="top", wrap=True)


def empty(ax, text="no data"):
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")


def legend(ax, **kw):
    if ax.get_legend_handles_labels()[0] or kw.get("handles"):
        ax.legend(fontsize=8, **kw)


def band(ax, x, y, e, color, label):
    ax.plot(x, y, "-", color=color, lw=1.2, label=label)
    if e is not None:
        ax.fill_between(x, y - e, y + e, color=color, alpha=0.25, lw=0)


def frame_R(ax, left_mm, Rmax_mm):
    """Axes from (left, 0) with a margin above the highest point and beyond the largest R."""
    ax.set_xlim(min(0.0, left_mm), 1.08 * Rmax_mm if Rmax_mm > 0 else 1.0)
    ax.set_ylim(0, 1.12 * ax.get_ylim()[1])


PAPER_LINE = {3: (26.3, -1.0), 2: (48.7, 0.1)}  # Hu et al.: g lambda [m/s^2], k2


def fig_v0sq(rep, runs, d):
    fig, ax = new_fig()
    notes = [f"{r.label}: v0 null, not plotted" for r in runs if r.v0 is None or r.R is None]
    good = [r for r in runs if r.v0 is not None and r.R is not None]
    for r in good:
        err = 2 * abs(r.v0) * r.v0_err if r.v0_err is not None else None
        ax.errorbar(r.R * 1e3, r.v0 ** 2, yerr=err, fmt="o", color=r.color, capsize=3, label=r.label)
    gl, k2 = num(rep.get("g_lambda")), num(rep.get("k2"))
    Rmax, left = max((r.R for r in good), default=0.0), 0.0
    if gl is not None and k2 is not None and good:
        x = np.array([-k2 * d, Rmax])
        ax.plot(x * 1e3, gl * (x + k2 * d), "k-", lw=1, label=r"$g\lambda\,(R + k_2 d)$")
        left = (x[0] - 0.5 * d) * 1e3
    else:
        notes.append("one radius: no fit" if len(good) < 2 else "fit not estimable")
    # the paper's line for comparison (Hu et al.: 3D 26.3 m/s^2, k2 = -1.0; 2D 48.7, 0.1)
    paper = PAPER_LINE.get(rep.get("dim"))
    if paper and good:
        pgl, pk2 = paper
        x = np.array([-pk2 * d, Rmax])
        ax.plot(x * 1e3, pgl * (x + pk2 * d), "--", lw=0.8, color="0.5",
                label=rf"paper: $g\lambda$ = {pgl:g} m/s$^2$, $k_2$ = {pk2:g}")
        left = min(left, (x[0] - 0.5 * d) * 1e3)
    ax.text(0.03, 0.97, rf"$g\lambda$ = {pm(gl, rep.get('g_lambda_err'))} m/s$^2$"
            f"\n$k_2$ = {pm(k2, rep.get('k2_err'))}\n"
            rf"$\chi^2$/dof = {pm(rep.get('fit_chi2_per_dof'))}"
            + (f" (right errors: {rep['fit_chi2_per_dof_expected']:.2f})"
               if isinstance(rep.get("fit_chi2_per_dof_expected"), (int, float)) else ""),
            transform=ax.transAxes, va="top", fontsize=9, bbox=BOX)
    if not good:
        empty(ax)
    frame_R(ax, left, Rmax * 1e3)
    ax.set(xlabel="R [mm]", ylabel=r"$v_0^2$ [m$^2$/s$^2$]")
    legend(ax, loc="lower right")
    footnote(fig, notes)
    return fig


def fig_profiles(rep, runs, along, g, notes):
    """along='r': profiles v_z(r) at fixed z/R_z; along='z': v_z(z) at fixed r/R_r."""
    fig, axs = new_fig(2, 3, (13, 7.5))
    notes = list(notes)
    for c, t in enumerate(CUTS):
        top, bot = axs[0, c], axs[1, c]
        for r in (r for r in runs if r.ok):
            if not r.ok_s:
                notes.append(f"{r.label}: R null, cut position unknown, not plotted")
                continue
            if along == "r":
                k = int(np.nanargmin(np.abs(r.z / r.R_z - t)))
                sel = lambda a: None if a is None else a[k, :]
                xraw, xs = r.r, r.r / r.R_r
            else:
                j = int(np.nanargmin(np.abs(r.r / r.R_r - t)))
                sel = lambda a: None if a is None else a[:, j]
                xraw, xs = r.z, r.z / r.R_z
            band(top, xraw * 1e3, sel(r.vz), sel(r.vz_err), r.color, r.label)
            if r.f is None:
                notes.append(f"{r.label}: f null, scaled profile not plotted")
            else:
                band(bot, xs, sel(r.f), sel(r.f_err), r.color, r.label)
        if c == 0 and along == "r":
            nu = num(rep.get("nu"))
            if nu is not None:
                x = np.linspace(0, 1, 201)
                bot.plot(x, (1 - x ** 2) ** nu, "k--", lw=1.2,
                         label=rf"$(1-(r/R_r)^2)^\nu$, $\nu$ = {pm(nu, rep.get('nu_err'))}")
            else:
                notes.append("nu null: no (1-x^2)^nu curve")
        if c == 0 and along == "z":
            gl, ls = num(rep.get("g_lambda")), num(rep.get("lambda_from_slope"))
            lam = gl / g if gl is not None else ls
            if lam:
                y = np.linspace(0, 0.5, 51)
                src = r"$g_\lambda/g$" if gl is not None else "lambda_from_slope"
                bot.plot(y, 1 - y / lam, "k--", lw=1.2,
                         label=rf"slope $-1/\lambda$, $\lambda$ = {lam:.3g} ({src})")
            else:
                notes.append("g_lambda and lambda_from_slope null: no slope line")
        top.set_title(f"${'z/R_z' if along == 'r' else 'r/R_r'}$ = {t:g}")
        top.set_xlabel(f"{along} [mm]")
        bot.set(xlabel=f"${along}/R_{along}$", xlim=(0, 2.5 if along == "r" else 3), ylim=(-0.1, 1.25))
        for ax in (top, bot):
            if not ax.has_data():
                empty(ax)
    axs[0, 0].set_ylabel("$v_z$ [m/s]")
    axs[1, 0].set_ylabel("$v_z/v_z(0,0)$")
    legend(axs[0, 0])
    legend(axs[1, 0])
    footnote(fig, notes)
    return fig


def fig_maps(runs, notes):
    n = max(1, len(runs))
    fig, axs = new_fig(2, n, (2.4 * n + 1.6, 8.5))
    notes = list(notes)
    vals = np.concatenate([r.vz.ravel() for r in runs if r.ok] or [np.array([np.nan])])
    vmin, vmax = (np.nanmin(vals), max(0.0, np.nanmax(vals))) if np.isfinite(vals).any() else (-1, 0)
    mtop = mbot = None
    for i, r in enumerate(runs):
        top, bot = axs[0, i], axs[1, i]
        try:  # fast flow bright in both rows
            if r.ok:
                mtop = top.pcolormesh(r.r * 1e3, r.z * 1e3, np.ma.masked_invalid(r.vz),
                                      shading="nearest", cmap="viridis_r", vmin=vmin, vmax=vmax)
            if r.ok_s and r.f is not None:
                mbot = bot.pcolormesh(r.r / r.R_r, r.z / r.R_z, np.ma.masked_invalid(r.f),
                                      shading="nearest", cmap="magma", vmin=0, vmax=1.1)
        except ValueError as exc:
            notes.append(f"{r.label}: cannot draw map ({exc})")
        if r.ok and not (r.ok_s and r.f is not None):
            notes.append(f"{r.label}: f or R null, no scaled map")
        top.set(title=r.label, xlabel="r [mm]", aspect="equal")
        bot.set(xlabel="$r/R_r$", xlim=(0, 2.5), ylim=(0, 3), aspect="equal")
        for ax in (top, bot):
            if not ax.collections:
                empty(ax)
    if not runs:
        empty(axs[0, 0], "no runs")
    axs[0, 0].set_ylabel("z [mm]")
    axs[1, 0].set_ylabel("$z/R_z$")
    if mtop is not None:
        fig.colorbar(mtop, ax=list(axs[0]), label="$v_z$ [m/s]", shrink=0.9)
    if mbot is not None:
        fig.colorbar(mbot, ax=list(axs[1]), label="$f = v_z/v_z(0,0)$", shrink=0.9)
    footnote(fig, notes)
    return fig


def fig_aeff(runs, g, notes):
    fig, ax = new_fig()
    notes = list(notes)
    for r in runs:
        if not (r.ok_s and r.a_eff is not None):
            notes.append(f"{r.label}: a_eff or R null, not plotted")
            continue
        j0 = int(np.argmin(np.abs(r.r)))
        y = r.z / r.R_z
        m = y <= 3
        e = r.a_eff_err[m, j0] / g if r.a_eff_err is not None else None
        ax.errorbar(y[m], r.a_eff[m, j0] / g, yerr=e, fmt="o-", ms=2.5, lw=1, elinewidth=0.6,
                    color=r.color, label=r.label)
    ax.axhline(-1, ls="--", color="k", lw=1, label="$a_{eff} = -g$ (boundary condition)")
    ax.set(xlim=(0, 3), xlabel="$z/R_z$", ylabel="$a_{eff}(0,z)/g$")
    legend(ax)
    footnote(fig, notes)
    return fig


def fig_W(rep, runs, d, g, dim):
    fig, ax = new_fig()
    notes = [f"{r.label}: R null" for r in runs if r.R is None]
    good = [r for r in runs if r.R is not None]
    Rmax = max((r.R for r in good), default=0.0)
    for r in good:
        if r.W is not None:
            ax.errorbar(r.R * 1e3, r.W, yerr=r.W_err, fmt="o", color=r.color, capsize=3, label=r.label)
        if r.W_profile is not None:
            ax.errorbar(r.R * 1e3 * 1.01, r.W_profile, yerr=r.W_profile_err, fmt="o", mfc="none",
                        color=r.color, capsize=3)
        if r.W is None and r.W_profile is None:
            notes.append(f"{r.label}: W null")
    rho = num(rep.get("flow_rho"))
    C, k, C1, k2 = (num(rep.get(x)) for x in ("beverloo_C", "beverloo_k", "C1", "k2"))
    R = np.linspace(0, 1.05 * Rmax, 400)
    pos = lambda a: np.where(a > 0, a, np.nan)
    if None not in (C, k, rho, dim) and Rmax > 0:
        ax.plot(R * 1e3, C * rho * math.sqrt(g) * pos(R - k * d) ** (dim - 0.5), "k--", lw=1,
                label=r"Beverloo $C\rho\sqrt{g}(R-kd)^{D-1/2}$")
    else:
        notes.append("Beverloo C, k, flow_rho or dim null: no Beverloo curve")
    if None not in (C1, k2, rho, dim) and Rmax > 0:
        ax.plot(R * 1e3, C1 * rho * math.sqrt(g) * pos(R - 0.5 * d) ** (dim - 1)
                * np.sqrt(pos(R + k2 * d)), "k-", lw=1, label=r"$C_1\rho\sqrt{g}R_r^{D-1}R_z^{1/2}$")
    else:
        notes.append("C1, k2, flow_rho or dim null: no C1 curve")
    ax.text(0.03, 0.97, f"C = {pm(C, rep.get('beverloo_C_err'))}, k = {pm(k, rep.get('beverloo_k_err'))}"
            f"\n$C_1$ = {pm(C1, rep.get('C1_err'))}", transform=ax.transAxes, va="top", fontsize=9,
            bbox=BOX)
    if not ax.has_data():
        empty(ax)
    handles = ax.get_legend_handles_labels()[0] + [
        Line2D([], [], ls="", marker="o", color="k", label="W (crossings)"),
        Line2D([], [], ls="", marker="o", mfc="none", color="k", label="W_profile")]
    legend(ax, handles=handles, loc="lower right")
    frame_R(ax, 0.0, Rmax * 1e3)
    ax.set(xlabel="R [mm]", ylabel="W [kg/s]")
    footnote(fig, notes)
    return fig


def fig_k2scan(rep, scan):
    fig, ax = new_fig()
    k2s, chi = arr(scan.get("k2")), arr(scan.get("chi2_per_dof"))
    if k2s is not None and chi is not None and k2s.shape == chi.shape:
        ax.plot(k2s, chi, "o-", ms=3, color="C0", label="collapse scan")
    else:
        empty(ax, "scan empty or malformed")
    k2, ck2 = num(rep.get("k2")), num(rep.get("collapse_k2"))
    if k2 is not None:
        ax.axvline(k2, color="k", ls="--", lw=1, label=f"$k_2$ (fit) = {pm(k2, rep.get('k2_err'))}")
    if ck2 is not None:
        ax.axvline(ck2, color="C3", lw=1, label=f"collapse $k_2$ = {pm(ck2, rep.get('collapse_k2_err'))}")
    ax.set(xlabel="$k_2$", ylabel=r"collapse $\chi^2$/dof")
    legend(ax)
    return fig


def main():
    ap = argparse.ArgumentParser(prog="siloflow_plots", description="Paper-style siloflow figures.")
    ap.add_argument("dir", help="analysis output directory (report.json, fields.json)")
    ap.add_argument("--formats", default="png", help="comma-separated, e.g. png,svg")
    args = ap.parse_args()
    formats = list(dict.fromkeys(f.strip().lower() for f in args.formats.split(",") if f.strip()))
    bad = [f for f in formats if f not in FigureCanvasBase.get_supported_filetypes()]
    if bad or not formats:
        print(f"siloflow_plots: unsupported format: {','.join(bad) or '(none)'}", file=sys.stderr)
        return 2
    rpath, fpath = (os.path.join(args.dir, n) for n in ("report.json", "fields.json"))
    try:
        rep, fld = load(rpath), load(fpath)
        d = num(rep.get("d")) or num(fld.get("d"))
        g = num(rep.get("g")) or num(fld.get("g"))
        if not d or d < 0 or not g or g < 0:
            raise InputError(f"{rpath}: 'd' and 'g' must be positive numbers")
    except InputError as exc:
        print(f"siloflow_plots: {exc}", file=sys.stderr)
        return 2
    dim = num(rep.get("dim")) or num(fld.get("dim"))
    k2u = num(fld.get("k2_used"))
    fnotes = [] if k2u is not None else ["k2_used null: R_z = R (k2 = 0)"]
    runs, fruns = make_runs(rep, d), make_runs(fld, d, k2u, fields=True)
    fnotes += [f"{r.label}: no usable v_z field" for r in fruns if not r.ok]
    order = sorted({r.id: r.R for r in runs + fruns}.items(), key=lambda p: (p[1] is None, p[1] or 0))
    cmap = plt.get_cmap("tab10" if len(order) <= 10 else "viridis")
    colors = {rid: cmap(i if len(order) <= 10 else i / len(order)) for i, (rid, _) in enumerate(order)}
    for r in runs + fruns:
        r.color = colors[r.id]
    figs = [("v0sq_vs_R", lambda: fig_v0sq(rep, runs, d)),
            ("vz_vs_r", lambda: fig_profiles(rep, fruns, "r", g, fnotes)),
            ("vz_vs_z", lambda: fig_profiles(rep, fruns, "z", g, fnotes)),
            ("vz_maps", lambda: fig_maps(fruns, fnotes)),
            ("aeff_vs_z", lambda: fig_aeff(fruns, g, fnotes)),
            ("W_vs_R", lambda: fig_W(rep, runs, d, g, dim))]
    if isinstance(rep.get("collapse_k2_scan"), dict):
        figs.append(("k2_scan", lambda: fig_k2scan(rep, rep["collapse_k2_scan"])))
    for name, make in figs:
        fig = make()
        try:
            for fmt in formats:
                path = os.path.join(args.dir, f"{name}.{fmt}")
                fig.savefig(path, dpi=120, bbox_inches="tight")
                print(f"wrote {path}")
        except OSError as exc:
            print(f"siloflow_plots: {path}: {exc.strerror or exc}", file=sys.stderr)
            return 1
        finally:
            plt.close(fig)
    return 0


if __name__ == "__main__":
    sys.exit(main())
