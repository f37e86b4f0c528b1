"""The sealed kernel: one sandbox and one set of resource limits per submission.

A grading kernel runs a student's code, so it is treated as hostile. On Linux with
`bubblewrap <https://github.com/containers/bubblewrap>`_ (``bwrap``) each kernel gets

- its own PID, network, IPC, UTS and mount namespaces: it sees only its own
  processes (not the grader's command line), has no network at all (not even
  the host's 127.0.0.1), and when it ends every process it started ends with it,
  daemons that left its session included;
- a file system of its own: the system (``/usr``, ``/etc``) and the Python
  installation read-only; writable only its home folder and a private ``/tmp``;
  no view of the repository, other submissions, the question definitions or the
  grader's output folder;
- a stand-in ``lib`` package on its path that holds only ``lib.grading.check``
  (which does nothing there) and the modules the exercise allows
  (``allowed`` of :class:`lib.grading.spec.Exercise`), so the reference implementations
  cannot be imported, found or read;
- the kernel's connection file and ZeroMQ sockets in a folder bound into this
  sandbox alone.

Every kernel also gets resource limits (:class:`Limits`), set with
``setrlimit`` in the process that becomes the sandbox: address space, number of
processes, file size, CPU time and open files. When the grader runs as root,
each kernel runs as an unprivileged user id of its own (:data:`UID_BASE` plus a
slot number), so that the process limit counts only that kernel's processes and
the kernel cannot write what root owns; the ids are leased across every grader
running on the machine (``_UidLease``), so no two kernels ever share one.

Where bubblewrap cannot run (macOS, user namespaces disabled, some containers)
the mode is ``limits-only``: the same limits and, as root, the same unprivileged
user, but the kernel can read whatever that user can read. The grader says so on
the terminal and in the ``isolation`` column of ``grades.csv``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, fields
from functools import cache
from pathlib import Path

__all__ = ["Limits", "ISOLATION_MODES", "Isolation", "choose_isolation", "KernelJail",
           "UID_BASE", "BLOCKED_MARKER", "stub_package"]

ISOLATION_MODES = ("auto", "require", "limits-only")
"""``--isolation``: seal when possible, refuse to grade unless sealed, or never seal."""

UID_BASE = 270_000
"""First of the user ids a root grader gives its kernels (one per parallel worker)."""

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
        Bytes of address space of each process (``RLIMIT_AS``; 2 GiB).
    processes : int
        Processes and threads the kernel may run at once (``RLIMIT_NPROC``; 256).
    file_size : int
        Largest file the kernel may write, in bytes (``RLIMIT_FSIZE``; 64 MiB).
    cpu_seconds : int
        CPU time of each process, in seconds (``RLIMIT_CPU``; 300).
    output : int
        Characters of output (printed text and displayed data) the whole submission
        may produce (1 MB, as Exercism's runners allow).
    """

    memory: int = 2 * 1024**3
    processes: int = 256
    file_size: int = 64 * 1024**2
    cpu_seconds: int = 300
    output: int = 1_000_000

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
        otherwise as the grader's own user.
    """

    mode: str
    reason: str = ""
    own_users: bool = False

    @property
    def warning(self) -> str:
        """The sentence printed on the terminal when the batch is not sealed."""
        if self.mode == "sealed":
            return ""
        who = ("an unprivileged user of its own" if self.own_users else
               "the grader's own user" + (" (root)" if os.geteuid() == 0 else ""))
        return (f"WARNING: grading with resource limits only, without a sandbox ({self.reason}). "
                f"Each kernel runs as {who} and can read every file that user can read, "
                "the reference implementations and other submissions included, and reach the "
                "network. Use --isolation require to refuse to grade unsealed.")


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


def _bwrap_args(home: Path, ipc: Path, stub: Path, as_root: bool) -> list[str]:
    """bubblewrap's arguments. ``as_root``: the grader is root, so bwrap sets up the
    namespaces with root's rights (no user namespace) and keeps only the right to
    change user, which the inner launcher uses at once to become the kernel's user."""
    if as_root:
        unshare = ["--unshare-pid", "--unshare-net", "--unshare-ipc", "--unshare-uts",
                   "--unshare-cgroup-try", "--cap-drop", "ALL", "--cap-add", "CAP_SETUID",
                   "--cap-add", "CAP_SETGID"]
    else:
        unshare = ["--unshare-all", "--cap-drop", "ALL"]
    args = ["bwrap", *unshare, "--die-with-parent", "--new-session", *_system_binds(),
            "--proc", "/proc", "--dev", "/dev", "--tmpfs", "/tmp", "--tmpfs", "/run",
            "--tmpfs", "/home"]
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
    args += ["--bind", str(home), HOME, "--bind", str(ipc), str(ipc), "--ro-bind", str(stub), STUB,
             "--chdir", HOME]
    return args


def kernel_env(ipc: Path) -> dict[str, str]:
    """The kernel's whole environment: nothing of the grader's (no secrets, no paths)."""
    bins = [str(Path(sys.executable).parent), "/usr/local/bin", "/usr/bin", "/bin"]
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
for name, value in cfg["limits"].items():
    which = getattr(resource, name)
    resource.setrlimit(which, (value, value))
if cfg["uid"] is not None:
    os.setgroups([])
    os.setgid(cfg["uid"])
    os.setuid(cfg["uid"])
os.umask(0o022)
os.execvpe(argv[0], argv, cfg["env"])
"""
"""Runs first in the kernel's process: limits, user, then ``exec`` of the sandbox or kernel."""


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


def _rlimits(limits: Limits, dedicated_uid: bool) -> dict[str, int]:
    nproc = limits.processes if dedicated_uid else _own_processes() + limits.processes
    return {
        "RLIMIT_AS": limits.memory,
        "RLIMIT_NPROC": nproc,
        "RLIMIT_FSIZE": limits.file_size,
        "RLIMIT_CPU": limits.cpu_seconds,
        "RLIMIT_NOFILE": 1024,
        "RLIMIT_CORE": 0,
    }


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
                    kernel_argv: list[str]) -> list[str]:
    env = kernel_env(ipc)
    rlimits = _rlimits(limits, uid is not None)
    if uid is None:
        outer, inner = {"limits": rlimits, "uid": None, "env": env}, []
    else:
        # The process limit counts the processes of the real user: root's while bwrap sets up
        # the sandbox (hundreds, on a busy machine), so it is set just before the switch to
        # the kernel's own user, by the launcher inside the sandbox.
        nproc = {"RLIMIT_NPROC": rlimits.pop("RLIMIT_NPROC")}
        outer = {"limits": rlimits, "uid": None, "env": env}
        inner = [sys.executable, "-c", _LAUNCHER, json.dumps({"limits": nproc, "uid": uid, "env": env})]
    return [sys.executable, "-c", _LAUNCHER, json.dumps(outer),
            *_bwrap_args(home, ipc, stub, uid is not None), *inner, *kernel_argv]


@cache
def _probe(own_user: bool) -> str:
    """Empty when a sealed kernel can start here (as a user of its own), else the reason it cannot."""
    if sys.platform != "linux":
        return f"bubblewrap needs Linux, this is {sys.platform}"
    if shutil.which("bwrap") is None:
        return "bubblewrap (bwrap) is not installed; on Debian: apt-get install bubblewrap"
    lease = _UidLease() if own_user else None
    uid = lease.uid if lease else None
    try:
        reason = _probe_as(uid)
        return _probe_as(uid) if reason else ""  # once more: a busy machine can lose one start
    finally:
        if lease:
            lease.release()


def _probe_as(uid: int | None) -> str:
    with tempfile.TemporaryDirectory(prefix="socrl-probe-") as tmp:
        root = Path(tmp)
        home, ipc = root / "home", root / "ipc"
        home.mkdir()
        ipc.mkdir()
        stub = stub_package(root / "stub")
        root.chmod(0o755)
        if uid is not None:
            for p in (home, ipc):
                os.chown(p, uid, uid)
        code = "import os, numpy, ipykernel; import lib.grading; print('sealed', os.getuid())"
        argv = _sealed_command(home, ipc, stub, Limits(), uid, [sys.executable, "-c", code])
        try:
            proc = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return f"bubblewrap did not start ({exc})"
        if proc.returncode != 0 or proc.stdout.split() != ["sealed", str(uid or os.getuid())]:
            err = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1][:200]
            return f"bubblewrap cannot run here: {err}"
    return ""


@cache
def _uid_can_run_python() -> bool:
    lease = _UidLease()
    cfg = {"limits": {}, "uid": lease.uid, "env": {"PATH": "/usr/bin:/bin", "HOME": "/"}}
    try:
        proc = subprocess.run([sys.executable, "-c", _LAUNCHER, json.dumps(cfg), sys.executable,
                               "-c", "import numpy, ipykernel"], capture_output=True, timeout=60,
                              cwd="/")
    except (OSError, subprocess.TimeoutExpired):
        return False
    finally:
        lease.release()
    return proc.returncode == 0


def choose_isolation(mode: str = "auto") -> Isolation:
    """Decide how the kernels of a batch are contained.

    Parameters
    ----------
    mode : {"auto", "require", "limits-only"}
        ``auto`` seals when bubblewrap can run and falls back to limits with a
        warning; ``require`` raises instead of falling back; ``limits-only``
        never seals.

    Raises
    ------
    RuntimeError
        With ``mode="require"`` where no sandbox can run, saying why.
    """
    if mode not in ISOLATION_MODES:
        raise ValueError(f"isolation must be one of {ISOLATION_MODES}, got {mode!r}")
    own = os.geteuid() == 0
    if mode != "limits-only":
        reason = _probe(own)
        if not reason:
            return Isolation("sealed", "", own)
        if mode == "require":
            raise RuntimeError(f"--isolation require: cannot seal the kernels: {reason}")
    else:
        reason = "--isolation limits-only"
    if own and not _uid_can_run_python():
        reason += f"; an unprivileged user cannot run {sys.executable}, so kernels run as root"
        own = False
    return Isolation("limits-only", reason, own)


class _UidLease:
    """A user id held for one kernel, by every grader on this machine at once.

    The ids :data:`UID_BASE` and up are leased through ``flock`` on a file each, in a
    folder only root can enter: a lock is held while its kernel runs and is released
    when the lease is returned or the grader's process ends. An id that any process
    still runs as is skipped, so that two graders (or anything else) never share one,
    and killing a kernel's user kills nothing of another batch.
    """

    def __init__(self):
        import fcntl

        import psutil

        folder = Path(tempfile.gettempdir()) / "socrl-grader-uids"
        folder.mkdir(mode=0o700, exist_ok=True)
        info = folder.lstat()
        if folder.is_symlink() or info.st_uid != os.geteuid() or info.st_mode & 0o077:
            raise RuntimeError(f"{folder} must be a folder of the grader's user, mode 700")
        busy = set()
        for proc in psutil.process_iter(["uids"]):
            try:
                if proc.info["uids"] is not None:
                    busy.add(proc.info["uids"].real)
            except psutil.Error:
                continue
        for uid in range(UID_BASE, UID_BASE + 4096):
            if uid in busy:
                continue
            fd = os.open(folder / str(uid), os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o600)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            self.uid, self._fd = uid, fd
            return
        raise RuntimeError(f"no free user id in {UID_BASE}..{UID_BASE + 4095}")

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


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


class KernelJail:
    """The folders, command line and clean-up of one contained kernel.

    Parameters
    ----------
    isolation : Isolation
    limits : Limits
    allowed : tuple of str
        Modules of lib the kernel may import (the exercise's allow-list).

    Notes
    -----
    ``root`` holds ``home/`` (the kernel's working folder), ``ipc/`` (its
    connection file and sockets) and ``stub/`` (the stand-in ``lib``). Use as a
    context manager; leaving it kills every process left behind and deletes the
    folders.
    """

    def __init__(self, isolation: Isolation, limits: Limits, allowed: tuple[str, ...] = ()):
        self.isolation = isolation
        self.limits = limits
        self.root = Path(tempfile.mkdtemp(prefix="socrl-kernel-"))
        self.home, self.ipc = self.root / "home", self.root / "ipc"
        self.home.mkdir()
        self.ipc.mkdir()
        self.stub = stub_package(self.root / "stub", allowed)
        self._lease = _UidLease() if isolation.own_users else None
        self.uid = self._lease.uid if self._lease else None
        self.root.chmod(0o711)
        if self.uid is not None:
            for p in (self.home, self.ipc):
                os.chown(p, self.uid, self.uid)

    @property
    def sealed(self) -> bool:
        return self.isolation.mode == "sealed"

    @property
    def cwd(self) -> Path:
        """The kernel's working folder, as the grader sees it."""
        return self.home

    def hand_over(self, path: Path) -> None:
        """Make a file the grader wrote in ``ipc`` or ``home`` readable by the kernel's user."""
        if self.uid is not None:
            os.chown(path, self.uid, self.uid)

    def command(self, kernel_argv: list[str]) -> list[str]:
        """The command that starts the kernel ``kernel_argv`` inside its limits (and sandbox)."""
        if self.sealed:
            return _sealed_command(self.home, self.ipc, self.stub, self.limits, self.uid,
                                   kernel_argv)
        env = kernel_env(self.ipc)
        env.update(HOME=str(self.home), PYTHONPATH=str(self.stub),
                   MPLCONFIGDIR=str(self.home / ".matplotlib"), IPYTHONDIR=str(self.home / ".ipython"))
        cfg = {"limits": _rlimits(self.limits, self.uid is not None), "uid": self.uid, "env": env}
        return [sys.executable, "-c", _LAUNCHER, json.dumps(cfg), *kernel_argv]

    def kill_all(self, pid: int | None) -> None:
        """Kill the process ``pid`` (the sandbox or kernel), its descendants and, when the
        kernel had a user id of its own, every process of that user; wait until all are gone."""
        import psutil

        victims: list[psutil.Process] = []
        if pid is not None:
            try:
                top = psutil.Process(pid)
                victims = [top, *top.children(recursive=True)]
            except psutil.Error:
                victims = []
        if self.uid is not None:
            for p in psutil.process_iter(["uids"]):
                try:
                    if p.info["uids"] is not None and p.info["uids"].real == self.uid:
                        victims.append(p)
                except psutil.Error:
                    continue
        for p in victims:
            try:
                p.kill()
            except psutil.Error:
                pass
        _wait_dead(victims, timeout=5.0)

    def close(self, pid: int | None = None) -> None:
        self.kill_all(pid)
        shutil.rmtree(self.root, ignore_errors=True)
        if self._lease is not None:
            self._lease.release()
            self._lease = None
            self.uid = None
