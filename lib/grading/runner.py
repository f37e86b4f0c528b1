"""Grade submissions: each in its own fresh kernel, on a temporary copy; compare here.

For one submission the grader

1. reads the file's bytes (never writing to it) and parses them as a notebook;
2. decides which exercise it answers (``--exercise`` or the notebook's
   ``metadata.grading.exercise``);
3. starts a fresh IPython kernel, sealed in a sandbox of its own and held to
   resource limits (:mod:`lib.grading.sandbox`), whose working directory is a new
   temporary folder holding a copy of the submission, and runs the student's code
   cells one by one, each with a timeout, going on after errors as a student
   pressing "Run all" would see them;
4. for each question, sends one harness cell: it calls the student's function on
   the hidden inputs *in the kernel*, encodes the returned values as JSON data
   (``lib.grading.codec``) and publishes them under a private MIME type with a
   nonce drawn afresh for that cell;
5. reads back only that output of that cell, decodes it as plain data and
   compares it with the references *in the grader's process*
   (``lib.grading.compare``).

The references and the comparison never enter the kernel, so replacing
``numpy.isclose``, builtins or the check functions inside the notebook changes
nothing; printed text is never read as an answer; a kernel that loops, ignores
interrupts, exits, floods its output or exhausts its memory is interrupted or
killed, and the batch goes on. When a submission is done, every process it
started is killed before any result is written. A question answered with the
book's own implementation (:mod:`lib.grading.provenance`) scores 0.
"""

from __future__ import annotations

import asyncio
import hashlib
import inspect
import json
import secrets
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from . import codec, intake, symtree
from .compare import QuestionResult, score_question
from .provenance import reference_uses
from .sandbox import BLOCKED_MARKER, Isolation, KernelJail, Limits, choose_isolation
from .spec import Exercise

__all__ = ["SubmissionResult", "grade_submission", "grade_many", "STATUSES"]

STATUSES = (
    "ok",
    "cell_errors",
    "uses_reference",
    "timeout",
    "output_limit",
    "memory_limit",
    "process_limit",
    "disk_limit",
    "bad_message",
    "tampered",
    "kernel_died",
    "submission_timeout",
    "notebook_too_large",
    "empty_notebook",
    "unknown_exercise",
    "wrong_exercise",
    "not_a_notebook",
    *intake.STATUSES,
    "grader_error",
)
"""Statuses in increasing severity; a submission reports the most severe one it hit."""

MAX_DISPLAYS = 20
INTERRUPT_GRACE = 3.0
READY_ASK_EVERY = 1.0
"""Seconds between two ``kernel_info`` requests while a kernel starts."""
READY_POLL_MS = 50
"""Milliseconds each wait for a message lasts while a kernel starts."""
RCV_QUEUE = 32
"""Messages each of the grader's sockets queues at most (ZeroMQ's ``RCVHWM``)."""
MESSAGE_SLACK = 256 * 1024
"""Bytes a message may exceed the output limit by (its headers)."""
MAX_CODE_CHARS = 2_000_000
"""Characters of code a notebook may have; a larger one is refused before its kernel starts
(the number of cells is bounded earlier, by :data:`lib.grading.intake.MAX_CELLS`)."""
DISK_CHECK_EVERY = 0.5
"""Seconds between two measurements of what a kernel wrote to disk."""
_CODEC_SOURCE = inspect.getsource(codec)
_SYMTREE_SOURCE = inspect.getsource(symtree)
_PREAMBLE = "get_ipython().ask_exit = lambda: None\n"
"""Run before the student's cells: ``exit()`` and ``quit()`` then leave the kernel running."""


@dataclass
class SubmissionResult:
    """The grade of one submission."""

    file: str
    sha256: str
    exercise: str | None
    questions: list[QuestionResult] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)
    seconds: float = 0.0
    isolation: str = ""
    leftovers: int = 0
    ran: tuple[float, float] | None = None
    """``time.monotonic()`` when its grading began and ended: every process of its kernel was
    started and killed in between (None when unknown)."""

    @property
    def total(self) -> float:
        """Points earned."""
        return float(sum(q.score for q in self.questions))

    @property
    def maximum(self) -> float:
        """Points available."""
        return float(sum(q.max_score for q in self.questions))

    @property
    def status(self) -> str:
        """The most severe status met while grading."""
        return max(self.statuses or ["ok"], key=STATUSES.index)

    def flag(self, status: str, message: str) -> None:
        """Record a status and the sentence explaining it."""
        self.statuses.append(status)
        self.messages.append(message)


class _KernelGone(Exception):
    """The kernel died or was killed; nothing more can run in it."""

    def __init__(self, message: str, status: str = "kernel_died"):
        super().__init__(message)
        self.status = status


@dataclass
class _CellRun:
    error: str | None = None
    timed_out: bool = False
    stream_chars: int = 0
    displays: list[dict] = field(default_factory=list)


_LAUNCH = (
    "import sys\n"
    "sys.modules['debugpy'] = None\n"
    "from ipykernel import kernelapp\n"
    "kernelapp.launch_new_instance()\n"
)
"""How a grading kernel starts: ipykernel as usual, without importing its debugger (0.3 s)."""


def _spec_manager(jail: KernelJail):
    from jupyter_client.kernelspec import KernelSpecManager

    class GradingSpecs(KernelSpecManager):
        """The named kernel spec, launched by :data:`_LAUNCH` inside ``jail``."""

        def get_kernel_spec(self, kernel_name):
            spec = super().get_kernel_spec(kernel_name)
            argv = list(spec.argv)
            for i in range(len(argv) - 1):
                if argv[i] == "-m" and argv[i + 1] == "ipykernel_launcher":
                    argv[i : i + 2] = ["-c", _LAUNCH]
                    break
            spec.argv = jail.command(argv)
            return spec

    return GradingSpecs()


class _Kernel:
    """A fresh IPython kernel in its own jail, driven message by message.

    Every channel is read: iopub for the cells' output, and shell, stdin and control
    drained and dropped, since the grader asks nothing on them that it needs. Each
    socket holds at most :data:`RCV_QUEUE` messages of at most :attr:`max_message`
    bytes (ZeroMQ's ``RCVHWM`` and ``MAXMSGSIZE``, so a larger message never reaches
    the grader's memory: ZeroMQ drops the connection, which the grader sees on a
    monitor socket). Whatever a kernel sends, the grader holds at most
    4 x :data:`RCV_QUEUE` x :attr:`max_message` bytes of it (about 160 MB). Every byte
    of every message counts toward the output limit, except the kernel's own small
    status messages and the echo of the grader's code.
    """

    def __init__(self, jail: KernelJail, kernel_name: str):
        self.jail = jail
        self.kernel_name = kernel_name
        self.km = None
        self.kc = None
        self.context = None
        self.monitors = []
        self.output = 0
        self.dropped = 0
        self.replies = 0
        self.sent: dict[str, int] = {}
        self.max_message = jail.limits.output + MESSAGE_SLACK
        self._next_disk_check = 0.0

    async def start(self, timeout: float) -> None:
        import zmq
        import zmq.asyncio
        from jupyter_client.manager import AsyncKernelManager

        self.context = zmq.asyncio.Context()
        self.context.setsockopt(zmq.MAXMSGSIZE, self.max_message)
        self.context.setsockopt(zmq.RCVHWM, RCV_QUEUE)
        self.km = AsyncKernelManager(kernel_name=self.kernel_name,
                                     kernel_spec_manager=_spec_manager(self.jail),
                                     transport="ipc", ip=str(self.jail.ipc / "kernel"),
                                     context=self.context)
        self.km.connection_file = str(self.jail.ipc / "kernel.json")
        self.km.write_connection_file()
        self.jail.hand_over(Path(self.km.connection_file))
        await self.km.start_kernel(
            cwd=str(self.jail.cwd),
            extra_arguments=["--HistoryManager.enabled=False"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        self.kc = self.km.client(context=self.context)
        channels = (self.kc.iopub_channel, self.kc.shell_channel, self.kc.stdin_channel,
                    self.kc.control_channel)
        self.monitors = [ch.socket.get_monitor_socket(zmq.EVENT_DISCONNECTED) for ch in channels]
        self.kc.start_channels()
        await self._ready(timeout)

    async def _ready(self, timeout: float) -> None:
        """Wait until the kernel answers ``kernel_info`` on shell and has been heard on iopub.

        A message on iopub (ipykernel's welcome to a new subscriber, or the status of a
        request) shows that the grader's subscription is in place, so no output of the first
        cell is lost. ``kernel_info`` is asked again every second until both have come (and
        the kernel is checked alive as often), and there is no wait once they have, unlike
        ``wait_for_ready``, which always waits for 0.2 s of silence on iopub at the end.

        Raises
        ------
        RuntimeError
            If the kernel exits first, or ``timeout`` seconds pass.
        """
        deadline = time.monotonic() + timeout
        shell, iopub = self.kc.shell_channel, self.kc.iopub_channel
        replied = heard = False
        ask_again = 0.0
        while not (replied and heard):
            now = time.monotonic()
            if now >= deadline:
                raise RuntimeError(f"the kernel did not answer within {timeout:g} s")
            if now >= ask_again:
                if not await self.km.is_alive():
                    raise RuntimeError("the kernel exited before it answered")
                self.kc.kernel_info()
                ask_again = now + READY_ASK_EVERY
            if not replied and await shell.socket.poll(READY_POLL_MS):
                replied = (await shell.get_msg(timeout=0))["msg_type"] == "kernel_info_reply"
            if not heard and await iopub.socket.poll(READY_POLL_MS if replied else 0):
                await iopub.get_msg(timeout=0)
                heard = True

    def interrupt(self) -> None:
        """Send SIGINT to the kernel process itself (not to the sandbox around it)."""
        import psutil

        try:
            top = psutil.Process(self.pid)
            kernels = [p for p in [top, *top.children(recursive=True)]
                       if _LAUNCH in p.cmdline() and p.name() != "bwrap"]
            if kernels:
                kernels[-1].send_signal(signal.SIGINT)
        except (psutil.Error, ValueError, TypeError):
            return

    @property
    def pid(self) -> int | None:
        process = getattr(getattr(self.km, "provisioner", None), "process", None)
        return None if process is None else process.pid

    async def alive(self) -> bool:
        return self.km is not None and await self.km.is_alive()

    async def run(self, code: str, timeout: float) -> _CellRun:
        """Execute ``code``; on timeout interrupt, and kill if the kernel stays busy."""
        msg_id = self.kc.execute(code, store_history=False, allow_stdin=False, stop_on_error=False)
        self.sent[msg_id] = len(code)
        run = _CellRun()
        if await self._collect(msg_id, run, time.monotonic() + timeout):
            return run
        if self.jail.memory_at_limit():
            await self.kill()
            raise _KernelGone(f"the notebook held the whole memory limit of "
                              f"{self.jail.limits.memory:,} bytes until its cell timed out, so its "
                              "kernel was stopped", "memory_limit")
        run.timed_out = True
        self.interrupt()
        if await self._collect(msg_id, _CellRun(), time.monotonic() + INTERRUPT_GRACE):
            return run
        await self.kill()
        raise _KernelGone(f"a cell ran longer than {timeout:g} s and the kernel did not respond "
                          "to an interrupt, so it was stopped", "timeout")

    async def _count(self, size: int) -> None:
        self.output += size
        if self.output > self.jail.limits.output:
            await self.kill()
            raise _KernelGone(f"the notebook produced more than {self.jail.limits.output:,} "
                              "characters of output, so its kernel was stopped", "output_limit")

    async def _watch(self) -> None:
        """Drain and drop shell, stdin and control; stop the kernel past a limit."""
        for channel in (self.kc.shell_channel, self.kc.stdin_channel, self.kc.control_channel):
            while await channel.socket.poll(0):
                frames = await channel.socket.recv_multipart(copy=False)
                size = sum(len(f.buffer) for f in frames)
                if channel is self.kc.shell_channel and self.replies < len(self.sent) + 8:
                    self.replies += 1  # a reply to a request (kernel_info, execute)
                    size = max(0, size - 4096)
                else:
                    self.dropped += 1
                await self._count(size)
        for monitor in self.monitors:
            if await monitor.poll(0):
                await monitor.recv_multipart()
                await asyncio.sleep(0.2)
                if await self.alive():
                    await self.kill()
                    raise _KernelGone(f"the kernel sent a message of more than "
                                      f"{self.max_message:,} bytes, so it was stopped",
                                      "output_limit")
        breach = self.jail.breaches()
        if breach.get("processes"):
            await self.kill()
            raise _KernelGone(f"the notebook tried to run more than {self.jail.limits.processes} "
                              "processes and threads at once, so its kernel was stopped",
                              "process_limit")
        if breach.get("memory"):
            await self.kill()
            raise _KernelGone(f"the notebook used more than {self.jail.limits.memory:,} bytes of "
                              "memory, so its kernel was stopped", "memory_limit")
        if time.monotonic() >= self._next_disk_check:
            self._next_disk_check = time.monotonic() + DISK_CHECK_EVERY
            used = self.jail.disk_used()
            if used > self.jail.limits.disk:
                await self.kill()
                raise _KernelGone(f"the notebook wrote more than {self.jail.limits.disk:,} bytes "
                                  "to disk, so its kernel was stopped", "disk_limit")

    async def _next_iopub(self, timeout: float):
        """The next iopub message, parsed, or None after ``timeout`` seconds."""
        socket = self.kc.iopub_channel.socket
        if not await socket.poll(int(timeout * 1000)):
            return None
        frames = await socket.recv_multipart(copy=False)
        try:
            _, parts = self.kc.session.feed_identities(frames, copy=False)
            msg = self.kc.session.deserialize(parts, content=True, copy=False)
            kind, content = msg["msg_type"], msg["content"]
            parent = msg.get("parent_header") or {}
            parent_id = parent.get("msg_id") if isinstance(parent, dict) else None
        except Exception as exc:  # noqa: BLE001 - whatever a hostile kernel signs and sends
            await self.kill()
            raise _KernelGone(f"the kernel sent a message the grader cannot read "
                              f"({type(exc).__name__}), so it was stopped", "bad_message") from None
        size = sum(len(f.buffer) for f in frames)
        if kind == "status" and size < 1024:
            size = 0
        elif kind == "execute_input" and parent_id in self.sent:
            size = max(0, size - 2 * self.sent[parent_id] - 1024)  # the code, JSON-escaped
        await self._count(size)
        return kind, content, parent_id

    async def _collect(self, msg_id: str, run: _CellRun, deadline: float) -> bool:
        """Read this cell's output messages until idle (True) or the deadline (False)."""
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            await self._watch()
            got = await self._next_iopub(min(0.25, remaining))
            if got is None:
                if not await self.alive():
                    for _ in range(10):  # the group counts the kill a moment after it
                        breach = self.jail.breaches()
                        if breach.get("memory") or breach.get("processes"):
                            break
                        await asyncio.sleep(0.05)
                    if breach.get("processes"):
                        raise _KernelGone(f"the notebook tried to run more than "
                                          f"{self.jail.limits.processes} processes and threads "
                                          "at once, so its kernel was stopped", "process_limit")
                    if breach.get("memory"):
                        raise _KernelGone(f"the notebook used more than {self.jail.limits.memory:,} "
                                          "bytes of memory, so its kernel was stopped",
                                          "memory_limit")
                    raise _KernelGone("the kernel exited")
                continue
            kind, content, parent_id = got
            if parent_id != msg_id:
                continue
            if not isinstance(content, dict):
                continue
            if kind == "status" and content.get("execution_state") == "idle":
                return True
            if kind == "stream":
                run.stream_chars += len(str(content.get("text", "")))
            elif kind == "error":
                run.error = f"{content.get('ename', 'Error')}: {content.get('evalue', '')}"[:300]
            elif kind == "display_data" and len(run.displays) < MAX_DISPLAYS:
                data = content.get("data", {})
                if isinstance(data, dict) and codec.MIME in data:
                    run.displays.append(data[codec.MIME])

    async def kill(self) -> None:
        """Stop the kernel, its sandbox, and every process it started."""
        self.jail.kill_all(self.pid)
        for monitor in self.monitors:
            monitor.close(linger=0)
        self.monitors = []
        if self.kc is not None:
            self.kc.stop_channels()
            self.kc = None
        if self.km is not None:
            try:
                await self.km.shutdown_kernel(now=True)
            except Exception:  # noqa: BLE001 - already dead is fine
                pass
            self.km = None
        if self.context is not None:
            self.context.destroy(linger=0)
            self.context = None


def _harness_code(request: str, nonce: str) -> str:
    return (
        "def _socrl_grading_harness():\n"
        "    namespace = {'__name__': '_socrl_codec'}\n"
        f"    exec({_CODEC_SOURCE!r}, namespace)\n"
        "    trees = {'__name__': '_socrl_symtree'}\n"
        f"    exec({_SYMTREE_SOURCE!r}, trees)\n"
        "    from IPython.display import display\n"
        f"    answers = namespace['run_question'](get_ipython().user_ns, {request!r},\n"
        "                                        {'symbolic': trees['encode']})\n"
        f"    answers['nonce'] = {nonce!r}\n"
        f"    display({{{codec.MIME!r}: answers}}, raw=True)\n"
        "try:\n"
        "    _socrl_grading_harness()\n"
        "finally:\n"
        "    del _socrl_grading_harness\n"
    )


def _request(question) -> str:
    cases = [
        {"args": codec.encode_input(list(c.args)), "kwargs": codec.encode_input(dict(c.kwargs))}
        for c in question.cases
    ]
    encoding = "symbolic" if question.answer == "symbolic" else "data"
    return json.dumps({"qid": question.id, "target": question.target, "kind": question.kind,
                       "encoding": encoding, "cases": cases})


def _read_notebook(data: bytes, result: SubmissionResult):
    try:
        return intake.parse_notebook(data, max_code_chars=MAX_CODE_CHARS)
    except intake.Refused as exc:
        result.flag(exc.status, str(exc))
        return None


def _claimed_exercise(nb) -> str | None:
    meta = nb.get("metadata", {})
    grading = meta.get("grading") if isinstance(meta, dict) else None
    name = grading.get("exercise") if isinstance(grading, dict) else None
    return name if isinstance(name, str) else None


def _choose_exercise(nb, exercises: dict[str, Exercise], exercise: str | None, result):
    claimed = _claimed_exercise(nb)
    if exercise is not None:
        if claimed is not None and claimed != exercise:
            result.flag("wrong_exercise",
                        f"this notebook belongs to exercise {claimed!r}, not {exercise!r}")
            return exercises[exercise], False
        return exercises[exercise], True
    if claimed in exercises:
        return exercises[claimed], True
    result.flag("unknown_exercise",
                "cannot tell which exercise this notebook answers (no grading metadata); "
                "pass --exercise")
    return None, False


def zero_scores(exercise: Exercise, reason: str) -> list[QuestionResult]:
    return [score_question(q, None, reason) for q in exercise.questions]


async def _run_kernel(jail: KernelJail, kernel_name: str, data: bytes, cells, chosen,
                      payloads, result, cell_timeout: float, timeout: float) -> None:
    """The kernel phase, under the submission's timeout: the cells, then one harness cell per
    question, whose published answers go into ``payloads`` (scored later, by the grader)."""
    kernel = _Kernel(jail, kernel_name)
    try:
        copy = jail.cwd / "submission.ipynb"
        copy.write_bytes(data)
        jail.hand_over(copy)
        await asyncio.wait_for(
            _run_all(kernel, cells, chosen, payloads, result, cell_timeout, timeout),
            timeout=timeout,
        )
    except TimeoutError:
        result.flag("submission_timeout",
                    f"running this submission took longer than {timeout:g} s and was stopped")
    finally:
        await kernel.kill()
        if kernel.dropped:
            result.messages.append(f"{kernel.dropped} messages the kernel sent unasked were "
                                   "counted as output and dropped")


def _too_large(cells) -> str | None:
    size = sum(len(c) for c in cells)
    if size > MAX_CODE_CHARS:
        return f"the notebook has {size:,} characters of code, more than the {MAX_CODE_CHARS:,} allowed"
    return None


def _grade(path: Path, data: bytes, result: SubmissionResult, exercises, exercise,
           cell_timeout: float, timeout: float, kernel_name: str, isolation: Isolation,
           limits: Limits) -> None:
    """Read, run (kernel phase, on the submission's clock), kill, then score (the grader's time)."""
    nb = _read_notebook(data, result)
    if nb is None:
        return
    chosen, runnable = _choose_exercise(nb, exercises, exercise, result)
    if chosen is None:
        return
    result.exercise = chosen.name
    if not runnable:
        result.questions = zero_scores(chosen, "the notebook belongs to another exercise")
        return
    cells = intake.code_sources(nb)
    if not cells:
        result.flag("empty_notebook", "the notebook has no code")
        result.questions = zero_scores(chosen, "the notebook has no code")
        return
    if (why := _too_large(cells)) is not None:
        result.flag("notebook_too_large", f"{why}, so it was not run")
        result.questions = zero_scores(chosen, "the notebook is too large to grade")
        return
    payloads: dict[str, object] = {}
    jail = KernelJail(isolation, limits, chosen.allowed)
    try:
        asyncio.run(_run_kernel(jail, kernel_name, data, cells, chosen, payloads, result,
                                cell_timeout, timeout))
    finally:
        jail.close()
        if jail.leftovers:
            result.messages.append(f"{jail.leftovers} processes the notebook left running were "
                                   "killed before any result was written")
        result.leftovers = jail.leftovers
    result.questions = [_score_payload(q, payloads.get(q.id), result) for q in chosen.questions]
    for q in result.questions:
        if any(c.message.startswith("raised MemoryError") for c in q.cases):
            result.flag("memory_limit", f"{q.id}: {chosen.question(q.id).target} ran out of memory")
    _zero_reference_answers(cells, chosen, result)


def _score_payload(question, payload, result) -> QuestionResult:
    if isinstance(payload, QuestionResult):
        return payload
    if payload is None:
        return score_question(question, None,
                              "not graded: " + (result.messages or ["stopped"])[-1])
    return _score_safely(question, payload, result)


def _zero_reference_answers(cells, exercise: Exercise, result: SubmissionResult) -> None:
    """Score 0 every question answered with the book's own implementation, and say why."""
    uses = reference_uses(cells, exercise)
    for i, q in enumerate(result.questions):
        blocked = [c.message for c in q.cases if BLOCKED_MARKER in c.message]
        why = uses.get(q.id) or (blocked[0].removeprefix("raised ")[:200] if blocked else None)
        if why is None:
            continue
        question = exercise.question(q.id)
        result.questions[i] = score_question(question, None, f"uses the reference: {why}")
        result.flag("uses_reference", f"{q.id} scores 0: {why}; answers must be the notebook's "
                    "own code, and the book's library is not available while grading")


async def _run_all(kernel: _Kernel, cells, exercise: Exercise, done, result,
                   cell_timeout: float, timeout: float) -> None:
    """Run the cells and the harness; ``done`` gets each question's published answers (or its
    zero score, when none could be taken)."""
    for attempt in range(3):  # a kernel that fails to start is the machine's fault, not the notebook's
        try:
            await kernel.start(timeout=min(60.0, timeout))
            break
        except Exception:  # noqa: BLE001
            await kernel.kill()
            if attempt == 2:
                raise
    try:
        await kernel.run(_PREAMBLE, cell_timeout)
        for i, src in enumerate(cells, start=1):
            run = await kernel.run(src, cell_timeout)
            if run.timed_out:
                result.flag("timeout", f"code cell {i} ran longer than {cell_timeout:g} s "
                            "and was interrupted")
            elif run.error and run.error.startswith("MemoryError"):
                await kernel.kill()
                raise _KernelGone(f"code cell {i} ran out of memory (the limit is "
                                  f"{kernel.jail.limits.memory:,} bytes of address space), so its "
                                  "kernel was stopped", "memory_limit")
            elif run.error:
                result.flag("cell_errors", f"code cell {i} raised {run.error}")
        for q in exercise.questions:
            nonce = secrets.token_hex(16)
            run = await kernel.run(_harness_code(_request(q), nonce), cell_timeout)
            found = [d for d in run.displays if isinstance(d, dict) and d.get("nonce") == nonce]
            if run.timed_out:
                result.flag("timeout", f"{q.id}: {q.target} ran longer than {cell_timeout:g} s")
                done[q.id] = score_question(q, None, f"{q.target} timed out")
            elif len(found) > 1:
                result.flag("tampered", f"{q.id}: more than one set of answers was published")
                done[q.id] = score_question(q, None, "answers were forged")
            elif not found:
                why = f"the grading harness failed ({run.error})" if run.error else \
                    "the notebook suppressed the answers"
                result.flag("cell_errors", f"{q.id}: {why}")
                done[q.id] = score_question(q, None, why)
            else:
                done[q.id] = found[0]
    except _KernelGone as exc:
        result.flag(exc.status, f"{exc}; the questions not yet graded score 0")


def _score_safely(question, payload, result) -> QuestionResult:
    try:
        return score_question(question, payload)
    except Exception as exc:  # noqa: BLE001 - a strange answer scores 0, the rest is kept
        result.flag("cell_errors", f"{question.id}: unreadable answers ({type(exc).__name__})")
        return score_question(question, None, "unreadable answers")


def grade_submission(path, exercises: dict[str, Exercise], *, exercise: str | None = None,
                     cell_timeout: float = 30.0, timeout: float = 120.0,
                     kernel_name: str = "python3", data: bytes | None = None,
                     isolation: Isolation | None = None,
                     limits: Limits | None = None) -> SubmissionResult:
    """Grade one submission file.

    Parameters
    ----------
    path : str or Path
        The submission (read only; never written).
    exercises : dict
        Exercise name -> :class:`~lib.grading.spec.Exercise` (the question definitions).
    exercise : str, optional
        Grade as this exercise; by default the notebook's metadata names it.
    cell_timeout, timeout : float
        Seconds allowed per cell and for the whole submission.
    kernel_name : str
        The Jupyter kernel to run the notebook in.
    data : bytes, optional
        The file's content, if already read; otherwise it is read with
        :func:`lib.grading.intake.read_submission` (never through a link).
    isolation : Isolation, optional
        How the kernel is contained (:func:`~lib.grading.sandbox.choose_isolation`
        with ``"auto"`` by default).
    limits : Limits, optional
        The kernel's resource limits (the defaults of :class:`~lib.grading.sandbox.Limits`).

    Returns
    -------
    SubmissionResult
    """
    path = Path(path)
    start = time.monotonic()
    if exercise is not None and exercise not in exercises:
        raise ValueError(f"exercise must be one of {sorted(exercises)}, got {exercise!r}")
    _check_timeouts(cell_timeout, timeout)
    isolation = isolation or choose_isolation("auto")
    limits = limits or Limits()
    if data is None:
        try:
            data = intake.read_submission(path).data
        except intake.Refused as exc:
            result = SubmissionResult(str(path), "", None, isolation=isolation.label)
            result.flag(exc.status, str(exc))
            return result
    result = SubmissionResult(str(path), hashlib.sha256(data).hexdigest(), None,
                              isolation=isolation.label)
    try:
        _grade(path, data, result, exercises, exercise, cell_timeout, timeout, kernel_name,
               isolation, limits)
    except Exception as exc:  # noqa: BLE001 - one broken submission must not stop a batch
        result.flag("grader_error", f"the grader failed on this file: {type(exc).__name__}: {exc}")
        if result.exercise is not None and not result.questions:
            result.questions = zero_scores(exercises[result.exercise], "grader error")
    end = time.monotonic()
    result.seconds, result.ran = end - start, (start, end)
    return result


def _check_timeouts(cell_timeout: float, timeout: float) -> None:
    for value, name in ((cell_timeout, "cell_timeout"), (timeout, "timeout")):
        if not isinstance(value, int | float) or isinstance(value, bool) or not value > 0 \
                or value == float("inf"):
            raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")


FLAGGING = ("output_limit", "memory_limit", "process_limit", "disk_limit", "bad_message")
"""Statuses of a submission that may have slowed the others of its batch."""
SLOWED = ("timeout", "submission_timeout", "kernel_died")
"""Statuses that another submission's load may have caused."""
AFTERMATH = 2.0
"""Seconds after a flagged submission's processes are gone during which it still counts as
running beside the others (the memory and caches it emptied are being filled again)."""


def _beside(a: SubmissionResult, b: SubmissionResult) -> bool:
    """``a`` and ``b`` were graded at the same time (:data:`AFTERMATH` after ``b`` included);
    when either time is unknown, they may have been."""
    if a.ran is None or b.ran is None:
        return True
    return a.ran[0] < b.ran[1] + AFTERMATH and b.ran[0] < a.ran[1]


def _grade_again_alone(results, paths, contents, exercises, **options) -> None:
    """Fairness under load: grade again, one at a time, every submission that timed out or
    whose kernel died while another one that hit a limit or left processes running was being
    graded, and keep the second grading (which says so). One that ended before the flagged
    one began, or began after it ended, ran beside nothing that could have slowed it."""
    flagged = [r for r in results if r.status in FLAGGING or r.leftovers]
    if not flagged:
        return
    for i, r in enumerate(results):
        if r.status not in SLOWED or r.leftovers:  # its own processes, not another's
            continue
        if not any(_beside(r, f) for f in flagged if f is not r):
            continue
        again = grade_submission(paths[i], exercises, data=contents[i], **options)
        again.messages.insert(0, f"graded again alone: in the batch it ended as {r.status!r} "
                              "while another submission hit a limit or left processes running")
        again.seconds += r.seconds
        results[i] = again


def grade_many(paths, exercises: dict[str, Exercise], *, exercise: str | None = None,
               workers: int = 2, cell_timeout: float = 30.0, timeout: float = 120.0,
               kernel_name: str = "python3", progress: bool = True,
               isolation: str | Isolation = "auto",
               limits: Limits | None = None,
               max_bytes: int = intake.MAX_BYTES) -> list[SubmissionResult]:
    """Grade many submissions in parallel, each driving its own sealed kernel.

    The files are read once before grading (:func:`lib.grading.intake.read_submission`:
    regular files only, never through a link, at most ``max_bytes``; any other
    file scores 0 with its own status) and checked afterwards: a file that
    changed in place while the batch ran (only a kernel that is not sealed could
    do that) is written back byte for byte, a file replaced by a link is left
    alone, and a message says which.

    Parameters
    ----------
    isolation : {"auto", "require", "limits-only"} or Isolation
        See :func:`~lib.grading.sandbox.choose_isolation`. When the batch cannot be
        sealed, a warning goes to standard error.
    limits : Limits, optional
        Each kernel's resource limits.
    max_bytes : int
        Largest submission read; a larger one scores 0 with status ``too_large``.

    Returns
    -------
    list of SubmissionResult
        In the order of ``paths``.
    """
    from tqdm.auto import tqdm

    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise ValueError(f"workers must be a whole number >= 1, got {workers!r}")
    _check_timeouts(cell_timeout, timeout)
    if not isinstance(isolation, Isolation):
        isolation = choose_isolation(isolation)
    if isolation.warning:
        print(isolation.warning, file=sys.stderr)
    limits = limits or Limits()
    paths = [Path(p) for p in paths]
    results: list[SubmissionResult | None] = [None] * len(paths)
    snapshots: dict[int, intake.Snapshot] = {}
    for i, p in enumerate(paths):
        try:
            snapshots[i] = intake.read_submission(p, max_bytes)
        except intake.Refused as exc:
            results[i] = SubmissionResult(str(p), "", None, isolation=isolation.label)
            results[i].flag(exc.status, str(exc))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {
            pool.submit(grade_submission, paths[i], exercises, exercise=exercise,
                        cell_timeout=cell_timeout, timeout=timeout, kernel_name=kernel_name,
                        data=snap.data, isolation=isolation, limits=limits): i
            for i, snap in snapshots.items()
        }
        bar = tqdm(total=len(paths), desc="grading", unit="nb", disable=not progress)
        bar.update(len(paths) - len(futures))
        for fut in as_completed(futures):
            results[futures[fut]] = fut.result()
            bar.update(1)
        bar.close()
    if workers > 1:
        _grade_again_alone(results, paths, {i: s.data for i, s in snapshots.items()}, exercises,
                           exercise=exercise, cell_timeout=cell_timeout, timeout=timeout,
                           kernel_name=kernel_name, isolation=isolation, limits=limits)
    for i, snap in snapshots.items():
        message = intake.restore_submission(paths[i], snap)
        if message is not None:
            results[i].messages.append(message)
    return results
