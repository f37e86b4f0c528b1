"""The sealed kernel: one sandbox and one set of resource limits per submission.

A grading kernel runs a student's code, so it is treated as hostile. On Linux with
`bubblewrap <https://github.com/containers/bubblewrap>`_ (``bwrap``) each kernel gets

- its own PID, network, IPC, UTS and mount namespaces: it sees only its own
  processes (not the grader's command line), has no network at all (not even
  the host's 127.0.0.1), and when it ends every process it started ends with it,
  daemons that left its session included;
- a file system of its own: the system (``/usr``, ``/etc``) and the Python
  installation read-only; writable only its home folder and ``/tmp``, each a
  tmpfs of ``Limits.disk`` bytes; no view of the repository, other
  submissions, the question definitions or the grader's output folder;
- a stand-in ``lib`` package on its path that holds only ``lib.grading.check``
  (which does nothing there) and the modules the exercise allows
  (``allowed`` of :class:`lib.grading.spec.Exercise`), so the reference implementations
  cannot be imported, found or read;
- a seccomp filter (:mod:`lib.grading.seccomp`): no new namespaces, no mounts,
  no ptrace, bpf, perf_event_open or keyrings;
- the kernel's connection file and ZeroMQ sockets in a folder bound into this
  sandbox alone.

Every kernel also gets resource limits (:class:`Limits`): per process with
``setrlimit`` (address space, file size, CPU time, open files), and for the
whole submission with a control group (:mod:`lib.grading.cgroups`: memory with
shared memory, memfds and tmpfs pages counted, processes, an equal CPU share)
wherever the grader can create one. When the grader runs as root, each kernel
runs as an unprivileged user id of its own, leased machine-wide
(:mod:`lib.grading.uids`): the per-user process limit counts only that kernel's
processes, and before any result is written every process of that id is killed
and shown gone. No kernel ever runs as root: where no unprivileged user can run
the interpreter, :func:`choose_isolation` refuses to grade.

Where bubblewrap cannot run (macOS, user namespaces disabled, some containers)
the mode is ``limits-only``: the same limits and, as root, the same unprivileged
user, but the kernel can read whatever that user can read. The grader says so on
the terminal and in the ``isolation`` column of ``grades.csv``, as it says when
control groups cannot be made.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, fields
from functools import cache
from pathlib import Path

from . import cgroups, seccomp, workdirs
from .uids import UID_BASE, UidLease, kill_uid

__all__ = ["Limits", "ISOLATION_MODES", "Isolation", "choose_isolation", "KernelJail", "launcher",
           "UID_BASE", "BLOCKED_MARKER", "stub_package", "interpreter"]

ISOLATION_MODES = ("auto", "require", "limits-only")
"""``--isolation``: seal when possible, refuse to grade unless sealed, or never seal."""

HOME = "/home/student"
"""The kernel's home and working folder inside the sandbox."""

STUB = "/opt/socrl-grading"
"""Where the stand-in ``lib`` package is mounted inside the sandbox."""

BLOCKED_MARKER = "is not available while grading"
"""Part of the ImportError a grading kernel gets for a module of lib it may not use."""


@dataclass(frozen=True)
class Limits:
    """Resource limits of one grading kernel (each 0 < value; see ``grade --help``).

    Parameters
    ----------
    memory : int
        Bytes of memory of the whole submission, every process, shared memory, memfd
        and tmpfs file together (its control group), and of address space of each
        process (``RLIMIT_AS``; 2 GiB).
    processes : int
        Processes and threads the kernel may run at once (its control group, and
        ``RLIMIT_NPROC`` of its own user id; 256).
    file_size : int
        Largest file the kernel may write, in bytes (``RLIMIT_FSIZE``; 64 MiB).
    cpu_seconds : int
        CPU time of each process, in seconds (``RLIMIT_CPU``; 300).
    output : int
        Characters of output (printed text and displayed data) the whole submission
        may produce (1 MB, as Exercism's runners allow); every message the kernel
        sends, on any channel, counts.
    disk : int
        Bytes the submission may write to files: the size of each of its tmpfs
        folders (home and ``/tmp``) and the budget of the folders on disk it can
        write to, checked while it runs (256 MiB).
    """

    memory: int = 2 * 1024**3
    processes: int = 256
    file_size: int = 64 * 1024**2
    cpu_seconds: int = 300
    output: int = 1_000_000
    disk: int = 256 * 1024**2

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise ValueError(f"the {f.name} limit must be a positive whole number, got {value!r}")


@dataclass(frozen=True)
class Isolation:
    """How the kernels of a batch are contained.

    Attributes
    ----------
    mode : str
        ``"sealed"`` or ``"limits-only"``.
    reason : str
        Why the batch is not sealed (empty when sealed).
    own_users : bool
        Each kernel runs as an unprivileged user id of its own (the grader is root);
        otherwise as the grader's own user, which is never root.
    cgroups : CgroupLayout or None
        Where each submission's control group is made; None where none can be.
    cgroup_reason : str
        Why there are no control groups (empty when there are).
    fallback : bool
        ``--isolation auto`` could not seal and fell back to limits only.
    """

    mode: str
    reason: str = ""
    own_users: bool = False
    cgroups: cgroups.CgroupLayout | None = None
    cgroup_reason: str = ""
    fallback: bool = False

    @property
    def label(self) -> str:
        """The ``isolation`` column of every row: the mode and what is missing from it."""
        parts = [self.mode + (" (auto fell back: not sealed)" if self.fallback else "")]
        if self.mode == "sealed" and seccomp.seccomp_available():
            parts.append("no seccomp filter")
        if self.cgroups is None:
            parts.append("no cgroups: per-process limits only")
        return "; ".join(parts)

    @property
    def warning(self) -> str:
        """The sentences printed on the terminal for what the batch lacks (empty if nothing)."""
        lines = []
        if self.mode != "sealed":
            who = "an unprivileged user of its own" if self.own_users else "the grader's own user"
            lines.append(
                f"WARNING: grading with resource limits only, without a sandbox ({self.reason}). "
                f"Each kernel runs as {who} and can read every file that user can read, "
                "the reference implementations and other submissions included, and reach the "
                "network. Use --isolation require to refuse to grade unsealed.")
        if self.mode == "sealed" and seccomp.seccomp_available():
            lines.append(f"WARNING: no seccomp filter in the sandbox ({seccomp.seccomp_available()}): "
                         "kernels may make new namespaces and mount file systems.")
        if self.cgroups is None:
            lines.append(
                f"WARNING: no control groups ({self.cgroup_reason}): memory, processes and CPU "
                "are limited per process and per user only, so a submission's children, memfds "
                "and shared memory are not bounded together.")
        return "\n".join(lines)


def interpreter() -> str:
    """The grader's Python as the kernels run it: its folder's real path, its own name.

    Resolving the folders (and not the file, which in a virtual environment is a link
    whose name tells Python which environment it belongs to) gives a path that exists
    inside the sandbox too, where only real paths are bound.
    """
    exe = Path(sys.executable)
    return str(exe.parent.resolve() / exe.name)


def _python_dirs() -> list[Path]:
    """The folders the kernel's Python needs: the environment and its base installation."""
    found = []
    for p in {sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix}:
        path = Path(p).resolve()
        if path.is_dir() and path not in found:
            found.append(path)
    return sorted(found)


def _lib_source() -> Path:
    """The folder of the real ``lib`` package (to be hidden from kernels)."""
    return Path(__file__).resolve().parents[1]


def _system_binds() -> list[str]:
    args = []
    for top in ("usr", "bin", "sbin", "lib", "lib32", "lib64", "libx32", "etc", "opt/conda"):
        path = Path("/") / top
        if path.is_symlink():
            args += ["--symlink", os.readlink(path), str(path)]
        elif path.is_dir():
            args += ["--ro-bind", str(path), str(path)]
    return args


SECCOMP_FD = "@SECCOMP_FD@"
"""Stands in bwrap's arguments for the descriptor the launcher opens on the filter."""


def _bwrap_args(home: Path, ipc: Path, stub: Path, as_root: bool, disk: int,
                filtered: bool) -> list[str]:
    """bubblewrap's arguments. ``as_root``: the grader is root, so bwrap sets up the
    namespaces with root's rights (no user namespace) and keeps only the right to
    change user, which the inner launcher uses at once to become the kernel's user.

    The kernel's home and ``/tmp`` are tmpfs folders of ``disk`` bytes each; every file
    the grader put in ``home`` is bound into the new home. ``filtered``: load the
    seccomp filter (:mod:`lib.grading.seccomp`)."""
    if as_root:
        unshare = ["--unshare-pid", "--unshare-net", "--unshare-ipc", "--unshare-uts",
                   "--unshare-cgroup-try", "--cap-drop", "ALL", "--cap-add", "CAP_SETUID",
                   "--cap-add", "CAP_SETGID"]
    else:  # a user namespace of its own, in which no further one may be made
        unshare = ["--unshare-user", "--unshare-ipc", "--unshare-pid", "--unshare-net",
                   "--unshare-uts", "--unshare-cgroup-try", "--disable-userns", "--cap-drop", "ALL"]
    args = ["bwrap", *unshare, "--die-with-parent", "--new-session", *_system_binds(),
            "--proc", "/proc", "--dev", "/dev",
            "--perms", "1777", "--size", str(disk), "--tmpfs", "/tmp",
            "--tmpfs", "/run", "--tmpfs", "/home",
            "--perms", "1777", "--size", str(disk), "--tmpfs", HOME]
    made: set[Path] = set()
    for path in [*_python_dirs(), ipc, Path(STUB)]:
        for parent in reversed(path.parents[:-1]):
            if parent not in made and not (Path("/") / parent.parts[1]).is_symlink():
                args += ["--perms", "0755", "--dir", str(parent)]
                made.add(parent)
    for path in _python_dirs():
        args += ["--ro-bind", str(path), str(path)]
    lib = _lib_source()
    if any(lib.is_relative_to(p) for p in _python_dirs()):  # lib installed into site-packages
        args += ["--tmpfs", str(lib)]
    for item in sorted(home.iterdir()):
        args += ["--bind", str(item), f"{HOME}/{item.name}"]
    args += ["--bind", str(ipc), str(ipc), "--ro-bind", str(stub), STUB, "--chdir", HOME]
    if filtered:
        args += ["--seccomp", SECCOMP_FD]
    return args


def kernel_env(ipc: Path) -> dict[str, str]:
    """The kernel's whole environment: nothing of the grader's (no secrets, no paths)."""
    bins = [str(Path(interpreter()).parent), "/usr/local/bin", "/usr/bin", "/bin"]
    return {
        "PATH": ":".join(dict.fromkeys(bins)),
        "HOME": HOME,
        "USER": "student",
        "LOGNAME": "student",
        "LANG": "C.UTF-8",
        "PYTHONPATH": STUB,
        "PYTHONNOUSERSITE": "1",
        "MPLBACKEND": "Agg",
        "MPLCONFIGDIR": "/tmp/matplotlib",
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "PYDEVD_DISABLE_FILE_VALIDATION": "1",
        "JUPYTER_RUNTIME_DIR": str(ipc),
        "IPYTHONDIR": "/tmp/ipython",
    }


_LAUNCHER = r"""
import json, os, resource, sys
cfg = json.loads(sys.argv[1])
argv = sys.argv[2:]
for path in cfg.get("cgroup", []):
    with open(path, "w") as f:
        f.write(str(os.getpid()))
if cfg.get("seccomp"):
    fd = os.open(cfg["seccomp"], os.O_RDONLY)
    os.set_inheritable(fd, True)
    argv = [str(fd) if a == "@SECCOMP_FD@" else a for a in argv]
for name, value in cfg["limits"].items():
    which = getattr(resource, name)
    resource.setrlimit(which, (value, value))
if cfg["uid"] is not None:
    os.setgroups([])
    os.setgid(cfg["uid"])
    os.setuid(cfg["uid"])
    if os.getuid() == 0 or os.geteuid() == 0:
        sys.exit("the kernel's user is still root")
os.umask(0o077)
os.execvpe(argv[0], argv, cfg["env"])
"""
"""Runs first in the kernel's process: control group, seccomp descriptor, limits, user,
then ``exec`` of the sandbox or the kernel."""


def launcher(cfg: dict) -> list[str]:
    """The command that runs :data:`_LAUNCHER` with ``cfg``, followed by what it ``exec``s.

    It needs only the standard library, so Python starts isolated and without ``site``
    (``-I -S``): no ``.pth`` file of the environment runs, which saves most of its start.
    """
    return [interpreter(), "-I", "-S", "-c", _LAUNCHER, json.dumps(cfg)]


def _rlimits(limits: Limits, dedicated_uid: bool) -> dict[str, int]:
    nproc = limits.processes if dedicated_uid else _own_processes() + limits.processes
    return {
        "RLIMIT_AS": limits.memory,
        "RLIMIT_NPROC": nproc,
        "RLIMIT_FSIZE": min(limits.file_size, limits.disk),
        "RLIMIT_CPU": limits.cpu_seconds,
        "RLIMIT_NOFILE": 1024,
        "RLIMIT_CORE": 0,
    }


def _own_processes() -> int:
    import psutil

    uid = os.getuid()
    n = 0
    for p in psutil.process_iter(["uids", "num_threads"]):
        try:
            if p.info["uids"] is not None and p.info["uids"].real == uid:
                n += p.info["num_threads"] or 1
        except psutil.Error:
            continue
    return n


def stub_package(folder: Path, allowed: tuple[str, ...] = ()) -> Path:
    """Write the stand-in ``lib`` package a grading kernel sees into ``folder``.

    It holds ``lib.grading.check``, which prints one line and checks nothing, the
    source files of the ``allowed`` modules, and an import hook that answers every
    other ``lib`` module with an ImportError containing ``BLOCKED_MARKER``.

    Returns
    -------
    Path
        ``folder``.
    """
    pkg = folder / "lib"
    (pkg / "grading").mkdir(parents=True, exist_ok=True)
    names = sorted({"lib", "lib.grading", *allowed})
    (pkg / "__init__.py").write_text(_STUB_INIT.replace("@ALLOWED@", repr(names)), encoding="utf-8")
    (pkg / "grading" / "__init__.py").write_text(_STUB_GRADING, encoding="utf-8")
    source = _lib_source()
    for module in allowed:
        rel = Path(*module.split(".")[1:]).with_suffix(".py")
        target = pkg / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source / rel, target)
        for parent in target.parents:
            if parent == pkg:
                break
            (parent / "__init__.py").touch()
    for path in [folder, *folder.rglob("*")]:
        path.chmod(0o755 if path.is_dir() else 0o644)
    return folder


_STUB_INIT = '''"""lib while grading: only lib.grading.check (which does nothing here) and the allowed modules."""
import sys


class _Blocked:
    allowed = set(@ALLOWED@)

    @classmethod
    def find_spec(cls, name, path=None, target=None):
        if (name == "lib" or name.startswith("lib.")) and name not in cls.allowed:
            raise ModuleNotFoundError(
                f"{name} is not available while grading: answers must be the notebook's own "
                "code, not the book's reference implementation", name=name)
        return None


sys.meta_path.insert(0, _Blocked)
'''

_STUB_GRADING = '''"""lib.grading while grading: check() does nothing; the grader runs the checks itself."""


def check(qid=None, obj=None):
    """Does nothing while grading (the grader runs every check itself)."""
    print(f"check({qid!r}): skipped while grading")
'''


def _sealed_command(home: Path, ipc: Path, stub: Path, limits: Limits, uid: int | None,
                    kernel_argv: list[str], cgroup: list[str] = ()) -> list[str]:
    env = kernel_env(ipc)
    rlimits = _rlimits(limits, uid is not None)
    filtered = not seccomp.seccomp_available()
    outer = {"limits": rlimits, "uid": None, "env": env, "cgroup": list(cgroup),
             "seccomp": str(seccomp.filter_file()) if filtered else None}
    if uid is None:
        inner = []
    else:
        # The process limit counts the processes of the real user: root's while bwrap sets up
        # the sandbox (hundreds, on a busy machine), so it is set just before the switch to
        # the kernel's own user, by the launcher inside the sandbox.
        outer["limits"] = {k: v for k, v in rlimits.items() if k != "RLIMIT_NPROC"}
        nproc = {"RLIMIT_NPROC": rlimits["RLIMIT_NPROC"]}
        inner = launcher({"limits": nproc, "uid": uid, "env": env})
    return [*launcher(outer),
            *_bwrap_args(home, ipc, stub, uid is not None, limits.disk, filtered), *inner,
            *kernel_argv]


@cache
def _probe(own_user: bool) -> str:
    """Empty when a sealed kernel can start here (as a user of its own), else the reason it cannot."""
    if sys.platform != "linux":
        return f"bubblewrap needs Linux, this is {sys.platform}"
    if shutil.which("bwrap") is None:
        return "bubblewrap (bwrap) is not installed; on Debian: apt-get install bubblewrap"
    lease = UidLease() if own_user else None
    uid = lease.uid if lease else None
    try:
        reason = _probe_as(uid)
        return _probe_as(uid) if reason else ""  # once more: a busy machine can lose one start
    finally:
        if lease:
            kill_uid(lease.uid)
            lease.release()


def _probe_as(uid: int | None) -> str:
    root = workdirs.new_workdir("socrl-probe-")
    try:
        home, ipc = root / "home", root / "ipc"
        home.mkdir()
        ipc.mkdir()
        stub = stub_package(root / "stub")
        if uid is not None:
            for p in (root, home, ipc):
                os.chown(p, uid, uid)
        code = "import os, numpy, ipykernel; import lib.grading; print('sealed', os.getuid())"
        argv = _sealed_command(home, ipc, stub, Limits(), uid, [interpreter(), "-c", code])
        try:
            proc = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return f"bubblewrap did not start ({exc})"
        if proc.returncode != 0 or proc.stdout.split() != ["sealed", str(uid or os.getuid())]:
            err = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1][:200]
            return f"bubblewrap cannot run here: {err}"
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return ""


@cache
def _uid_can_run_python() -> bool:
    """An unprivileged user id can start the kernels' Python with numpy and ipykernel."""
    lease = UidLease()
    cfg = {"limits": {}, "uid": lease.uid, "env": {"PATH": "/usr/bin:/bin", "HOME": "/"}}
    try:
        proc = subprocess.run([*launcher(cfg), interpreter(),
                               "-c", "import numpy, ipykernel"], capture_output=True, timeout=60,
                              cwd="/")
    except (OSError, subprocess.TimeoutExpired):
        return False
    finally:
        kill_uid(lease.uid)
        lease.release()
    return proc.returncode == 0


def choose_isolation(mode: str = "auto") -> Isolation:
    """Decide how the kernels of a batch are contained.

    Parameters
    ----------
    mode : {"auto", "require", "limits-only"}
        ``auto`` seals when bubblewrap can run and falls back to limits with a
        warning (and says so in every row); ``require`` raises instead of falling
        back; ``limits-only`` never seals.

    Raises
    ------
    RuntimeError
        With ``mode="require"`` where no sandbox can run, and in any mode where the
        kernels would have to run as root, saying why and how to fix it.
    """
    if mode not in ISOLATION_MODES:
        raise ValueError(f"isolation must be one of {ISOLATION_MODES}, got {mode!r}")
    workdirs.remove_stale()
    own = os.geteuid() == 0
    layout, why_not = cgroups.cgroup_support()
    if mode != "limits-only":
        reason = _probe(own)
        if not reason:
            return Isolation("sealed", "", own, layout, why_not)
        if mode == "require":
            raise RuntimeError(f"--isolation require: cannot seal the kernels: {reason}")
    else:
        reason = "--isolation limits-only"
    if own and not _uid_can_run_python():
        raise RuntimeError(
            f"Refusing to grade: no kernel may run as root, and an unprivileged user cannot run "
            f"{interpreter()} ({reason}); install the grader's Python where every user can read "
            "it (a virtual environment under /opt or /usr/local, not under a private home "
            "folder), or make bubblewrap work so that kernels are sealed.")
    return Isolation("limits-only", reason, own, layout, why_not, fallback=mode == "auto")


class KernelJail:
    """The folders, command line, control group and clean-up of one contained kernel.

    Parameters
    ----------
    isolation : Isolation
    limits : Limits
    allowed : tuple of str
        Modules of lib the kernel may import (the exercise's allow-list).

    Notes
    -----
    ``root`` (mode 0700, in the grader's private folder, :mod:`lib.grading.workdirs`;
    owned by the kernel's user when it is not sealed but has a user of its own)
    holds ``home/`` (what the grader gives the kernel's working folder), ``ipc/`` (its
    connection file and sockets) and ``stub/`` (the stand-in ``lib``). Use
    :meth:`close` when done: it kills every process left behind, shows them gone,
    removes the control group and deletes the folders.
    """

    def __init__(self, isolation: Isolation, limits: Limits, allowed: tuple[str, ...] = ()):
        self.isolation = isolation
        self.limits = limits
        self.leftovers = 0
        self.root = workdirs.new_workdir("socrl-kernel-", passable=isolation.mode != "sealed"
                                         and isolation.own_users)
        self.home, self.ipc = self.root / "home", self.root / "ipc"
        self.home.mkdir(mode=0o700)
        self.ipc.mkdir(mode=0o700)
        self.stub = stub_package(self.root / "stub", allowed)
        self._lease = UidLease() if isolation.own_users else None
        self.uid = self._lease.uid if self._lease else None
        self.cgroup = None
        try:
            if isolation.cgroups is not None:
                self.cgroup = cgroups.SubmissionCgroup(isolation.cgroups, limits.memory,
                                                       limits.processes)
            if self.uid is not None:
                for p in (self.home, self.ipc):
                    os.chown(p, self.uid, self.uid)
                if not self.sealed:  # the kernel's user must reach its folders itself
                    os.chown(self.root, self.uid, self.uid)
        except BaseException:
            self.close()
            raise

    @property
    def sealed(self) -> bool:
        return self.isolation.mode == "sealed"

    @property
    def cwd(self) -> Path:
        """The kernel's working folder, as the grader sees it."""
        return self.home

    def hand_over(self, path: Path) -> None:
        """Make a file the grader wrote in ``ipc`` or ``home`` the kernel's (mode 0600)."""
        path.chmod(0o600)
        if self.uid is not None:
            os.chown(path, self.uid, self.uid)

    def command(self, kernel_argv: list[str]) -> list[str]:
        """The command that starts the kernel ``kernel_argv`` inside its limits (and sandbox)."""
        kernel_argv = [interpreter() if i == 0 and Path(a).name.startswith("python") else a
                       for i, a in enumerate(kernel_argv)]
        group = self.cgroup.procs_files if self.cgroup is not None else []
        if self.sealed:
            return _sealed_command(self.home, self.ipc, self.stub, self.limits, self.uid,
                                   kernel_argv, group)
        env = kernel_env(self.ipc)
        env.update(HOME=str(self.home), PYTHONPATH=str(self.stub),
                   MPLCONFIGDIR=str(self.home / ".matplotlib"), IPYTHONDIR=str(self.home / ".ipython"))
        cfg = {"limits": _rlimits(self.limits, self.uid is not None), "uid": self.uid, "env": env,
               "cgroup": group}
        return [*launcher(cfg), *kernel_argv]

    def disk_used(self) -> int:
        """Bytes in the files the kernel can write on disk (its folders outside any tmpfs)."""
        folders = [self.ipc] if self.sealed else [self.home, self.ipc]
        total = 0
        for folder in folders:
            for dirpath, dirnames, filenames in os.walk(folder):
                for name in filenames:
                    try:
                        total += os.lstat(os.path.join(dirpath, name)).st_blocks * 512
                    except OSError:
                        continue
                total += 4096 * len(dirnames)
        return total

    def breaches(self) -> dict[str, int]:
        """How often the control group's memory and process limits were hit."""
        return self.cgroup.breaches() if self.cgroup is not None else {}

    def memory_at_limit(self) -> bool:
        """The control group's memory reached its limit at some time (peak within 2 %)."""
        return self.cgroup is not None and self.cgroup.memory_peak() >= 0.98 * self.limits.memory

    def kill_all(self, pid: int | None) -> int:
        """Kill the process ``pid`` (the sandbox or kernel), its descendants, every process
        of the kernel's control group and of its own user id, until none is found.

        Returns
        -------
        int
            How many processes were still there besides the sandbox and kernel themselves.
        """
        import psutil

        tree: list[psutil.Process] = []
        if pid is not None:
            try:
                top = psutil.Process(pid)
                tree = [top, *top.children(recursive=True)]
            except psutil.Error:
                tree = []
        kernels = {p.pid for p in tree if p.pid == pid or _is_sandbox_or_kernel(p, tree)}
        others = {p.pid for p in tree} - kernels
        for p in tree:
            try:
                p.kill()
            except psutil.Error:
                pass
        if self.cgroup is not None:
            others |= self.cgroup.pids() - kernels
            self.cgroup.kill()
        if self.uid is not None:
            others |= {p.pid for p in _processes_of(self.uid)} - kernels
            kill_uid(self.uid)
        _wait_dead(tree, timeout=5.0)
        self.leftovers = max(self.leftovers, len(others))
        return len(others)

    def close(self, pid: int | None = None) -> None:
        """Kill everything left (see :meth:`kill_all`), then remove the group, the folders and
        the lease, in that order."""
        try:
            self.kill_all(pid)
        finally:
            if self.cgroup is not None:
                self.cgroup.remove()
                self.cgroup = None
            shutil.rmtree(self.root, ignore_errors=True)
            if self._lease is not None:
                self._lease.release()
                self._lease = None
                self.uid = None


def _is_sandbox_or_kernel(proc, tree) -> bool:
    """bwrap, a launcher, or the kernel itself (not a process the kernel forked)."""
    import psutil

    def is_kernel(p) -> bool:
        cmd = p.cmdline()
        code = cmd[cmd.index("-c") + 1] if "-c" in cmd[:-1] else ""
        return bool(cmd) and Path(cmd[0]).name != "bwrap" and "kernelapp.launch_new_instance" in code

    try:
        cmd = proc.cmdline()
        if cmd and (Path(cmd[0]).name == "bwrap" or _LAUNCHER in cmd):
            return True
        parent = proc.parent()
        return is_kernel(proc) and (parent is None or not is_kernel(parent))
    except psutil.Error:
        return False


def _processes_of(uid: int):
    from .uids import processes_of

    return processes_of(uid)


def _wait_dead(procs, timeout: float) -> None:
    """Wait until every process is gone or a zombie (which runs nothing), for ``timeout`` s."""
    import time

    import psutil

    deadline = time.monotonic() + timeout
    while procs and time.monotonic() < deadline:
        alive = []
        for p in procs:
            try:
                if p.status() != psutil.STATUS_ZOMBIE:
                    alive.append(p)
            except psutil.Error:
                continue
        procs = alive
        if procs:
            time.sleep(0.01)
