"""The simulation benchmark runs its cases and derives its figures as documented (a smoke test: no
timing is asserted)."""

import json
import math
import statistics
from pathlib import Path

import numpy as np
import pytest

from eval.benchmarks import edges, orca, render, report, scenes, sim, walls
from mjsocial import cli


def test_depth_and_state_cases_report_their_figures():
    # an even count of blocks: the medians are the true ones (the mean of the two middle blocks'), not the lower
    depth = sim.bench_depth(steps=15, blocks=4, views_every=5)
    assert depth["humans"] == 4 and depth["depth_size"] == 128
    rates = depth["blocks_steps_per_s"]
    assert len(rates) == 4
    assert depth["steps_per_s"] == statistics.median(rates) != statistics.median_low(rates)
    assert set(depth["split_ms"]) == {"physics", "crowd", "render", "rest"}
    assert all(math.isfinite(v) and v > 0 for k, v in depth["split_ms"].items() if k != "rest")
    # the split is the mean of the two middle blocks': its parts add up to their median step time
    assert depth["step_ms"] == pytest.approx(statistics.median(1e3 / r for r in rates), rel=1e-12)
    assert sum(depth["split_ms"].values()) == pytest.approx(depth["step_ms"], rel=1e-9)
    # the ratio pairs each block's step time with the render alone of 3 of the views it rendered, and is the
    # median of these per-block ratios
    ratios, render_ms = depth["blocks_step_over_render"], depth["blocks_render_alone_ms"]
    assert depth["views_per_block"] == 3 and len(ratios) == 4
    assert ratios == pytest.approx([1e3 / r / t for r, t in zip(rates, render_ms)], rel=1e-12)
    assert depth["step_over_render"] == statistics.median(ratios) > 0
    middle = sorted(range(4), key=ratios.__getitem__)[1:3]   # the times shown with it: its two blocks' means
    assert depth["ratio_step_ms"] == pytest.approx(statistics.fmean(1e3 / rates[i] for i in middle), rel=1e-12)
    assert depth["ratio_render_alone_ms"] == pytest.approx(statistics.fmean(render_ms[i] for i in middle), rel=1e-12)

    state = sim.bench_state(steps=15, blocks=3)
    assert state["humans"] == 5
    assert set(state["split_ms"]) == {"physics", "crowd", "rest"}   # nothing rendered
    assert state["steps_per_s"] == statistics.median(state["blocks_steps_per_s"])
    assert state["step_ms"] == 1e3 / state["steps_per_s"]   # an odd count: the median block's
    assert sum(state["split_ms"].values()) == pytest.approx(state["step_ms"], rel=1e-9)
    assert state["reset_ms"] > 0 and state["first_reset_s"] > 0 and state["env_build_s"] > 0
    for case in (depth, state):   # ORCA's part of the crowd figure, timed alone on the case's own scene
        assert 0 < case["orca_alone_ms"] < 1.0
        assert 0 < case["mujoco_alone_ms"] < case["split_ms"]["physics"] * 10   # a replay, not a constant

    workers = {"workers": 2, "total_steps_per_s": 1234.0}
    table = sim.table({"depth": depth, "depth_2_workers": workers, "state": state, "state_2_workers": workers})
    assert f"{depth['steps_per_s']:.0f} steps/s" in table and f"{state['steps_per_s']:.0f} steps/s" in table
    assert "2 workers: 1234 steps/s in total" in table
    assert f"(of it ORCA, alone: {state['orca_alone_ms']:.3f})" in table
    assert f"(of it MuJoCo's steps, alone: {depth['mujoco_alone_ms']:.3f})" in table
    memory = {"peak_rss_mib": 1.0, "steps": 6, "growth_mib": 0.8, "growth_last_segment_mib": -0.012,
              "growth_by_segment_mib": [0.8, 0.788]}
    md = report.markdown({"simulation": {"depth": depth, "depth_2_workers": workers, "state": state,
                                         "state_2_workers": workers}, "memory": memory, "scenes": {"cases": {}}})
    assert f"| {depth['mujoco_alone_ms']:.3f} / {state['mujoco_alone_ms']:.3f} |" in md
    assert "| +0.8 MiB (+0.0 MiB) |" in md   # a last segment that shrank by 0.012 MiB: not "-0.0"


def test_workers_time_a_common_window():
    """Every worker is warmed up before any starts its timed steps (a barrier), and the total is all their
    steps over the one window from the first start to the last end, not a sum of rates timed apart."""
    result = sim.bench_workers(("all_state", {"area_classes": ("small",)}), steps=10, workers=2, blocks=2)
    assert result["workers"] == 2 and result["steps"] == 10 and result["blocks"] == 2
    assert len(result["workers_ready_s"]) == 2 and max(result["workers_ready_s"]) <= 0.0
    assert 0.0 < result["all_timing_s"] <= result["window_s"]
    assert result["total_steps_per_s"] == pytest.approx(2 * 2 * 10 / result["window_s"], rel=1e-12)
    assert result["total_steps_per_s"] <= sum(result["per_worker_steps_per_s"]) * (1 + 1e-12)


def test_a_failing_worker_is_reported_not_waited_for():
    with pytest.raises(RuntimeError, match=r"benchmark worker \d of 2 \('no_such_task'\) failed"):
        sim.bench_workers("no_such_task", steps=10, workers=2)


def test_mujoco_alone_replays_the_steps_the_env_took():
    """The MuJoCo-alone figure times the same computation as the step: a saved rollout, replayed on the
    scratch MjData, passes through the very states the env's step did."""
    env = sim._make_env("small_continuous")
    env.reset()
    alone = sim._MujocoAlone(env.physics, every=2, steps=4)
    states = []
    for action in ([1.0, 0.5], [0.3, -1.0], [0.8, 0.0], [-0.5, 1.0]):
        env.step(action)
        states.append(env.physics.substep_states.copy())
    assert len(alone.saved) == 2   # steps 0 and 2
    for saved, expected in zip(alone.saved, states[::2]):
        seconds, replayed = alone.replay(saved)
        assert seconds > 0
        np.testing.assert_array_equal(replayed, expected)
    alone.after_block(0)
    assert len(alone.block_ms) == 1 and alone.block_ms[0] > 0 and not alone.saved


def test_render_benchmark_compares_the_procedural_and_scan_like_meshes():
    from eval.benchmarks import render

    results = render.run(seed=1234, area_class="small", views=2)
    procedural, scan = results["cases"]["procedural"], results["cases"]["scan_like"]
    assert scan["triangles"] > 50 * procedural["triangles"] > 0   # HM3D-like density against boxes
    for case in (procedural, scan):
        assert case["renders"] == 6 and case["render_ms_median"] > 0
        lo, hi = case["render_ms_p10_p90"]
        assert 0 < lo <= case["render_ms_median"] <= hi
    assert f"{scan['triangles']} triangles" in render.table(results)


def test_a_saved_view_renders_again_as_the_step_rendered_it():
    import mujoco
    import numpy as np

    env = sim._make_env("medium")
    env.reset()
    camera, _ = env.task._sensors(env.physics.scene)
    model = env.physics.model.ptr
    views = sim._record_views(camera, every=2)
    depths = [env.step(1).observation["depth"] for _ in range(3)]   # renders 0 and 2 are saved
    assert len(views) == 2
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, views[1], mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(model, data)
    np.testing.assert_array_equal(camera.render(data), depths[2])


def test_memory_growth_is_measured_after_each_segment():
    from eval.benchmarks import report

    memory = report.memory_growth(12, segments=3)
    growth = memory["growth_by_segment_mib"]
    assert memory["steps"] == 12 and len(growth) == 3
    assert memory["growth_mib"] == growth[-1] and memory["growth_last_segment_mib"] == growth[2] - growth[1]
    assert memory["rss_after_mib"] == memory["rss_after_warmup_mib"] + growth[-1] > 0
    assert memory["process_peak_rss_mib"] >= memory["rss_after_mib"]   # the peak of the process that measured it


def test_memory_growth_runs_in_a_process_of_its_own():
    """Its figures, its peak (VmHWM, read there) included, are a fresh spawned process's: no env of another
    case in them, and the peak is never below the resident memory it measured."""
    memory = report.memory_growth_process(12, segments=3)
    assert memory["steps"] == 12 and len(memory["growth_by_segment_mib"]) == 3
    assert memory["process_peak_rss_mib"] >= memory["rss_after_mib"] > 0


def test_each_case_closes_its_env_and_removes_its_timers(monkeypatch):
    """Before the memory figures are read: the envs (GL contexts, scene models) are closed as their cases end,
    and the crowd's step, timed at class level, is its own again (it went on timing every later env)."""
    from mjsocial.humans.crowd import Crowd

    crowd_step, made = vars(Crowd)["step"], []
    make_env = sim._make_env

    def recording(*args, **kwargs):
        made.append(make_env(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(sim, "_make_env", recording)
    sim.bench_state(steps=15, blocks=1)
    sim.bench_depth(steps=15, blocks=1, views_every=5)
    assert len(made) == 2 and all(env._closed for env in made)
    assert vars(Crowd)["step"] is crowd_step
    assert "step" not in vars(made[0].physics)   # the instance's timer is gone, the class's method shows


def test_the_committed_report_still_reads():
    """The Markdown of the committed report, made from its JSON by today's code, is the committed one (a
    report from before the peaks were told apart by process included)."""
    results = Path(report.__file__).parent / "results"
    committed = json.loads((results / "report-2core-cpu.json").read_text())
    assert report.markdown(committed) == (results / "report-2core-cpu.md").read_text()


def test_report_markdown_names_the_process_of_each_peak():
    depth = {"depth_size": 128, "humans": 4, "steps_per_s": 700.0, "step_over_render": 2.0, "ratio_step_ms": 1.4,
             "ratio_render_alone_ms": 0.7, "step_ms": 1.43, "split_ms": {"physics": 1.0}, "mujoco_alone_ms": 0.3}
    state = {"humans": 5, "steps_per_s": 1800.0, "split_ms": {"physics": 0.5}, "mujoco_alone_ms": 0.25,
             "env_build_s": 0.1, "first_reset_s": 0.05, "reset_ms": 2.0}
    workers = {"workers": 2, "total_steps_per_s": 1000.0}
    memory = {"steps": 6, "growth_mib": 0.8, "growth_last_segment_mib": 0.0, "growth_by_segment_mib": [0.8, 0.8],
              "process_peak_rss_mib": 300.4, "simulation_peak_rss_mib": 420.0, "workers_peak_rss_mib": 350.6}
    md = report.markdown({"simulation": {"depth": depth, "depth_2_workers": workers, "state": state,
                                         "state_2_workers": workers}, "memory": memory, "scenes": {"cases": {}}})
    assert ("| memory: peak RSS, MiB: the one-env cases' process / a worker process (most) / the growth run's "
            "process | 420 / 351 / 300 | |") in md


def _no_benchmark(monkeypatch):
    def run(*args, **kwargs):
        raise AssertionError("the benchmark ran")

    for module in (edges, orca, render, report, scenes, sim, walls):
        monkeypatch.setattr(module, "run", run)


@pytest.mark.parametrize("main, argv, module", [
    (lambda argv: cli.main(["bench", *argv]), [], sim),
    (lambda argv: cli.main(["bench", *argv]), ["--out", "OUT"], sim),
    (lambda argv: cli.main(["bench", *argv]), ["--report", "--out", "OUT"], report),
    (orca.main, [], orca), (render.main, [], render), (scenes.main, [], scenes), (walls.main, [], walls),
    (edges.main, [], edges)])
def test_a_benchmark_prints_its_json_alone_on_stdout(main, argv, module, tmp_path, monkeypatch, capsys):
    """``> x.json`` parses: the table, the report's Markdown and its "wrote" lines go to stderr."""
    results = {"depth": {"figure": 1.5}}
    monkeypatch.setattr(module, "run", lambda *args, **kwargs: results)
    monkeypatch.setattr(module, "table", lambda r: "TABLE", raising=False)
    monkeypatch.setattr(report, "markdown", lambda r: "MARKDOWN")
    monkeypatch.setattr(sim, "setup", lambda *args: {"parameters": {}})
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert json.loads(out) == ({"setup": {"parameters": {}}, **results} if module is sim else results)
    assert ("MARKDOWN" if module is report else "TABLE") in err
    if module is report:
        assert f"wrote {Path('OUT') / 'report.json'}" in err


def test_bench_json_says_what_ran(capsys):
    """A real (short) `mjsocial bench`: its stdout parses, and names the parameters, the cases, the versions and
    git state, the GL backend and renderer, and the CPU."""
    import os

    assert cli.main(["bench", "--steps", "10", "--blocks", "1", "--workers", "1"]) == 0
    results = json.loads(capsys.readouterr().out)
    setup = results["setup"]
    assert setup["parameters"] == {"steps": 10, "blocks": 1, "workers": 1, "report": False}
    assert setup["cases"] == ["depth", "depth_1_workers", "state", "state_1_workers"] == list(results)[1:]
    assert {"python", "mujoco", "dm_control", "git_commit", "git_uncommitted_changes"} <= set(setup["versions"])
    assert setup["gl"]["MUJOCO_GL"] == os.environ.get("MUJOCO_GL")
    assert setup["gl"]["backend"] in ("egl", "osmesa") and setup["gl"]["renderer"]
    assert setup["cpu"]["count"] == os.cpu_count() and set(setup["cpu"]) == {"model", "count", "usable"}


def test_report_json_says_what_ran(monkeypatch):
    cases = {"depth": {"gl_renderer": "R"}, "depth_2_workers": {"per_worker_peak_rss_mib": [1.0, 2.0]}}
    monkeypatch.setattr(sim, "run", lambda steps, blocks, workers: cases)
    monkeypatch.setattr(report, "memory_growth_process", lambda steps: {"steps": steps})
    monkeypatch.setattr(scenes, "run", lambda skip_scan, cached_repeats, workers: {"cases": {"medium": {}}})
    results = report.run(20, 3, 2, 60, True)
    setup = results["setup"]
    assert setup["parameters"] == {"steps": 20, "blocks": 3, "workers": 2, "report": True, "long_steps": 60,
                                   "skip_scan": True, "cached_repeats": report.CACHED_REPEATS}
    assert setup["cases"] == ["depth", "depth_2_workers", "memory", "scene medium"]
    assert setup["gl"]["renderer"] == "R" and results["memory"]["workers_peak_rss_mib"] == 2.0


@pytest.mark.parametrize("main, flag, bound, value", [
    (lambda argv: cli.main(["bench", *argv]), "--steps", sim.VIEWS_EVERY, "0"),
    (lambda argv: cli.main(["bench", *argv]), "--steps", sim.VIEWS_EVERY, "-3"),
    (lambda argv: cli.main(["bench", *argv]), "--steps", sim.VIEWS_EVERY, "9"),   # no view of a block re-rendered
    (lambda argv: cli.main(["bench", *argv]), "--blocks", 1, "0"),
    (lambda argv: cli.main(["bench", *argv]), "--workers", 1, "0"),
    (lambda argv: cli.main(["bench", *argv]), "--long-steps", 6, "5"),             # a segment of 0 steps
    (render.main, "--views", 1, "0"),
    (render.main, "--seed", 0, "-1"),
    (scenes.main, "--cached-repeats", 1, "0"),
    (scenes.main, "--workers", 1, "0"),
    (orca.main, "--states", 1, "0"),
    (orca.main, "--calls", 1, "0"),
    (orca.main, "--blocks", 1, "-1"),
])
def test_benchmark_counts_are_checked_as_the_command_line_is_parsed(main, flag, bound, value, monkeypatch,
                                                                     capsys):
    """Not as a ZeroDivisionError or StatisticsError after (part of) the benchmark ran."""
    _no_benchmark(monkeypatch)
    with pytest.raises(SystemExit) as exit:
        main([flag, value])
    assert exit.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1].endswith(
        f"error: argument {flag}: must be an integer >= {bound}, got {int(value)}")


@pytest.mark.parametrize("module", [render, scenes, orca])
def test_a_benchmark_output_path_in_the_way_is_refused_before_it_runs(module, tmp_path, monkeypatch, capsys):
    _no_benchmark(monkeypatch)
    (tmp_path / "F").write_text("x")
    with pytest.raises(SystemExit):
        module.main(["--out", str(tmp_path / "F" / "sub")])
    assert capsys.readouterr().err.splitlines()[-1].endswith(
        f"error: argument --out: {tmp_path}/F/sub: {tmp_path}/F exists and is not a directory")


@pytest.mark.parametrize("argv", [["--out", "F"], ["--report", "--out", "F"]])
def test_bench_output_path_in_the_way_is_refused_before_it_runs(argv, tmp_path, monkeypatch, capsys):
    _no_benchmark(monkeypatch)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "F").write_text("x")
    assert cli.main(["bench", *argv]) == 2
    assert capsys.readouterr().err == "mjsocial: error: --out F: exists and is not a directory\n"


@pytest.mark.parametrize("argv, error", [
    (["--report"], "--report writes report.json and report.md: name their directory with --out"),
    (["--long-steps", "600"], "--long-steps: options of --report's benchmarks, which run only with --report"),
    (["--skip-scan", "--out", "D"], "--skip-scan: options of --report's benchmarks, which run only with --report"),
    (["--long-steps", "600", "--skip-scan"],
     "--long-steps, --skip-scan: options of --report's benchmarks, which run only with --report"),
])
def test_bench_refuses_what_it_would_ignore_or_write_where_unasked(argv, error, tmp_path, monkeypatch, capsys):
    """As `mjsocial video` and `eval` do: --report needs --out (it wrote ./bench unasked), and --report's own
    options are not accepted and dropped without it."""
    _no_benchmark(monkeypatch)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["bench", *argv]) == 2
    assert capsys.readouterr().err == f"mjsocial: error: {error}\n"
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("argv, name, module", [([], "sim.json", sim), (["--report"], "report.md", report)])
def test_bench_replaces_its_files_only_with_overwrite(argv, name, module, tmp_path, monkeypatch, capsys):
    _no_benchmark(monkeypatch)
    (tmp_path / name).write_text("kept")
    assert cli.main(["bench", *argv, "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == (f"mjsocial: error: --out {tmp_path}: {tmp_path / name} already there "
                                       f"(--overwrite replaces it)\n")
    assert (tmp_path / name).read_text() == "kept"
    monkeypatch.setattr(module, "run", lambda *args: {"depth": {}} if module is sim else {})
    monkeypatch.setattr(sim, "setup", lambda *args: {})
    monkeypatch.setattr(sim, "table", lambda results: "TABLE")
    monkeypatch.setattr(report, "markdown", lambda results: "MARKDOWN")
    assert cli.main(["bench", *argv, "--out", str(tmp_path), "--overwrite"]) == 0
    assert (tmp_path / name).read_text() != "kept"


def test_wall_benchmark_counts_its_trials_and_repeats_itself():
    """Every scene of the split runs its trials; stuck trials are pushed ones; the same seed gives the same
    figures (the scene models are built anew each run)."""
    results = walls.run("val", trials=3, seed=5)
    assert set(results["scenes"]) == {"val-000-small", "val-001-medium", "val-002-large"}
    total = results["all"]
    assert total["trials"] == 9 == sum(s["trials"] for s in results["scenes"].values())
    assert total["pushed"] == sum(s["pushed"] for s in results["scenes"].values())
    for s in (*results["scenes"].values(), total):
        assert 0 <= s["trapped"] <= s["stuck"] <= s["pushed"] <= s["trials"]
        assert s["tilted_over_20_deg"] <= s["tilted_over_10_deg"] <= s["trials"]
        assert 0.0 <= s["max_tilt_deg"] < 90.0
    assert total["turn_asked_deg"] == pytest.approx(100.0)
    if total["pushed"]:
        assert 0.0 <= total["turned_deg"]["p10"] <= total["turned_deg"]["p50"] <= total["turned_deg"]["p90"] <= 180.0
    assert walls.run("val", trials=3, seed=5) == results
    assert f"all: {total['stuck']} of {total['pushed']} pushed could not turn (< 60 %), {total['trapped']} either way" \
        in walls.table(results)


def test_a_wall_trial_in_the_open_turns_as_asked():
    """Away from everything the robot drives 3 m without touching a hull and turns the 100° it is asked, either
    way (the other TURN driven from the same state)."""
    import mujoco

    from mjsocial.robot import DiscreteAction

    scene = walls._scene_models("val")["val-002-large"]
    navmap = scene.asset.navmap
    for cell in np.argwhere(navmap.navigable)[::7]:
        x, y = navmap.cell_to_world(cell)
        # 3.6 m of navigable floor ahead (+x), also 0.3 m to either side of the line
        stretch = [(x + d, y + o) for d in np.linspace(0.0, 3.6, 37) for o in (-0.3, 0.0, 0.3)]
        if navmap.is_navigable(np.array(stretch)).all():
            break
    else:
        pytest.fail("no open 3.6 m stretch along +x in the large scene")
    result = walls.trial(scene, mujoco.MjData(scene.model), float(x), float(y), 0.0, int(DiscreteAction.TURN_LEFT))
    assert not result["pushed"]
    assert result["turned_deg"] == pytest.approx(100.0, abs=10.0)
    assert result["other_turned_deg"] == pytest.approx(result["turned_deg"], abs=0.5)
    assert result["max_tilt_deg"] < 10.0


def test_edge_benchmark_reports_each_case_and_repeats():
    """Each (top height, approach) case stops the robot at the edge; the figures add up and repeat exactly."""
    results = edges.run(heights=(0.45, 0.9))
    assert [(c["height_m"], c["yaw_deg"]) for c in results["cases"]] == [
        (0.45, 0.0), (0.45, edges.OBLIQUE_DEG), (0.9, 0.0), (0.9, edges.OBLIQUE_DEG)]
    for c in results["cases"]:
        assert edges.EDGE_X - 0.05 < c["front_m"] < edges.EDGE_X + 0.1   # at the edge, not under the top
        assert 0.0 <= c["max_tilt_deg"] < 10.0 and c["yaw_swing_deg"] >= 0.0
    assert results["cases"][0]["yaw_swing_deg"] < 2.0                    # square on at 0.45 m: held
    assert results["swinging"] == sum(c["yaw_swing_deg"] > edges.SWING_LIMIT_DEG for c in results["cases"])
    assert results["max_swing_deg"] == max(c["yaw_swing_deg"] for c in results["cases"])
    assert edges.run(heights=(0.45, 0.9)) == results
    assert f"{results['swinging']} of 4 cases swing more than" in edges.table(results)
