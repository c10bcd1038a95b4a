#!/usr/bin/python3
"""Real-browser test of the monitor page (study/monitor/page.html) served by `siloflow monitor`.

    python3 tests/web/test_monitor_page.py BUILD/siloflow [--screenshot PNG] [--keep]
    python3 tests/web/test_monitor_page.py --stand-in       (a Python stand-in for the server)

It writes a study directory (report.json, fields.json, status.json of 3 runs, shaped as in
docs/report.md), starts `siloflow monitor DIR --http 127.0.0.1:0 --no-terminal`, checks the
server's side of the contract with plain HTTP, then drives headless Chromium over the
DevTools protocol (--remote-debugging-pipe: no TCP port of its own) and checks, waiting for
each with a timeout:
  1. every run's row and values, the study line (g lambda), four non-blank canvases with one
     curve of each run's colour, no JS exception or console error;
  2. report.json, fields.json, status.json rewritten atomically with a 4th run and another
     g lambda: the page shows them without reloading;
  3. the study finished and the analyzer's PNGs present: the page shows their thumbnails;
  4. status.json removed: the page says so; the server stopped: the page says it is
     unreachable and keeps the last data, still without an exception.
Exits 0 on success, 1 with a message on failure; stops Chromium and the server on every path.
Standard library only (Debian's chromium at /usr/bin/chromium, or --chromium PATH).
"""
import argparse
import base64
import fcntl
import http.server
import json
import math
import os
import random
import re
import shutil
import signal
import socketserver
import struct
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
import zlib
from datetime import datetime, timedelta, timezone

HERE = os.path.dirname(os.path.realpath(__file__))
PAGE_FILE = os.path.normpath(os.path.join(HERE, "..", "..", "study", "monitor", "page.html"))
TOTAL_BUDGET_S = 55.0
PM = " \u00b1 "
FIGURES = ["v0sq_vs_R", "vz_vs_r", "vz_vs_z", "vz_maps", "aeff_vs_z", "W_vs_R", "k2_scan"]
# tab10, the page's palette: run i (in order of R/d) gets PALETTE[i]
PALETTE = [(0x1f, 0x77, 0xb4), (0xff, 0x7f, 0x0e), (0x2c, 0xa0, 0x2c), (0xd6, 0x27, 0x28)]


class Failure(Exception):
    pass


class Timeout(Failure):
    pass


T0 = time.monotonic()


def log(msg):
    print(f"[{time.monotonic() - T0:5.1f} s] {msg}", flush=True)


# --------------------------------------------------------------------------- study data
D = 1e-3
G = 9.81
RHO = 2500.0
FLOW_RHO = 2.0 / 3.0 * RHO * D          # quasi-2D: kg/m^2
K2 = -1.0822
NU = 0.3592
LAMBDA = 4.526

# per run: run_id, R/d, v0, v0_err, W, W_err, a_eff00/g, err, snapshots, used, batches, averaged_time
RUNS = [
    ("study-R4", 4, -0.357018, 0.00464, 2.3112e-3, 2.49e-5, -1.3026, 0.2818, 111, 101, 25, 1.0101),
    ("study-R6", 6, -0.478355, 0.00512, 4.9640e-3, 5.31e-5, -0.9614, 0.1973, 148, 135, 33, 1.3500),
    ("study-R8", 8, -0.551616, 0.00571, 8.3010e-3, 8.12e-5, -1.0871, 0.1650, 163, 150, 37, 1.5012),
]
RUN4 = ("study-R10", 10, -0.619302, 0.01920, 1.1950e-2, None, None, None, 47, 37, 9, 0.3703)
# what the page must show (its own formatting: error to 2 significant digits)
EXPECT_V0_RUN = "study-R6"
EXPECT_V0_TEXT = "-0.4784" + PM + "0.0051"
EXPECT_V0_RUN4_TEXT = "-0.619" + PM + "0.019"
G_LAMBDA_1 = (44.398910, 1.255971)
EXPECT_G_LAMBDA_1 = "44.4" + PM + "1.3"
G_LAMBDA_2 = (46.1203, 0.8712)
EXPECT_G_LAMBDA_2 = "46.12" + PM + "0.87"


def sig6(x):
    return None if x is None else float(f"{x:.6g}")


def utc(dt):
    return dt.strftime("%Y-%m-%dT%H:%M:%SZ")


def make_report(runs, g_lambda, generated, converged=True):
    gl, gle = g_lambda
    out_runs = []
    for (rid, rd, v0, v0e, w, we, a, ae, snaps, used, batches, avg) in runs:
        R = rd * D
        conv = v0e / abs(v0) < 0.02 and we is not None and we / w < 0.03 and batches >= 16
        why = []
        if v0e / abs(v0) >= 0.02:
            why.append(f"err v0 / abs v0 = {v0e / abs(v0):.3f} > 0.02")
        if we is None:
            why.append("W_err: too few batches")
        if batches < 16:
            why.append(f"{batches} batches < 16")
        out_runs.append({
            "run_id": rid, "R": R, "R_over_d": float(rd), "R_r": R - D / 2, "R_z": R + K2 * D, "H": 0.025,
            "snapshots": snaps, "snapshots_used": used, "batches": batches, "averaged_time": avg,
            "ended": conv, "flowing": True,
            "v0": v0, "v0_err": v0e, "W": w, "W_err": we,
            "W_profile": w * 0.973, "W_profile_err": (we or w * 0.02) * 2.1,
            "W_flux": w * 0.986, "W_flux_err": (we or w * 0.02) * 1.9,
            "a_eff00_over_g": a, "a_eff00_over_g_err": ae,
            "dvz_dz00": None if a is None else a * G / v0, "dvz_dz00_err": None if ae is None else ae * G / abs(v0),
            "nu": NU + 0.01 * (rd - 6) / 2, "nu_err": 0.03 if batches >= 16 else None,
            "converged": conv, "convergence": "converged" if conv else "; ".join(why),
            "notes": [] if ae is not None else ["a_eff00_over_g: too few batches for an error"],
        })
    return {
        "siloflow_report_version": 1, "generated": generated, "source": "live: ipc:///tmp/webtest-collector",
        "code_version": "0.1.0", "dim": 2, "d": D, "rho": RHO, "g": G, "flow_rho": FLOW_RHO,
        "runs": out_runs,
        "g_lambda": gl, "g_lambda_err": gle, "k2": K2, "k2_err": 0.137, "cov_g_lambda_k2": -0.164,
        "lambda": gl / G, "lambda_err": gle / G, "fit_chi2_per_dof": 2.84, "fit_dof": len(runs) - 2,
        "collapse_chi2_per_dof": 2.243, "collapse_dof": 208, "collapse_k2": -1.5136, "collapse_k2_err": 0.0696,
        "collapse_k2_scan": {"k2": [-3.0, -1.5, 0.0, 1.5, 3.0], "chi2_per_dof": [10.8, 1.97, 4.03, 5.65, 9.17]},
        "slope_f_z00": -0.3054, "slope_f_z00_err": 0.030, "lambda_from_slope": 3.274, "lambda_from_slope_err": 0.322,
        "boundary_condition_pull": -3.61,
        "beverloo_C": 2.6808, "beverloo_C_err": 0.0304, "beverloo_k": 0.9645, "beverloo_k_err": 0.0389,
        "beverloo_chi2_per_dof": 2.43, "C1": 2.4944, "C1_err": 0.0343, "C1_chi2_per_dof": 11.66,
        "nu": NU, "nu_err": 0.0104,
        "converged": converged, "convergence": "converged" if converged else "k2_err 0.61 > 0.5",
        "notes": ["boundary_condition_pull: |pull| > 3, a_eff(0,0) = -g is not met within errors"],
        "settings": {"W_rel_err": 0.03, "v0_rel_err": 0.02, "min_batches": 16, "min_snapshots": 100,
                     "g_lambda_rel_err": 0.05, "k2_abs_err": 0.5, "derivative_window": 0.75},
    }


def make_fields(runs, seed=1):
    """Fields on the analyzer's grid (r <= 2.5 R, z <= 3 R_z, bins d/2 apart), from a smooth
    model with a little noise, a few null bins, 6 significant digits."""
    rnd = random.Random(seed)
    out = []
    for (rid, rd, v0, v0e, *_rest) in runs:
        R = rd * D
        Rr, Rz = R - D / 2, R + K2 * D
        r = [i * D / 2 for i in range(int(round(2.5 * R / (D / 2))) + 1)]
        z = [k * D / 2 for k in range(int(3 * Rz / (D / 2)) + 1)]

        def model(rv, zv):
            y = zv / Rz
            w = 1.0 + 0.6 * y
            x = rv / Rr / w
            shape = (1.0 - x * x) ** NU if x < 1.0 else 0.0
            return v0 / (1.0 + y / LAMBDA) * shape / w

        vz, vze, f, fe, ae, aee = [], [], [], [], [], []
        for k, zv in enumerate(z):
            row_v, row_ve, row_f, row_fe, row_a, row_ae = [], [], [], [], [], []
            for i, rv in enumerate(r):
                err = 0.012 * abs(v0) * (1.0 + rv / R)
                v = model(rv, zv) + (rnd.gauss(0.0, err) if (i, k) != (0, 0) else 0.0)
                h = D / 4
                dv = (model(rv, zv + h) - model(rv, max(0.0, zv - h))) / (zv + h - max(0.0, zv - h))
                a = model(rv, zv) * dv
                empty = k == len(z) - 1 and i == len(r) - 1        # an empty bin: nulls
                row_v.append(None if empty else sig6(v))
                row_ve.append(None if empty else sig6(err))
                row_f.append(None if empty else sig6(v / v0))
                row_fe.append(None if empty else sig6(err / abs(v0)))
                row_a.append(None if empty or k == len(z) - 1 else sig6(a))
                row_ae.append(None if empty or k == len(z) - 1 else sig6(abs(a) * 0.2 + 0.05))
            vz.append(row_v); vze.append(row_ve); f.append(row_f); fe.append(row_fe)
            ae.append(row_a); aee.append(row_ae)
        out.append({"run_id": rid, "R": R, "R_r": Rr, "R_z": Rz, "v0": v0, "r": [sig6(x) for x in r],
                    "z": [sig6(x) for x in z], "vz": vz, "vz_err": vze, "f": f, "f_err": fe,
                    "a_eff": ae, "a_eff_err": aee})
    return {"dim": 2, "d": D, "g": G, "k2_used": K2, "runs": out}


def make_status(runs, study_state, states, elapsed, out="/tmp/webtest"):
    # the contract's keys, and the extra ones `siloflow study` writes (analyzer, out, parallel, log)
    return {"study": "webtest", "elapsed_s": elapsed, "state": study_state, "out": out, "parallel": 2,
            "collector": {"running": study_state == "running", "restarts": 1},
            "analyzer": {"running": study_state == "running", "restarts": 0},
            "runs": [{"run_id": r[0], "R_d": float(r[1]), "state": s,
                      "exit_status": 0 if s == "finished" else None,
                      "log": f"{out}/logs/{r[0]}.log",
                      "resumed_from_checkpoint": r[0] == "study-R8"}
                     for r, s in zip(runs, states)]}


def write_atomic(path, obj):
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(obj, fh, indent=1)
    os.replace(tmp, path)


def tiny_png(w, h, rgb):
    raw = b"".join(b"\0" + bytes(rgb) * w for _ in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xffffffff)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


# --------------------------------------------------------------------------- stand-in server
def serve_stand_in(directory):
    """The HTTP side of `siloflow monitor` in Python, for developing the page."""
    class Handler(http.server.BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass

        def send(self, code, body, ctype):
            self.send_response(code)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            if self.command != "HEAD":
                self.wfile.write(body)

        def do_GET(self):
            path = self.path.split("?", 1)[0]
            if path == "/":
                with open(PAGE_FILE, "rb") as fh:
                    return self.send(200, fh.read(), "text/html; charset=utf-8")
            m = re.fullmatch(r"/(report|fields|status)\.json", path)
            p = re.fullmatch(r"/plots/([A-Za-z0-9_.-]+\.png)", path)
            if m or p:
                name = m.group(0)[1:] if m else p.group(1)
                try:
                    with open(os.path.join(directory, name), "rb") as fh:
                        body = fh.read()
                except OSError:
                    return self.send(404, json.dumps({"error": f"{name} not found"}).encode(), "application/json")
                return self.send(200, body, "application/json" if m else "image/png")
            self.send(404, b'{"error": "no such page"}', "application/json")

        do_HEAD = do_GET

    class Server(socketserver.ThreadingMixIn, http.server.HTTPServer):
        daemon_threads = True

    srv = Server(("127.0.0.1", 0), Handler)
    print(f"monitor: serving http://127.0.0.1:{srv.server_address[1]}/", flush=True)
    signal.signal(signal.SIGTERM, lambda *a: sys.exit(0))
    try:
        srv.serve_forever()
    except KeyboardInterrupt:
        pass
    return 0


# --------------------------------------------------------------------------- processes
class Deadline:
    def __init__(self, seconds):
        self.end = time.monotonic() + seconds

    def left(self):
        return self.end - time.monotonic()


class Proc:
    """A child in its own process group, its output collected by a thread."""

    def __init__(self, name, argv, **kw):
        self.name = name
        self.lines = []
        self.cond = threading.Condition()
        self.eof = False
        self.p = subprocess.Popen(argv, stdin=subprocess.DEVNULL, start_new_session=True, **kw)
        if self.p.stdout is not None:
            threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for raw in self.p.stdout:
            with self.cond:
                self.lines.append(raw.decode(errors="replace").rstrip("\n"))
                self.cond.notify_all()
        with self.cond:
            self.eof = True
            self.cond.notify_all()

    def wait_line(self, pattern, timeout):
        """The first match of pattern in the child's output; None on timeout or when it ended without one."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        with self.cond:
            while True:
                for ln in self.lines:
                    m = rx.search(ln)
                    if m:
                        return m
                left = end - time.monotonic()
                if left <= 0 or self.eof:
                    return None
                self.cond.wait(min(left, 0.2))

    def output(self, n=30):
        with self.cond:
            return "\n".join(self.lines[-n:])

    def stop(self, signals=(signal.SIGINT, signal.SIGTERM), grace=4.0):
        """Signals the child (then its group with SIGKILL); returns its exit status."""
        if self.p.poll() is None:
            for sig in signals:
                try:
                    self.p.send_signal(sig)
                except ProcessLookupError:
                    break
                try:
                    self.p.wait(grace / len(signals))
                    break
                except subprocess.TimeoutExpired:
                    pass
        try:
            os.killpg(self.p.pid, signal.SIGKILL)        # leftovers of its group (chromium's helpers)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            return self.p.wait(3)
        except subprocess.TimeoutExpired:
            return None


# --------------------------------------------------------------------------- DevTools over a pipe
class Cdp:
    def __init__(self, wfd, rfd):
        self.wfd, self.rfd = wfd, rfd
        self.next_id = 0
        self.cond = threading.Condition()
        self.results = {}
        self.events = []
        self.closed = False
        threading.Thread(target=self._reader, daemon=True).start()

    def _reader(self):
        buf = b""
        while True:
            try:
                chunk = os.read(self.rfd, 1 << 16)
            except OSError:
                chunk = b""
            if not chunk:
                with self.cond:
                    self.closed = True
                    self.cond.notify_all()
                return
            buf += chunk
            while b"\0" in buf:
                raw, buf = buf.split(b"\0", 1)
                try:
                    msg = json.loads(raw)
                except ValueError:
                    continue
                with self.cond:
                    if "id" in msg:
                        self.results[msg["id"]] = msg
                    else:
                        self.events.append(msg)
                    self.cond.notify_all()

    def send(self, method, params=None, session=None, timeout=10.0):
        with self.cond:
            self.next_id += 1
            mid = self.next_id
        msg = {"id": mid, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        data = json.dumps(msg).encode() + b"\0"
        try:
            while data:
                data = data[os.write(self.wfd, data):]
        except OSError as exc:
            raise Failure(f"DevTools pipe: {method}: {exc}")
        end = time.monotonic() + timeout
        with self.cond:
            while mid not in self.results:
                left = end - time.monotonic()
                if self.closed:
                    raise Failure(f"DevTools pipe closed (chromium exited?) during {method}")
                if left <= 0:
                    raise Timeout(f"no DevTools answer to {method} within {timeout:.0f} s")
                self.cond.wait(min(left, 0.2))
            res = self.results.pop(mid)
        if "error" in res:
            raise Failure(f"DevTools {method}: {res['error']}")
        return res.get("result", {})

    def events_since(self, start):
        with self.cond:
            return self.events[start:], len(self.events)


def start_chromium(binary, user_data_dir, log_path):
    # commands go to chromium's fd 3, answers come from its fd 4; high copies first, so the
    # shell's redirections cannot clobber one another
    cmd_r, cmd_w = os.pipe()
    res_r, res_w = os.pipe()
    a = fcntl.fcntl(cmd_r, fcntl.F_DUPFD, 20)
    b = fcntl.fcntl(res_w, fcntl.F_DUPFD, 20)
    os.close(cmd_r)
    os.close(res_w)
    argv = ["/bin/bash", "-c", f'exec "$@" 3<&{a} 4>&{b} {a}<&- {b}>&-', "bash", binary,
            "--headless=new", "--no-sandbox", "--disable-gpu", "--remote-debugging-pipe",
            f"--user-data-dir={user_data_dir}", "--no-first-run", "--no-default-browser-check",
            "--disable-extensions", "--disable-background-networking", "--disable-component-update",
            "--disable-sync", "--disable-default-apps", "--mute-audio", "--hide-scrollbars",
            "--disable-dev-shm-usage", "--window-size=1400,1000", "about:blank"]
    logf = open(log_path, "wb")
    try:
        proc = Proc("chromium", argv, stdout=logf, stderr=subprocess.STDOUT, pass_fds=(a, b))
    finally:
        logf.close()
        os.close(a)
        os.close(b)
    return proc, Cdp(cmd_w, res_r), (cmd_w, res_r)


# --------------------------------------------------------------------------- the page, from the browser
PROBE = r"""
(() => {
  if (!document.body || !document.getElementById('figures')) return { loading: true, url: location.href };
  const txt = id => { const e = document.getElementById(id); return e ? e.textContent : null; };
  const rows = Array.from(document.querySelectorAll('#runs-body tr[data-run-id]')).map(tr => ({
    id: tr.dataset.runId, cells: Array.from(tr.cells).map(td => td.textContent),
    v0: (tr.querySelector('td.v0') || {}).textContent || null,
    state: (tr.querySelector('td.state') || {}).textContent || null }));
  const palette = PALETTE;
  const canvases = {};
  for (const c of document.querySelectorAll('canvas')) {
    const out = { w: c.width, h: c.height, series: c.dataset.series || null, points: c.dataset.points || null,
                  nonwhite: 0, per_colour: palette.map(() => 0) };
    if (c.width > 0 && c.height > 0) {
      const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
      for (let i = 0; i < d.length; i += 4) {
        const r = d[i], g = d[i + 1], b = d[i + 2];
        if (r < 245 || g < 245 || b < 245) out.nonwhite++;
        for (let k = 0; k < palette.length; k++) {
          const p = palette[k];
          if (Math.abs(r - p[0]) + Math.abs(g - p[1]) + Math.abs(b - p[2]) < 60) out.per_colour[k]++;
        }
      }
    }
    canvases[c.id] = out;
  }
  const figs = Array.from(document.querySelectorAll('#figure-list img'))
    .filter(i => i.complete && i.naturalWidth > 0).map(i => i.alt);
  return { generated: document.body.dataset.reportGenerated || null, conn: document.body.dataset.conn || null,
           status: document.body.dataset.status || null, connText: txt('conn'), gLambda: txt('g-lambda'),
           k2: txt('k2'), studyName: txt('study-name'), studyState: txt('study-state'), refreshed: txt('refreshed'),
           converged: txt('converged'), rows, canvases, figures: figs,
           figuresHidden: document.getElementById('figures').hidden,
           marker: window.__monitorTestMarker || null };
})()
""".replace("PALETTE", json.dumps([list(p) for p in PALETTE]))


class Page:
    def __init__(self, cdp, session):
        self.cdp, self.session = cdp, session
        self.seen = 0
        self.problems = []
        self.last = None

    def eval(self, expr, timeout=10.0):
        res = self.cdp.send("Runtime.evaluate", {"expression": expr, "returnByValue": True}, self.session, timeout)
        if "exceptionDetails" in res:
            raise Failure(f"the test's own probe threw: {res['exceptionDetails']}")
        return res.get("result", {}).get("value")

    def collect_problems(self):
        evs, self.seen = self.cdp.events_since(self.seen)
        for ev in evs:
            m, p = ev.get("method"), ev.get("params", {})
            if m == "Runtime.exceptionThrown":
                det = p.get("exceptionDetails", {})
                exc = det.get("exception", {}).get("description") or det.get("text")
                self.problems.append(f"JS exception: {exc} (line {det.get('lineNumber')})")
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                args = " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))
                self.problems.append(f"console.{p.get('type')}: {args}")
            elif m == "Log.entryAdded":
                e = p.get("entry", {})
                # failed requests (404s, a stopped server) are the page's expected situations
                if e.get("level") == "error" and e.get("source") != "network":
                    self.problems.append(f"log error ({e.get('source')}): {e.get('text')}")
        return self.problems

    def no_problems(self, when):
        if self.collect_problems():
            raise Failure(f"{when}: " + "; ".join(self.problems))

    def wait(self, what, check, deadline, timeout):
        """Polls the probe until check(snapshot) returns None (all good) or a reason; fails on timeout."""
        start = time.monotonic()
        end = min(start + timeout, deadline.end)
        why = "not evaluated"
        while True:
            self.no_problems(what)
            self.last = self.eval(PROBE)
            why = "the page is still loading" if self.last.get("loading") else check(self.last)
            if why is None:
                return self.last
            if time.monotonic() >= end:
                cut = " (the test's whole time ran out)" if end < start + timeout else ""
                raise Timeout(f"{what}: still not so after {time.monotonic() - start:.1f} s{cut}: {why}\n"
                              f"  page state: {summary(self.last)}")
            time.sleep(0.15)


def summary(s):
    if not s or s.get("loading"):
        return repr(s)
    rows = ", ".join(f"{r['id']}[v0 {r['v0']!r}, state {r['state']!r}]" for r in s["rows"])
    canv = ", ".join(f"{k}: series {v['series']}, points {v['points']}, non-white {v['nonwhite']}, "
                     f"run colours {v['per_colour']}" for k, v in s["canvases"].items())
    return (f"generated={s['generated']!r} conn={s['conn']!r} ({s['connText']!r}) status={s['status']!r} "
            f"g-lambda={s['gLambda']!r} rows=[{rows}] canvases=[{canv}] figures={s['figures']}")


def check_rendered(expect_ids, generated, g_text, v0_checks):
    def check(s):
        if s["generated"] != generated:
            return f"data-report-generated is {s['generated']!r}, want {generated!r}"
        ids = [r["id"] for r in s["rows"]]
        if ids != expect_ids:
            return f"run rows {ids}, want {expect_ids}"
        for rid, text in v0_checks:
            row = next(r for r in s["rows"] if r["id"] == rid)
            if row["v0"] != text:
                return f"v_z(0,0) of {rid} shows {row['v0']!r}, want {text!r}"
        if not s["gLambda"] or g_text not in s["gLambda"]:
            return f"g-lambda shows {s['gLambda']!r}, want {g_text!r}"
        n = len(expect_ids)
        for cid, c in s["canvases"].items():
            if c["w"] == 0 or c["nonwhite"] < 500:
                return f"canvas {cid} is blank ({c['nonwhite']} non-white pixels)"
            need = 20 if cid in ("plot-collapse", "plot-vz-z") else 5
            short = [k for k in range(n) if c["per_colour"][k] < need]
            if short:
                return f"canvas {cid}: no curve/points in the colour of run(s) {[expect_ids[k] for k in short]}"
            if c["series"] != str(n):
                return f"canvas {cid} drew {c['series']} run series, want {n}"
        return None
    return check


# --------------------------------------------------------------------------- HTTP checks
def http_get(url, timeout=5.0):
    try:
        with urllib.request.urlopen(url, timeout=timeout) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def check_http(base, study):
    code, hdr, body = http_get(base)
    if code != 200:
        raise Failure(f"GET / -> HTTP {code}")
    if not hdr.get("Content-Type", "").startswith("text/html"):
        raise Failure(f"GET / Content-Type is {hdr.get('Content-Type')!r}, want text/html")
    with open(PAGE_FILE, "rb") as fh:
        want = fh.read()
    if body != want:
        raise Failure(f"GET / is not study/monitor/page.html ({len(body)} bytes served, {len(want)} in the file): "
                      "the binary embeds an older page? rebuild")
    for name in ("report.json", "fields.json", "status.json"):
        code, hdr, body = http_get(base + name)
        if code != 200:
            raise Failure(f"GET /{name} -> HTTP {code}")
        if "no-store" not in hdr.get("Cache-Control", ""):
            raise Failure(f"GET /{name}: Cache-Control is {hdr.get('Cache-Control')!r}, want no-store")
        with open(os.path.join(study, name), "rb") as fh:
            if json.loads(body) != json.loads(fh.read()):
                raise Failure(f"GET /{name} differs from the file")
    code, hdr, body = http_get(base + "plots/v0sq_vs_R.png")
    if code != 404:
        raise Failure(f"GET /plots/v0sq_vs_R.png before it exists -> HTTP {code}, want 404")
    try:
        err = json.loads(body)
    except ValueError:
        raise Failure(f"the 404 of /plots/v0sq_vs_R.png is not JSON: {body[:80]!r}")
    if not isinstance(err, dict) or "error" not in err:
        raise Failure(f"the 404 body has no \"error\": {body[:80]!r}")
    log("  ok  HTTP: / is page.html (text/html); the JSON files with Cache-Control: no-store; "
        "a missing PNG is 404 {\"error\": ...}")


# --------------------------------------------------------------------------- the test
def run(args):
    deadline = Deadline(TOTAL_BUDGET_S)
    tmp = tempfile.mkdtemp(prefix="siloflow_web_")
    study = os.path.join(tmp, "study")
    os.mkdir(study)
    server = chrome = None
    pipes = ()
    t0 = time.monotonic()
    try:
        now = datetime.now(timezone.utc).replace(microsecond=0)
        gen1, gen2 = utc(now - timedelta(seconds=40)), utc(now - timedelta(seconds=5))
        write_atomic(os.path.join(study, "report.json"), make_report(RUNS, G_LAMBDA_1, gen1, converged=False))
        write_atomic(os.path.join(study, "fields.json"), make_fields(RUNS))
        write_atomic(os.path.join(study, "status.json"),
                     make_status(RUNS, "running", ["finished", "running", "running"], 123.4))
        log(f"study directory {study}: 3 runs")

        if args.stand_in:
            argv = [sys.executable, os.path.abspath(__file__), "--serve-stand-in", study]
        else:
            argv = [args.siloflow, "monitor", study, "--http", "127.0.0.1:0", "--no-terminal"]
        log("server: " + " ".join(argv))
        server = Proc("server", argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        m = server.wait_line(r"monitor: serving (http://\S+)", min(15.0, deadline.left()))
        if not m:
            rc = server.p.poll()
            raise Failure("no 'monitor: serving http://HOST:PORT/' line from the server "
                          + (f"before it exited (status {rc})" if rc is not None else "within 15 s")
                          + f"; its output:\n{server.output()}")
        base = m.group(1)
        if not base.endswith("/"):
            base += "/"
        if re.search(r":0/$", base):
            raise Failure(f"the server printed port 0 ({base}), not the port it listens on")
        log(f"  ok  server listening: {base}")
        check_http(base, study)

        chrome, cdp, pipes = start_chromium(args.chromium, os.path.join(tmp, "chromium-profile"),
                                            os.path.join(tmp, "chromium.log"))
        try:
            version = cdp.send("Browser.getVersion", timeout=min(20.0, deadline.left()))
        except Failure as exc:
            with open(os.path.join(tmp, "chromium.log"), errors="replace") as fh:
                raise Failure(f"chromium did not answer: {exc}\n{fh.read()[-2000:]}")
        log(f"  ok  browser: {version.get('product')} (headless, DevTools over a pipe)")
        target = cdp.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = cdp.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for method in ("Runtime.enable", "Log.enable", "Page.enable"):
            cdp.send(method, session=session)
        cdp.send("Emulation.setDeviceMetricsOverride",
                 {"width": 1400, "height": 1000, "deviceScaleFactor": 1, "mobile": False}, session)
        page = Page(cdp, session)
        url = base + f"?refresh={args.refresh}"
        nav = cdp.send("Page.navigate", {"url": url}, session)
        if nav.get("errorText"):
            raise Failure(f"navigating to {url}: {nav['errorText']}")
        log(f"  ..  page {url}")

        # 1. the first render
        ids3 = [r[0] for r in RUNS]
        s = page.wait("first render", check_rendered(ids3, gen1, EXPECT_G_LAMBDA_1, [(EXPECT_V0_RUN, EXPECT_V0_TEXT)]),
                      deadline, 20)
        if s["conn"] != "ok" or s["status"] != "present":
            raise Failure(f"connection state {s['conn']!r}/{s['status']!r} ({s['connText']!r}), want ok/present")
        states = {r["id"]: r["state"] for r in s["rows"]}
        if states != {"study-R4": "finished", "study-R6": "running", "study-R8": "running (resumed)"}:
            raise Failure(f"state column {states}")
        if s["studyName"] != "webtest" or s["studyState"] != "running":
            raise Failure(f"header: study {s['studyName']!r}, state {s['studyState']!r}")
        if not s["converged"].startswith("no: k2_err"):
            raise Failure(f"study converged shows {s['converged']!r}, want 'no: k2_err ...'")
        log(f"  ok  first render: rows {ids3}; v_z(0,0) of {EXPECT_V0_RUN} = {EXPECT_V0_TEXT!r}; "
            f"g lambda {s['gLambda']!r}; states {states}; 4 canvases with one curve per run; "
            f"connection {s['connText']!r}")
        page.eval("window.__monitorTestMarker = 'no-reload'; true")

        # 2. a 4th run and another g lambda, written atomically
        runs4 = RUNS + [RUN4]
        write_atomic(os.path.join(study, "fields.json"), make_fields(runs4, seed=2))
        write_atomic(os.path.join(study, "status.json"),
                     make_status(runs4, "running", ["finished", "finished", "running", "running"], 161.0))
        write_atomic(os.path.join(study, "report.json"), make_report(runs4, G_LAMBDA_2, gen2, converged=True))
        ids4 = ids3 + [RUN4[0]]
        s = page.wait("after the 4th run", check_rendered(ids4, gen2, EXPECT_G_LAMBDA_2,
                                                          [(EXPECT_V0_RUN, EXPECT_V0_TEXT), (RUN4[0], EXPECT_V0_RUN4_TEXT)]),
                      deadline, 15)
        if s["marker"] != "no-reload":
            raise Failure("the page reloaded (the marker set from the test is gone)")
        row4 = next(r for r in s["rows"] if r["id"] == RUN4[0])
        if "n/a" not in row4["cells"][6] or row4["cells"][7] != "n/a" or not row4["cells"][8].startswith("no: "):
            raise Failure(f"the 4th run's nulls: W {row4['cells'][6]!r}, a_eff {row4['cells'][7]!r}, "
                          f"converged {row4['cells'][8]!r}")
        log(f"  ok  live update without reload: rows {ids4}; g lambda {s['gLambda']!r}; the 4th run's nulls "
            f"show as n/a (W {row4['cells'][6]!r}, a_eff {row4['cells'][7]!r}); converged {row4['cells'][8]!r}")

        # 3. the study finished and its figures drawn (all but k2_scan)
        for i, name in enumerate(FIGURES[:-1]):
            with open(os.path.join(study, name + ".png"), "wb") as fh:
                fh.write(tiny_png(160, 100, PALETTE[i % len(PALETTE)]))
        write_atomic(os.path.join(study, "status.json"), make_status(runs4, "finished", ["finished"] * 4, 175.5))
        want_figs = FIGURES[:-1]

        def figures_shown(s):
            if s["studyState"] != "finished":
                return f"study state {s['studyState']!r}"
            if s["figuresHidden"] or sorted(s["figures"]) != sorted(want_figs):
                return f"figures shown {s['figures']} (hidden {s['figuresHidden']}), want {want_figs}"
            return None
        s = page.wait("the figures of a finished study", figures_shown, deadline, 15)
        log(f"  ok  study finished: thumbnails of {s['figures']} (k2_scan.png absent, not shown)")
        if args.screenshot:
            metrics = cdp.send("Page.getLayoutMetrics", session=session)
            size = metrics.get("cssContentSize") or metrics.get("contentSize")
            shot = cdp.send("Page.captureScreenshot",
                            {"format": "png", "captureBeyondViewport": True,
                             "clip": {"x": 0, "y": 0, "width": 1400, "height": math.ceil(size["height"]), "scale": 1}},
                            session, timeout=20)
            with open(args.screenshot, "wb") as fh:
                fh.write(base64.b64decode(shot["data"]))
            log(f"  ok  screenshot {args.screenshot} (1400 x {math.ceil(size['height'])})")

        # 4. degraded: no status.json, then no server
        os.remove(os.path.join(study, "status.json"))
        code, _, body = http_get(base + "status.json")
        if code != 404 or "error" not in json.loads(body or b"{}"):
            raise Failure(f"GET /status.json after its removal -> HTTP {code} {body[:80]!r}, want 404 {{\"error\": ...}}")

        def no_status(s):
            if s["status"] != "absent" or "no status.json" not in (s["connText"] or ""):
                return f"status {s['status']!r}, connection line {s['connText']!r}"
            if any(r["state"] != "n/a" for r in s["rows"]) or len(s["rows"]) != 4:
                return f"rows {[(r['id'], r['state']) for r in s['rows']]}"
            return None
        s = page.wait("status.json removed", no_status, deadline, 10)
        log(f"  ok  status.json removed: {s['connText']!r}; state column n/a; study state {s['studyState']!r}")

        fetches = page.eval("performance.getEntriesByType('resource').filter(e => /json$/.test(e.name))"
                            ".map(e => [e.name.split('/').pop(), Math.round(e.duration)])") or []
        slowest = {}
        for name, ms in fetches:
            slowest[name] = max(ms, slowest.get(name, 0))
        log(f"  ..  info: {len(fetches)} JSON fetches by the page, the slowest of each (ms): {slowest}")
        rc = server.stop()
        log(f"  ..  server stopped (exit status {rc})")

        def unreachable(s):
            if s["conn"] != "unreachable" or "unreachable" not in (s["connText"] or ""):
                return f"connection {s['conn']!r} ({s['connText']!r})"
            if [r["id"] for r in s["rows"]] != ids4 or s["generated"] != gen2:
                return "the last data are gone"
            return None
        s = page.wait("server stopped", unreachable, deadline, 10)
        time.sleep(min(1.0, max(0.0, deadline.left() - 1)))     # a few more failed refreshes
        page.no_problems("after the server stopped")
        log(f"  ok  server gone: {s['connText']!r}; the last data stay; no JS exception or console error")
        log(f"PASS web.monitor_page ({time.monotonic() - t0:.1f} s)")
        return 0
    except Exception as exc:          # Failure, Timeout, and whatever else: always a message and exit 1
        if isinstance(exc, Failure):
            log(f"FAIL web.monitor_page: {exc}")
        else:
            import traceback
            log(f"FAIL web.monitor_page: unexpected {type(exc).__name__}: {exc}\n{traceback.format_exc()}")
        if server is not None and server.p.poll() is not None and server.lines:
            log("server output:\n" + server.output())
        return 1
    finally:
        if chrome is not None:
            try:
                if chrome.p.poll() is None:
                    cdp.send("Browser.close", timeout=3)
            except Failure:
                pass
            chrome.stop(signals=(signal.SIGTERM,), grace=3.0)
        for fd in pipes:
            try:
                os.close(fd)
            except OSError:
                pass
        if server is not None:
            server.stop()
        if args.keep:
            log(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("siloflow", nargs="?", help="the siloflow binary")
    ap.add_argument("--stand-in", action="store_true", help="serve with a Python stand-in, not siloflow")
    ap.add_argument("--serve-stand-in", metavar="DIR", help=argparse.SUPPRESS)
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("--refresh", type=int, default=400, help="the page's ?refresh=MS (default 400)")
    ap.add_argument("--screenshot", metavar="PNG", help="save a full-page screenshot of the finished study")
    ap.add_argument("--keep", action="store_true", help="keep the temporary directory")
    args = ap.parse_args()
    if args.serve_stand_in:
        return serve_stand_in(args.serve_stand_in)
    if not args.stand_in and not args.siloflow:
        ap.error("the siloflow binary (or --stand-in)")
    if args.siloflow and not os.access(args.siloflow, os.X_OK):
        log(f"FAIL web.monitor_page: {args.siloflow} is not an executable")
        return 1
    if not os.access(args.chromium, os.X_OK):
        log(f"FAIL web.monitor_page: no chromium at {args.chromium}")
        return 1

    def on_alarm(signum, frame):
        raise Timeout(f"the whole test ran past {TOTAL_BUDGET_S + 3:.0f} s")
    signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(int(TOTAL_BUDGET_S) + 3)
    try:
        return run(args)
    finally:
        signal.alarm(0)


if __name__ == "__main__":
    sys.exit(main())
