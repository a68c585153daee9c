"""`mjsocial bench --report`: the simulation and scene benchmarks in one JSON plus a Markdown table.

Adds memory figures: peak resident memory of the process, and the growth of resident memory over a long
run of env steps, measured after each of several equal segments. The task keeps bounded caches (the
people's planned paths, the goals' distance fields, per scene), which fill during the first episodes; a
leak shows as growth that goes on in the last segments.
"""

from __future__ import annotations

import json
import resource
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
    """RSS after warm-up, and its growth after each of ``segments`` runs of ``steps // segments`` control
    steps of the medium depth task (each with its own policy seed)."""
    env = sim._make_env("medium")
    sim._run_steps(env, 200)
    before = _rss_mb()
    t = time.perf_counter()
    per_segment, growth = steps // segments, []
    for k in range(segments):
        sim._run_steps(env, per_segment, seed=k + 1)
        growth.append(_rss_mb() - before)
    return {"steps": per_segment * segments, "rss_after_warmup_mib": before, "rss_after_mib": before + growth[-1],
            "growth_mib": growth[-1], "growth_by_segment_mib": growth,
            "growth_last_segment_mib": growth[-1] - (growth[-2] if segments > 1 else 0.0),
            "seconds": time.perf_counter() - t}


def run(steps: int, blocks: int, workers: int, long_steps: int, skip_scan: bool) -> dict:
    results = {"simulation": sim.run(steps, blocks, workers), "memory": memory_growth(long_steps)}
    # The envs' peak, before the scene builds (whose meshes take far more, in this process and in CoACD's).
    results["memory"]["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    results["scenes"] = scenes.run(skip_scan, cached_repeats=5, workers=workers)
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
        f"| memory: peak RSS of the simulation benchmarks | {m['peak_rss_mib']:.0f} MiB | |",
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


def _signed(value: float) -> str:
    """``value`` to one decimal with its sign, and a change that rounds to nothing as +0.0 (not -0.0)."""
    return f"{round(value, 1) + 0.0:+.1f}"


def write(results: dict, out: Path) -> tuple[Path, Path]:
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(results, indent=1))
    (out / "report.md").write_text(markdown(results))
    return out / "report.json", out / "report.md"
