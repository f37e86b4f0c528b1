"""One control group per submission: memory, processes and CPU share of the whole of it.

``setrlimit`` bounds one process; forks, memfds, shared memory and a tmpfs escape it.
A control group bounds every process of a submission together, and the kernel
charges the pages of memfds, shared memory and tmpfs files to the group of the
process that touched them. :class:`SubmissionCgroup` hides the two layouts:

- cgroup v2 (one tree, ``memory.max``, ``pids.max``, ``cpu.weight``, the breaches
  counted in ``memory.events`` and ``pids.events``), used where its controllers
  are enabled;
- cgroup v1 (one tree per controller under ``/sys/fs/cgroup/<controller>``:
  ``memory.limit_in_bytes``, ``pids.max``, ``cpu.shares``; the breaches in
  ``memory.oom_control``, ``memory.failcnt`` and ``pids.events``).

:func:`cgroup_support` says whether groups can be made here (root, or a delegated
v2 tree) and, when not, why; the grader then says so in the ``isolation`` column.
Every group lives under a folder named for the grader's process (``socrl-<pid>``)
inside the grader's own group, so a grader removes its own groups and no other's,
and removes what a grader that crashed left.
"""

from __future__ import annotations

import atexit
import os
import secrets
import time
from dataclasses import dataclass
from functools import cache
from pathlib import Path

__all__ = ["CgroupLayout", "SubmissionCgroup", "cgroup_support", "CPU_SHARE", "KERNELS_WEIGHED"]

ROOT = Path("/sys/fs/cgroup")
V1_CONTROLLERS = ("memory", "pids", "cpu")
CPU_SHARE = 1024
"""Each submission's CPU share (v1 ``cpu.shares``; v2 ``cpu.weight`` 100): all equal."""
KERNELS_WEIGHED = (os.cpu_count() or 1) + 1
"""How many ordinary processes a grader's groups weigh together (the default number of workers).

The kernels' groups sit in one folder per grader, and the kernel divides the CPU between that
folder and each of the other processes of the machine. At the weight of a single process, a
grader's kernels would share one process's time while a browser or a build runs beside them,
and honest submissions would run into their time limits; at this weight each kernel gets what
it would get as a process of its own.
"""


@dataclass(frozen=True)
class CgroupLayout:
    """Where a grader's groups go: ``version`` 1 or 2 and the parent folder of each tree."""

    version: int
    parents: tuple[Path, ...]


def _v2_root() -> Path | None:
    for path in (ROOT, ROOT / "unified"):
        controllers = path / "cgroup.controllers"
        if controllers.is_file() and {"memory", "pids"} <= set(controllers.read_text().split()):
            return path
    return None


def _v1_roots() -> tuple[Path, ...] | None:
    roots = tuple(ROOT / c for c in V1_CONTROLLERS)
    if all((r / "cgroup.procs").is_file() for r in roots) and (roots[0] / "memory.limit_in_bytes").is_file():
        return roots
    return None


def _own_group(controller: str) -> str:
    """This process's group in the tree of ``controller`` (v1) or in the v2 tree (``""``)."""
    for line in Path("/proc/self/cgroup").read_text().splitlines():
        _, names, path = line.split(":", 2)
        if (controller == "" and names == "") or controller in names.split(","):
            return path.lstrip("/")
    return ""


def _remove_stale(folder: Path) -> None:
    """Remove the groups of graders that ended without removing them."""
    import psutil

    for old in folder.glob("socrl-*"):
        pid = old.name.removeprefix("socrl-")
        if pid.isdigit() and not psutil.pid_exists(int(pid)):
            _remove_tree(old)


def _remove_tree(group: Path) -> None:
    """Remove a group and every group nested in it, deepest first (each must have no process)."""
    for dirpath, _, _ in sorted(os.walk(group), key=lambda entry: -len(entry[0])):
        try:
            os.rmdir(dirpath)
        except OSError:
            pass


def _try_layout(version: int, roots: tuple[Path, ...]) -> CgroupLayout:
    names = ("",) if version == 2 else V1_CONTROLLERS
    homes = tuple(r / _own_group(n) for r, n in zip(roots, names, strict=True))
    parents = tuple(h / f"socrl-{os.getpid()}" for h in homes)
    for h, p in zip(homes, parents, strict=True):
        _remove_stale(h)
        p.mkdir(exist_ok=True)
    if version == 2:
        (parents[0] / "cgroup.subtree_control").write_text("+memory +pids +cpu\n")
        if (parents[0] / "cpu.weight").exists():
            _write(parents[0] / "cpu.weight", 100 * KERNELS_WEIGHED)
    else:
        _write(parents[V1_CONTROLLERS.index("cpu")] / "cpu.shares", CPU_SHARE * KERNELS_WEIGHED)
    return CgroupLayout(version, parents)


@cache
def cgroup_support() -> tuple[CgroupLayout | None, str]:
    """``(layout, "")`` when this grader can make control groups, else ``(None, why not)``."""
    if not ROOT.is_dir():
        return None, "no control groups here (/sys/fs/cgroup is missing)"
    attempts = []
    v2 = _v2_root()
    v1 = _v1_roots()
    for version, roots in ((2, (v2,) if v2 else None), (1, v1)):
        if roots is None:
            continue
        try:
            layout = _try_layout(version, roots)
            atexit.register(remove_layout, layout)
            return layout, ""
        except OSError as exc:
            attempts.append(f"cgroup v{version}: {exc.strerror}")
    if not attempts:
        return None, "no cgroup v2 tree with memory and pids, nor cgroup v1 memory, pids and cpu"
    return None, "cannot create control groups (" + "; ".join(attempts) + ")"


class SubmissionCgroup:
    """The control group of one submission's kernel.

    Parameters
    ----------
    layout : CgroupLayout
    memory : int
        Bytes of memory for all its processes together, page cache, shared memory,
        memfds and tmpfs files included.
    processes : int
        Processes and threads together.
    """

    def __init__(self, layout: CgroupLayout, memory: int, processes: int):
        self.layout = layout
        name = f"kernel-{secrets.token_hex(6)}"
        self.dirs = tuple(p / name for p in layout.parents)
        for d in self.dirs:
            d.mkdir()
        try:
            if layout.version == 2:
                d = self.dirs[0]
                _write(d / "memory.max", memory)
                if (d / "memory.swap.max").exists():
                    _write(d / "memory.swap.max", 0)
                _write(d / "pids.max", processes)
                if (d / "cpu.weight").exists():
                    _write(d / "cpu.weight", 100)
            else:
                mem, pids, cpu = self.dirs
                _write(mem / "memory.limit_in_bytes", memory)
                if (mem / "memory.swappiness").exists():
                    _write(mem / "memory.swappiness", 0)
                if (mem / "memory.memsw.limit_in_bytes").exists():
                    try:
                        _write(mem / "memory.memsw.limit_in_bytes", memory)
                    except OSError:
                        pass
                _write(pids / "pids.max", processes)
                _write(cpu / "cpu.shares", CPU_SHARE)
        except OSError:
            self.remove()
            raise

    @property
    def procs_files(self) -> list[str]:
        """The ``cgroup.procs`` files a process writes its pid to, to join the group."""
        return [str(d / "cgroup.procs") for d in self.dirs]

    def pids(self) -> set[int]:
        found: set[int] = set()
        for d in self.dirs:
            try:
                found.update(int(x) for x in (d / "cgroup.procs").read_text().split())
            except OSError:
                continue
        return found

    def breaches(self) -> dict[str, int]:
        """How often each limit was hit: ``{"memory": n, "processes": n}``."""
        if self.layout.version == 2:
            mem = _keyed(self.dirs[0] / "memory.events")
            pids = _keyed(self.dirs[0] / "pids.events")
            return {"memory": mem.get("oom_kill", 0), "processes": pids.get("max", 0)}
        mem, pid_dir, _ = self.dirs
        return {"memory": _keyed(mem / "memory.oom_control").get("oom_kill", 0),
                "processes": _keyed(pid_dir / "pids.events").get("max", 0)}

    def memory_peak(self) -> int:
        d = self.dirs[0]
        for name in ("memory.peak", "memory.max_usage_in_bytes"):
            if (d / name).exists():
                return _read_int(d / name)
        return 0

    def kill(self, timeout: float = 20.0) -> int:
        """SIGKILL every process in the group until it is empty; return how many were killed."""
        import psutil

        d = self.dirs[0]
        if self.layout.version == 2 and (d / "cgroup.kill").exists():
            _write(d / "cgroup.kill", 1)
        killed: set[int] = set()
        deadline = time.monotonic() + timeout
        while True:
            alive = []
            for pid in self.pids():
                try:
                    proc = psutil.Process(pid)
                    if proc.status() != psutil.STATUS_ZOMBIE:
                        proc.kill()
                        killed.add(pid)
                        alive.append(pid)
                except psutil.Error:
                    continue
            if not alive:
                return len(killed)
            if time.monotonic() > deadline:
                raise RuntimeError(f"{len(alive)} processes of {d} survived {timeout:g} s of SIGKILL")
            time.sleep(0.005)

    def remove(self) -> None:
        """Remove the group's folders and any group made inside them (their processes must be
        gone)."""
        for d in self.dirs:
            for _ in range(200):
                _remove_tree(d)
                if not d.exists():
                    break
                time.sleep(0.01)  # the last zombies are still being reaped


def _write(path: Path, value) -> None:
    path.write_text(f"{value}\n")


def _read_int(path: Path) -> int:
    try:
        return int(path.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 0


def _keyed(path: Path) -> dict[str, int]:
    out = {}
    try:
        for line in path.read_text().splitlines():
            parts = line.split()
            if len(parts) == 2 and parts[1].lstrip("-").isdigit():
                out[parts[0]] = int(parts[1])
    except OSError:
        pass
    return out


def remove_layout(layout: CgroupLayout) -> None:
    """Remove the grader's parent folders (when every submission's group is gone)."""
    for p in layout.parents:
        try:
            p.rmdir()
        except OSError:
            pass
