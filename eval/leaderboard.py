"""A leaderboard of evaluation directories: a Markdown table ranked by Total and a PNG bar chart.

    board = compare(["runs/oracle", "runs/random"], out="runs/board", reference=True)

Each row is one ``results.json`` (`eval.results`): SR, SPL, PSC, H-Coll and Total with their 95 %
intervals (Wilson score for SR and H-Coll, percentile bootstrap for the others), the protocol, task, split
and episode count. Rows are sorted by Total, highest first.
With ``reference``, the seed paper's published rows (`REFERENCE_ROWS`: the Falcon baseline and the top
three teams of its Table I) are ranked beside ours and marked with a dagger: they were measured on
Social-HM3D in Habitat, on the challenge's private test set, not in this simulator, and have no intervals;
a further note says so where measured rows ran under another protocol than theirs (robosense).

The chart (`bar_chart`) has one group of five bars per row, in table order, the bar height the mean and a
whisker the interval; reference groups are drawn pale and labelled ``REF``, ours with their rank. It is
drawn with numpy and labelled with `mjsocial.video`'s bitmap font (upper case); the Markdown carries the
full names.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Sequence

import numpy as np

from eval.results import MAIN_METRICS, RESULTS_FILE, departures, read_results

MARKDOWN_FILE, PNG_FILE = "leaderboard.md", "leaderboard.png"

REFERENCE_SOURCE = "seed paper Table I: Social-HM3D in Habitat, not here"
REFERENCE_NOTE = ("† Published in the seed paper's Table I (IROS 2025 RoboSense challenge, social navigation "
                  "track, private test set): measured on Social-HM3D in Habitat, not here, so not directly "
                  "comparable with the mjsocial rows; no intervals were published.")
PRIVILEGED_NOTE = ("‡ Privileged baseline: reads the simulator (the map's geodesics, the people's positions), "
                   "not only the depth image and GPS+compass a policy sees; a reference point, not a competitor.")

#: The seed paper's Table I rows: (paper rank, team, SR, SPL, PSC, H-Coll, Total).
REFERENCE_ROWS = (
    (1, "Are Ivan", 0.6600, 0.5977, 0.8629, 0.3240, 0.7022),
    (2, "Xiaomi EV-AD VLA (seed paper: Falcon + risk head)", 0.6560, 0.5958, 0.8608, 0.3300, 0.6994),
    (3, "Auto Robot", 0.6480, 0.6010, 0.8607, 0.3420, 0.6977),
    (16, "Falcon (baseline)", 0.5400, 0.4997, 0.8630, 0.3920, 0.6248),
)


@dataclasses.dataclass(frozen=True)
class Entry:
    """One leaderboard row.

    name: the policy or team; metrics: {metric key: (mean, ci_low, ci_high)}, bounds None when unknown;
    protocol, task, split, episodes (None when unknown): what was measured; source: where the row comes
    from (an evaluation directory, or the seed paper); reference: a published row, not measured here;
    task_config: the task's full configuration; episode_files: {file: sha256} of the split's episode
    files; scenes: {scene: sha256 of its scene.json} of the scenes that ran (both empty when unknown);
    seed, version: the evaluation's seed and mjsocial version (None when unknown); privileged: the policy
    reads the simulator (`Policy.privileged`); intervals: {metric key: "wilson" or "bootstrap"}, the kind
    of each interval (empty for reference rows; "bootstrap" for all in results written before Wilson);
    stack: the ``versions`` block of results.json (`eval.results.stack_versions`; empty when unknown).
    """

    name: str
    metrics: dict
    protocol: str
    task: str
    split: str
    episodes: int | None
    source: str
    reference: bool = False
    task_config: dict = dataclasses.field(default_factory=dict)
    episode_files: dict = dataclasses.field(default_factory=dict)
    scenes: dict = dataclasses.field(default_factory=dict)
    seed: int | None = None
    version: str | None = None
    privileged: bool = False
    intervals: dict = dataclasses.field(default_factory=dict)
    stack: dict = dataclasses.field(default_factory=dict)

    @property
    def total(self) -> float:
        return self.metrics["total"][0]


def entry_from_results(path: str | Path) -> Entry:
    """The row of one evaluation directory (or results.json file)."""
    results = read_results(path)
    summary = results["summary"]
    metrics = {key: (summary["metrics"][key]["mean"], summary["metrics"][key]["ci_low"],
                     summary["metrics"][key]["ci_high"]) for key, _ in MAIN_METRICS}
    return Entry(name=results["policy"]["name"], metrics=metrics, protocol=results["protocol"]["name"],
                 task=results["task"]["name"], split=results["split"]["name"], episodes=summary["num_episodes"],
                 source=f"{path} (mjsocial {results.get('mjsocial_version', '?')})",
                 task_config=results["task"].get("config", {}),
                 episode_files=results["split"].get("episode_files", {}), scenes=results["split"].get("scenes", {}),
                 seed=results.get("seed"), version=results.get("mjsocial_version"),
                 privileged=results["policy"].get("privileged") is True,
                 intervals={key: summary["metrics"][key].get("interval", "bootstrap") for key, _ in MAIN_METRICS},
                 stack=results.get("versions", {}))


def reference_entries() -> list[Entry]:
    """The seed paper's published rows (`REFERENCE_ROWS`), marked as references."""
    keys = [key for key, _ in MAIN_METRICS]
    return [Entry(name=f"{team} †", metrics={k: (v, None, None) for k, v in zip(keys, values)},
                  protocol="robosense", task="Social-HM3D", split=f"private test (rank {rank})", episodes=None,
                  source=REFERENCE_SOURCE, reference=True)
            for rank, team, *values in REFERENCE_ROWS]


def ranked(entries: Sequence[Entry]) -> list[Entry]:
    """``entries`` by Total, highest first (ties by name)."""
    return sorted(entries, key=lambda e: (-e.total, e.name))


def _cell(mean: float, low: float | None, high: float | None) -> str:
    return f"{mean:.4f}" if low is None else f"{mean:.4f} [{low:.4f}, {high:.4f}]"


def markdown_table(entries: Sequence[Entry]) -> str:
    """The leaderboard as Markdown, ranked by Total, with notes on mixed protocols and on references.
    Measured rows are numbered by rank among themselves; reference rows sit where their Total puts them,
    marked † instead of a number; privileged baselines (the oracle, ORCA) are marked ‡ after their name."""
    rows = ranked(entries)
    header = ["#", "policy", *(title for _, title in MAIN_METRICS), "protocol", "task", "split", "episodes",
              "measured"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    rank = 0
    for e in rows:
        rank += not e.reference
        name = f"{e.name} ‡" if e.privileged else e.name
        task = ", ".join([e.task, *departures(e.task_config)])   # a run without people must not pass unseen
        cells = ["†" if e.reference else str(rank), name, *(_cell(*e.metrics[key]) for key, _ in MAIN_METRICS),
                 e.protocol, task, e.split, "" if e.episodes is None else str(e.episodes), e.source]
        lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")   # a | would split a cell
    measured = [e for e in rows if not e.reference]
    lines += ["", f"Ranked by Total = 0.4 SR + 0.3 SPL + 0.3 PSC; {_interval_legend(measured)}, fractions as in "
              f"the seed paper. H-Coll: lower is better."]
    lines += _mismatch_notes(measured)
    if any(e.reference for e in rows):
        lines.append(REFERENCE_NOTE)
        lines += _reference_protocol_note([e for e in rows if e.reference], measured)
    if any(e.privileged for e in rows):
        lines.append(PRIVILEGED_NOTE)
    return "\n".join(lines)


def _interval_legend(measured: Sequence[Entry]) -> str:
    """"mean [95 % CI: Wilson score for SR, H-Coll; percentile bootstrap for SPL, PSC, Total]", the kinds
    of the measured rows' intervals; where rows differ in them, "mean [95 % CI]" (and `_mismatch_notes`
    has a note)."""
    kinds = {json.dumps(e.intervals, sort_keys=True) for e in measured}
    if len(kinds) != 1:
        return "mean [95 % CI]"
    intervals = measured[0].intervals
    by_kind = {kind: [title for key, title in MAIN_METRICS if intervals.get(key) == kind]
               for kind in ("wilson", "bootstrap")}
    if not by_kind["wilson"]:
        return "mean [95 % bootstrap CI]"
    return (f"mean [95 % CI: Wilson score for {', '.join(by_kind['wilson'])}; percentile bootstrap for "
            f"{', '.join(by_kind['bootstrap'])}]")


def _reference_protocol_note(references: Sequence[Entry], measured: Sequence[Entry]) -> list[str]:
    """A note where measured rows ran under a protocol other than the reference rows' (robosense): their
    success and PSC are defined otherwise (`mjsocial.metrics.PROTOCOLS`), beyond the † note's caveats."""
    theirs = sorted({e.protocol for e in references})
    others = sorted({e.protocol for e in measured} - set(theirs))
    if not others:
        return []
    return [f"Note: the reference rows (†) were scored under the {', '.join(theirs)} protocol, measured rows "
            f"here under {', '.join(others)}: success and PSC are defined differently, so SR, SPL, PSC and "
            f"Total are not comparable with them even as a rough guide; compare with --protocol "
            f"{', '.join(theirs)} runs."]


def _mismatch_notes(measured: Sequence[Entry]) -> list[str]:
    """A note for each way the measured rows were not measured alike: protocol, task, split (by name and
    by its episode files), a scene that ran in several rows but was built differently, episode count, any
    task setting (people, step limit, observations ...), the seed, the kinds of interval, the mjsocial
    version, and the stack (`Entry.stack`: mujoco and dm_control versions, git commit, robot MJCF)."""
    notes = []
    for what in ("protocol", "task", "split"):
        values = sorted({getattr(e, what) for e in measured})
        if len(values) > 1:
            notes.append(f"Note: the measured rows differ in {what} ({', '.join(values)}); compare rows of "
                         f"the same {what}.")
    if len({json.dumps(e.episode_files, sort_keys=True) for e in measured}) > 1:
        notes.append("Note: the measured rows ran on different episode files (their hashes in results.json "
                     "differ), whatever their split is called.")
    rebuilt = sorted(name for name in {name for e in measured for name in e.scenes}
                     if len({e.scenes[name] for e in measured if name in e.scenes}) > 1)
    if rebuilt:   # only scenes that several rows ran in: running other scenes is another episode selection
        notes.append(f"Note: the measured rows ran in different builds of the scene(s) {', '.join(rebuilt)} "
                     f"(their scene.json hashes in results.json differ).")
    counts = sorted({e.episodes for e in measured if e.episodes is not None})
    if len(counts) > 1:
        notes.append(f"Note: the measured rows differ in episode count ({', '.join(map(str, counts))}).")
    # The protocol has its note; the scene cache changes no result (and results.json before it lack it).
    keys = sorted({k for e in measured for k in e.task_config} - {"protocol", "scene_cache_size"})
    for key in keys:
        values = sorted({json.dumps(e.task_config.get(key)) for e in measured})
        if len(values) > 1:
            notes.append(f"Note: the measured rows differ in the task setting {key} ({', '.join(values)}).")
    seeds = sorted({json.dumps(e.seed) for e in measured})
    if len(seeds) > 1:
        notes.append(f"Note: the measured rows differ in seed ({', '.join(seeds)}): the people's speeds, pauses "
                     f"and ORCA nudges differ, so the rows are not paired comparisons.")
    kinds = {key: sorted({e.intervals.get(key, "bootstrap") for e in measured}) for key, _ in MAIN_METRICS}
    mixed = [title for key, title in MAIN_METRICS if len(kinds[key]) > 1]
    if mixed:
        notes.append(f"Note: the measured rows' intervals of {', '.join(mixed)} are of different kinds (Wilson "
                     f"score, percentile bootstrap: results.json written before Wilson intervals have bootstrap "
                     f"ones, which are too narrow for rates at small n).")
    versions = sorted({str(e.version) for e in measured})
    if len(versions) > 1:
        notes.append(f"Note: the measured rows come from different mjsocial versions ({', '.join(versions)}).")
    notes += _stack_notes(measured)
    return notes


def _stack_notes(measured: Sequence[Entry]) -> list[str]:
    """Notes on rows run on other mujoco or dm_control versions, other code (git commit) or another robot
    MJCF; rows whose results.json predates the versions block get one note of their own, not one per item."""
    notes = []
    unknown, known = [e for e in measured if not e.stack], [e for e in measured if e.stack]
    if unknown and known:
        notes.append(f"Note: the results of {', '.join(sorted({e.name for e in unknown}))} record no code or stack "
                     f"versions (written before results.json had them): whether they ran the same code, mujoco "
                     f"and robot as the other rows is unknown.")
    for key in ("mujoco", "dm_control"):
        values = sorted({str(e.stack.get(key) or "unknown") for e in known})
        if len(values) > 1:
            notes.append(f"Note: the measured rows ran with different {key} versions ({', '.join(values)}): the "
                         f"physics may differ.")
    commits = sorted({_commit(e.stack) for e in known})
    if len(commits) > 1:
        notes.append(f"Note: the measured rows ran from different mjsocial code ({', '.join(commits)}).")
    robots = {json.dumps(e.stack.get("robot_mjcf_sha256"), sort_keys=True) for e in known}
    if len(robots) > 1:
        notes.append("Note: the measured rows ran with different robot models (their robot MJCF hashes in "
                     "results.json differ).")
    return notes


def _commit(stack: dict) -> str:
    """A row's code as a note names it: "commit 1a2b3c4d5e6f" (+ "with uncommitted changes"), or "unknown
    commit" (not run from a git checkout, or git was missing)."""
    commit = stack.get("git_commit")
    if not isinstance(commit, str):
        return "unknown commit"
    return f"commit {commit[:12]}" + (" with uncommitted changes" if stack.get("git_uncommitted_changes") else "")


# ------------------------------------------------------------------------------------------------------
# The chart

BAR_COLOURS = ((51, 102, 204), (230, 140, 30), (60, 160, 80), (210, 60, 50), (90, 60, 140))  # MAIN_METRICS order
BAR_WIDTH, BAR_GAP, GROUP_GAP = 12, 2, 24
GROUP_WIDTH = len(MAIN_METRICS) * (BAR_WIDTH + BAR_GAP) - BAR_GAP + GROUP_GAP
LEFT, RIGHT, TOP, PLOT_HEIGHT, BOTTOM = 40, 16, 34, 200, 34
MIN_WIDTH = 240  # room for the legend
BACKGROUND, AXIS, GRID, TEXT, WHISKER = (255, 255, 255), (40, 40, 40), (225, 225, 225), (30, 30, 30), (0, 0, 0)


def chart_shape(num_entries: int) -> tuple[int, int, int]:
    """(height, width, 3) of the chart of ``num_entries`` rows."""
    return TOP + PLOT_HEIGHT + BOTTOM, max(LEFT + num_entries * GROUP_WIDTH + RIGHT, MIN_WIDTH), 3


def _y(value: float) -> int:
    """Pixel row of a metric value in [0, 1] (1 at the top of the plot); `read_results` refuses others."""
    assert 0.0 <= value <= 1.0, f"metric value {value!r} outside [0, 1]"
    return TOP + int(round((1.0 - float(value)) * PLOT_HEIGHT))


def _pale(colour) -> tuple:
    return tuple(int(c + 0.55 * (255 - c)) for c in colour)


def bar_chart(entries: Sequence[Entry]) -> np.ndarray:
    """(H, W, 3) uint8 chart of ``entries`` in ranked order; see the module docstring."""
    from mjsocial.video import draw_text, text_size

    rows = ranked(entries)
    height, width, _ = chart_shape(len(rows))
    image = np.full((height, width, 3), BACKGROUND, np.uint8)
    for tick in (0.0, 0.25, 0.5, 0.75, 1.0):
        y = _y(tick)
        image[y, LEFT:width - RIGHT] = GRID
        label = f"{tick:g}"
        draw_text(image, label, LEFT - 6 - text_size(label, 1)[0], y - 2, TEXT, scale=1)
    x = LEFT
    for (_, title), colour in zip(MAIN_METRICS, BAR_COLOURS):  # legend
        image[8:16, x:x + 8] = colour
        draw_text(image, title, x + 11, 9, TEXT, scale=1)
        x += 14 + text_size(title, 1)[0] + 10
    rank = 0
    for g, entry in enumerate(rows):
        rank += not entry.reference
        x0 = LEFT + g * GROUP_WIDTH + GROUP_GAP // 2
        for b, ((key, _), colour) in enumerate(zip(MAIN_METRICS, BAR_COLOURS)):
            mean, low, high = entry.metrics[key]
            bx = x0 + b * (BAR_WIDTH + BAR_GAP)
            image[_y(mean):_y(0.0), bx:bx + BAR_WIDTH] = _pale(colour) if entry.reference else colour
            if low is not None:
                cx, top, bottom = bx + BAR_WIDTH // 2, _y(high), _y(low)
                image[top:bottom + 1, cx] = WHISKER
                image[[top, bottom], cx - 3:cx + 4] = WHISKER
        label = "REF" if entry.reference else str(rank)
        draw_text(image, label, x0, _y(0.0) + 6, TEXT, scale=2)
        name = entry.name.rstrip(" †")[: (GROUP_WIDTH - GROUP_GAP) // 4]
        draw_text(image, name, x0, _y(0.0) + 22, TEXT, scale=1)
    image[TOP:_y(0.0) + 1, LEFT - 1] = AXIS
    image[_y(0.0), LEFT - 1:width - RIGHT] = AXIS
    return image


def _refuse_duplicates(dirs: Sequence[str | Path]) -> None:
    """Raise ValueError, naming both arguments, where two of ``dirs`` are the same results.json (``run``,
    ``run/`` and ``run/results.json``, or a link to it): it would be ranked against itself."""
    seen = {}
    for d in dirs:
        path = Path(d)
        file = (path / RESULTS_FILE if path.is_dir() else path).resolve()
        if file in seen:
            raise ValueError(f"{seen[file]} and {d} are the same evaluation ({file}); name each one once")
        seen[file] = d


def compare(dirs: Sequence[str | Path], out: str | Path | None = None, reference: bool = False) -> str:
    """The Markdown leaderboard of evaluation directories ``dirs`` (plus the seed paper's rows with
    ``reference``); with ``out``, also write ``leaderboard.md`` and ``leaderboard.png`` there."""
    import mediapy

    if not dirs:
        raise ValueError("compare needs at least one evaluation directory")
    _refuse_duplicates(dirs)
    entries = [entry_from_results(d) for d in dirs] + (reference_entries() if reference else [])
    board = markdown_table(entries)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / MARKDOWN_FILE).write_text(board + "\n")
        mediapy.write_image(out / PNG_FILE, bar_chart(entries))
    return board
