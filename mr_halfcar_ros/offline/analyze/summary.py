"""summary.md: the bags and what they say about their runs (controllers and parameters, model,
plant), the segments with their transmissibilities, the reference, the J table, and the faults
seen in /diagnostics and in the data."""
from __future__ import annotations

from mr_halfcar_ros.offline.analyze.report import Report, all_bags, fault_lines
from mr_halfcar_ros.offline.evaluation import TRANSMISSIBILITIES
from mr_halfcar_ros.offline.metrics.iso2631 import comfort_reaction
from mr_halfcar_ros.offline.results import (
    J_COLUMNS,
    REFERENCE_LABEL,
    T_COLUMNS,
    format_index_table,
)
from mr_halfcar_ros.params import ControllerParams, ParameterError

# the ControllerParams fields the paper's five laws read (they predate the laws' own declared
# parameters, which every other law uses and law_text shows from the registry)
_PAPER_FIELDS = {"passive": ("passive_current",), "skyhook": ("g_f", "g_r"),
                 "skyhook2d_heave": ("s_vs", "s_F"), "skyhook2d_pitch": ("s_ws", "s_F"),
                 "mixed_fxlms": ("g_f", "fxlms_taps", "fxlms_mu", "fxlms_leakage", "fxlms_zeta",
                                 "c_avg")}


def law_text(cp: ControllerParams) -> list[str]:
    """`name = value` of every parameter the law declares (control/registry.py: its LawParams
    with the values of cp, defaults for the rest), or, for a law that does not load here (a
    plug-in not installed on this machine), the values the bag stored for it."""
    from mr_halfcar_ros.control import registry
    try:
        cls, prefix, _ = registry.resolve(cp.algorithm)
        values = registry.law_values(cls, prefix, cp)
    except ParameterError:
        return [f"{k} = {v}" for k, v in cp.law_params]
    return [f"{prefix}.{k} = {v:g}" if isinstance(v, float) else f"{prefix}.{k} = {v}"
            for k, v in values.items()]


def _params_text(cp: ControllerParams) -> str:
    shown = ", ".join([f"{k} = {getattr(cp, k):g}" for k in _PAPER_FIELDS.get(cp.algorithm, ())]
                      + law_text(cp))
    sensing = "ideal sensing" if cp.ideal_sensing else (
        f"sensor-based estimator (f_hp = {cp.estimator_f_hp:g} Hz, "
        f"f_obs = {cp.estimator_f_obs:g} Hz)")
    return f"{cp.algorithm}: {shown}; {sensing}" if shown else f"{cp.algorithm}; {sensing}"


def summary_markdown(report: Report) -> str:
    L: list[str] = ["# mr-halfcar-analyze summary", ""]
    L += _bags_section(report)
    if report.table:
        L += _segments_section(report)
        L += ["", "## Reference", "",
              f"passive 0 A (`{REFERENCE_LABEL}`): {report.reference.description}", ""]
        L += ["## Quality indices", "",
              "J < 1 is better than the passive 0 A reference. Heave indices (J_vs, J_as) are "
              "the paper's for in-phase excitation, pitch indices (J_ws, J_es) for antiphase.",
              "", format_index_table(report.indices), ""]
    if report.roads:
        L += road_section(report)
    L += _faults_section(report)
    L += ["", "## Files", ""]
    if report.table:
        L += ["`transmissibility.csv` (" + ",".join(T_COLUMNS) + "), `indices.csv` (" +
              ",".join(J_COLUMNS) + "): the columns of `mr-halfcar-sweep`; "
              "`transmissibility_<phase>.png`, `indices.png`.", ""]
    if report.roads:
        L += ["`metrics.csv`, `summary.csv`: the columns of `mr-halfcar-sweep --road` "
              "(docs/roads.md); `comfort_vs_speed.png`, `tyre_load_vs_speed.png`, "
              "`tradeoff.png`.", ""]
    return "\n".join(L)


def road_section(report: Report) -> list[str]:
    """The road segments with their main ride metrics (all of them are in metrics.csv)."""
    L = ["## Road segments", "",
         "Each evaluated over its evaluation window from rest (the whole segment when "
         "eval_window = dwell, as `mr-halfcar-run --road` runs it), with the ride metrics of "
         "`mr-halfcar-sweep --road` (docs/roads.md).", "",
         "| bag | # | controller | road | a_w CG [m/s^2] | a_v worst point [m/s^2] | "
         "a_w pitch [rad/s^2] | tyre load f / r | stroke RMS f / r [mm] | comfort (Annex C) | "
         "faults |",
         "|---|--:|---|---|--:|--:|--:|---|---|---|---|"]
    for a in report.analyses:
        for s in a.segments:
            if s.road.is_bumps:
                continue
            m = s.metrics
            worst = max(m[k] for k in ("av_cg", "av_front", "av_rear"))
            L.append(f"| {a.path.name} | {s.index} | {s.controller} | {s.road.text} | "
                     f"{m['aw_cg']:.4f} | {worst:.4f} | {m['aw_pitch']:.4f} | "
                     f"{m['tyre_load_f']:.4f} / {m['tyre_load_r']:.4f} | "
                     f"{1e3 * m['stroke_rms_f']:.2f} / {1e3 * m['stroke_rms_r']:.2f} | "
                     f"{comfort_reaction(worst)} | "
                     + ("; ".join(s.faults) if s.faults else "none") + " |")
    return L + [""]


def _bags_section(report: Report) -> list[str]:
    L = ["## Bags", "",
         "| bag | storage | size | truth msgs | segments | decoding |",
         "|---|---|--:|--:|--:|---|"]
    bags = all_bags(report)
    for a in bags:
        role = " (reference)" if a is report.reference_bag else ""
        L.append(f"| `{a.path}`{role} | {a.storage} | {a.size_bytes / 1e6:.2f} MB | "
                 f"{a.truth_messages} | {len(a.segments)} | {a.decode} |")
    L.append("")
    for a in bags:
        L += [f"### `{a.path.name}`", ""]
        labels = {}
        for s in a.segments:
            labels.setdefault(s.controller, s.params)
        for label, cp in labels.items():
            L.append(f"- controller `{label}`: {_params_text(cp)}")
        L.append(f"- model parameters: {a.run.model_source}; plant rate "
                 f"{a.run.model.timing.plant_rate_hz:g} Hz, control rate "
                 f"{a.run.model.timing.control_rate_hz:g} Hz, amplitude "
                 f"{a.run.model.road.amplitude:g} m/s")
        plant = a.run.plant
        if plant:
            # (the program itself, dwell and window, is what the segment messages say)
            keys = ("mode", "fallback", "failsafe_current", "command_timeout", "model_file")
            L.append("- plant: " + ", ".join(
                f"{k} = {plant[k]!r}" if isinstance(plant[k], str) else f"{k} = {plant[k]}"
                for k in keys if k in plant))
        L.append(f"- run parameters from {a.run.source}")
        for note in a.run.notes:
            L.append(f"- **note**: {note}")
        if a.truncated:
            L.append(f"- **truncated**: {a.truncated.file} was cut off at byte "
                     f"{a.truncated.complete_bytes} of {a.truncated.size}; analysed what it "
                     f"holds: {a.truncated.what()}")
        for s in a.skipped:
            L.append(f"- **skipped** {s}")
        L.append("")
    return L


def _segments_section(report: Report) -> list[str]:
    L = ["## Segments", "",
         "| bag | # | controller | phase | f [Hz] | dwell [s] | eval [s] | samples | "
         "T_vs | T_ws | T_as | T_es | faults |",
         "|---|--:|---|---|--:|--:|--:|--:|--:|--:|--:|--:|---|"]
    for a in all_bags(report):
        for s in a.segments:
            if not s.road.is_bumps:
                continue
            L.append(f"| {a.path.name} | {s.index} | {s.controller} | {s.phase} | "
                     f"{s.frequency_hz:g} | {s.dwell_s:g} | {s.eval_s:g} | "
                     f"{s.n_samples}/{s.n_expected} | " +
                     " | ".join(f"{s.T[n]:.4f}" for n in TRANSMISSIBILITIES) + " | " +
                     ("; ".join(s.faults) if s.faults else "none") + " |")
    return L


def _faults_section(report: Report) -> list[str]:
    L = ["## Faults", "",
         "Seen in /diagnostics (any status above OK; clipped commands, missed periods, command "
         "timeouts, dropped samples, late commands, fallback) and in the data (commands outside "
         "the current range, missing truth samples, parameter changes mid-segment). The numbers "
         "above were computed over these segments as recorded: judge them accordingly.", ""]
    L += [f"- {line}" for line in fault_lines(report)] or [
        "None during the evaluated segments."]
    outside = [(a, f) for a in all_bags(report) for f in a.faults if not f.segments]
    if outside:
        L += ["", "Outside the evaluated segments (start-up, between or after segments; they do "
                  "not touch the numbers):", ""]
        L += [f"- {a.path.name}: {f.source}: {f.what}" for a, f in outside]
    return L
