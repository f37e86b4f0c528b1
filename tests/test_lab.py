"""``make lab``: a JupyterLab server whose kernel imports ``lib``, as root and as another user.

The test starts the server exactly as a reader does, through ``make lab`` (with ``LAB_FLAGS``
binding it to 127.0.0.1 on a free port with a token and no browser), asks its REST API for the
kernelspecs, starts the book's kernel, runs one cell over the kernel's websocket, and stops
the server. As root (a container, WSL, a cloud VM) JupyterLab refuses to start unless given
``--allow-root``, which ``make lab`` adds for root only: the server is started as the user who
runs the tests, and the command ``make lab`` would run is read (``make -n``) for root and for an
unprivileged user alike.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
import uuid
from pathlib import Path

import pytest
from browser_utils import BOOK_ROOT

_NOBODY = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", "--"]
_CELL = "import pathlib, lib\nprint(pathlib.Path(lib.__file__).resolve().parent)"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _api(base: str, token: str, path: str, method: str = "GET", body: dict | None = None):
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(f"{base}{path}", data=data, method=method,
                                     headers={"Authorization": f"token {token}"})
    with urllib.request.urlopen(request, timeout=10) as response:
        text = response.read().decode()
    return json.loads(text) if text else None


def _wait_for_server(base: str, token: str, proc: subprocess.Popen, log: Path, timeout: float = 180) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"make lab exited with {proc.returncode}:\n{log.read_text()[-3000:]}", pytrace=False)
        try:
            _api(base, token, "/api/status")
            return
        except (urllib.error.URLError, ConnectionError, TimeoutError):
            time.sleep(0.5)
    pytest.fail(f"no server after {timeout} s:\n{log.read_text()[-3000:]}", pytrace=False)


async def _run_cell(ws_url: str, token: str, code: str, timeout: float = 120) -> str:
    """Execute ``code`` over the kernel's websocket; return its stdout (messaging protocol 5)."""
    from tornado.httpclient import HTTPRequest
    from tornado.websocket import websocket_connect

    conn = await websocket_connect(HTTPRequest(ws_url, headers={"Authorization": f"token {token}"}))
    msg_id = uuid.uuid4().hex
    conn.write_message(json.dumps({
        "header": {"msg_id": msg_id, "msg_type": "execute_request", "username": "test", "session": uuid.uuid4().hex,
                   "version": "5.3", "date": ""},
        "parent_header": {}, "metadata": {}, "channel": "shell", "buffers": [],
        "content": {"code": code, "silent": False, "store_history": False, "user_expressions": {},
                    "allow_stdin": False, "stop_on_error": True},
    }))
    stdout, errors = [], []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        raw = await conn.read_message()
        if raw is None:
            break
        msg = json.loads(raw)
        if msg.get("parent_header", {}).get("msg_id") != msg_id:
            continue
        kind = msg["msg_type"]
        if kind == "stream" and msg["content"]["name"] == "stdout":
            stdout.append(msg["content"]["text"])
        elif kind == "error":
            errors.append("\n".join(msg["content"]["traceback"]))
        elif kind == "status" and msg["content"]["execution_state"] == "idle":
            break
    conn.close()
    assert not errors, "the cell raised:\n" + "\n".join(errors)
    return "".join(stdout)


def _private_env(home: Path) -> dict[str, str]:
    """The environment with Jupyter's, IPython's and matplotlib's folders in ``home``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JUPYTER", "IPYTHON", "MPL"))}
    env.update(HOME=str(home), JUPYTER_RUNTIME_DIR=str(home / "runtime"), JUPYTER_CONFIG_DIR=str(home / "config"),
               JUPYTER_DATA_DIR=str(home / "data"), IPYTHONDIR=str(home / "ipython"), MPLCONFIGDIR=str(home / "mpl"))
    return env


def _lab_command(prefix: list[str], folder: Path = BOOK_ROOT) -> str:
    """The command ``make lab`` runs, printed by ``make -n`` (as the user ``prefix`` switches to)."""
    out = subprocess.run([*prefix, "make", "-n", "--no-print-directory", "lab"], cwd=folder,
                         capture_output=True, text=True, check=True).stdout
    return next(line for line in out.splitlines() if "jupyter lab" in line)


def test_make_lab_allows_root_and_only_root():
    root = os.geteuid() == 0
    assert ("--allow-root" in _lab_command([]).split()) == root
    if root:
        # The user nobody reads a copy of what make reads: the checkout (and pytest's tmp_path)
        # may be private to root.
        with tempfile.TemporaryDirectory(prefix="socrl-lab-") as tmp:
            folder = Path(tmp)
            for name in ("Makefile", "pyproject.toml", "constraints.txt", "_config.yml"):
                shutil.copy(BOOK_ROOT / name, folder / name)
            for path in (folder, *folder.iterdir()):
                path.chmod(0o755 if path.is_dir() else 0o644)
            assert "--allow-root" not in _lab_command(_NOBODY, folder).split()


def test_make_lab_serves_a_kernel_that_imports_lib(tmp_path):
    import asyncio

    home = tmp_path / "home"
    home.mkdir()
    env = _private_env(home)
    port, token = _free_port(), secrets.token_hex(16)
    flags = (f"--no-browser --ServerApp.ip=127.0.0.1 --ServerApp.port={port} --ServerApp.port_retries=0 "
             f"--IdentityProvider.token={token}")
    log = tmp_path / "lab.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(["make", "--no-print-directory", "lab", f"LAB_FLAGS={flags}"],
                                cwd=BOOK_ROOT, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    try:
        _wait_for_server(base, token, proc, log)
        specs = _api(base, token, "/api/kernelspecs")
        assert "python3" in specs["kernelspecs"], specs
        spec = specs["kernelspecs"]["python3"]["spec"]
        assert spec["display_name"] == "Python 3 (book)"
        assert Path(spec["argv"][0]).parent == Path(sys.executable).parent, spec["argv"]
        kernel = _api(base, token, "/api/kernels", "POST", {"name": "python3"})
        ws_url = f"ws://127.0.0.1:{port}/api/kernels/{kernel['id']}/channels"
        printed = asyncio.run(_run_cell(ws_url, token, _CELL))
        assert printed.strip() == str(BOOK_ROOT / "lib"), printed
        _api(base, token, f"/api/kernels/{kernel['id']}", "DELETE")
        _api(base, token, "/api/shutdown", "POST")
        assert proc.wait(timeout=60) == 0, log.read_text()[-3000:]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=30)
