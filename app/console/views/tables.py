"""Pure HTML and markdown views of the console: the dynamic list, metrics, head, review,
recordings and comparison tables.

Nothing here computes any part of the tracker: every number shown is read from a
:class:`app.session.FrameSummary`, :meth:`app.session.Session.metrics_dict` or a
:class:`tracker.HeadState`.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from typing import Any

from tracker.metric import N_T_FOOTNOTE, counted, id_text

from .plots import target_colour

__all__ = [
    "STATUS_TEXT",
    "MOTION_TEXT",
    "api_base_js",
    "dynamic_list_html",
    "metrics_html",
    "stages_html",
    "head_markdown",
    "review_markdown",
    "recordings_html",
    "compare_html",
]

STATUS_TEXT = {
    "tracked": "tracked",
    "selected": "selected, not tracked",
    "new": "new",
    "listed": "",
}


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "void"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-"
        return f"{v:.{digits}f}"
    return html.escape(str(v))


_TABLE_CSS = "border-collapse:collapse;font-size:11px;width:100%;font-family:monospace;"
# 4 px a side: the dynamic list's eleven columns fit the sidebar (at 6 px it was 16 px
# wider, and the sidebar's horizontal scrollbar then lay over the list's last rows)
_TH = "style='text-align:right;padding:1px 4px;border-bottom:1px solid #999'"
_TD = "style='text-align:right;padding:1px 4px'"


def api_base_js(api_port: int) -> str:
    """A JavaScript expression: the API's base URL as the page's browser reaches it (the
    page's own host, the API's port). The same for the console opened on viser's port and
    behind the token on the API's (``/console/``), from this machine or another."""
    return f"(location.protocol+'//'+location.hostname+':{int(api_port)}')"


def dynamic_list_html(
    summary: Any, attending: int | None = None, api_port: int | None = None, query: str = ""
) -> str:
    """The dynamic list (section 2.5) of the latest processed frame as an HTML table.

    With ``api_port`` a click on a row posts ``/api/attend/{id}`` + ``query`` to the API:
    top-down attention to that target.
    """
    if summary is None:
        return "<p style='font-size:12px'>No processed frame yet.</p>"
    terms = ("npix", "velocity", "density", "timer", "disparity")
    head = [
        "id",
        "occ",
        "a1 #pix",
        "a2 |v|",
        "a3 dens",
        "1-a4 t",
        "a5 disp",
        "I",
        "λ1/λ2",
        "κd",
        "status",
    ]
    rows = []
    for tg in sorted(summary.targets, key=lambda t: -float(t["interest"])):
        status = tg.get("status", "")
        style = ""
        if status == "tracked":
            style = "background:#d8f5d8;font-weight:bold"
        elif status == "selected":
            style = "background:#d6f4f7;font-weight:bold"
        text = STATUS_TEXT.get(status, status)
        if attending is not None and tg["id"] == attending:
            text += " (top-down)"
        cells = [
            f"<td {_TD}><span style='color:{target_colour(tg['id'])}'>&#9632;</span>"
            f"{tg['id']}</td>",
            f"<td {_TD}>{tg['occurrences']}</td>",
            *[f"<td {_TD}>{_fmt(tg['terms'].get(k))}</td>" for k in terms],
            f"<td {_TD}><b>{_fmt(tg['interest'])}</b></td>",
            f"<td {_TD} title='{_CURVATURE_HINT}'>{_curvature(tg.get('curvature'))}</td>",
            f"<td {_TD} title='{_DISPARITY_HINT}'>"
            f"{_disparity_confidence(tg.get('disparity_curvature'))}</td>",
            f"<td style='text-align:left;padding:1px 3px'>{html.escape(text)}</td>",
        ]
        click = ""
        if api_port:
            path = html.escape(f"/api/attend/{int(tg['id'])}{query}", quote=True)
            click = (
                f" onclick=\"fetch({api_base_js(api_port)}+'{path}',{{method:'POST'}})\""
                f" title='Click to attend to target {int(tg['id'])}'"
            )
            style += ";cursor:pointer"
        rows.append(f"<tr style='{style}' data-target-id='{tg['id']}'{click}>{''.join(cells)}</tr>")
    if not rows:
        rows.append(f"<tr><td colspan='{len(head)}' style='padding:2px'>empty list</td></tr>")
    ths = "".join(f"<th {_TH}>{h}</th>" for h in head)
    return (
        f"<div style='font-size:11px;margin:0 8px;overflow-x:auto'>"
        f"Dynamic list, frame {summary.frame} "
        f"(t = {summary.t:.2f} s), weighted terms of eq. 11"
        f"<table id='otelo-dynamic-list' style='{_TABLE_CSS}'><tr>{ths}</tr>{''.join(rows)}"
        "</table></div>"
    )


_CURVATURE_HINT = (
    "curvatures of the SSD/SSP match at its minimum (eq. 16): large is a well placed "
    "pattern; a small second one, a pattern that slides along an edge"
)


_DISPARITY_HINT = (
    "curvature of the registration's correlation peak along the epipolar line (section 4, "
    "per px^2): sharp is a well placed disparity; - where it is void"
)


def _disparity_confidence(kappa: Any) -> str:
    """A target's disparity curvature to 2 decimals, ``-`` where its disparity is void."""
    return "-" if kappa is None else _fmt(float(kappa), 2)


def _curvature(pair: Any) -> str:
    """``lam1/lam2`` of a target's correspondence, ``-`` for a new target."""
    if not pair:
        return "-"
    return f"{_fmt(float(pair[0]), 2)}/{_fmt(float(pair[1]), 2)}"


def _pct(v: Any) -> str:
    return "-" if v is None else f"{100.0 * float(v):.0f}"


def _num(v: Any) -> str:
    return "-" if v is None else f"{float(v):.1f}"


def metrics_html(rep: dict[str, Any], top: int = 8) -> str:
    """The per-target table of the paper (Tables 3-6) and the run's figures, as HTML."""
    targets = list(rep.get("targets") or [])
    shown = [t for t in targets if t.get("tracked_frames", 0) > 0][:top]
    if len(shown) < top:
        shown += [t for t in targets if t not in shown][: top - len(shown)]
    correct = bool(shown) and shown[0].get("correct_registration_pairs") is not None
    head = [
        "target",
        "detected (frames)",
        "correct reg. (pairs)" if correct else "valid reg. (pairs)",
        "N_t *",
        "N_c dom/non",
        "P dom/non (%)",
    ]
    rows = []
    for t in shown:
        reg = t["correct_registration_pairs"] if correct else t["registered_pairs"]
        cells = [
            str(t["id"]),
            str(t["detected_frames"]),
            str(reg),
            str(t["tracked_frames"]),
            f"{t['in_window_dominant']}/{t['in_window_nondominant']}",
            f"{_pct(t['lock_on_dominant'])}/{_pct(t['lock_on_nondominant'])}",
        ]
        rows.append("<tr>" + "".join(f"<td {_TD}>{c}</td>" for c in cells) + "</tr>")
    if not rows:
        rows.append(f"<tr><td colspan='{len(head)}'>no target detected yet</td></tr>")
    ths = "".join(f"<th {_TH}>{h}</th>" for h in head)
    table = f"<table id='otelo-metrics' style='{_TABLE_CSS}'><tr>{ths}</tr>{''.join(rows)}</table>"
    run = [
        ("source", rep.get("source")),
        (
            "frames grabbed (processed)",
            f"{rep.get('frames')} ({rep.get('processed_frames')}; the rest arrived during a "
            "ballistic motion or as the reference after one)",
        ),
        ("duration (s)", _fmt(rep.get("duration_s"), 1)),
        (
            "pairs/s (engine)",
            "-" if rep.get("pairs_per_s") is None else _fmt(rep["pairs_per_s"], 1),
        ),
        ("reorientations", rep.get("reorientations")),
    ]
    truth = rep.get("truth")
    if truth:
        run += [
            ("truth: tracked frames", truth.get("tracked_frames")),
            (
                "truth: lock-on dom/non (%)",
                f"{_pct(truth.get('lock_on_dominant'))}/{_pct(truth.get('lock_on_nondominant'))}",
            ),
            ("truth: identity switches", truth.get("identity_switches")),
            ("truth: of them clearly on one object", truth.get("clear_identity_switches")),
            ("truth: ids per object a minute", _num(truth.get("ids_per_object_per_min"))),
            ("truth: spurious reorientations", truth.get("spurious_reorientations")),
        ]
        att = truth.get("attention")
        if att:
            state = "lost, released" if att["released"] else "ended" if att["ended"] else "holding"
            run.append(
                (
                    f"truth: attention to {att['id']} ({att['object'] or '?'})",
                    f"{state} {att['held_s']:.1f} s, on it {_pct(att['on_object'])} %, "
                    f"unseen {att['lost_frames']} frames",
                )
            )
    run_rows = "".join(
        f"<tr><td style='padding:1px 3px'>{html.escape(str(k))}</td><td {_TD}>"
        f"{html.escape(str(v))}</td></tr>"
        for k, v in run
    )
    return (
        "<div style='font-size:11px;margin:0 8px'><b>Per target</b> (the paper's Tables 3-6; "
        "N_t tracked frames, N_c in the test window, P = N_c / N_t)"
        f"{table}<div style='color:#666'>* {html.escape(N_T_FOOTNOTE)}</div>"
        f"<br><b>Run</b><table id='otelo-run' style='{_TABLE_CSS}'>{run_rows}</table></div>"
    )


def stages_html(recent: dict[str, float], mean: dict[str, float] | None = None) -> str:
    """Milliseconds per stage (the paper's Table 1): recent frames and the run's mean."""
    rows = []
    total_r = sum(recent.values())
    total_m = sum(mean.values()) if mean else None
    for k, v in recent.items():
        m = "" if mean is None else _fmt(mean.get(k, 0.0), 2)
        rows.append(
            f"<tr><td style='padding:1px 3px'>{html.escape(k)}</td><td {_TD}>{v:.2f}</td>"
            f"<td {_TD}>{m}</td></tr>"
        )
    rows.append(
        f"<tr style='font-weight:bold'><td style='padding:1px 3px'>total</td>"
        f"<td {_TD}>{total_r:.2f}</td><td {_TD}>{'' if total_m is None else f'{total_m:.2f}'}"
        "</td></tr>"
    )
    return (
        "<div style='font-size:11px;margin:0 8px'><b>Time per stage (ms)</b> (Table 1)"
        f"<table id='otelo-stages' style='{_TABLE_CSS}'><tr><th {_TH}>stage</th>"
        f"<th {_TH}>last 50 frames</th><th {_TH}>run mean</th></tr>{''.join(rows)}</table></div>"
    )


MOTION_TEXT = {
    "static_search": "static search",
    "ballistic": "ballistic motion",
    "saccade": "saccade",
    "smooth_pursuit": "smooth pursuit",
}


def head_markdown(result: Any, counts: dict[str, int] | None) -> str:
    """Motion in force, the three angles and velocities, encoder counts."""
    if result is None:
        return "No frame yet."
    h = result.head
    motion = MOTION_TEXT.get(result.motion, result.motion)
    c = counts or {}

    def deg(v: float) -> str:
        return f"{math.degrees(v):+.2f}"

    lines = [
        f"**Motion in force: {motion}**" + (" (ballistic move under way)" if h.ballistic else ""),
        "",
        "| axis | angle (deg) | velocity (deg/s) | counts |",
        "|---|---:|---:|---:|",
        f"| tilt | {deg(h.tilt)} | {deg(h.tilt_vel)} | {c.get('tilt', '-')} |",
        f"| vergence dominant (left) | {deg(h.verg_dom)} | {deg(h.verg_dom_vel)} | "
        f"{c.get('verg_dom', '-')} |",
        f"| vergence non-dominant (right) | {deg(h.verg_nondom)} | {deg(h.verg_nondom_vel)} | "
        f"{c.get('verg_nondom', '-')} |",
        "",
        f"Command: {result.command.kind}; tracked: {id_text(result.tracked_id)}; "
        f"selected: {id_text(result.selected_id)}",
    ]
    return "\n".join(lines)


def _since(state: dict[str, Any]) -> str:
    """The time of the frame shown: since the recording's start, as Figure 11 counts it."""
    if state.get("t_rec") is None:
        return f"t = {state['t']:.2f} s"
    return f"{state['t_rec']:.2f} s into the recording"


def review_markdown(state: dict[str, Any] | None, result: Any) -> str:
    """The review's position (``frame k / n``), mode, and the command of the frame shown."""
    if state is None:
        return (
            "No recording under review. Open one in the **Recordings** tab or choose a "
            "`replay:` source in the Live tab."
        )
    n = state["n_frames"]
    mode = "as recorded" if state["mode"] == "as_recorded" else "re-run, current parameters"
    play = "playing" if state["playing"] else "paused"
    lines = [
        f"**Review: frame {state['shown']} / {n - 1}** ({play}, {state['speed']:g}x"
        + (", loop" if state["loop"] else "")
        + f") · {mode}",
    ]
    if state.get("busy") and state["mode"] == "rerun":
        lines.append(
            f"re-running to frame {state['frame']}: {state['rerun_cached']} frames done..."
        )
    if state.get("frame_index") is not None:
        lines.append(
            f"the engine's frame {state['frame_index']} when it was recorded · {_since(state)} · "
            f"tracker frame {state['tracker_frame']}"
        )
    if result is not None:
        c = result.command
        what = "would give" if state["mode"] == "rerun" else "gave"
        lines.append(
            f"command the tracker {what}: **{c.kind}** (tilt {c.tilt:+.4f}, vergence "
            f"dom {c.verg_dom:+.4f}, non-dom {c.verg_nondom:+.4f}; counts {tuple(c.counts)}) · "
            f"selected {id_text(result.selected_id)} · tracked {id_text(result.tracked_id)}"
        )
    lines.append(f"`{html.escape(str(state.get('path', '')))}`")
    return "\n\n".join(lines)


def _size(n: int) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024  # type: ignore[assignment]
    return str(n)


def recordings_html(recs: Sequence[dict[str, Any]], current: str | None) -> str:
    """The recordings folder: name, time, duration, frames, source, size."""
    head = ["name", "time", "duration (s)", "frames", "source", "size"]
    rows = []
    for r in recs:
        style = ""
        if current is not None and str(current).endswith(str(r.get("name"))):
            style = "background:#d6f4f7;font-weight:bold"
        source = r.get("source") if r.get("readable", True) else "unreadable"
        cells = [
            html.escape(str(r.get("id"))),
            html.escape(str(r.get("time") or "")[:19].replace("T", " ")),
            f"{float(r.get('duration_s') or 0.0):.1f}",
            str(r.get("frames", 0)),
            html.escape(str(source)),
            _size(int(r.get("size") or 0)),
        ]
        tds = "".join(
            f"<td style='text-align:{'left' if i in (0, 1, 4) else 'right'};padding:1px 3px'>"
            f"{c}</td>"
            for i, c in enumerate(cells)
        )
        rows.append(
            f"<tr style='{style}' data-recording-id='{html.escape(str(r.get('id')))}'>{tds}</tr>"
        )
    if not rows:
        rows.append(f"<tr><td colspan='{len(head)}' style='padding:2px'>no recording</td></tr>")
    ths = "".join(f"<th {_TH}>{h}</th>" for h in head)
    return (
        "<div style='font-size:11px;margin:0 8px'><b>Recordings</b>"
        f"<table id='otelo-recordings' style='{_TABLE_CSS}'><tr>{ths}</tr>{''.join(rows)}"
        "</table></div>"
    )


def _lock_table(rep: dict[str, Any], top: int = 5) -> str:
    targets = [t for t in rep.get("targets") or [] if t.get("tracked_frames", 0) > 0][:top]
    head = ["target", "N_t *", "N_c dom/non", "P dom/non (%)"]
    rows = [
        "<tr>"
        + "".join(
            f"<td {_TD}>{c}</td>"
            for c in (
                t["id"],
                t["tracked_frames"],
                f"{t['in_window_dominant']}/{t['in_window_nondominant']}",
                f"{_pct(t['lock_on_dominant'])}/{_pct(t['lock_on_nondominant'])}",
            )
        )
        + "</tr>"
        for t in targets
    ] or [f"<tr><td colspan='{len(head)}'>no tracked target</td></tr>"]
    ths = "".join(f"<th {_TH}>{h}</th>" for h in head)
    note = f"<div style='color:#666'>* {html.escape(N_T_FOOTNOTE)}</div>"
    return f"<table style='{_TABLE_CSS}'><tr>{ths}</tr>{''.join(rows)}</table>{note}"


def _reorient_table(items: Sequence[dict[str, Any]], top: int = 12) -> str:
    rows = [
        f"<tr><td {_TD}>{r['frame']}</td><td {_TD}>{r['t_rec']:.2f}</td>"
        f"<td {_TD}>{id_text(r['tracked_id'])}</td></tr>"
        for r in list(items)[:top]
    ] or ["<tr><td colspan='3'>none</td></tr>"]
    more = f"<tr><td colspan='3'>... {len(items) - top} more</td></tr>" if len(items) > top else ""
    ths = "".join(f"<th {_TH}>{h}</th>" for h in ("frame", "t (s)", "tracked"))
    return f"<table style='{_TABLE_CSS}'><tr>{ths}</tr>{''.join(rows)}{more}</table>"


def compare_html(cmp: dict[str, Any], max_rows: int = 30) -> str:
    """:func:`app.recordings.report.compare`: frames where the selection differs, then both runs'
    reorientations and lock-on tables side by side (a: recorded, b: current parameters)."""
    changed = cmp.get("params_changed") or {}
    ch = ", ".join(f"{html.escape(k)} {v['a']} &rarr; {v['b']}" for k, v in changed.items())
    diffs = [
        d for d in cmp.get("differences", []) if d["a"]["selected_id"] != d["b"]["selected_id"]
    ]
    rows = [
        f"<tr data-frame='{d['seq']}'><td {_TD}>{d['seq']}</td><td {_TD}>{d['t_rec']:.2f}</td>"
        f"<td {_TD}>{id_text(d['a']['selected_id'])}</td>"
        f"<td {_TD}>{id_text(d['b']['selected_id'])}</td>"
        f"<td {_TD}>{html.escape(str(d['a']['motion']))}</td>"
        f"<td {_TD}>{html.escape(str(d['b']['motion']))}</td></tr>"
        for d in diffs[:max_rows]
    ] or ["<tr><td colspan='6'>the selection is the same at every frame</td></tr>"]
    if len(diffs) > max_rows:
        rows.append(f"<tr><td colspan='6'>... {len(diffs) - max_rows} more</td></tr>")
    ths = "".join(
        f"<th {_TH}>{h}</th>"
        for h in ("frame", "t (s)", "a: selected", "b: selected", "a: motion", "b: motion")
    )
    side = "".join(
        f"<td style='vertical-align:top;width:50%;padding:2px'><b>Run {name}</b> "
        f"({'recorded' if name == 'a' else 'current'} parameters): "
        f"{counted(len(cmp[name]['reorientations']), 'reorientation')}"
        f"{_reorient_table(cmp[name]['reorientations'])}<br>lock-on"
        f"{_lock_table(cmp[name]['report'])}</td>"
        for name in ("a", "b")
    )
    return (
        "<div style='font-size:11px;margin:0 8px'>"
        f"Parameters changed (a &rarr; b): {ch or 'none'}.<br>"
        f"{cmp.get('differing_frames', 0)} of {cmp.get('frames', 0)} frames differ in selection, "
        "tracking or motion; frames where the selection differs:"
        f"<table id='otelo-compare-diffs' style='{_TABLE_CSS}'><tr>{ths}</tr>{''.join(rows)}"
        f"</table><table id='otelo-compare-runs' style='width:100%'><tr>{side}</tr></table></div>"
    )
