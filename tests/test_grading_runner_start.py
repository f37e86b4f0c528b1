"""A grading kernel is ready when it has answered on shell and been heard on iopub.

Readiness ends as soon as both are true, so the first cell of a fresh kernel must still
reach the grader whole: a subscription to iopub that was not yet in place would lose its
output. A kernel that exits, or never answers, ends the start with an error that says
which, and the kernel is stopped.
"""

from __future__ import annotations

import asyncio

import pytest
from grading_support import kernel_output

import lib.grading.runner as runner
from lib.grading.sandbox import KernelJail, Limits, choose_isolation


@pytest.mark.parametrize("attempt", range(3))
def test_the_first_cell_of_a_fresh_kernel_is_heard_whole(attempt):
    code = 'import sys\nprint("first", sys.argv[0] != "")\nprint("x" * 5000)'
    assert kernel_output(code) == "first True\n" + "x" * 5000 + "\n"


def _start(launch: str, timeout: float, monkeypatch) -> str:
    monkeypatch.setattr(runner, "_LAUNCH", launch)

    async def start() -> str:
        jail = KernelJail(choose_isolation("require"), Limits())
        kernel = runner._Kernel(jail, "python3")
        try:
            with pytest.raises(RuntimeError) as info:
                await kernel.start(timeout)
            return str(info.value)
        finally:
            await kernel.kill()
            jail.close()

    return asyncio.run(start())


def test_a_kernel_that_exits_at_once_is_reported_as_exited(monkeypatch):
    message = _start("import sys\nsys.exit(3)\n", 60.0, monkeypatch)
    assert message == "the kernel exited before it answered"


def test_a_kernel_that_never_answers_is_given_up_after_the_timeout(monkeypatch):
    message = _start("import time\ntime.sleep(60)\n", 2.0, monkeypatch)
    assert message == "the kernel did not answer within 2 s"
