"""`mjsocial bench --report`: the simulation and scene benchmarks in one JSON plus a Markdown table.

Adds memory figures: the peak resident memory of each process, named (this one, through the one-env
cases, each case's env closed as it ends; each worker process; the growth run's), and the growth of
resident memory over a long run of env steps, in a spawned process of its own, measured after each of
several equal segments. The task keeps bounded caches (the people's planned paths, the goals' distance
fields, per scene), which fill during the first episodes; a leak shows as growth that goes on in the last
segments.
"""

from __future__ import annotations

import json
import multiprocessing
import time
from pathlib import Path

from eval.benchmarks import scenes, sim

#: Segments of the memory-growth run, each measured after it.
SEGMENTS = 6


def _rss_mb() -> float:
    """Current resident set size of this process, MiB (Linux /proc)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def memory_growth(steps: int, segments: int = SEGMENTS) -> dict:
    """RSS (MiB) after warm-up, and its growth after each of ``segments`` runs of ``steps // segments`` control
    steps of the medium depth task (each with its own policy seed); ``process_peak_rss_mib``: this process's peak
    (`sim.peak_rss_mib`, read once the env is closed, or the highest RSS read here where that is higher: the
    kernel's counters are approximate, and VmHWM was seen 0.05 MiB under an RSS read before it). Run it in a
    process of its own (`memory_growth_process`): in one that has run other envs, their memory is in the
    figures."""
    env = sim._make_env("medium")
    try:
        sim._run_steps(env, 200)
        before = _rss_mb()
        t = time.perf_counter()
        per_segment, growth = steps // segments, []
        for k in range(segments):
            sim._run_steps(env, per_segment, seed=k + 1)
            growth.append(_rss_mb() - before)
        seconds = time.perf_counter() - t
    finally:
        env.close()
    peak = max(sim.peak_rss_mib(), before + max(growth))
    return {"steps": per_segment * segments, "rss_after_warmup_mib": before, "rss_after_mib": before + growth[-1],
            "growth_mib": growth[-1], "growth_by_segment_mib": growth,
            "growth_last_segment_mib": growth[-1] - (growth[-2] if segments > 1 else 0.0),
            "seconds": seconds, "process_peak_rss_mib": peak}


def memory_growth_process(steps: int, segments: int = SEGMENTS) -> dict:
    """`memory_growth` in a spawned process of its own (its figures, its peak, are that process's)."""
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        return pool.apply(memory_growth, (steps, segments))


#: Timed builds of each scene from the cache (`scenes.run`'s ``cached_repeats``).
CACHED_REPEATS = 5


def run(steps: int, blocks: int, workers: int, long_steps: int, skip_scan: bool) -> dict:
    """The report's results: ``setup`` (`sim.setup`: the parameters, versions, GL, CPU), ``simulation``
    (`sim.run`), ``memory`` and ``scenes``."""
    parameters = {"steps": steps, "blocks": blocks, "workers": workers, "report": True, "long_steps": long_steps,
                  "skip_scan": skip_scan, "cached_repeats": CACHED_REPEATS}
    results = {"setup": None, "simulation": sim.run(steps, blocks, workers)}
    # This process's peak through the one-env cases (each env closed as its case ends), before the scene
    # builds (whose meshes take far more, in this process and in CoACD's); the workers' are their own.
    simulation_peak = sim.peak_rss_mib()
    results["memory"] = {**memory_growth_process(long_steps), "process": "the growth run: a spawned process of its own",
                         "simulation_peak_rss_mib": simulation_peak,
                         "workers_peak_rss_mib": max(p for case in results["simulation"].values()
                                                     for p in case.get("per_worker_peak_rss_mib", ()))}
    results["scenes"] = scenes.run(skip_scan, cached_repeats=CACHED_REPEATS, workers=workers)
    cases = [*results["simulation"], "memory", *(f"scene {name}" for name in results["scenes"]["cases"])]
    results["setup"] = sim.setup(parameters, cases, results["simulation"]["depth"].get("gl_renderer"))
    return results


def markdown(results: dict) -> str:
    s = results["simulation"]
    d, st = s["depth"], s["state"]
    w = next(v for k, v in s.items() if k.startswith("depth_") and k.endswith("_workers"))
    sw = next(v for k, v in s.items() if k.startswith("state_") and k.endswith("_workers"))
    m = results["memory"]
    rows = [
        "| figure | value | target |", "|---|---|---|",
        f"| steps/s, one env, depth {d['depth_size']}², {d['humans']} people | {d['steps_per_s']:.0f} | ≥ 300 |",
        f"| step time / depth render alone (median over blocks) | {d['step_over_render']:.2f} (step "
        f"{d['ratio_step_ms']:.2f} ms, render alone {d['ratio_render_alone_ms']:.2f} ms) | ≤ 1.5 |",
        f"| step split, ms (median block: {d['step_ms']:.2f} ms) | "
        + ", ".join(f"{k} {v:.2f}" for k, v in d["split_ms"].items()) + " | |",
        f"| steps/s, depth, {w['workers']} worker processes (total) | {w['total_steps_per_s']:.0f} | |",
        f"| steps/s, state observations, {st['humans']} people, one env | {st['steps_per_s']:.0f} | ≥ 3000 |",
        f"| state step split, ms (median block: {st.get('step_ms', 1e3 / st['steps_per_s']):.2f} ms) | "
        + ", ".join(f"{k} {v:.2f}" for k, v in st["split_ms"].items()) + " | |",
        f"| steps/s, state observations, {sw['workers']} worker processes (total) | {sw['total_steps_per_s']:.0f} | |",
        f"| MuJoCo's 15 steps of a control step alone, ms: depth case / state case | {d['mujoco_alone_ms']:.3f} / "
        f"{st['mujoco_alone_ms']:.3f} | |",
        f"| state env: build / first reset / later resets | {st['env_build_s']:.2f} s / {st['first_reset_s']:.2f} s / "
        f"{st['reset_ms']:.1f} ms | |",
        *_peak_rows(m),
        f"| memory: growth over {m['steps']} steps (of which the last {m['steps'] // len(m['growth_by_segment_mib'])}) | "
        f"{_signed(m['growth_mib'])} MiB ({_signed(m['growth_last_segment_mib'])} MiB) | last ~0 |",
    ]
    for name, case in results["scenes"]["cases"].items():
        f = case["first"]
        rows.append(f"| scene `{name}` ({f['triangles']} triangles, {f['hulls']} hulls), first build | "
                    f"{f['total_s']:.1f} s | ≤ {case['target_first_s']} s |")
        if "cached_median_s" in case:
            rows.append(f"| scene `{name}`, from cache | {case['cached_median_s']:.3f} s | ≤ {case['target_cached_s']} s |")
    return "\n".join(rows) + "\n"


def _peak_rows(m: dict) -> list[str]:
    """The peak memory rows: each process's, or the one figure of a report from before they were told apart
    (``peak_rss_mib`` alone: the benchmark process's ``ru_maxrss``, read after the growth run in it)."""
    if "simulation_peak_rss_mib" not in m:
        return [f"| memory: peak RSS of the simulation benchmarks | {m['peak_rss_mib']:.0f} MiB | |"]
    return [f"| memory: peak RSS, MiB: the one-env cases' process / a worker process (most) / the growth run's "
            f"process | {m['simulation_peak_rss_mib']:.0f} / {m['workers_peak_rss_mib']:.0f} / "
            f"{m['process_peak_rss_mib']:.0f} | |"]


def _signed(value: float) -> str:
    """``value`` to one decimal with its sign, and a change that rounds to nothing as +0.0 (not -0.0)."""
    return f"{round(value, 1) + 0.0:+.1f}"


def write(results: dict, out: Path) -> tuple[Path, Path]:
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(results, indent=1))
    (out / "report.md").write_text(markdown(results))
    return out / "report.json", out / "report.md"
