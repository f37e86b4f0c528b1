"""The figures of the benchmark rows, drawn from what the rows measured (``results.json``).

Measuring and drawing are apart: each row of ``run.py`` records its numbers in its
``details``, and each function here draws one figure from them alone, so that
``python benchmarks/plots.py _build/bench/results.json OUT`` redraws every figure of a run
without measuring again.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import lib  # noqa: E402


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lib.plotting.use_book_style()
    return plt


def _save(fig, out: Path, name: str) -> str:
    fig.savefig(out / name)
    _plt().close(fig)
    return name


def sampling(details: dict, out: Path) -> list[str]:
    """Row 1: episodes per second of the library at each batch size and of the Gymnasium loop."""
    plt = _plt()
    batches = details["batches"]
    fig, ax = plt.subplots()
    labels = [f"lib, batch {n:,}" for n in batches] + ["Gymnasium loop"]
    values = [details[f"lib_episodes_per_s_{n}"] for n in batches] + [details["gym_episodes_per_s"]]
    ax.bar(labels, values, color=[lib.plotting.PALETTE[0]] * len(batches) + [lib.plotting.PALETTE[1]])
    ax.set_yscale("log")
    ax.set_ylabel("episodes per second")
    ax.set_title(f"Sampling slippery FrozenLake-v1, H = {details['horizon']}")
    return [_save(fig, out, "sampling.png")]


def accuracy(details: dict, out: Path) -> list[str]:
    """Row 2: relative error of REINFORCE against N, with the :math:`N^{-1/2}` reference."""
    plt = _plt()
    sizes, errors, slopes = details["sizes"], details["errors"], details["slopes"]
    names = list(errors)
    fig, ax = plt.subplots()
    for name in names:
        ax.loglog(sizes, errors[name], "o-", label=f"{name} (slope {slopes[name]:.2f})")
    ref = np.array(sizes, float)
    ax.loglog(ref, errors[names[0]][0] * np.sqrt(sizes[0] / ref), ":", color="0.4", label=r"$\propto N^{-1/2}$")
    ax.set_xlabel("trajectories N")
    ax.set_ylabel(r"$\|\hat g - \nabla J_H\| \,/\, \|\nabla J_H\|$ (RMS)")
    ax.set_title(f"REINFORCE error on the grid, p = 0.2, H = {details['horizon']}")
    ax.legend()
    return [_save(fig, out, "accuracy.png")]


def variance(details: dict, out: Path) -> list[str]:
    """Row 3: total variance of each estimator relative to the lecture's, at each policy and problem."""
    plt = _plt()
    names = details["estimators"]
    fig, axes = plt.subplots(1, 2, figsize=lib.plotting.WIDE)
    for ax, env_name in zip(axes, details["environments"], strict=True):
        for j, point in enumerate(details["points"]):
            entry = details[f"{env_name} {point}"]
            total, frac = entry["total_variance"], entry["J/J*"]
            x = np.arange(len(names)) + (j - 0.5) * 0.4
            ax.bar(x, [total[k] / total[names[0]] for k in names], width=0.4, label=f"{point} ({frac:.0%} of J*)",
                   color=lib.plotting.PALETTE[j])
        ax.set_xticks(range(len(names)), ["total\nreturn", "reward-\nto-go", "+ mean\nbaseline",
                                          "+ value\nbaseline"])
        ax.set_ylim(0, 1.35)
        ax.set_title(f"{env_name}, N = {details['n']}")
        ax.legend(loc="upper right")
    axes[0].set_ylabel("total variance / lecture's")
    return [_save(fig, out, "variance.png")]


def efficiency(details: dict, out: Path) -> list[str]:
    """Row 4: :math:`J_H / J^*_H` along every REINFORCE run, against the episodes used."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=lib.plotting.WIDE)
    for ax, (env_name, by_estimator) in zip(axes, details["curves"].items(), strict=True):
        for colour, (est_name, curves) in zip(lib.plotting.PALETTE, by_estimator.items(), strict=False):
            for i, (x, y) in enumerate(curves):
                ax.plot(x[1:], y[1:], color=colour, alpha=0.6, lw=1, label=f"{est_name} estimator" if i == 0 else None)
        ax.axhline(0.95, color="0.4", ls=":", lw=1)
        ax.axhline(0.9, color="0.4", ls="--", lw=1)
        ax.set_xscale("log")
        ax.set_xlabel("episodes")
        ax.set_title(env_name)
    axes[0].set_ylabel(r"$J_H(\pi_\theta) / J^*_H$")
    axes[0].legend(loc="lower right")
    return [_save(fig, out, "efficiency.png")]


def notebooks(details: dict, out: Path) -> list[str]:
    """Row 6: each notebook's execution time during a clean build (nothing if none was executed)."""
    times = details.get("notebook_seconds") or {}
    if not times:
        return []
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 0.3 * len(times) + 1.2))
    names = sorted(times)
    ax.barh(names, [times[k] for k in names])
    ax.axvline(10, color=lib.plotting.PALETTE[1], ls=":", label="10 s")
    ax.invert_yaxis()
    ax.set_xlabel("execution time (s)")
    ax.set_title("Notebook execution during a clean build")
    ax.legend()
    return [_save(fig, out, "notebooks.png")]


FIGURES = {1: sampling, 2: accuracy, 3: variance, 4: efficiency, 6: notebooks}
"""The figure of each row that has one."""


def draw(details: dict[int, dict], out: Path) -> list[str]:
    """Draw the figure of every row in ``details`` (row number to its details) into ``out``; the file names."""
    return [name for row, d in sorted(details.items()) if row in FIGURES for name in FIGURES[row](d, out)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("results", type=Path, help="a results.json written by run.py")
    parser.add_argument("out", type=Path, help="folder for the figures")
    args = parser.parse_args(argv)
    payload = json.loads(args.results.read_text(encoding="utf-8"))
    args.out.mkdir(parents=True, exist_ok=True)
    names = draw({int(k): v for k, v in payload["details"].items()}, args.out)
    print(f"drew {', '.join(names) or 'nothing'} into {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
