"""Scene build benchmark: seed -> SceneAsset -> compiled MJCF, first build and from cache.

    python -m eval.benchmarks.scenes [--out DIR] [--skip-scan] [--cached-repeats 5]

Cases (targets on a 2-core machine, from the scene-pipeline issue):
- ``medium``: a procedural medium apartment, first build with an empty cache (<= 60 s), then from cache
  (<= 1 s, median of the repeats);
- ``large_scan``: a scan-like large apartment of >= 500k triangles (HM3D scale), first build (<= 10 min).
Prints JSON on stdout (and writes it to DIR/scenes.json with --out), a short table on stderr.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from eval.benchmarks import emit
from mjsocial.cli import integer, output_dir


def _seed_to_mjcf(seed: int, area_class: str, scan_like: bool, cache_dir: Path, workers: int) -> dict:
    from mjsocial.asset.scene_asset import build_scene_asset
    from mjsocial.scenes import generate_apartment

    t0 = time.perf_counter()
    scene = generate_apartment(seed, area_class, scan_like=scan_like)
    t1 = time.perf_counter()
    asset = build_scene_asset(scene, cache_dir=cache_dir, workers=workers)
    t2 = time.perf_counter()
    asset.spec().compile()
    t3 = time.perf_counter()
    return {"total_s": t3 - t0, "generate_s": t1 - t0, "asset_s": t2 - t1, "mjcf_compile_s": t3 - t2,
            "triangles": int(len(scene.mesh.faces)), "hulls": asset.info["num_hulls"],
            "stolen_floor_pct": 100 * asset.quality["stolen_floor"], "quality_ok": asset.quality["ok"],
            "attempts": len(asset.info["attempts"]), "from_cache": bool(asset.info.get("from_cache"))}


def run(skip_scan: bool, cached_repeats: int, workers: int) -> dict:
    results = {"machine": {"cpus": os.cpu_count()}, "cases": {}}
    with tempfile.TemporaryDirectory(prefix="mjsocial-bench-") as tmp:
        cache_dir = Path(tmp)
        first = _seed_to_mjcf(1234, "medium", False, cache_dir, workers)
        cached = [_seed_to_mjcf(1234, "medium", False, cache_dir, workers) for _ in range(cached_repeats)]
        results["cases"]["medium"] = {"first": first, "cached_median_s": statistics.median(c["total_s"] for c in cached),
                                      "cached_runs_s": [c["total_s"] for c in cached], "target_first_s": 60,
                                      "target_cached_s": 1}
        if not skip_scan:
            scan = _seed_to_mjcf(4321, "large", True, cache_dir, workers)
            results["cases"]["large_scan"] = {"first": scan, "target_first_s": 600}
    return results


def table(results: dict) -> str:
    rows = [("case", "first build s", "cached s", "triangles", "hulls", "stolen %", "ok")]
    for name, case in results["cases"].items():
        f = case["first"]
        cached = f"{case['cached_median_s']:.3f}" if "cached_median_s" in case else "-"
        rows.append((name, f"{f['total_s']:.1f}", cached, str(f["triangles"]), str(f["hulls"]),
                     f"{f['stolen_floor_pct']:.2f}", str(f["quality_ok"])))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=output_dir, default=None)
    p.add_argument("--skip-scan", action="store_true", help="skip the scan-like large case (minutes)")
    p.add_argument("--cached-repeats", type=integer(1), default=5)
    p.add_argument("--workers", type=integer(1), default=2)
    args = p.parse_args(argv)
    results = run(args.skip_scan, args.cached_repeats, args.workers)
    emit(results, table(results), args.out, "scenes.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
