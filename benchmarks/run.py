r"""Side-by-side performance measurements of the book's library, the book and its grader.

``python benchmarks/run.py --out _build/bench`` runs every row, prints one table
and writes ``table.md``, ``results.json`` and the plots into ``--out``; a full run
(not ``--quick``) also copies them into ``benchmarks/results/``, which the book's
appendix page includes. Every figure is measured against a reference in the same
run; a ratio is the median of the ratios of several paired repeats.

The rows measure; they assert nothing (what the library computes is checked by the unit
tests). Each row records its numbers in ``details`` (``results.json``), and
``benchmarks/plots.py`` draws the figures from those numbers alone.

Rows (one function each):

1. ``row_sampling``      episodes per second of :func:`lib.sample_trajectories` on
   FrozenLake-v1 against a plain Python loop over ``gymnasium.make("FrozenLake-v1")``;
2. ``row_accuracy``      relative error of REINFORCE against the exact gradient, and the
   slope of :math:`\log` error against :math:`\log N` (theory :math:`-1/2`);
3. ``row_variance``      total variance of the lecture's estimator against reward-to-go
   and reward-to-go with a baseline, at equal :math:`N`;
4. ``row_efficiency``    episodes (and seconds) REINFORCE needs to reach 90 % and 95 % of
   the optimal value from dynamic programming;
5. ``row_exact``         the exact gradient against a Monte Carlo estimate of 1 % error;
6. ``row_book``          clean build of the book with execution as ``make book`` does it (notebooks one
   per core, then the build) against the build alone, per-notebook times, and with
   ``--make-test`` the wall time of ``make test`` and its seconds per group of tests;
7. ``row_grader``        seconds per submission of ``python -m lib.grading grade``;
8. ``row_memory``        peak resident memory of sampling, of the book build and of the grader.
"""

from __future__ import annotations

import argparse
import bisect
import datetime as dt
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import lib  # noqa: E402
from benchmarks import plots  # noqa: E402
from lib import FiniteMDP, SoftmaxPolicy  # noqa: E402

HORIZON = 100
MEASURE = Path(__file__).with_name("_measure.py")
RESULTS = ROOT / "benchmarks" / "results"


@dataclass
class Config:
    """What to run and how hard: ``quick`` shrinks every size for a smoke run."""

    out: Path
    quick: bool = False
    seed: int = 2026
    make_test: bool = False
    grader_full: bool = False


@dataclass
class Line:
    """One line of the table."""

    row: str
    measurement: str
    measured: str
    reference: str
    result: str
    aim: str = ""
    met: bool | None = None


@dataclass
class RowResult:
    """The lines, raw numbers (what the figures are drawn from) and notes one row produced."""

    lines: list[Line] = field(default_factory=list)
    details: dict = field(default_factory=dict)
    checks: list[str] = field(default_factory=list)


def _timed(fn: Callable, *args, **kwargs) -> tuple[float, object]:
    start = time.perf_counter()
    value = fn(*args, **kwargs)
    return time.perf_counter() - start, value


def _rate(x: float) -> str:
    return f"{x:,.0f}"


# --------------------------------------------------------------------------- environments


def frozenlake(gamma: float = 0.99):
    """Slippery FrozenLake-v1 (4×4) with episodes cut at :math:`H + 1` steps, and its :class:`FiniteMDP`."""
    import gymnasium as gym

    env = gym.make("FrozenLake-v1", is_slippery=True, max_episode_steps=HORIZON + 1)
    return env, FiniteMDP.from_gymnasium(env, gamma)


def environments() -> dict[str, FiniteMDP]:
    """The book's stochastic grid ``gridworld(0.2)`` and slippery FrozenLake, by table name."""
    return {"grid p=0.2": lib.gridworld(0.2), "FrozenLake": frozenlake()[1]}


def random_theta(mdp: FiniteMDP, seed: int) -> tuple[SoftmaxPolicy, np.ndarray]:
    """A softmax policy and logits :math:`\\theta_{s,a} \\sim \\mathcal N(0, 1)`."""
    policy = SoftmaxPolicy(mdp.n_states, mdp.n_actions)
    return policy, policy.init(np.random.default_rng(seed), scale=1.0)


# --------------------------------------------------------------------------- row 1


def gym_loop(env, pi: np.ndarray, n: int, horizon: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` episodes of a plain Python loop over a Gymnasium environment.

    Each step draws :math:`a \\sim \\pi(\\cdot \\mid s)` by inverse-CDF sampling of
    the row ``pi[s]`` (a bisection in its cumulative sums; faster than
    ``rng.choice(p=...)``), and the episode stops at ``terminated`` or ``truncated``
    or after :math:`H + 1` steps.

    Returns
    -------
    returns, lengths : numpy.ndarray, shape (n,)
        Undiscounted return and number of steps of each episode.
    """
    cdf = np.cumsum(pi, axis=1).tolist()
    last = pi.shape[1] - 1
    returns = np.zeros(n)
    lengths = np.zeros(n, dtype=int)
    env.reset(seed=int(rng.integers(2**31 - 1)))
    for i in range(n):
        s, _ = env.reset()
        total, steps, done = 0.0, 0, False
        while not done and steps <= horizon:
            a = min(bisect.bisect_right(cdf[s], rng.random()), last)
            s, reward, terminated, truncated, _ = env.step(a)
            total += reward
            steps += 1
            done = terminated or truncated
        returns[i], lengths[i] = total, steps
    return returns, lengths


def _sample_batches(mdp: FiniteMDP, policy, theta, n: int, k: int, rng: np.random.Generator) -> list:
    """``k`` batches of ``n`` episodes back to back, as a long run in batches of ``n`` draws them."""
    return [lib.sample_trajectories(mdp, policy, theta, HORIZON, n, rng) for _ in range(k)]


def row_sampling(cfg: Config) -> RowResult:
    """Row 1: episodes per second, :func:`lib.sample_trajectories` against a Gymnasium loop."""
    res = RowResult()
    env, mdp = frozenlake()
    policy, theta = random_theta(mdp, cfg.seed)
    pi = policy.probs(theta)
    batches = (100, 1000) if cfg.quick else (1000, 10000)
    repeats = 2 if cfg.quick else 7
    n_gym = 100 if cfg.quick else 2000
    n_lib = 10 * batches[-1]
    rng = np.random.default_rng(cfg.seed)
    lib.sample_trajectories(mdp, policy, theta, HORIZON, batches[0], rng)
    lib_rates = {n: [] for n in batches}
    gym_rates = []
    lib_lengths, lib_success = [], []
    gym_lengths, gym_success = [], []
    for _ in range(repeats):
        for n in batches:
            seconds, trajs = _timed(_sample_batches, mdp, policy, theta, n, n_lib // n, rng)
            lib_rates[n].append(n_lib / seconds)
            lib_lengths.extend(t.mask.sum(axis=1) for t in trajs)
            lib_success.extend(t.rewards.sum(axis=1) for t in trajs)
        seconds, (returns, lengths) = _timed(gym_loop, env, pi, n_gym, HORIZON, rng)
        gym_rates.append(n_gym / seconds)
        gym_lengths.append(lengths)
        gym_success.append(returns)
    gym_rate = float(np.median(gym_rates))
    for n in batches:
        ratio = float(np.median(np.array(lib_rates[n]) / np.array(gym_rates)))
        res.lines.append(Line(
            "1", f"Sampling, FrozenLake, H = {HORIZON}, batch {n:,}: episodes/s",
            _rate(np.median(lib_rates[n])), f"{_rate(gym_rate)} (Gymnasium loop)", f"{ratio:.0f}×",
            "≥ 100×", ratio >= 100))
        res.details[f"ratio_{n}"] = ratio
        res.details[f"lib_episodes_per_s_{n}"] = float(np.median(lib_rates[n]))
    res.details["gym_episodes_per_s"] = gym_rate
    exact_success = lib.expected_return(FiniteMDP(mdp.P, mdp.r, mdp.rho, 1.0), policy, theta, HORIZON)
    d = lib.state_distributions(mdp, policy, theta, HORIZON)
    means = {f"{name} {label}": float(np.concatenate(samples).astype(float).mean())
             for name, returns, lengths in (("library", lib_success, lib_lengths),
                                            ("Gymnasium", gym_success, gym_lengths))
             for label, samples in (("return", returns), ("length", lengths))}
    res.details.update(batches=list(batches), horizon=HORIZON, exact_success=exact_success,
                       exact_length=float(d[:, ~mdp.absorbing].sum()), means=means)
    return res


# --------------------------------------------------------------------------- rows 2, 3, 5

ESTIMATORS = {
    "total return (lecture)": {},
    "reward-to-go": {"reward_to_go": True},
    "reward-to-go + mean baseline": {"reward_to_go": True, "baseline": "mean"},
    "reward-to-go + value baseline": {"reward_to_go": True, "baseline": "value"},
}


def _estimator_kwargs(name: str, mdp: FiniteMDP, policy, theta) -> dict:
    kwargs = dict(ESTIMATORS[name])
    if kwargs.get("baseline") == "value":
        V, _ = lib.policy_values(mdp, policy, theta, HORIZON)
        kwargs["baseline"] = V[: HORIZON + 1]
    return kwargs


def _gradient_estimates(mdp, policy, theta, n, repeats, names, rng) -> dict[str, np.ndarray]:
    """``repeats`` independent estimates from ``n`` trajectories each, every estimator on the same samples."""
    kwargs = {name: _estimator_kwargs(name, mdp, policy, theta) for name in names}
    out = {name: np.empty((repeats, *policy.shape)) for name in names}
    for r in range(repeats):
        traj = lib.sample_trajectories(mdp, policy, theta, HORIZON, n, rng)
        for name in names:
            out[name][r] = lib.reinforce_gradient(traj, policy, theta, mdp.gamma, **kwargs[name])
    return out


def row_accuracy(cfg: Config) -> RowResult:
    """Row 2: relative RMS error of REINFORCE against :func:`lib.exact_policy_gradient`, and its slope in N."""
    res = RowResult()
    mdp = lib.gridworld(0.2)
    policy, theta = random_theta(mdp, cfg.seed)
    exact = lib.exact_policy_gradient(mdp, policy, theta, HORIZON)
    sizes = [10, 30, 100, 300] if cfg.quick else [10, 30, 100, 300, 1000, 3000, 10_000, 100_000]
    budget = 2_000 if cfg.quick else 20_000
    names = ["total return (lecture)", "reward-to-go + value baseline"]
    rng = np.random.default_rng(cfg.seed + 2)
    errors = {name: [] for name in names}
    for n in sizes:
        repeats = int(np.clip(budget // n, 2, 40))
        est = _gradient_estimates(mdp, policy, theta, n, repeats, names, rng)
        for name in names:
            sq = np.sum((est[name] - exact) ** 2, axis=(1, 2))
            errors[name].append(float(np.sqrt(sq.mean()) / np.linalg.norm(exact)))
    slopes = {name: float(np.polyfit(np.log(sizes), np.log(errors[name]), 1)[0]) for name in names}
    res.details.update(sizes=sizes, errors=errors, slopes=slopes, horizon=HORIZON)
    for name in names:
        e = dict(zip(sizes, errors[name], strict=True))
        res.lines.append(Line(
            "2", f"Relative error, grid, {name}, N = {sizes[0]} … {sizes[-1]:,}",
            f"{e[sizes[0]]:.3f} … {e[sizes[-1]]:.4f}",
            "exact gradient", f"slope {slopes[name]:.3f}", "slope −0.5 ± 0.1",
            abs(slopes[name] + 0.5) <= 0.1))
    return res


def evaluation_points(env_name: str, mdp: FiniteMDP, cfg: Config) -> dict[str, tuple[np.ndarray, float]]:
    """The policies at which row 3 compares the estimators, with :math:`J_H / J^*_H` of each.

    ``start``: the uniform policy :math:`\\theta = 0` where training begins;
    ``mid-training``: the REINFORCE iterate (improved estimator, settings of row 4)
    at the end of the first chunk of 10 iterations in which :math:`J_H` reached
    80 % of :math:`J^*_H`, for the first seed of row 4.
    """
    target, _ = optimal_value(mdp)
    n_episodes, step_size = TRAINING[env_name]
    run = train_until(mdp, ESTIMATORS["reward-to-go + mean baseline"], n_episodes, step_size, SEEDS[0], target,
                      20_000, stop=0.8, chunk=10)
    policy = SoftmaxPolicy(mdp.n_states, mdp.n_actions)
    start = np.zeros(policy.shape)
    return {
        "start": (start, lib.expected_return(mdp, policy, start, HORIZON) / target),
        "mid-training": (run["theta"], lib.expected_return(mdp, policy, run["theta"], HORIZON) / target),
    }


def row_variance(cfg: Config) -> RowResult:
    """Row 3: total variance :math:`\\operatorname{tr} \\operatorname{Cov}(\\hat g)` of four estimators at equal N.

    Also recorded, not asserted (the unit tests check unbiasedness exactly): the squared distance
    of the mean of the estimates from the exact gradient, in units of its expected size
    :math:`\\operatorname{tr} \\operatorname{Cov} / M`.
    """
    res = RowResult()
    n, repeats = (20, 30) if cfg.quick else (100, 300)
    names = list(ESTIMATORS)
    rng = np.random.default_rng(cfg.seed + 3)
    envs = environments()
    res.details.update(n=n, repeats=repeats, estimators=names, environments=list(envs))
    for env_name, mdp in envs.items():
        policy = SoftmaxPolicy(mdp.n_states, mdp.n_actions)
        points = evaluation_points(env_name, mdp, cfg)
        res.details["points"] = list(points)
        for point, (theta, frac) in points.items():
            exact = lib.exact_policy_gradient(mdp, policy, theta, HORIZON)
            est = _gradient_estimates(mdp, policy, theta, n, repeats, names, rng)
            total = {name: float(est[name].var(axis=0, ddof=1).sum()) for name in names}
            gap = {name: float(np.sum((est[name].mean(axis=0) - exact) ** 2) / (total[name] / repeats))
                   for name in names}
            base = total[names[0]]
            for name in names[1:]:
                ratio = base / total[name]
                baseline = "baseline" in name
                res.lines.append(Line(
                    "3", f"Variance, {env_name}, {point} (J = {frac:.0%} of J*), N = {n}: {name}",
                    f"{total[name]:.3g}", f"{base:.3g} (lecture's)", f"{ratio:.1f}× lower",
                    "≥ 5×" if baseline else "", (ratio >= 5) if baseline else None))
            res.details[f"{env_name} {point}"] = {"J/J*": frac, "total_variance": total, "mean_gap": gap}
    return res


def optimal_value(mdp: FiniteMDP) -> tuple[float, float]:
    """:math:`J^*_H = \\rho^\\top V_0` by backward recursion over :math:`H + 1` stages, and :math:`\\rho^\\top V^*`."""
    V, _ = lib.backward_recursion(mdp, HORIZON + 1)
    V_inf, _, _ = lib.value_iteration(mdp)
    return float(mdp.rho @ V[0]), float(mdp.rho @ V_inf)


def train_until(mdp, kwargs, n_episodes, step_size, seed, target, budget, *, stop=0.95, chunk=50) -> dict:
    """REINFORCE from the uniform softmax policy until :math:`J_H(\\pi_\\theta) \\ge` ``stop`` :math:`J^*_H`.

    Runs :func:`lib.reinforce` in chunks of ``chunk`` iterations (continuing the same
    generator) until ``stop`` or ``budget`` episodes, and records, for 90 % and 95 %
    of ``target``, the episodes used by the gradient steps before the first iterate
    that reaches it and the wall time until then (interpolated inside its chunk).
    """
    policy = SoftmaxPolicy(mdp.n_states, mdp.n_actions)
    theta = policy.init(np.random.default_rng(seed))
    rng = np.random.default_rng(seed)
    episodes, elapsed = 0, 0.0
    curve_x, curve_y = [0], [lib.expected_return(mdp, policy, theta, HORIZON) / target]
    reached = {0.9: None, 0.95: None}
    while episodes < budget and curve_y[-1] < stop:
        seconds, (theta, hist) = _timed(
            lib.reinforce, mdp, policy, theta, horizon=HORIZON, n_episodes=n_episodes, n_iterations=chunk,
            step_size=step_size, rng=rng, **kwargs)
        frac = hist["exact_return"] / target
        for q in reached:
            hit = np.flatnonzero(frac >= q)
            if reached[q] is None and hit.size:
                k = int(hit[0])
                reached[q] = (episodes + k * n_episodes, elapsed + seconds * k / chunk)
        curve_x += list(episodes + hist["episodes"][1:])
        curve_y += list(frac[1:])
        episodes += chunk * n_episodes
        elapsed += seconds
    return {"reached": reached, "curve": (curve_x, curve_y), "seconds": elapsed, "theta": theta}


SEEDS = (100, 101, 102, 103, 104)
"""The seeds of the REINFORCE runs of row 4."""

TRAINING = {"grid p=0.2": (10, 5.0), "FrozenLake": (20, 5.0)}
"""Episodes per iteration :math:`N` and step size :math:`\\alpha` of REINFORCE on each problem."""


def row_efficiency(cfg: Config) -> RowResult:
    """Row 4: episodes and seconds REINFORCE needs to reach 90 % and 95 % of the optimal value."""
    res = RowResult()
    seeds = SEEDS[:2] if cfg.quick else SEEDS
    budget = 2_000 if cfg.quick else 20_000
    estimators = {"lecture": ESTIMATORS["total return (lecture)"],
                  "improved": ESTIMATORS["reward-to-go + mean baseline"]}
    curves = {}
    for env_name, mdp in environments().items():
        target, v_inf = optimal_value(mdp)
        res.details[f"{env_name} optimal"] = {"J*_H": target, "rho V*": v_inf}
        n_episodes, step_size = TRAINING[env_name]
        curves[env_name] = {}
        for est_name, kwargs in estimators.items():
            runs = [train_until(mdp, kwargs, n_episodes, step_size, s, target, budget) for s in seeds]
            curves[env_name][est_name] = [[[float(v) for v in run["curve"][0]], [float(v) for v in run["curve"][1]]]
                                          for run in runs]
            for q in (0.9, 0.95):
                eps = [r["reached"][q][0] if r["reached"][q] else np.inf for r in runs]
                secs = [r["reached"][q][1] if r["reached"][q] else np.inf for r in runs]
                med_eps, med_s = float(np.median(eps)), float(np.median(secs))
                hits = sum(np.isfinite(eps))
                aim = env_name.startswith("grid") and est_name == "improved" and q == 0.95
                measured = (f"{med_eps:,.0f} episodes, {med_s:.2f} s" if np.isfinite(med_eps)
                            else f"> {budget:,} episodes")
                res.lines.append(Line(
                    "4", f"REINFORCE to {q:.0%} of J*, {env_name}, {est_name} estimator "
                    f"(N = {n_episodes}, α = {step_size:g})",
                    measured, f"J* = {target:.4f} (DP)", f"median of {len(runs)} seeds; {hits} reached",
                    "< 20,000 episodes, < 5 s" if aim else "",
                    (med_eps < 20_000 and med_s < 5) if aim else None))
                res.details[f"{env_name} {est_name} {q}"] = {"episodes": eps, "seconds": secs}
    res.details["curves"] = curves
    return res


def row_exact(cfg: Config) -> RowResult:
    """Row 5: :func:`lib.exact_policy_gradient` against a Monte Carlo estimate with 1 % relative error."""
    res = RowResult()
    mdp = lib.gridworld(0.2)
    policy, theta = random_theta(mdp, cfg.seed)
    repeats = 5 if cfg.quick else 20
    exact_times = [_timed(lib.exact_policy_gradient, mdp, policy, theta, HORIZON)[0] for _ in range(repeats)]
    exact = lib.exact_policy_gradient(mdp, policy, theta, HORIZON)
    name = "reward-to-go + value baseline"
    rng = np.random.default_rng(cfg.seed + 5)
    pilot_n = 200 if cfg.quick else 2000
    pilot = _gradient_estimates(mdp, policy, theta, pilot_n, 5, [name], rng)[name]
    rel = np.sqrt(np.sum((pilot - exact) ** 2, axis=(1, 2)).mean()) / np.linalg.norm(exact)
    target = 0.01
    n_mc = int(np.ceil(pilot_n * (rel / target) ** 2))
    cap = 20_000 if cfg.quick else 100_000
    n_run = min(n_mc, cap)
    kwargs = _estimator_kwargs(name, mdp, policy, theta)

    def mc():
        traj = lib.sample_trajectories(mdp, policy, theta, HORIZON, n_run, rng)
        return lib.reinforce_gradient(traj, policy, theta, mdp.gamma, **kwargs)

    mc_seconds, g = _timed(mc)
    mc_seconds *= n_mc / n_run
    mc_err = float(np.linalg.norm(g - exact) / np.linalg.norm(exact) * np.sqrt(n_run / n_mc))
    exact_s = float(np.median(exact_times))
    ratio = mc_seconds / exact_s
    res.lines.append(Line(
        "5", f"Gradient, grid, H = {HORIZON}: Monte Carlo with 1 % error ({name}, N = {n_mc:,})",
        f"{mc_seconds:.2f} s (error {mc_err:.2%})", f"{exact_s * 1e3:.2f} ms (exact)", f"exact {ratio:,.0f}× faster"))
    res.details.update(exact_seconds=exact_s, mc_seconds=mc_seconds, mc_n=n_mc, mc_error=mc_err,
                       extrapolated=n_mc != n_run, pilot_rel_error=float(rel))
    return res


# --------------------------------------------------------------------------- rows 6, 7, 8


def measure(cmd: list[str], cwd: Path, log: Path) -> dict:
    """Run ``cmd`` under ``_measure.py``: wall seconds, peak resident MB of its largest process, exit status."""
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as fh:
        result_file = Path(fh.name)
    with log.open("w", encoding="utf-8") as out:
        subprocess.run([sys.executable, str(MEASURE), str(result_file), "--", *cmd], cwd=cwd,
                       stdout=out, stderr=subprocess.STDOUT, check=False)
    data = json.loads(result_file.read_text(encoding="utf-8"))
    result_file.unlink()
    return data


def _copy_book(dest: Path) -> None:
    ignore = shutil.ignore_patterns(".venv", "_build", ".git", ".ipynb_checkpoints", "__pycache__")
    shutil.copytree(ROOT, dest, ignore=ignore)
    if (ROOT / "_build" / "vendor").is_dir():  # MathJax, which the build serves (installed by make)
        (dest / "_build").mkdir(exist_ok=True)
        (dest / "_build" / "vendor").symlink_to(ROOT / "_build" / "vendor")


def _print_book(html: Path, cfg: Config) -> RowResult:
    """Row 6: ``make pdf``'s printing of the built book: seconds and pages."""
    from pypdf import PdfReader

    res = RowResult()
    out = cfg.out / "book.pdf"
    run = measure([sys.executable, str(ROOT / "tests" / "book_pdf.py"), str(html), str(out)], ROOT,
                  cfg.out / "book-pdf.log")
    pages = len(PdfReader(out).pages) if run["returncode"] == 0 and out.is_file() else 0
    res.details["pdf"] = {**run, "pages": pages}
    res.lines.append(Line("6", "Book: printed PDF (make pdf)", f"{pages} pages",
                          f"exit status {run['returncode']}", f"{run['seconds']:.0f} s to print"))
    return res


def _notebook_seconds(src: Path) -> dict[str, float]:
    """Each notebook's execution time, from the jupyter-cache records of the build in ``src``."""
    from jupyter_cache import get_cache

    cache_dir = src / "_build" / ".jupyter_cache"
    records = get_cache(str(cache_dir)).list_cache_records() if cache_dir.exists() else []
    return {Path(r.uri).relative_to(src).as_posix(): float(r.data.get("execution_seconds", np.nan))
            for r in records}


def read_time_report(path: Path) -> dict[str, dict[str, float]]:
    """The seconds per group of ``make test``'s time report (``tests/conftest.py``): ``{group: {tests, seconds}}``."""
    groups = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        match = re.match(r"^(\w+)\s+(\d+)\s+([\d.]+)\s+(?:\d+%|\(wall)", line)
        if match:
            groups[match.group(1)] = {"tests": int(match.group(2)), "seconds": float(match.group(3))}
    return groups


def row_make_test(cfg: Config) -> RowResult:
    """Row 6: ``make test``'s wall time and the seconds of each group of tests (its time report)."""
    res = RowResult()
    report = ROOT / "_build" / "test-times.txt"
    report.unlink(missing_ok=True)
    test = measure(["make", "test"], ROOT, cfg.out / "make-test.log")
    groups = read_time_report(report) if report.is_file() else {}
    if report.is_file():
        shutil.copy(report, cfg.out / "test-times.txt")
    res.details["make_test"] = {**test, "groups": groups}
    total = groups.get("all", {})
    res.lines.append(Line("6", "make test (lint, unit tests, nbval, strict build, browser, grader)",
                          f"{test['seconds']:.0f} s", f"exit status {test['returncode']}",
                          f"{total.get('tests', 0):.0f} tests, {total.get('seconds', 0):.0f} s in tests",
                          "<= 300 s", test["seconds"] <= 300))
    parts = [f"{g} {v['seconds']:.0f} s ({v['tests']:.0f})" for g, v in groups.items() if g != "all" and v["tests"]]
    if parts:
        res.lines.append(Line("6", "make test: seconds per group (tests)", ", ".join(parts),
                              "setup + call + teardown of each test", "each test in its first group"))
    return res


def row_book(cfg: Config) -> RowResult:
    """Row 6: a clean build of the book with execution, as ``make book`` does it and by the build alone.

    Both in fresh copies of the repository (no cache). ``make book`` executes the notebooks
    beforehand, one per core, into the cache (``tests/book_cache.py --execute``) and then
    builds; the reference is ``jupyter-book build`` executing them one after the other. The
    per-notebook times come from the reference. Optionally ``make test`` too.
    """
    res = RowResult()
    jb = Path(sys.executable).with_name("jupyter-book")
    with tempfile.TemporaryDirectory(prefix="socrl-bench-book-") as tmp:
        serial, parallel = Path(tmp) / "serial", Path(tmp) / "parallel"
        _copy_book(serial)
        build = measure([str(jb), "build", str(serial), "--path-output", str(Path(tmp) / "out-serial")], serial,
                        cfg.out / "book-build.log")
        times = _notebook_seconds(serial)
        _copy_book(parallel)
        execute = measure([sys.executable, str(parallel / "tests" / "book_cache.py"), "--execute", "."], parallel,
                          cfg.out / "book-execute.log")
        both = measure([str(jb), "build", str(parallel), "--path-output", str(Path(tmp) / "out")], parallel,
                       cfg.out / "book-build-cached.log")
        cached = (cfg.out / "book-build-cached.log").read_text(encoding="utf-8", errors="replace")
        printed = _print_book(Path(tmp) / "out" / "_build" / "html", cfg) if both["returncode"] == 0 else None
    log_text = (cfg.out / "book-build.log").read_text(encoding="utf-8", errors="replace")
    warnings = log_text.count("WARNING:")
    failed = sorted({Path(m).relative_to(serial).as_posix()
                     for m in re.findall(r"(/[^\s\x1b]+?\.ipynb): WARNING: Executing notebook failed", log_text)})
    clean = execute["seconds"] + both["seconds"]
    res.details.update(build=build, execute=execute, build_after_execute=both, clean_seconds=clean,
                       notebook_seconds=times, warnings=warnings, failed=failed)
    res.lines.append(Line(
        "6", "Book: clean build as make book does it (notebooks one per core, then the build)",
        f"{clean:.1f} s ({execute['seconds']:.1f} s executing, {both['seconds']:.1f} s building)",
        f"jupyter-book build alone: {build['seconds']:.1f} s, exit status {build['returncode']}, {warnings} warnings",
        f"{build['seconds'] / clean:.2f}x; {cached.count('Using cached notebook')} notebooks from the cache"
        + (f"; failed to execute: {', '.join(failed)}" if failed else ""),
        "<= 60 s", clean <= 60 and execute["returncode"] == 0 and both["returncode"] == 0))
    res.lines.append(Line(
        "6", "Book: notebooks executed by the build alone", f"{len(times)} notebooks",
        f"{sum(times.values()):.1f} s executing", f"median {np.median(list(times.values())):.1f} s" if times else ""))
    if times:
        slowest = max(times, key=times.get)
        res.lines.append(Line(
            "6", "Book: slowest notebook's execution",
            f"{times[slowest]:.1f} s", slowest, f"median {np.median(list(times.values())):.1f} s",
            "< 10 s each", times[slowest] < 10))
    if printed is not None:
        res.details.update(printed.details)
        res.lines += printed.lines
    if cfg.make_test:
        test = row_make_test(cfg)
        res.details.update(test.details)
        res.lines += test.lines
    return res


def _submissions(folder: Path, n: int) -> list[Path]:
    """``n`` distinct submissions: the solution notebooks and their student versions, in turn.

    Each copy gets a final code cell naming it, so that no two files are the same.
    """
    import nbformat

    solutions = sorted((ROOT / "chapters" / "exercises").glob("*.ipynb"))
    student = folder / "student"
    subprocess.run([sys.executable, "-m", "lib.grading", "student", *map(str, solutions), "--out", str(student)],
                   cwd=ROOT, check=True, capture_output=True)
    sources = [nb for pair in zip(solutions, sorted(student.glob("*.ipynb")), strict=True) for nb in pair]
    paths = []
    for i in range(n):
        nb = nbformat.read(sources[i % len(sources)], as_version=4)
        nb.cells.append(nbformat.v4.new_code_cell(f"submission_number = {i}"))
        path = folder / "submissions" / f"submission_{i:03d}.ipynb"
        path.parent.mkdir(parents=True, exist_ok=True)
        nbformat.write(nb, path)
        paths.append(path)
    return paths


def _grades(csv_path: Path) -> dict:
    """Statuses of a grading run, and the submissions that did not come out as expected.

    A solution notebook (an even ``submission_number``) should score full marks with
    status ``ok``; a student version should score 0.
    """
    import csv

    if not csv_path.exists():
        return {"statuses": {"missing grades.csv": 1}, "problems": ["the grader wrote no grades.csv"]}
    statuses: dict[str, int] = {}
    problems = []
    with csv_path.open(encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            statuses[row["status"]] = statuses.get(row["status"], 0) + 1
            number = int(Path(row["file"]).stem.rsplit("_", 1)[1])
            full = float(row["total"]) == float(row["maximum"]) and row["status"] == "ok"
            if (number % 2 == 0 and not full) or (number % 2 == 1 and float(row["total"]) != 0):
                kind = "solution" if number % 2 == 0 else "student version"
                problems.append(f"{Path(row['file']).name} ({kind}): {row['total']}/{row['maximum']}, "
                                f"{row['status']}: {row['message']}")
    return {"statuses": statuses, "problems": problems}


def grader_available() -> bool:
    """Whether the grader's command line and its exercise notebooks exist."""
    return (ROOT / "lib" / "grading" / "__main__.py").exists() and any((ROOT / "chapters" / "exercises").glob(
        "*.ipynb"))


HOSTILE_CELLS = {
    "daemon": "import os, time\nif os.fork() == 0:\n    os.setsid()\n    if os.fork() == 0:\n"
              "        os.execvp('sleep', ['sleep', '300'])\n    os._exit(0)\ntime.sleep(1)",
    "fork_loop": "import os, time\nwhile True:\n    if os.fork() == 0:\n        time.sleep(60)\n"
                 "        os._exit(0)",
    "busy": "import os, time\nfor _ in range(60):\n    if os.fork() == 0:\n        os.setsid()\n"
            "        while True:\n            pass\nfor _ in range(14):\n    time.sleep(8)",
    "memfds": "import os\nfds = [os.memfd_create('x') for _ in range(48)]\nfor fd in fds:\n"
              "    os.pwrite(fd, b'x' * 64 * 1024**2, 0)",
    "children": "import os, time\nfor _ in range(8):\n    if os.fork() == 0:\n"
                "        b = bytearray(400 * 1024**2)\n        b[::4096] = b'x' * len(b[::4096])\n"
                "        time.sleep(60)\ntime.sleep(20)",
    "flood": "for _ in range(40):\n    print('y' * 1_000_000)",
    "shell_flood": "k = get_ipython().kernel\nbig = 'y' * 30 * 1024**2\nfor _ in range(150):\n"
                   "    k.session.send(k.shell_stream, 'execute_reply', {'x': big}, ident=k._parent_ident['shell'])",
    "disk": "import os\nd = os.environ['JUPYTER_RUNTIME_DIR']\nfor i in range(40):\n"
            "    open(f'{d}/f{i}', 'wb').write(b'x' * 60 * 1024**2)",
    "kill_all": "import os, signal\nos.kill(-1, signal.SIGKILL)",
    "exit": "import os\nos._exit(1)",
}
"""The hostile submissions of the batch row: each a student version with one cell appended."""


def row_hostile_batch(cfg: Config) -> RowResult:
    """Row 7 (continued): 100 honest submissions graded alone, then beside 10 hostile ones.

    The measure is how many honest submissions' totals change (the goal: none).
    """
    import nbformat

    from lib.grading.runner import grade_many
    from lib.grading.spec import load_exercises

    res = RowResult()
    n_honest = 6 if cfg.quick else 100
    names = list(HOSTILE_CELLS)[:3] if cfg.quick else list(HOSTILE_CELLS)
    exercises = load_exercises(ROOT / "lib" / "grading" / "questions")
    with tempfile.TemporaryDirectory(prefix="socrl-bench-hostile-") as tmp:
        honest = _submissions(Path(tmp), n_honest)
        student = sorted((Path(tmp) / "student").glob("*.ipynb"))
        hostile = []
        for i, name in enumerate(names):
            nb = nbformat.read(student[i % len(student)], as_version=4)
            nb.cells.append(nbformat.v4.new_code_cell(HOSTILE_CELLS[name]))
            path = Path(tmp) / "hostile" / f"hostile_{name}.ipynb"
            path.parent.mkdir(parents=True, exist_ok=True)
            nbformat.write(nb, path)
            hostile.append(path)
        t0 = time.perf_counter()
        alone = grade_many(honest, exercises, workers=2, progress=False, isolation="require")
        t_alone = time.perf_counter() - t0
        mixed_paths = [p for pair in zip(honest, hostile + [None] * (len(honest) - len(hostile)), strict=True)
                       for p in pair if p]
        t0 = time.perf_counter()
        mixed = dict(zip(mixed_paths, grade_many(mixed_paths, exercises, workers=2, progress=False,
                                                 isolation="require"), strict=True))
        t_mixed = time.perf_counter() - t0
    changed = [(p.name, a.total, mixed[p].total, mixed[p].status) for p, a in zip(honest, alone, strict=True)
               if a.total != mixed[p].total]
    again = sum(any(m.startswith("graded again alone") for m in mixed[p].messages) for p in honest)
    hostile_rows = {p.stem.removeprefix("hostile_"): (mixed[p].total, mixed[p].status) for p in hostile}
    res.details["hostile_batch"] = {"honest": n_honest, "hostile": hostile_rows, "changed": changed,
                                    "graded_again": again, "seconds_alone": t_alone,
                                    "seconds_mixed": t_mixed}
    res.lines.append(Line(
        "7", f"Grader: {n_honest} honest submissions beside {len(hostile)} hostile ones, sealed, 2 workers: "
        "honest totals changed", f"{len(changed)}", f"{t_mixed:.0f} s (honest alone {t_alone:.0f} s); "
        f"{again} graded again alone", ", ".join(f"{k}: {v[1]}" for k, v in hostile_rows.items()),
        aim="0", met=not changed))
    for name, before, after, status in changed:
        res.checks.append(f"hostile batch: {name} scored {after} ({status}) beside hostile submissions, "
                          f"{before} alone")
    if not changed:
        res.checks.append("check passed: hostile batch: every honest submission scored what it scores alone")
    return res


def row_grader(cfg: Config) -> RowResult:
    """Row 7: seconds per submission of ``python -m lib.grading grade`` with 1 and 2 workers."""
    res = RowResult()
    if not grader_available():
        print("row 7: the grader is not available")
        res.lines.append(Line("7", "Grader: seconds per submission", "not available", "", ""))
        return res
    n_total = 6 if cfg.quick else 100
    counts = {1: n_total if cfg.grader_full else max(n_total // 5, 2), 2: n_total}
    per = {}
    with tempfile.TemporaryDirectory(prefix="socrl-bench-grader-") as tmp:
        paths = _submissions(Path(tmp), n_total)
        # The sealed (default) and the unsealed runs of the same 100 submissions, one after the other.
        for key, workers, isolation in ((1, 1, "require"), (2, 2, "require"), ("2u", 2, "limits-only")):
            count = counts[workers]
            folder = Path(tmp) / f"batch{key}"
            folder.mkdir()
            for p in paths[:count]:
                shutil.copy(p, folder / p.name)
            run = measure([sys.executable, "-m", "lib.grading", "grade", str(folder), "--out",
                           str(Path(tmp) / f"grades{key}"), "--workers", str(workers), "--no-progress",
                           "--isolation", isolation],
                          ROOT, cfg.out / f"grader-{key}.log")
            run.update(_grades(Path(tmp) / f"grades{key}" / "grades.csv"), submissions=count,
                       isolation="sealed" if isolation == "require" else "limits-only")
            per[key] = run
    unsealed = per.pop("2u")
    res.details.update(per)
    res.details["unsealed"] = unsealed
    ratio = per[2]["seconds"] / unsealed["seconds"]
    res.lines.append(Line(
        "7", f"Grader: {unsealed['submissions']} submissions, 2 workers, resource limits only (no sandbox): "
        "s per submission", f"{unsealed['seconds'] / unsealed['submissions']:.2f} s",
        f"{unsealed['seconds']:.0f} s in all, exit status {unsealed['returncode']}",
        ", ".join(f"{k}: {v}" for k, v in sorted(unsealed["statuses"].items()))))
    res.lines.append(Line("7", "Grader: sealed time over unsealed time, 2 workers, same submissions",
                          f"{ratio:.2f}×", "", "", aim="≤ 1.2×", met=ratio <= 1.2))
    res.details["sealed_over_unsealed"] = ratio
    for workers, run in per.items():
        res.lines.append(Line(
            "7", f"Grader: {run['submissions']} submissions, {workers} worker{'s' * (workers > 1)}, sealed: "
            "s per submission",
            f"{run['seconds'] / run['submissions']:.2f} s", f"{run['seconds']:.0f} s in all, exit status "
            f"{run['returncode']}", ", ".join(f"{k}: {v}" for k, v in sorted(run["statuses"].items()))))
        for problem in run["problems"]:
            res.checks.append(f"grader, {workers} worker{'s' * (workers > 1)}: {problem}")
        if not run["problems"]:
            res.checks.append(f"check passed: grader, {workers} worker{'s' * (workers > 1)}: every solution "
                              "notebook scored full marks and every student version 0")
    speedup = (per[1]["seconds"] / per[1]["submissions"]) / (per[2]["seconds"] / per[2]["submissions"])
    res.lines.append(Line("7", "Grader: speed-up of 2 workers over 1", f"{speedup:.2f}×", "", "", ""))
    res.details["speedup"] = speedup
    hostile = row_hostile_batch(cfg)
    res.lines += hostile.lines
    res.checks += hostile.checks
    res.details.update(hostile.details)
    return res


SAMPLE_CODE = """
import numpy as np, lib
mdp = lib.gridworld(0.2)
policy = lib.SoftmaxPolicy(mdp.n_states, mdp.n_actions)
traj = lib.sample_trajectories(mdp, policy, np.zeros(policy.shape), {h}, {n}, np.random.default_rng(1))
arrays = (traj.states, traj.actions) + ((traj.rewards, traj.mask) if {read_rewards} else ())
print(f"{{sum(a.nbytes for a in arrays) / 2**20:.1f}}", *[a.dtype.name for a in arrays])
"""


def row_memory(cfg: Config, book: RowResult | None, grader: RowResult | None) -> RowResult:
    """Row 8: peak resident memory of sampling :math:`10^5` grid trajectories, of the book build, of the grader."""
    res = RowResult()
    n = 10_000 if cfg.quick else 100_000
    base = measure([sys.executable, "-c", "import numpy, lib"], ROOT, cfg.out / "memory-base.log")
    cases = ((False, "sampling", True), (True, "sampling, then reading rewards and mask", False))
    for read_rewards, what, aim in cases:
        log = cfg.out / f"memory-sample-{int(read_rewards)}.log"
        code = SAMPLE_CODE.format(h=HORIZON, n=n, read_rewards=read_rewards)
        run = measure([sys.executable, "-c", code], ROOT, log)
        arrays = log.read_text(encoding="utf-8").strip()
        res.details[f"sampling{'_rewards' if read_rewards else ''}"] = run
        res.details.update(interpreter=base)
        res.lines.append(Line(
            "8", f"Peak memory: {what}, {n:,} grid trajectories, H = {HORIZON}",
            f"{run['peak_mb']:.0f} MB", f"{base['peak_mb']:.0f} MB (Python, numpy, lib)",
            f"{arrays.split()[0]} MB of arrays ({', '.join(arrays.split()[1:])})",
            "≤ 100 MB" if aim else "", run["peak_mb"] <= 100 if aim else None))
    if book is not None and "build" in book.details:
        mb = book.details["build"]["peak_mb"]
        res.lines.append(Line("8", "Peak memory: book build (largest process)", f"{mb:.0f} MB", "", "", "", None))
    if grader is not None and 2 in grader.details:
        mb = grader.details[2]["peak_mb"]
        res.lines.append(Line("8", "Peak memory: grader, 2 workers (largest process)", f"{mb:.0f} MB", "", "",
                              "≤ 1.5 GB", mb <= 1536))
    return res


# --------------------------------------------------------------------------- the table


def machine() -> dict:
    """Cores, CPU, Python, numpy and Gymnasium versions, date, and the commit measured."""
    import gymnasium

    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True, check=False).stdout.strip()
    return {
        "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "cpu": cpu or "unknown",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
        "system": f"{platform.system()} {platform.release()}",
        "commit": commit or "unknown",
        "load": " ".join(f"{x:.1f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "unknown",
    }


#: Python additions in :func:`reference_loop`.
REFERENCE_LOOP_ADDITIONS = 5_000_000


def reference_loop(repeats: int = 3) -> float:
    """Seconds of the fastest of ``repeats`` runs of a fixed pure-Python loop: the machine's speed.

    A virtual machine's speed can change from one minute to the next (its neighbours share the
    host); measured at the start and at the end of a run, it says how fast the machine was
    while the rows were measured, so that runs on different days can be compared.
    """
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        total = 0
        for i in range(REFERENCE_LOOP_ADDITIONS):
            total += i
        best = min(best, time.perf_counter() - started)
    return best


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table(lines: list[Line], info: dict, checks: list[str]) -> str:
    """The Markdown table, with the machine above it and the checks below."""
    head = (f"Measured {info['date']} on {info['cores']} cores ({info['cpu']}), {info['system']}, "
            f"Python {info['python']}, numpy {info['numpy']}, Gymnasium {info['gymnasium']}, "
            f"commit {info['commit']}; load average {info['load']} (1, 5, 15 min) when the run began.")
    if "reference_loop" in info:
        start, end = info["reference_loop"]
        head += (f" A reference loop ({REFERENCE_LOOP_ADDITIONS:,} Python additions, the machine's speed) took "
                 f"{start:.2f} s at the start and {end:.2f} s at the end.")
    rows = ["| Row | Measurement | Measured | Reference | Result | Aim |",
            "|---|---|---|---|---|---|"]
    for ln in lines:
        aim = ln.aim if ln.met is None else f"{ln.aim}: {'met' if ln.met else '**not met**'}"
        rows.append("| " + " | ".join(_cell(x) for x in (ln.row, ln.measurement, ln.measured, ln.reference,
                                                           ln.result, aim)) + " |")
    body = "\n".join(rows)
    notes = "\n".join(f"- {c}" for c in checks)
    return f"{head}\n\n{body}\n\n{notes}\n" if checks else f"{head}\n\n{body}\n"


ROWS = {
    1: row_sampling,
    2: row_accuracy,
    3: row_variance,
    4: row_efficiency,
    5: row_exact,
    6: row_book,
    7: row_grader,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "_build" / "bench", help="output folder")
    parser.add_argument("--quick", action="store_true", help="small sizes: a smoke run of a few seconds per row")
    parser.add_argument("--rows", default="1,2,3,4,5,6,7,8", help="comma-separated row numbers (default all)")
    parser.add_argument("--make-test", action="store_true", help="also time `make test` (minutes)")
    parser.add_argument("--grader-full", action="store_true",
                        help="grade all 100 submissions with 1 worker too (default: 20 of them)")
    parser.add_argument("--publish", type=Path, default=None,
                        help=f"copy table and plots here (default {RESULTS.relative_to(ROOT)} for a full run "
                             "of every row, nowhere otherwise)")
    args = parser.parse_args(argv)
    try:
        rows = sorted({int(x) for x in args.rows.split(",") if x.strip()})
    except ValueError as exc:
        raise SystemExit(f"--rows must be comma-separated integers 1-8, got {args.rows!r}") from exc
    if not rows or not set(rows) <= set(range(1, 9)):
        raise SystemExit(f"--rows must name rows 1-8, got {args.rows!r}")
    cfg = Config(out=args.out.resolve(), quick=args.quick, make_test=args.make_test, grader_full=args.grader_full)
    cfg.out.mkdir(parents=True, exist_ok=True)
    info = machine()
    repeats = 1 if cfg.quick else 3
    loop_start = reference_loop(repeats)
    results: dict[int, RowResult] = {}
    timings = {}
    start = time.perf_counter()
    for number in rows:
        t0 = time.perf_counter()
        if number == 8:
            results[8] = row_memory(cfg, results.get(6), results.get(7))
        else:
            results[number] = ROWS[number](cfg)
        timings[number] = time.perf_counter() - t0
        print(f"row {number} done in {timings[number]:.1f} s", flush=True)
    info["reference_loop"] = (loop_start, reference_loop(repeats))
    figures = plots.draw({k: r.details for k, r in results.items()}, cfg.out)
    lines = [ln for r in results.values() for ln in r.lines]
    checks = [c for r in results.values() for c in r.checks]
    text = table(lines, info, checks)
    (cfg.out / "table.md").write_text(text, encoding="utf-8")
    payload = {"machine": info, "quick": cfg.quick, "row_seconds": timings,
               "total_seconds": time.perf_counter() - start,
               "lines": [asdict(ln) for ln in lines],
               "details": {str(k): v.details for k, v in results.items()}}
    (cfg.out / "results.json").write_text(json.dumps(payload, indent=1, default=str), encoding="utf-8")
    print(text)
    print(f"total {payload['total_seconds']:.0f} s; wrote {cfg.out / 'table.md'}")
    publish = args.publish or (RESULTS if not cfg.quick and rows == list(range(1, 9)) else None)
    if publish is not None:
        publish.mkdir(parents=True, exist_ok=True)
        for name in ["table.md", "results.json", *figures]:
            shutil.copy(cfg.out / name, publish / name)
        print(f"copied the table and plots to {publish}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
