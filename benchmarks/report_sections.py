"""The sections of benchmarks/report.py: one function per benchmark, results -> Markdown + plots.

Each ``sec_<name>(results, out, figs)`` renders its benchmark's records (``results[key]`` as
report.py stores them: ``ok``, ``data``, ``error``, ...) as a Markdown section, writing its plots
into ``out`` atomically; :data:`RENDER` maps the report's section keys to them.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from hertzfix.files import write_bytes_atomic

HERE = Path(__file__).resolve().parent

# ----------------------------------------------------------------------------- formatting

def fmt(x, spec=".4g", none="–"):
    if x is None:
        return none
    if isinstance(x, bool):
        return "yes" if x else "no"
    return format(x, spec)


def table(header, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def save_fig(fig, path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    write_bytes_atomic(path, buf.getvalue())


def new_fig(ncols=1, width=6.4, height=4.0):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width * ncols if ncols > 1 else width, height))
    axes = fig.subplots(1, ncols, squeeze=False)[0]
    return fig, axes


def data_of(results, key):
    r = results.get(key)
    return r["data"] if r and r.get("ok") else None


def failures(results, keys) -> str:
    if not any(k in results for k in keys):
        return "\n*Not run in this report.*\n"
    bad = [k for k in keys if k in results and not results[k]["ok"]]
    return "".join(f"\n**FAILED: `{k}`** — {results[k]['error']}\n" for k in bad)


# ----------------------------------------------------------------------------- sections

def sec_stiffness(results, out, figs):
    keys = [k for k in results if k.startswith("stiffness_m")]
    rows, pts = [], []
    for k in keys:
        d = data_of(results, k)
        if d is None:
            continue
        vec, floor, loop = (1e6 / d[x] for x in ("us_per_fixture", "eigvalsh_floor_us",
                                                   "loop_us_per_fixture"))
        pts.append((d["contacts"], vec, floor, loop))
        rows.append([d["contacts"], d["n_fixtures"], fmt(d["us_per_fixture"], ".2f"),
                     fmt(vec, ",.0f"), fmt(floor, ",.0f"), fmt(loop, ",.0f"),
                     fmt(d["ratio_to_floor"], ".2f"), fmt(d["speedup_over_loop"], ".0f")])
    text = ["## 1. Stiffness evaluation\n",
            "K (first and second order) plus λ_min of the scaled K̄ for random fixtures of m "
            "spherical tips, in one vectorized call (`bench_stiffness.py --m M`), beside numpy's "
            "batched `eigvalsh` of as many 6x6 matrices (the floor: λ_min alone costs that much) "
            "and a per-fixture Python loop over the same function, all in the same process. "
            "Medians of the repeats.\n",
            table(["m", "fixtures", "µs / fixture", "fixtures/s (vectorized)",
                   "fixtures/s (eigvalsh floor)", "fixtures/s (loop)", "x floor",
                   "speed-up over loop"], rows)]
    if pts:
        pts.sort()
        m, vec, floor, loop = (np.array(c) for c in zip(*pts, strict=True))
        fig, (ax,) = new_fig()
        ax.semilogy(m, floor, "s--", color="0.5", label="numpy eigvalsh floor (6x6)")
        ax.semilogy(m, vec, "o-", color="C0", label="hertzfix vectorized K + λ_min")
        ax.semilogy(m, loop, "^-", color="C3", label="per-fixture Python loop")
        ax.set_xlabel("contacts m")
        ax.set_ylabel("fixtures per second")
        ax.set_xticks(m)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        ax.set_title("Stiffness evaluation throughput")
        save_fig(fig, out / "stiffness.png")
        figs.append("stiffness.png")
        text.append("\n![stiffness throughput](stiffness.png)")
    text.append(failures(results, keys))
    return "\n".join(text)


def sec_preload(results, out, figs):
    d = data_of(results, "preload")
    text = ["## 2. Preload programs\n",
            "Re-solve times of the nearest-equilibrium QP and the stiffest-preload conic program "
            "(cvxpy + Clarabel, built once per m, re-solved with new parameters) for random "
            "feasible placements (`bench_preload.py`). Targets at m = 7: QP <= 5 ms, conic <= "
            "20 ms.\n"]
    if d:
        ms = sorted(d, key=int)
        text.append(table(["m", "placements", "QP build s", "QP re-solve ms (median)",
                           "conic build s", "conic re-solve ms (median)",
                           "conic max rel. gap"],
                          [[m, d[m]["n"], fmt(d[m]["qp_build_s"], ".3f"),
                            fmt(d[m]["qp_median_ms"], ".2f"), fmt(d[m]["conic_build_s"], ".3f"),
                            fmt(d[m]["conic_median_ms"], ".2f"),
                            fmt(d[m]["conic_max_rel_gap"], ".1e")] for m in ms]))
        fig, (ax,) = new_fig(height=3.4)
        x = [int(m) for m in ms]
        ax.plot(x, [d[m]["qp_median_ms"] for m in ms], "o-", label="equilibrium QP")
        ax.plot(x, [d[m]["conic_median_ms"] for m in ms], "s-", label="stiffest-preload conic")
        ax.set_xlabel("contacts m")
        ax.set_ylabel("median re-solve time, ms")
        ax.set_xticks(x)
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.3)
        ax.legend()
        save_fig(fig, out / "preload.png")
        figs.append("preload.png")
        text.append("\n![preload re-solve times](preload.png)")
    text.append(failures(results, ["preload"]))
    return "\n".join(text)


def sec_anytime(results, out, figs):
    d = data_of(results, "anytime")
    text = ["## 3. Planner quality against time\n",
            "Best quality found so far (lowest natural frequency, screening model) against wall "
            "time for each planner on each example part, same candidates and seed "
            "(`bench_anytime.py`). swap runs unlimited restarts until the budget; greedy is one "
            "deterministic log-det pass. The exhaustive optimum over the full candidate set is "
            "out of reach, so it is computed on a small candidate subset holding one planted "
            "feasible set, where each planner then searches for a short budget.\n"]
    if d:
        budget = d["seconds"]
        rows, rrows, erows = [], [], []
        for p in d["parts"]:
            for name in d["planners"]:
                c = p["curves"][name]
                rows.append([p["part"], p["candidates"], name,
                             fmt(c["quality"], ".5g", "infeasible"),
                             fmt(c["times"][-1] if c["times"] else None, ".2f"),
                             fmt(c["evaluations"], ",d")])
            for name, row in p["ratio_to_random"].items():
                rrows.append([p["part"], name] + [fmt(v, ".3f") for v in row.values()])
            e = p["exhaustive_subset"]
            if "optimum" in e:
                erows.append([p["part"], e["size"], fmt(e["sets"], ",d"),
                              fmt(e["seconds"], ".2f"), fmt(e["optimum"], ".5g")]
                             + [fmt(e.get(f"{n}_over_optimum"), ".4f", "infeasible")
                                for n in d["planners"]])
        marks = list(d["parts"][0]["ratio_to_random"]["swap"]) if d["parts"] else []
        text += [f"Budget {budget:g} s per planner and part, seed {d['seed']}.\n",
                 table(["part", "candidates", "planner", "best Hz", "last improvement s",
                        "sets screened"], rows),
                 "\nRatio planner / random at equal wall time (best-so-far values):\n",
                 table(["part", "planner"] + [f"{m} s" for m in marks], rrows),
                 f"\nExhaustive optimum on a candidate subset ({d['subset_seconds']:g} s per "
                 "planner there); planner / optimum:\n",
                 table(["part", "subset", "sets", "exhaustive s", "optimum Hz"]
                       + list(d["planners"]), erows)]
        if any(not p["curves"]["greedy"]["feasible"] for p in d["parts"]):
            text.append("\nWhere greedy shows *infeasible*, its log-det set (full rank to first "
                        "order) admits no frictionless equilibrium preload with every contact "
                        "loaded; greedy alone is a start for the other planners, not a planner "
                        "to use on its own.")
        fig, axes = new_fig(ncols=len(d["parts"]), width=4.6, height=3.8)
        colors = {"swap": "C0", "greedy": "C2", "random": "C3"}
        for ax, p in zip(axes, d["parts"], strict=True):
            for name in d["planners"]:
                c = p["curves"][name]
                if c["times"]:
                    t = np.r_[c["times"], max(budget, c["times"][-1])]
                    q = np.r_[c["best"], c["best"][-1]]
                    ax.step(np.maximum(t, 1e-3), q, where="post", color=colors.get(name),
                            label=name, lw=1.8)
                else:
                    ax.plot([], [], color=colors.get(name), label=f"{name}: no feasible set")
            ax.set_xscale("log")
            ax.set_xlabel("wall time, s")
            ax.set_title(f"{p['part']} ({p['candidates']} candidates)")
            ax.grid(True, which="both", alpha=0.3)
            ax.set_ylim(bottom=0)
        axes[0].set_ylabel("best lowest natural frequency, Hz")
        for ax in axes:
            ax.legend(loc="center right", fontsize=8)
        save_fig(fig, out / "anytime.png")
        figs.append("anytime.png")
        text.append("\n![anytime curves](anytime.png)")
    text.append(failures(results, ["anytime"]))
    return "\n".join(text)


def sec_scaling(results, out, figs):
    d = data_of(results, "part_scaling")
    text = ["## 4. Scaling of part preparation\n",
            "Load, repair, regions and surface recognition, and candidate sampling with "
            "normals, curvatures and edge distances, for meshes of increasing size, each in a "
            "fresh process (`bench_part_scaling.py`; default `--source cad`: a perforated plate "
            "built with manifold3d whose vertices lie on the true surfaces, as in a CAD export, "
            "its holes long sliver strips); peak memory is the process's VmHWM. Aim (issue 10): "
            "1M faces in <= 20 s and <= 2 GiB.\n"]
    if d:
        rows = d["rows"]
        text.append(table(["target faces", "faces", "file MiB", "load s", "sample s", "total s",
                           "peak MiB"],
                          [[fmt(r["target_faces"], ",d"), fmt(r["faces"], ",d"),
                            fmt(r["file_mib"], ".1f"), fmt(r["load_s"], ".2f"),
                            fmt(r["sample_s"], ".2f"), fmt(r["total_s"], ".2f"),
                            fmt(r["maxrss_mib"], ".0f")] for r in rows]))
        text.append(f"\nGrowth exponents (log-log fits): time ∝ faces^"
                    f"{fmt(d['time_exponent'], '.2f')}, memory ∝ faces^"
                    f"{fmt(d['memory_exponent'], '.2f')}. {d['candidates']} candidates.")
        big = [r for r in rows if r["faces"] >= 500_000]
        if big:
            r = big[-1]
            ok = r["total_s"] <= 20 and r["maxrss_mib"] <= 2048
            text.append(f"\nAt {r['faces']:,} faces: {r['total_s']:.1f} s, "
                        f"{r['maxrss_mib'] / 1024:.2f} GiB — aim {'met' if ok else 'NOT met'}.")
        fig, (ax,) = new_fig(height=3.8)
        f = np.array([r["faces"] for r in rows], float)
        ax.loglog(f, [r["total_s"] for r in rows], "o-", color="C0", label="time, s")
        ax.loglog(f, [r["maxrss_mib"] / 1024 for r in rows], "s-", color="C1",
                  label="peak memory, GiB")
        ax.axhline(60, color="C0", ls=":", lw=1)
        ax.axhline(2, color="C1", ls=":", lw=1)
        ax.set_xlabel("faces")
        ax.set_title("Part preparation (dotted: aims 60 s, 2 GiB)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="upper left")
        save_fig(fig, out / "part_scaling.png")
        figs.append("part_scaling.png")
        text.append("\n![part scaling](part_scaling.png)")
    text.append(failures(results, ["part_scaling"]))
    return "\n".join(text)


def sec_accuracy(results, out, figs):
    d = data_of(results, "accuracy")
    text = ["## 5. Accuracy of the mechanics\n",
            "Hertz point contact (hertzfix) against the ContactMechanics FFT boundary-element "
            "solution of the same elastic half-space problem (elliptic paraboloid, "
            "displacement-controlled), for ratios r1/r2 = 1, 10, 100 at two grid resolutions; "
            "and principal curvatures of analytic meshes against the closed forms "
            "(`bench_accuracy.py`). Deviations are (numerical − Hertz) / Hertz.\n"]
    if d:
        text.append(table(["r1/r2", "grid", "px per b", "δ µm", "F BEM N", "F Hertz N", "dF %",
                           "da %", "db %", "d area %", "edge?"],
                          [[fmt(r["ratio"], "g"), r["n"], fmt(r["px_per_b"], ".1f"),
                            fmt(r["delta"] * 1e6, ".2f"), fmt(r["F_num"], ".5g"),
                            fmt(r["F_hertz"], ".5g"), fmt(r["F_dev_pct"], "+.3f"),
                            fmt(r["a_dev_pct"], "+.2f"), fmt(r["b_dev_pct"], "+.2f"),
                            fmt(r["area_dev_pct"], "+.2f"), fmt(r["touches_edge"])]
                           for r in d["hertz"]]))
        text.append("\nCurvature error |k − k_exact|·R (hertzfix at sampled points, libigl at "
                    "vertices):\n")
        text.append(table(["shape", "mesh", "faces", "edge mm", "hertzfix mean", "hertzfix max",
                           "igl mean", "igl max"],
                          [[r["kind"], r["mesh"], fmt(r["faces"], ",d"),
                            fmt(r["edge_length"] * 1e3, ".3f"), fmt(r["hertzfix_mean"], ".2e"),
                            fmt(r["hertzfix_max"], ".2e"), fmt(r["igl_mean"], ".2e"),
                            fmt(r["igl_max"], ".2e")] for r in d["curvature"]]))
        text.append("\nLog-log slope of the mean error against the edge length (– where the "
                    "error is at round-off): "
                    + "; ".join(f"{s['kind']}: hertzfix {fmt(s['hertzfix_slope'], '.2f')}, igl "
                                f"{fmt(s['igl_slope'], '.2f')}" for s in d["curvature_slopes"]))
        fig, (ax,) = new_fig(height=3.8)
        for i, kind in enumerate(dict.fromkeys(r["kind"] for r in d["curvature"])):
            rs = [r for r in d["curvature"] if r["kind"] == kind]
            h = [r["edge_length"] * 1e3 for r in rs]
            ax.loglog(h, [max(r["hertzfix_mean"], 1e-16) for r in rs], "o-", color=f"C{i}",
                      label=f"{kind}, hertzfix")
            ax.loglog(h, [max(r["igl_mean"], 1e-16) for r in rs], "s--", color=f"C{i}",
                      label=f"{kind}, libigl")
        from matplotlib.ticker import ScalarFormatter

        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(ScalarFormatter())
        ax.set_xlabel("mean edge length, mm")
        ax.set_ylabel("mean |k − k_exact|·R")
        ax.set_title("Curvature error against resolution (floored at 1e-16)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
        save_fig(fig, out / "curvature.png")
        figs.append("curvature.png")
        text.append("\n![curvature error](curvature.png)")
    text.append(failures(results, ["accuracy"]))
    return "\n".join(text)


TABLE1 = [("eps", "ε", ".2f"), ("A", "A", ".3f"), ("k_bar", "k̄", ".3f"), ("xi_T", "ξ_T", ".4f"),
          ("xi_R", "ξ_R", ".3f"), ("delta0_over_dr", "δ0/Δr", ".4f"), ("phi_deg", "φ °", ".1f")]


def classic_summary(d):
    """(part, hertz Hz, {model: (Hz, loss %)}) from bench_classic's first seed per part."""
    out = []
    for r in d["rows"]:
        if r["seed"] == 0:
            out.append((r["part"], r["hertz_hz"],
                        {m: (v["quality"], v["loss_percent"]) for m, v in r["models"].items()}))
    return out


def sec_classic(results, out, figs):
    d = data_of(results, "classic")
    text = ["## 6. The classic model's error\n",
            "Every example part planned three times with the same candidates, seed, restarts and "
            "time limit, changing only the search model: `linear` (classic linear springs "
            "matched at the nominal preload — the usual practice), `first-order` (Hertz without "
            "the curvature terms) and `hertz` (full Hertz with curvature). Every finished plan "
            "is preloaded and analysed with full Hertz plus curvature, so the lowest natural "
            "frequencies compare fairly. Loss = 1 − f_model / f_hertz (`bench_classic.py`).\n"]
    if d:
        c = d["config"]
        text.append(f"{c['candidates']} candidates, {c['restarts']} restarts, time limit "
                    f"{c['time_limit']:g} s, {c['seeds']} seed(s).\n")
        rows, better = [], []
        for r in d["rows"]:
            cells = [r["part"], r["seed"]]
            for m in ("linear", "first-order", "hertz"):
                v = r["models"][m]
                cells += [fmt(v["quality"], ".5g"), fmt(v["loss_percent"], "+.1f"),
                          fmt(v["restart_spread"], ".3f")]
                if m != "hertz" and v["loss_percent"] is not None and v["loss_percent"] < 0:
                    better.append((r["part"], m, -v["loss_percent"]))
            rows.append(cells)
        text.append(table(["part", "seed", "linear Hz", "linear loss %", "linear spread",
                           "first-order Hz", "first-order loss %", "first-order spread",
                           "hertz Hz", "hertz loss %", "hertz spread"], rows))
        text.append("\n*spread*: worst / best restart of that search in its own model (1 = all "
                    "restarts agreed).")
        fo = [r["models"]["first-order"]["loss_percent"] for r in d["rows"]]
        lin = [r["models"]["linear"]["loss_percent"] for r in d["rows"]]
        if fo and all(x is not None and abs(x) < 0.5 for x in fo):
            text.append(f"\nThe first-order plans are within {max(abs(x) for x in fo):.2f} % of "
                        "the hertz plans: on these parts with these tips the curvature "
                        "(second-order) terms hardly change which contacts are best.")
        if lin and all(x is not None and x > 1 for x in lin):
            text.append("\nThe linear model's loss comes from treating each contact's stiffness "
                        "as a constant matched at its stress-limited preload, while in the "
                        "finished plan the preloads are set by equilibrium and each contact's "
                        "Hertz stiffness grows as f^(1/3) with its own preload.")
        if better:
            text.append("\n**A classic-model plan beat the hertz plan**: " + "; ".join(
                f"{p} with `{m}` by {x:.2f} %" for p, m, x in better)
                + ". The search is a time-limited heuristic (swap search with restarts, then "
                "refinement on the surface), so plans of near-equal quality come out in either "
                "order: differences of this size are search noise, not evidence that the "
                "classic model steers better. Where the models agree on the stiff directions "
                "(first-order vs hertz differ only by the curvature terms), this is expected.")
        fig, (ax,) = new_fig(height=3.6)
        summ = classic_summary(d)
        x = np.arange(len(summ))
        for i, m in enumerate(("linear", "first-order")):
            losses = [s[2][m][1] or 0.0 for s in summ]
            bars = ax.bar(x + (i - 0.5) * 0.38, losses, 0.38, label=m, color=f"C{i + 1}")
            ax.bar_label(bars, fmt="%.1f %%", fontsize=8)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(x, [s[0] for s in summ])
        ax.set_ylabel("loss of lowest natural frequency, %")
        ax.set_title("Planning with a classic model vs hertzfix's Hertz model")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend()
        save_fig(fig, out / "classic.png")
        figs.append("classic.png")
        text.append("\n![classic model loss](classic.png)")
    p = data_of(results, "paper_table1")
    text.append("\n### Table 1 of the paper (Lin, Burdick & Rimon, Sec. 6, Ex. 6.2)\n")
    if p:
        for key, label in (("table1_simplified", "with the paper's three simplifications"),
                           ("table1_exact", "with exact geometry")):
            text.append(f"\n{label.capitalize()} (`paper_table1.py`):\n")
            text.append(table([h for _, h, _ in TABLE1],
                              [[fmt(r[k], s) for k, _, s in TABLE1] for r in p[key]]))
    text.append(failures(results, ["classic", "paper_table1"]))
    return "\n".join(text)


def sec_planner(results, out, figs):
    d = data_of(results, "planner")
    text = ["## 7. Planner benchmark\n", "`bench_planner.py`: (a) a large part end to end, (b) "
            "the exhaustive optimum on planted small candidate sets, (c) swap against random "
            "search at equal time.\n"]
    if d:
        a = d["large_part"]
        text.append(f"(a) {a['faces']:,} faces, {a['candidates']} candidates: "
                    + ", ".join(f"{k} {v:.2f} s" for k, v in a["timings"].items())
                    + f". Search quality {a['search_quality']:.5g} Hz, final "
                      f"{a['final_quality']:.5g} Hz; a {a['factor']}x longer multistart reached "
                      f"{a['reference_quality']:.5g} Hz (ratio {a['ratio']:.4f}).\n")
        e = d["exhaustive"]
        text.append(f"(b) swap reached the exhaustive optimum on "
                    f"{100 * e['found_fraction']:.1f} % of {len(e['instances'])} subsets of "
                    f"{e['size']} candidates.\n")
        text.append("(c)\n")
        text.append(table(["part", "candidates", "seconds", "swap Hz", "random Hz", "ratio",
                           "seeds"],
                          [[r["part"], r["candidates"], fmt(r["seconds"], "g"),
                            fmt(r["swap"], ".5g"), fmt(r["random"], ".5g"), fmt(r["ratio"], ".3f"),
                            r["seeds"]] for r in d["versus_random"]]))
    text.append(failures(results, ["planner"]))
    return "\n".join(text)


def sec_batch(results, out, figs):
    d = data_of(results, "batch")
    text = ["## 8. Batch planning\n", "`bench_batch.py`: `plan_batch` over the example parts "
            "in-process and on a local Dask cluster.\n"]
    if d:
        text.append(f"Plan options `{' '.join(d['plan_options'])}`, {d['runs']} run(s) per "
                    "configuration.\n")
        text.append(table(["executor", "workers", "start-up s", "median s", "parts/min", "ok",
                           "failed"],
                          [[r["executor"], r["workers"], fmt(r["startup_s"], ".2f"),
                            fmt(r["median_s"], ".2f"), fmt(r["parts_per_minute"], ".1f"),
                            r["counts"]["ok"], r["counts"]["failed"]] for r in d["rows"]]))
        o = d.get("dask_overhead_1_worker") or {}
        text.append(f"\nDask overhead with 1 worker: {fmt(o.get('seconds'), '.2f')} s "
                    f"({fmt(100 * o['relative'] if o.get('relative') is not None else None, '.1f')}"
                    f" %); speed-up of 2 over 1 Dask workers: "
                    f"{fmt(d.get('speedup_2_over_1_dask_workers'), '.2f')}.")
    text.append(failures(results, ["batch"]))
    return "\n".join(text)


def sec_stress(results, out, figs):
    d = data_of(results, "stress")
    text = ["## 9. Stress limits: first yield / SF and hardened tips\n",
            "`bench_stress.py`: (a) the largest sub-surface stress on the axis under elliptical "
            "Hertz pressure, c(b/a, ν) = max τ1/p0 (Tresca) and max σ_vM/p0 (von Mises), with "
            "the depth of the maximum, from the project's quadrature of the Boussinesq field "
            "(docs/theory.md §6b); (b) the example grasps and plans before (the first version's "
            "rule τ = 0.31 p_max ≤ 0.6 σ_a, `steel` tips with σ_a = 140 MPa) and after (first "
            "yield of the weaker body / 1.5, Tresca, `bearing-steel` tips).\n"]
    if d:
        text.append(f"![shear factor]({d['plot'].split('/')[-1]})\n")
        nus = [f"{nu:.2f}" for nu in d["nus"]]
        text.append(table(["b/a"] + [f"ν = {nu}: τ1/p0, z/b, σ_vM/p0" for nu in nus],
                          [[fmt(r["b_over_a"], ".2f")] + [
                              f"{r[nu]['tresca']:.4f}, {r[nu]['depth_b']:.3f}, "
                              f"{r[nu]['von_mises']:.4f}" for nu in nus] for r in d["factors"]]))
        text.append(f"\nBefore: measured on {d['before_code']}; the commands are stored in "
                    "`benchmarks/results/stress_before.json`. After: measured by this run. "
                    "\"Same contacts\" re-preloads the before plan's contacts, so it shows the "
                    "rule alone; a new plan also differs by the time-limited search.\n")
        before = {c["name"]: c for c in d["before"]}

        def forces(f):
            f = np.asarray(f)
            return f"Σ {f.sum():.4g} ({f.min():.3g}–{f.max():.3g})"
        rows = []
        for c in d["after"]:
            b = before[c["name"]]
            rows.append([c["name"], c["variant"], forces(b["forces"]),
                         fmt(b["lowest_frequency_hz"], ".5g"), forces(c["forces"]),
                         fmt(c["lowest_frequency_hz"], ".5g"),
                         f"{c['governing']}, {c['limit']}"])
        text.append(table(["case", "after is", "before forces N", "before f1 Hz",
                           "after forces N", "after f1 Hz", "critical contact"], rows))
        rep = d.get("repeat")
        if rep:
            text.append(f"\nThe before plans come from a time-limited search on a loaded machine: "
                        f"repeating the {rep['name']} plan gave f1 = "
                        f"{rep['lowest_frequency_hz']:.5g} Hz (vs "
                        f"{before[rep['name']]['lowest_frequency_hz']:.5g} Hz above); that is why "
                        "the comparison re-preloads the same contacts. shaft_vblock is free to "
                        "turn about its axis (f1 ≈ 0); its second frequency goes from "
                        + " to ".join(
                            f"{c['natural_frequencies_hz'][1]:.5g}" for c in
                            (before["shaft_vblock"], next(a for a in d["after"]
                                                          if a["name"] == "shaft_vblock")))
                        + " Hz.")
        text.append("\nThe before commands: " + "; ".join(
            f"`{c['command']}`" for c in d["before"]) + ". After: " + "; ".join(
            f"`{c['command']}`" for c in d["after"]) + ".")
    text.append(failures(results, ["stress"]))
    return "\n".join(text)


def sec_step(results, out, figs):
    """[issue 13] STEP parts with exact B-rep geometry against their STL twins."""
    d = data_of(results, "step")
    text = ["## 10. STEP parts: exact B-rep geometry\n",
            "`bench_step.py`: every STEP file of the real-parts folder loaded (read, tessellate, "
            "classify edges), sampled (exact candidates) and planned with the default settings; "
            "where an STL twin exists, the mesh path is planned with the same settings and its "
            "curvature compared with the exact one at the mesh's candidates (relative error on "
            "curved faces; share of planar-face points where the mesh sees curvature).\n"]
    if d and d.get("skipped"):
        text.append(f"*Skipped: {d['skipped']}.*")
    elif d:
        text.append(f"Plans: 7 contacts, tip {d['tip_radius_m'] * 1e3:.3g} mm, "
                    f"{d['candidates']} candidates, time limit {d['time_limit_s']:.3g} s.\n")

        def hz(o):
            if not o:
                return "–"
            return fmt(o.get("frequency_hz"), ".4g") if o.get("planned") else "refused"
        rows = []
        for r in d["results"]:
            cv = r.get("curvature") or {}
            rows.append([r["file"], r.get("faces", "–"), fmt(r.get("load_s"), ".2f"),
                         fmt(r.get("candidates_s"), ".2f"),
                         fmt((r.get("exact") or {}).get("plan_s"), ".1f"), hz(r.get("exact")),
                         hz(r.get("mesh")),
                         fmt(cv.get("curved_rel_error_median"), ".2%"),
                         fmt(cv.get("curved_rel_error_p95"), ".2%"),
                         fmt(cv.get("planar_points_with_mesh_curvature"), ".1%")])
        text.append(table(["file", "faces", "load s", "candidates s", "plan s", "exact Hz",
                           "mesh Hz", "k err median", "k err p95", "planar with k ≠ 0"], rows))
        refusals = [f"- {r['file']} ({k}): {r[k]['reason']}" for r in d["results"]
                    for k in ("exact", "mesh") if r.get(k) and not r[k].get("planned")]
        if refusals:
            text.append("\nRefused:\n\n" + "\n".join(refusals))
    text.append(failures(results, ["step"]))
    return "\n".join(text)


def sec_realparts(results, out, figs):
    d = data_of(results, "realparts")
    text = ["## 11. Real CAD parts\n", "`bench_realparts.py`: every mesh of the realparts library "
            "(SolidWorks, Fusion 360, Onshape, Inventor, FreeCAD, OpenSCAD exports) planned with "
            "the default settings, each plan verified (planners/verify.py) or refused.\n"]
    if d:
        import importlib.util

        spec = importlib.util.spec_from_file_location(
            "bench_realparts", HERE / "bench_realparts.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        text.append(f"Time limit {d['time_limit']:g} s, load average "
                    f"{', '.join(f'{x:.2f}' for x in d['load_average'])}.\n")
        text.append(mod.table(d["parts"]))
        text.append("\nHow to read the refusals: a part whose reachable surfaces are all, within "
                    "the mesh's faceting, surfaces of revolution about one axis (the pulley, the "
                    "retainer ring, the shaft once its bolt holes are out of the tip's reach) "
                    "cannot be held against spinning about that axis by frictionless contacts; "
                    "the message names the axis. A refusal is the answer, not a failure: hold "
                    "such a part on a non-round feature, or with friction.\n")
    text.append(failures(results, ["realparts"]))
    return "\n".join(text)


def sec_speed(results, out, figs):
    """§12: every core (bench_parallel.py), the anytime curve of the whole pipeline on the
    96k-face bracket (bench_anytime.py --large) and the whole command at short limits
    (bench_cli_anytime.py)."""
    text = ["## 12. Speed: every core, and quality against time on a large part\n"]
    par = data_of(results, "parallel")
    if par:
        c, p = par["ceiling"], par["plan"]
        text.append(f"`hertzfix plan --jobs {p['jobs']}` against `--jobs 1` on "
                    f"{Path(p['part']).name}, {p['restarts']} restarts, {p['candidates']} "
                    f"candidates, median of {p['repeats']} alternating runs "
                    f"(`bench_parallel.py`); the same plan: {'yes' if p['same_plan'] else 'NO'}. "
                    f"The machine's own ceiling, measured in the same run (two copies of a numpy "
                    f"workload at once against one after the other): {c['median']:.2f}x.\n")
        rows = [[f"--jobs {n}", fmt(v["wall_s"], ".2f"), fmt(v["search_s"], ".2f")]
                for n, v in p["median"].items()]
        rows.append(["speed-up", fmt(p["speedup_wall"], ".2f") + "x",
                     fmt(p["speedup_search"], ".2f") + "x"])
        text.append(table(["", "whole command s", "search stage s"], rows))
        if "allowed_speedup_wall" in p:
            text.append("\nPair by pair (whole command, and the ceiling measured just before "
                        "the pair): " + ", ".join(f"{q['speedup_wall']:.2f}x/{q['ceiling']:.2f}x"
                                                  for q in p["pairs"])
                        + f". What the pairs' median ceiling ({p['pair_ceiling_median']:.2f}x) "
                        f"allows the whole command: {p['allowed_speedup_wall']:.2f}x (Amdahl: "
                        f"its first {p['start_s']:.2f} s, the interpreter's start and the "
                        "imports, run in one process whatever `--jobs`; the rest at best at the "
                        "ceiling).\n")
        lim = par.get("limit")
        if lim:
            text.append(f"\nThe quality reached at `--time-limit {lim['time_limit']:g}` (1000 "
                        "restarts asked, so that the limit cuts them), medians of "
                        f"{lim['repeats']}:\n")
            text.append(table(["", "wall s", "restarts run", "search Hz", "final Hz"],
                              [[f"--jobs {n}", fmt(v["wall_s"], ".2f"),
                                fmt(v["restarts_run"], "g"), fmt(v["search_quality"], ".5g"),
                                fmt(v["final_quality"], ".5g")]
                               for n, v in lim["median"].items()]))
    big = data_of(results, "anytime_large")
    if big:
        ref = big["reference_quality"]
        text.append(f"\nThe whole `plan` pipeline (plan_part with the command's time reserves, "
                    f"{big['jobs']} jobs) on the {big['faces']:,}-face bracket "
                    f"({big['candidates']} candidates) at each time limit, against a "
                    f"{big['factor']}x multistart on the same candidates "
                    f"({big['reference_restarts']} restarts, {big['reference_seconds']:.0f} s): "
                    f"{ref:.5g} Hz. Times count from the start of plan_part (the command's "
                    "imports come before: see the command columns).\n")
        rows = [[fmt(r["time_limit"], "g"), fmt(r["timings"]["load"] + r["timings"]["candidates"],
                                                 ".2f"),
                 fmt(r["timings"]["search"], ".2f"), fmt(r["timings"]["total"], ".2f"),
                 r["restarts_run"], fmt(r["search_quality"], ".5g"), fmt(r["ratio"], ".4f")]
                + ([fmt(r["command"]["wall_s"], ".2f"), fmt(r["command"]["ratio"], ".4f"),
                    "yes" if r["command"]["warned_over_limit"] else "no"]
                   if "command" in r else [])
                for r in big["runs"]]
        cmd = ["command wall s", "command x reference", "warned: over the limit"] \
            if big["runs"] and "command" in big["runs"][0] else []
        text.append(table(["limit s", "preparation s", "search s", "plan_part s", "restarts",
                           "search Hz", "x reference"] + cmd, rows))
        if cmd:
            text.append("\nThe command columns: `hertzfix plan` itself at each limit, its wall "
                        "time from process start to exit (imports, pictures and plan.html "
                        "included).\n")
        fig, axes = new_fig(ncols=1, width=7.0, height=4.0)
        ax = axes[0]
        for r in big["runs"]:
            if r["times_since_start"]:
                t = np.r_[r["times_since_start"], r["timings"]["total"]]
                q = np.r_[r["best"], r["best"][-1]] / ref
                ax.step(t, q, where="post", lw=1.6, label=f"--time-limit {r['time_limit']:g}")
        ax.axhline(0.99, color="0.4", ls="--", lw=0.8, label="0.99 of the reference")
        ax.set_xlabel("time since plan_part started, s")
        ax.set_ylabel("best screened quality / reference")
        ax.set_ylim(0, 1.05)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
        save_fig(fig, out / "anytime_large.png")
        figs.append("anytime_large.png")
        text.append("\n![anytime curve on the 96k-face bracket](anytime_large.png)")
    cli = data_of(results, "cli_anytime")
    if cli:
        text.append(cli_anytime_text(cli))
    text.append(failures(results, ["parallel", "anytime_large", "cli_anytime"]))
    return "\n".join(text)


def cli_anytime_text(d) -> str:
    """[issue 31] The whole command at short limits (bench_cli_anytime.py --json): one row per
    part, limit and cache state, then the targets."""
    load = ", ".join(f"{x:.2f}" for x in d["load_before"])
    text = ["\n### The whole command at a short `--time-limit` (issue 31, "
            "`bench_cli_anytime.py`)\n",
            "`hertzfix plan` as a user runs it (a fresh process: imports, preparing the part or "
            "reading the cache, the search, the finish, plan.json, the pictures and plan.html), "
            "each run's wall time from just before the process starts to its exit, its quality "
            "against a `--time-limit 60` plan of the same part measured in the same run. Cold: "
            "an empty `--cache-dir`; warm: the folder the cold run has just filled. Repeat k "
            f"runs with `--seed k`; medians of {d['repeats']} runs. Load average before the "
            f"runs {load} on {d['cpus']} cores.\n"]
    rows = []
    for name, part in d["parts"].items():
        for r in part["rows"]:
            n = len(r["runs"])
            rows.append([f"{name} ({part['faces']:,} faces)", fmt(r["time_limit"], "g"),
                         r["cache"], f"{r['hits']}/{n}", fmt(r["median_read_or_prepare_s"], ".2f"),
                         fmt(r["median_search_start_s"], ".2f"), fmt(r["median_search_s"], ".2f"),
                         fmt(r["median_after_search_s"], ".2f"), fmt(r["median_wall_s"], ".2f"),
                         fmt(r["worst_wall_s"], ".2f"), fmt(r["median_ratio"], ".3f"),
                         fmt(r["worst_ratio"], ".3f"), r["over_5_percent"],
                         f"{r.get('files_after_exit', 0)}/{n}",
                         fmt(r.get("median_files_s"), ".2f"), f"{r.get('no_plan', 0)}/{n}",
                         fmt(r.get("median_cache_stored_s"), ".2f")])
    text.append(table(["part", "limit s", "cache", "hits", "prep s", "search starts s",
                       "search s", "after it s", "wall s", "worst", "ratio", "worst",
                       "> 5 % over", "files after exit", "all files at s", "no plan",
                       "cached at s"], rows))
    text.append("\nFiles after exit: runs whose plan.png and convergence.png (or plan.html) "
                "were not written when the limit came; the command ended without them, and its "
                "painter (or a child for the page) wrote them into the plan's folder after it "
                "(the note on stderr says so). All files at: when plan.png, convergence.png and "
                "plan.html were all there, s after the start (median). No plan: runs that "
                "ended at their limit without a plan (exit status 3: the part could not be "
                "prepared in time; counted as ratio 0, the other columns are of the runs with a "
                "plan); their preparation went on after the exit and stored the part in the "
                "cache, at the time in 'cached at s' (median), where the warm run found it.")
    refs = "; ".join(f"{name} {p['reference']['quality']:.6g} Hz in "
                     f"{p['reference']['wall_s']:.1f} s"
                     + (", converged" if p["reference"]["converged"] else ", NOT converged")
                     for name, p in d["parts"].items())
    text.append(f"\nThe 60 s plans (seed 0): {refs}. Targets:\n")
    for c in d["checks"]:
        text.append(f"- {'met' if c['met'] else '**not met**'}: {c['target']} — "
                    f"{c['median_wall_s']:.2f} s, {c['median_ratio']:.3f}")
    text.append(f"- runs more than 5 % past their limit: {d['runs_over_5_percent']} of "
                f"{d['runs']}")
    return "\n".join(text)


RENDER = {"stiffness": sec_stiffness, "preload": sec_preload, "anytime": sec_anytime,
          "part_scaling": sec_scaling, "accuracy": sec_accuracy, "classic": sec_classic,
          "planner": sec_planner, "batch": sec_batch, "stress": sec_stress,
          "step": sec_step, "realparts": sec_realparts, "speed": sec_speed}
