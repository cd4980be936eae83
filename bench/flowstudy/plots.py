"""The study's pictures: EPE against CPU time, and the validation curves."""

from __future__ import annotations

from pathlib import Path

from .catalog import MODELS


def plot(rows: dict[str, dict], col: str, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for key, r in rows.items():
        if r.get(col) is None:
            continue
        if key == "zero":  # no runtime to place on a log axis: a reference line
            ax.axhline(r[col], color="grey", ls="--", lw=1)
            ax.annotate(f"zero flow {r[col]:.2f}", (0.01, r[col]), xycoords=("axes fraction", "data"), fontsize=7,
                        xytext=(0, 3), textcoords="offset points", color="grey")
            continue
        deep = key in MODELS
        ax.scatter(r["seconds"] * 1000, r[col], marker="o" if deep else "s", color="tab:blue" if deep else "tab:orange")
        order = sorted((k for k in rows if k in MODELS), key=lambda k: rows[k]["seconds"])
        nudge = (4, 5) if not deep or order.index(key) % 2 == 0 else (4, -11)  # neighbours alternate above/below
        ax.annotate(r["method"].split(" (width")[0], (r["seconds"] * 1000, r[col]), fontsize=7,
                    xytext=nudge, textcoords="offset points")
    ax.set_xscale("log")
    ax.set_xlabel("CPU time per pair (ms, log scale)")
    ax.set_ylabel(f"EPE on {col} (px)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_curves(curve: dict[str, dict[int, float]], refs: dict[str, float], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for m, c in curve.items():
        steps = sorted(c)
        ax.plot(steps, [c[k] for k in steps], marker="o", ms=3, label=m)
    for (name, v), color in zip(refs.items(), ("grey", "tab:orange", "tab:red", "tab:green")):
        ax.axhline(v, color=color, ls="--", lw=1)
        ax.annotate(f"{name} {v:.2f}", (1.0, v), xycoords=("axes fraction", "data"), fontsize=7, ha="right",
                    xytext=(0, 3), textcoords="offset points", color=color)
    ax.set_xlabel("training step (batch 8)")
    ax.set_ylabel("test EPE (px)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
