"""The comparison laws in the reproduction (issue 11): Groundhook, hybrid Skyhook-Groundhook,
on-off Skyhook and ADD (control/comparison.py), each at its declared default parameters (the
optimum of the reproduction's pattern search on J_avg, docs/controllers.md), evaluated on the
reproduction's own plan (frequencies, dwell, window, both sensing modes) beside quarter Skyhook
at the paper's 1800/1400, and reported as the section "The comparison laws" of report.md.

A full `mr-halfcar-reproduce` writes the section with the rest; `mr-halfcar-reproduce --laws-only
--out DIR` evaluates only these laws and the passive reference (no search: a fraction of the
full run) and replaces the section in DIR/report.md, leaving the rest of the report as it is."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from mr_halfcar_ros.control import registry
from mr_halfcar_ros.offline.batch import PHASES
from mr_halfcar_ros.offline.reproduce.evaluate import Evaluator
from mr_halfcar_ros.offline.reproduce.plans import MODE_TITLES, MODES, PAPER_GAINS, Plan
from mr_halfcar_ros.offline.results import REFERENCE_LABEL, compute_indices
from mr_halfcar_ros.params import ControllerParams, ModelParams

LAWS = tuple(registry.COMPARISON)            # groundhook, hybrid, skyhook_onoff, add
YARDSTICK = "skyhook_1800_1400"
HEADING = "## The comparison laws"
BEFORE = "## What the FxLMS part contributes"    # where the section goes in the report


def configs(base: ControllerParams) -> dict[str, ControllerParams]:
    """label -> configuration: each comparison law at its defaults, and the yardstick."""
    out = {name: base.replace(algorithm=name) for name in LAWS}
    out[YARDSTICK] = base.replace(algorithm="skyhook", g_f=PAPER_GAINS[0], g_r=PAPER_GAINS[1])
    return out


def numbers(ev: Evaluator, cfgs: dict[str, ControllerParams]) -> dict[str, dict]:
    """label -> {'J': J_vs, J_ws, J_as, J_es (the paper's phase for each) and J_avg, 'params':
    the law's parameter text}, from configurations `ev` has run."""
    assert ev.reference is not None
    labelled = [(REFERENCE_LABEL, ev.reference), *cfgs.items()]
    rows = compute_indices(ev.rows(labelled), reference=REFERENCE_LABEL)
    by = {(r.controller, r.phase): r for r in rows}
    out = {}
    for label, cp in cfgs.items():
        j = {"J_vs": by[(label, "in")].J("J_vs"), "J_as": by[(label, "in")].J("J_as"),
             "J_ws": by[(label, "anti")].J("J_ws"), "J_es": by[(label, "anti")].J("J_es")}
        j["J_avg"] = 0.5 * (j["J_vs"] + j["J_ws"])
        out[label] = {"J": j, "params": _params(cp)}
    return out


def _params(cp: ControllerParams) -> str:
    if cp.algorithm == "skyhook":
        return f"g_f = {cp.g_f:g}, g_r = {cp.g_r:g} N s/m"
    cls, prefix, _ = registry.resolve(cp.algorithm)
    return ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                     for k, v in registry.law_values(cls, prefix, cp).items())


def section(a: Callable[[str], None], by_mode: dict[str, dict[str, dict]], plan: Plan,
            regenerate: str) -> None:
    """The report's section: per sensing mode, each law's indices beside the yardstick."""
    a(HEADING)
    a("")
    a("Groundhook, hybrid Skyhook-Groundhook, on-off Skyhook and ADD (docs/controllers.md), "
      "each at its declared defaults, which are the optimum of the same pattern search on "
      "J_avg that the quarter Skyhook's gains come from (`scripts/optimise_laws.py`, on a "
      "coarser grid: 1-10 Hz in 0.5 Hz, 4 s dwell; docs/controllers.md). Evaluated here on "
      f"this report's plan: {len(plan.freqs)} frequencies, {plan.dwell:g} s dwell, the last "
      f"{plan.eval_window:g} s, against the same passive 0 A reference. Quarter Skyhook at the "
      f"paper's {PAPER_GAINS[0]:g}/{PAPER_GAINS[1]:g} is the yardstick; the optimised paper "
      "controllers are in the table above. J_vs, J_as: in phase; J_ws, J_es: antiphase. "
      f"Regenerate this section alone: `{regenerate}`.")
    for mode in MODES:
        nums = by_mode[mode]
        a("")
        a(f"### {MODE_TITLES[mode]}")
        a("")
        a("| law | parameters | J_vs | J_ws | J_as | J_es | J_avg |")
        a("|---|---|--:|--:|--:|--:|--:|")
        for label, v in nums.items():
            j = v["J"]
            a(f"| {label} | {v['params']} | " + " | ".join(
                f"{j[k]:.4f}" for k in ("J_vs", "J_ws", "J_as", "J_es", "J_avg")) + " |")
        best = min(nums, key=lambda k: nums[k]["J"]["J_avg"])
        y = nums[YARDSTICK]["J"]["J_avg"]
        a("")
        a(f"Lowest J_avg: {best} ({nums[best]['J']['J_avg']:.4f}, the yardstick {y:.4f}). "
          "Better than the yardstick on J_avg: " + (", ".join(
              k for k in nums if k != YARDSTICK and nums[k]["J"]["J_avg"] < y) or "none") + ".")
    a("")


def splice(report: str, text: str) -> str:
    """`report` with its comparison section replaced by `text` (or inserted before the FxLMS
    section, else at the end)."""
    lines = report.split("\n")
    if HEADING in lines:
        i = lines.index(HEADING)
        j = next((k for k in range(i + 1, len(lines)) if lines[k].startswith("## ")),
                 len(lines))
        return "\n".join(lines[:i] + text.rstrip("\n").split("\n") + [""] + lines[j:])
    if BEFORE in lines:
        i = lines.index(BEFORE)
        return "\n".join(lines[:i] + text.rstrip("\n").split("\n") + [""] + lines[i:])
    return report.rstrip("\n") + "\n\n" + text


def laws_only(out: Path, plan: Plan, mp: ModelParams, base: ControllerParams, progress: bool,
              log: Callable[[str], None], regenerate: str) -> Path:
    """Evaluate the comparison laws in both modes and replace their section of out/report.md
    (which must exist: FileNotFoundError otherwise)."""
    path = out / "report.md"
    report = path.read_text()
    ev = Evaluator(mp, plan.freqs, plan.dwell, plan.eval_window, progress, log)
    ev.reference = base.replace(algorithm="passive", passive_current=0.0, ideal_sensing=True)
    cfgs = {mode: configs(base.replace(ideal_sensing=(mode == "ideal"))) for mode in MODES}
    ev.run([ev.reference, *(c for d in cfgs.values() for c in d.values())],
           desc=f"comparison laws, both modes, {len(PHASES)} phases")
    L: list[str] = []
    section(L.append, {m: numbers(ev, cfgs[m]) for m in MODES}, plan, regenerate)
    path.write_text(splice(report, "\n".join(L) + "\n"))
    return path
