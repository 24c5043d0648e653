"""Run every benchmark under benchmarks/ and write REPORT.md, results.json and PNG plots.

Each benchmark runs as its own subprocess with ``--json`` (``--quick`` is passed through to
those that support it); its wall time is recorded, and a failing benchmark (non-zero exit,
time-out or output that is not JSON) is shown as a failure in the report instead of stopping
the run; report.py then exits 1 after writing everything. Outputs are written atomically
(hertzfix.files.write_bytes_atomic / write_json_atomic); non-finite numbers in a benchmark's
output are stored as null (and counted in results.json under "non_finite").

    python benchmarks/report.py [--quick] [--out DIR] [--only KEY,KEY] [--update-readme]
    python benchmarks/report.py --render-only [--out DIR] [--update-readme]   # from results.json

``--update-readme`` rewrites the "Performance and accuracy" section of README.md (between
``<!-- perf:start -->`` and ``<!-- perf:end -->``) from the figures of this run and copies the
two plots it embeds into benchmarks/results/.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from hertzfix.files import write_bytes_atomic, write_json_atomic

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
README = ROOT / "README.md"
DEFAULT_OUT = HERE / "results"

sys.path.insert(0, str(HERE))       # report_sections.py sits beside this script
from report_sections import RENDER, classic_summary, data_of, fmt, table  # noqa: E402

START, END = "<!-- perf:start -->", "<!-- perf:end -->"
README_PLOTS = ("stiffness.png", "classic.png")
STIFFNESS_MS = tuple(range(3, 13))
STIFFNESS_N = {m: 50_000 if m <= 5 else 30_000 if m <= 9 else 20_000 for m in STIFFNESS_MS}


def jobs(quick: bool):
    """(key, section, script, extra args, passes --quick, time-out s) of every benchmark run."""
    out = []
    for m in ((3, 7, 12) if quick else STIFFNESS_MS):
        args = ["--m", str(m)] + ([] if quick else ["--n", str(STIFFNESS_N[m]), "--repeats", "3",
                                                    "--loop", "300"])
        out.append((f"stiffness_m{m}", "stiffness", "bench_stiffness.py", args, True, 600))
    out += [
        ("preload", "preload", "bench_preload.py", [], True, 600),
        ("anytime", "anytime", "bench_anytime.py", [], True, 900),
        ("part_scaling", "part_scaling", "bench_part_scaling.py", [], True, 900),
        ("accuracy", "accuracy", "bench_accuracy.py", [], True, 900),
        ("classic", "classic", "bench_classic.py", [], True, 900),
        ("paper_table1", "classic", "paper_table1.py", [], False, 300),
        ("planner", "planner", "bench_planner.py", [], True, 1500),
        # one run per configuration keeps `make bench` within its time budget
        ("batch", "batch", "bench_batch.py", [] if quick else ["--runs", "1"], True, 900),
        ("stress", "stress", "bench_stress.py", [], True, 900),
        ("step", "step", "bench_step.py", [], True, 1800),                      # [issue 13]
        ("realparts", "realparts", "bench_realparts.py", ["--quick"] if quick else [], True,
         2400),
        ("parallel", "speed", "bench_parallel.py", ["--repeats", "5", "--skip-batch"], True, 1200),
        ("anytime_large", "speed", "bench_anytime.py", ["--large", "--limits", "3,5,10"], True,
         900),
        ("cli_anytime", "speed", "bench_cli_anytime.py", ["--repeats", "5"], True, 2400),
    ]
    return out


SECTIONS = ["stiffness", "preload", "anytime", "part_scaling", "accuracy", "classic", "planner",
            "batch", "stress", "step", "realparts", "speed"]


def machine() -> dict:
    load = os.getloadavg() if hasattr(os, "getloadavg") else (None, None, None)
    return {"cpus": os.cpu_count(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(), "numpy": np.__version__,
            "load_average": [round(x, 2) for x in load if x is not None]}


def clean(obj, counter):
    """obj with non-finite floats replaced by None (counted in counter[0])."""
    if isinstance(obj, float) and not math.isfinite(obj):
        counter[0] += 1
        return None
    if isinstance(obj, dict):
        return {str(k): clean(v, counter) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v, counter) for v in obj]
    return obj


def run_job(script, args, quick, passes_quick, timeout) -> dict:
    cmd = [sys.executable, str(HERE / script), "--json", *args]
    if quick and passes_quick:
        cmd.append("--quick")
    t = time.perf_counter()
    rec = {"cmd": " ".join([Path(cmd[0]).name, *cmd[1:]]).replace(str(ROOT) + "/", ""),
           "date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
           "load_before": machine()["load_average"][:1]}
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    except subprocess.TimeoutExpired:
        rec.update(ok=False, wall_s=time.perf_counter() - t, error=f"timed out after {timeout} s")
        return rec
    rec["wall_s"] = time.perf_counter() - t
    if p.returncode != 0:
        tail = "\n".join(p.stderr.strip().splitlines()[-8:])
        rec.update(ok=False, error=f"exit status {p.returncode}: {tail}")
        return rec
    try:
        counter = [0]
        rec["data"] = clean(json.loads(p.stdout, parse_constant=lambda c: float(c)), counter)
        rec["non_finite"] = counter[0]
        rec["ok"] = True
    except json.JSONDecodeError as exc:
        rec.update(ok=False, error=f"output is not JSON ({exc}): {p.stdout[:300]!r}")
    return rec



def machine_line(meta) -> str:
    m = meta["machine"]
    return (f"{m['cpus']} CPUs ({m['processor']}), {m['platform']}, Python {m['python']}, "
            f"numpy {m['numpy']}, load average {', '.join(map(str, m['load_average']))} at the "
            f"start")


def render_report(meta, results, out) -> str:
    figs = []
    head = ["# hertzfix benchmark report\n",
            f"Generated {meta['date']} by `benchmarks/report.py"
            f"{' --quick' if meta['quick'] else ''}` in {meta['total_s']:.0f} s.\n",
            f"Machine: {machine_line(meta)}; load average at the end "
            f"{', '.join(map(str, meta['load_average_end']))}. The machine may be shared "
            "with other work (see the load column): compare figures measured side by side in "
            "one benchmark rather than absolute times across runs.\n",
            table(["benchmark", "command", "measured", "wall s", "1-min load before", "status"],
                  [[k, f"`{r['cmd']}`", r.get("date") or "–", fmt(r["wall_s"], ".1f"),
                    fmt((r.get("load_before") or [None])[0], ".2f"),
                    "ok" if r["ok"] else "**FAILED**"] for k, r in results.items()])]
    if meta.get("partial_updates"):
        head.insert(2, "Later runs of some benchmarks alone (`--only`) are merged in: "
                    + "; ".join(f"{u.get('date')}: {', '.join(u.get('jobs', []))}"
                                for u in meta["partial_updates"])
                    + ". Each result's date is in the table.\n")
    body = [RENDER[s](results, out, figs) for s in SECTIONS]
    return "\n".join(head) + "\n\n" + "\n\n".join(body) + "\n"


# ----------------------------------------------------------------------------- README

def headline(meta, results) -> str:
    lines = []
    st = {int(k.removeprefix("stiffness_m")): r["data"] for k, r in results.items()
          if k.startswith("stiffness_m") and r["ok"]}
    if 7 in st:
        d = st[7]
        lines.append(f"- Stiffness of 7-contact fixtures (K to second order + λ_min): "
                     f"{1e6 / d['us_per_fixture']:,.0f} fixtures/s, {d['ratio_to_floor']:.1f}x "
                     f"numpy's bare batched eigvalsh and {d['speedup_over_loop']:.0f}x a "
                     "per-fixture loop.")
    p = data_of(results, "preload")
    if p and "7" in p:
        lines.append(f"- Preload re-solve at m = 7: equilibrium QP {p['7']['qp_median_ms']:.1f} "
                     f"ms, stiffest-preload conic program {p['7']['conic_median_ms']:.1f} ms.")
    a = data_of(results, "anytime")
    if a:
        last = str([c for c in a["parts"][0]["ratio_to_random"]["swap"]][-1])
        rs = [p["ratio_to_random"]["swap"].get(last) for p in a["parts"]]
        rs = [r for r in rs if r is not None]
        if rs:
            lines.append(f"- Planner: after {last} s the swap search's plan is "
                         f"{min(rs):.1f}–{max(rs):.1f}x stiffer (lowest natural frequency) than "
                         "random search's at equal time on the example parts.")
    s = data_of(results, "part_scaling")
    if s and s["rows"]:
        r = s["rows"][-1]
        lines.append(f"- Part preparation: {r['faces']:,} faces in {r['total_s']:.1f} s, peak "
                     f"{r['maxrss_mib'] / 1024:.2f} GiB (time ∝ faces^{s['time_exponent']:.2f}).")
    acc = data_of(results, "accuracy")
    if acc:
        fine = max(r["n"] for r in acc["hertz"])
        dev = max(abs(r["F_dev_pct"]) for r in acc["hertz"] if r["n"] == fine)
        lines.append(f"- Hertz force against an FFT boundary-element solution (r1/r2 = 1, 10, "
                     f"100; {fine}² grid): within {dev:.2f} %.")
    c = data_of(results, "classic")
    if c:
        summ = classic_summary(c)
        for m in ("linear", "first-order"):
            ls = [x[2][m][1] for x in summ if x[2][m][1] is not None]
            if ls:
                lines.append(f"- Planning with the {m} model loses "
                             f"{min(ls):.2f} to {max(ls):.2f} % of the lowest natural "
                             "frequency against hertzfix's Hertz-with-curvature plan"
                             + (" (negative: the classic plan came out better — search noise)."
                                if min(ls) < 0 else "."))
    return "\n".join(lines)


def readme_section(meta, results) -> str:
    m = meta["machine"]
    plots = [f"![{p}](benchmarks/results/{p})" for p in README_PLOTS]
    return "\n".join([
        START, "## Performance and accuracy", "",
        f"Measured by `make bench` on {meta['date'][:10]} on {m['cpus']} CPUs "
        f"({m['platform']}, Python {m['python']}, numpy {m['numpy']}, load average "
        f"{', '.join(map(str, m['load_average']))}); the full report with every table is "
        "`benchmarks/results/REPORT.md` (raw figures in `results.json`).", "",
        headline(meta, results), "", *plots, END])


def update_readme(meta, results, out) -> None:
    import shutil

    text = README.read_text()
    section = readme_section(meta, results)
    if START in text and END in text:
        pre, rest = text.split(START, 1)
        post = rest.split(END, 1)[1]
        text = pre + section + post
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    if out.resolve() != DEFAULT_OUT.resolve():
        for p in README_PLOTS:
            if (out / p).exists():
                write_bytes_atomic(DEFAULT_OUT / p, (out / p).read_bytes())
                shutil.copystat(out / p, DEFAULT_OUT / p)
    write_bytes_atomic(README, text.encode("utf-8"))


# ----------------------------------------------------------------------------- main

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="pass --quick to every benchmark")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    ap.add_argument("--only", default=None,
                    help="comma-separated job keys or section names to run (default: all)")
    ap.add_argument("--update-readme", action="store_true",
                    help="rewrite README.md's Performance and accuracy section")
    ap.add_argument("--render-only", action="store_true",
                    help="re-render REPORT.md and the plots from OUT/results.json (no runs)")
    a = ap.parse_args(argv)
    if a.render_only:
        saved = json.loads((a.out / "results.json").read_text())
        results = saved.pop("benchmarks")
        saved.pop("format", None)
        write_bytes_atomic(a.out / "REPORT.md", render_report(saved, results, a.out).encode())
        if a.update_readme:
            update_readme(saved, results, a.out)
        return 1 if any(not r["ok"] for r in results.values()) else 0
    only = set(a.only.split(",")) if a.only else None
    meta = {"date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "quick": a.quick, "machine": machine()}
    t0 = time.perf_counter()
    results = {}
    saved_path = a.out / "results.json"
    if only and saved_path.exists():
        # --only re-runs those jobs: the others keep their stored results (and the report its
        # other sections), each with the command and date it was measured by
        try:
            saved = json.loads(saved_path.read_text())
            results = saved.get("benchmarks", {})
        except (OSError, ValueError):
            saved, results = {}, {}
        # records stored before they had their own date: the last partial update that ran
        # them, else the full run's
        updates = saved.get("partial_updates") or []
        for key, rec in results.items():
            dates = [u.get("date") for u in updates if key in u.get("jobs", ())]
            rec.setdefault("date", dates[-1] if dates else saved.get("date"))
        meta["partial_updates"] = updates + [{"date": meta["date"], "jobs": sorted(only),
                                              "machine": meta["machine"]}]
        # the report stays the full run's (its date, machine and time), with this update
        # listed
        if saved.get("date") and saved.get("machine"):
            meta = {**{k: v for k, v in saved.items() if k not in ("format", "benchmarks")},
                    "partial_updates": meta["partial_updates"], "merged": True}
    for key, section, script, args, passes_quick, timeout in jobs(a.quick):
        if only and key not in only and section not in only:
            continue
        print(f"[report] {key}: running {script} ...", file=sys.stderr, flush=True)
        results[key] = rec = run_job(script, args, a.quick, passes_quick, timeout)
        print(f"[report] {key}: {'ok' if rec['ok'] else 'FAILED'} in {rec['wall_s']:.1f} s",
              file=sys.stderr, flush=True)
    if not meta.get("merged"):
        meta["total_s"] = time.perf_counter() - t0
        meta["load_average_end"] = machine()["load_average"]
    meta.pop("merged", None)
    a.out.mkdir(parents=True, exist_ok=True)
    report = render_report(meta, results, a.out)
    write_json_atomic(a.out / "results.json", {"format": "hertzfix.bench/1", **meta,
                                               "benchmarks": results})
    write_bytes_atomic(a.out / "REPORT.md", report.encode("utf-8"))
    if a.update_readme:
        update_readme(meta, results, a.out)
    failed = [k for k, r in results.items() if not r["ok"]]
    print(f"[report] wrote {a.out / 'REPORT.md'} in {meta['total_s']:.0f} s"
          + (f"; FAILED: {', '.join(failed)}" if failed else ""), file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
