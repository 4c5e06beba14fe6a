"""A study's figures (matplotlib, PNG): the optimisation history, the score against each tuned
field, and a heat map of a two-field grid sweep."""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["write_plots"]

_DPI = 110


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_plots(
    trials: list[Any],
    fields: list[str],
    folder: str | Path,
    *,
    objective: str = "composite",
    paper: dict[str, Any] | None = None,
    grid: bool = False,
) -> list[Path]:
    """Write ``history.png``, ``score_vs_<field>.png`` for each field, and ``heatmap.png``
    for a two-field grid, into ``folder``; their paths.

    ``trials``: :class:`app.tune.study.TrialRecord` (failed ones are left out); ``paper``:
    the paper's values, marked on each field's plot.
    """
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    done = [t for t in trials if t.score is not None]
    paths = [_history(done, out / "history.png", objective)]
    for name in fields:
        mark = None if paper is None else paper.get(name)
        paths.append(_field(done, name, out / f"score_vs_{name}.png", objective, mark))
    if grid and len(fields) == 2 and done:
        paths.append(_heatmap(done, fields, out / "heatmap.png", objective))
    return paths


def _history(done: list[Any], path: Path, objective: str) -> Path:
    plt = _pyplot()
    fig = history_figure(done, objective)
    fig.savefig(path)
    plt.close(fig)
    return path


def _whole_locator() -> Any:
    """Ticks at whole numbers only (trial numbers)."""
    from matplotlib.ticker import MaxNLocator

    return MaxNLocator(integer=True)


def history_figure(done: list[Any], objective: str) -> Any:
    """The optimisation history of the finished trials ``done``: each trial's score and the
    best so far against the trial number, ticked at whole trials only (a three-trial study
    was ticked at 0.25, 0.5, ...)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=_DPI)
    xs = [t.number for t in done]
    ys = [t.score for t in done]
    best, run = [], float("-inf")
    for y in ys:
        run = max(run, y)
        best.append(run)
    ax.plot(xs, ys, "o", color="tab:blue", ms=4, label="trial")
    ax.step(xs, best, where="post", color="tab:red", label="best so far")
    ax.set_xlabel("trial number")
    ax.xaxis.set_major_locator(_whole_locator())
    ax.set_ylabel(f"score ({objective}, higher is better)")
    ax.set_title("Optimisation history")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", framealpha=0.6)
    fig.tight_layout()
    return fig


def _field(done: list[Any], name: str, path: Path, objective: str, mark: Any) -> Path:
    plt = _pyplot()
    fig = field_figure(done, name, objective, mark)
    fig.savefig(path)
    plt.close(fig)
    return path


def field_figure(done: list[Any], name: str, objective: str, mark: Any) -> Any:
    """Each finished trial's score against its value of ``name``, coloured by trial number
    (the colour bar ticked at whole trials), the paper's value ``mark`` (None: none) dashed."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=_DPI)
    pts = [(t.values[name], t.score, t.number) for t in done if name in t.values]
    if pts:
        sc = ax.scatter(
            [p[0] for p in pts], [p[1] for p in pts], c=[p[2] for p in pts], cmap="viridis", s=18
        )
        bar = fig.colorbar(sc, ax=ax, label="trial number")
        bar.locator = _whole_locator()  # trials are numbered: no tick at 0.5 (a trial)
        bar.update_ticks()  # (a new-user trial read 0.5, 1.5, 2.5 on this bar)
    if mark is not None:
        ax.axvline(mark, color="tab:red", ls="--", lw=1, label=f"paper's {name} = {mark:.4g}")
        ax.legend(loc="best", framealpha=0.6)
    ax.set_xlabel(_label(name))
    ax.set_ylabel(f"score ({objective})")
    ax.set_title(f"Score against {name}")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _label(name: str) -> str:
    """An axis label: the field and its unit (:mod:`tracker.params`)."""
    from tracker import Params

    unit = next((f.unit for f in Params.fields_info() if f.name == name), "")
    return f"{name} ({unit})" if unit else name


def _heatmap(done: list[Any], fields: list[str], path: Path, objective: str) -> Path:
    import numpy as np

    plt = _pyplot()
    fx, fy = fields
    xs = sorted({t.values[fx] for t in done})
    ys = sorted({t.values[fy] for t in done})
    z = np.full((len(ys), len(xs)), np.nan)
    for t in done:
        z[ys.index(t.values[fy]), xs.index(t.values[fx])] = t.score
    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=_DPI)
    im = ax.imshow(z, origin="lower", cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(xs)), [f"{v:.3g}" for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:.3g}" for v in ys])
    for i in range(len(ys)):
        for j in range(len(xs)):
            if not np.isnan(z[i, j]):
                ax.text(j, i, f"{z[i, j]:.3f}", ha="center", va="center", fontsize=7, color="w")
    fig.colorbar(im, ax=ax, label=f"score ({objective})")
    ax.set_xlabel(_label(fx))
    ax.set_ylabel(_label(fy))
    ax.set_title(f"Grid sweep: score over {fx} and {fy}")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
