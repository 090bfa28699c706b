"""What a reviewer sees: the rerun blueprint of the QA recording and the text panels beside it.

The blueprint is the same for every item (every item is its own recording of one application, and
rerun gives the recordings of an application one blueprint), so views are found by entity path:

    decision  contact | pre-contact | crop              the sample as it was decided and as it is trained
    evidence  item card | per-frame plots | tabs: numbers, window frames, matches, tool use, ..., grasps

Only the entity paths below are relied on; ``egomine.qa.draw`` logs to them.
"""

from __future__ import annotations

import rerun.blueprint as rrb

# Entity paths (relative to the root of each item's recording).
CONTACT, PRECONTACT, CROP = "contact", "precontact", "crop"
CARD, NUMBERS = "card", "numbers"
EVIDENCE = "evidence"  # evidence/<series>: per-frame scalars on the ``frame`` timeline
WINDOW, MATCHES, TOOLUSE, CORRESPOND = "window", "matches", "tooluse", "correspond"
GRASPS2D, GRASP = "grasps2d", "grasp"
# Plots shown one per view (most telling first); any other per-frame series shares the last view.
PLOTS_FIRST = ["clearance_px", "hand_cover", "n_inliers", "reproj_error_px"]
MAX_PLOTS = 6
LEGEND = ("green graspable · magenta functional · cyan hand · red contact points · white grasp points, magenta "
          "functional point (grey: before snapping onto the part) · yellow object box; panes zoom on hand and "
          "object (full frames: matches)")


def plot_groups(series: dict[str, bool]) -> list[tuple[str, list[str]]]:
    """The plots of the evidence row: (title, series paths under ``evidence/``), at most ``MAX_PLOTS``.

    ``series`` maps each series name to whether all its values lie in [0, 1]. Series are grouped by
    their last name part (``clearance_px/left`` and ``/right`` by the one before): the known ones
    (``PLOTS_FIRST``) and those on other scales get a plot each, scores in [0, 1] share one, and
    whatever does not fit shares the last plot.
    """
    groups: dict[str, list[str]] = {}
    for name in sorted(series):
        parts = name.split("/")
        key = parts[-2] if parts[-1] in ("left", "right") and len(parts) > 1 else parts[-1]
        if key not in PLOTS_FIRST and series[name]:
            key = "scores (0 to 1)"
        groups.setdefault(key, []).append(name)
    rank = {k: i for i, k in enumerate(PLOTS_FIRST)}
    keys = sorted(groups, key=lambda k: (rank.get(k, len(rank)), k.startswith("scores"), k))
    out = [(k.replace("_", " "), groups[k]) for k in keys[: MAX_PLOTS - 1]]
    rest = [n for k in keys[MAX_PLOTS - 1:] for n in groups[k]]
    if rest:
        out.append(("other per-frame values" if len(keys) > MAX_PLOTS else keys[-1].replace("_", " "), rest))
    return out


def blueprint(series: dict[str, bool]) -> rrb.Blueprint:
    """The decision views first (about two thirds of the window), the evidence below them."""
    plots = [rrb.TimeSeriesView(name=title, origin=EVIDENCE, contents=[f"$origin/{n}" for n in names],
                                plot_legend=rrb.PlotLegend(visible=len(names) > 1))
             for title, names in plot_groups(series)]
    if not plots:
        plots = [rrb.TimeSeriesView(name="per-frame values", origin=EVIDENCE)]
    decision = rrb.Horizontal(
        rrb.Spatial2DView(name="contact: hand mask, object, contact points", origin=CONTACT),
        rrb.Spatial2DView(name="pre-contact: part masks, grasp + functional points", origin=PRECONTACT),
        rrb.Spatial2DView(name="crop + label map, as trained", origin=CROP),
        column_shares=[1.0, 1.0, 0.72], name="decision")
    evidence = rrb.Horizontal(
        rrb.TextDocumentView(name="item", origin=CARD),
        rrb.Grid(*plots, grid_columns=3 if len(plots) > 4 else 2, name="per-frame evidence"),
        rrb.Tabs(rrb.TextDocumentView(name="numbers", origin=NUMBERS),
                 rrb.Spatial2DView(name="window frames", origin=WINDOW),
                 rrb.Spatial2DView(name="matches", origin=MATCHES),
                 rrb.Spatial2DView(name="tool use", origin=TOOLUSE),
                 rrb.Spatial2DView(name="correspondence", origin=CORRESPOND),
                 rrb.Spatial2DView(name="grasps", origin=GRASPS2D),
                 rrb.Spatial3DView(name="grasps 3D", origin=GRASP), active_tab=0),
        column_shares=[0.9, 1.7, 0.9], name="evidence")
    return rrb.Blueprint(rrb.Vertical(decision, evidence, row_shares=[1.75, 1.0]),
                         rrb.SelectionPanel(state="collapsed"), rrb.TimePanel(state="collapsed", timeline="frame"),
                         auto_layout=False, auto_views=False)


def md_table(head: list[str], rows: list[list]) -> str:
    """A markdown table (cells with ``|`` escaped)."""
    cell = lambda x: str(x).replace("|", "\\|")  # noqa: E731
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return "\n".join(lines + ["| " + " | ".join(cell(x) for x in r) + " |" for r in rows])


def fmt(v) -> str:
    """A number as a reviewer reads it: ints as is, floats to 4 significant digits."""
    if isinstance(v, bool) or not isinstance(v, float):
        return str(v)
    return f"{v:.4g}"
