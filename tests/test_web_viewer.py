"""The web viewer, `rover-sim view DIR --web`: the project's only network service.

Where it listens (127.0.0.1 unless --bind), the address it prints (the one that opens the
recording, on its own line), how it ends (with the command, on Ctrl-C, SIGTERM, SIGHUP and even
SIGKILL), busy ports named before it starts; and that printed address opened in a real browser -
Debian's chromium, headless with software GL, driven through the DevTools protocol - showing this
run's recording with every plot's legend whole. The browser tests skip, saying why, where
chromium is not installed (.ci/run installs it).
"""

from __future__ import annotations

import base64
import json
import os
import queue
import select
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from conftest import ROOT, rover_sim  # noqa: E402
from rover_sim.config import RunConfig  # noqa: E402
from rover_sim.rerun_log import SAND_RGB, blueprint  # noqa: E402
from rover_sim.run_files import write_run  # noqa: E402
from rover_sim.runner import simulate  # noqa: E402

LINUX = sys.platform.startswith("linux")
needs_proc = pytest.mark.skipif(not LINUX, reason="reads listening sockets and children in /proc")
START_TIMEOUT_S = 90.0  # the viewer prints its address within this (the recording is prebuilt)
STOP_TIMEOUT_S = 45.0  # a stop takes ~1 s; 15 s ran out once at load 6 on 2 cores (2026-12-20)
PAGE_TIMEOUT_S = 240.0  # chromium compiles the 40 MB viewer and streams the recording, on 2 cores
WINDOW = (1440, 900)  # a laptop's screen
# The legend of a plot in the real page (rerun 0.41, 1 px per point): 23 px per series, and the
# x-axis labels and frame take 30 px of the plot's pane (measured on screenshots of this page).
LEGEND_ROW_PX, LEGEND_MARGIN_PX = 24, 30


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    run = write_run(simulate(RunConfig(path="straight", speed_mm_s=1500.0, seed=1), keep=True),
                    tmp_path_factory.mktemp("web") / "straight")
    proc = rover_sim("view", run, "--rrd-only")  # built once, served by every test
    assert proc.returncode == 0, proc.stderr
    return run


def free_ports(n: int = 2) -> list[int]:
    """``n`` distinct ports that nothing listens on just now (the kernel's picks)."""
    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def listening(port: int) -> set[str]:
    """The local addresses with a TCP socket listening on ``port`` (from /proc/net/tcp*)."""
    out = set()
    for table, width in (("/proc/net/tcp", 4), ("/proc/net/tcp6", 16)):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            hexaddr, hexport = local.split(":")
            if state != "0A" or int(hexport, 16) != port:  # 0A: LISTEN
                continue
            raw = bytes.fromhex(hexaddr)
            raw = b"".join(raw[i:i + 4][::-1] for i in range(0, width, 4))  # host-order words
            family = socket.AF_INET if width == 4 else socket.AF_INET6
            out.add(socket.inet_ntop(family, raw))
    return out


def port_free(port: int, bind: str = "127.0.0.1") -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((bind, port))
            return True
        except OSError:
            return False


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, exited but not yet reaped, does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


def wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout:g} s: {what}")
        time.sleep(0.1)


class Viewer:
    """`rover-sim view DIR --web ARGS` in a subprocess; ``url`` is the address it printed."""

    def __init__(self, run_dir: Path, *args: str, env: dict | None = None) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "cli", "view", str(run_dir), "--web",
                                      *args], cwd=ROOT, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env)
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.stdout: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        self.url = self._address()
        self.viewers = self.children() if LINUX else []  # the rerun process(es) it started

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def _address(self) -> str:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=1.0)
            except queue.Empty:
                continue
            if line is None:
                break
            self.stdout.append(line)
            if line.startswith("http"):
                return line.rstrip("\n")
        self.stop()
        raise AssertionError(f"no address printed: {self.stdout} {self.proc.stderr.read()}")

    def children(self) -> list[int]:
        path = Path(f"/proc/{self.proc.pid}/task/{self.proc.pid}/children")
        return [int(p) for p in path.read_text().split()]

    def stop(self, sig: int = signal.SIGTERM) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(STOP_TIMEOUT_S)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
        for pid in self.viewers:  # never leave a server behind, even when a test fails
            if alive(pid):
                os.kill(pid, signal.SIGKILL)


def expected_url(port: int, grpc_port: int, host: str = "127.0.0.1") -> str:
    return (f"http://{host}:{port}/?url=rerun%2Bhttp%3A%2F%2F{host}%3A{grpc_port}%2Fproxy")


# ---------------------------------------------------------------------------------------------
# Where it listens, what it prints, how it ends (no browser)


@needs_proc
def test_listens_on_loopback_only_and_prints_the_address_that_opens_the_recording(run_dir):
    port, grpc_port = free_ports()
    with Viewer(run_dir, "--port", str(port), "--grpc-port", str(grpc_port)) as viewer:
        assert viewer.url == expected_url(port, grpc_port)  # on a line of its own
        assert listening(port) == {"127.0.0.1"} and listening(grpc_port) == {"127.0.0.1"}
        with urllib.request.urlopen(viewer.url, timeout=10) as page:
            assert page.status == 200 and b"re_viewer.js" in page.read()


@needs_proc
def test_bind_listens_where_asked(run_dir):
    port, grpc_port = free_ports()
    with Viewer(run_dir, "--bind", "0.0.0.0", "--port", str(port),
                "--grpc-port", str(grpc_port)) as viewer:
        assert listening(port) == {"0.0.0.0"} and listening(grpc_port) == {"0.0.0.0"}
        assert viewer.url == expected_url(port, grpc_port)  # the address that works here


@needs_proc
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT],
                         ids=lambda s: signal.Signals(s).name)
def test_a_stop_signal_ends_the_viewer_and_frees_its_ports(run_dir, sig):
    port, grpc_port = free_ports()
    ports = ("--port", str(port), "--grpc-port", str(grpc_port))
    with Viewer(run_dir, *ports) as viewer:
        (child,) = viewer.children()
        assert viewer.stop(sig) == 0
        assert not alive(child)
        assert port_free(port) and port_free(grpc_port)
    with Viewer(run_dir, *ports) as again:  # the second `view --web` of the issue starts
        assert again.url == expected_url(port, grpc_port)


# A viewer that ignores SIGTERM: listens on the ports it is given, as rerun does, and sleeps.
STUBBORN_VIEWER = """#!{python}
import signal, socket, sys, time
signal.signal(signal.SIGTERM, signal.SIG_IGN)
args = sys.argv[1:]
socks = []
for option in ("--web-viewer-port", "--port"):
    s = socket.socket()
    s.bind((args[args.index("--bind") + 1], int(args[args.index(option) + 1])))
    s.listen()
    socks.append(s)
while True:
    time.sleep(1)
"""


@needs_proc
def test_a_viewer_that_ignores_sigterm_is_killed_and_rover_sim_ends(run_dir, tmp_path):
    """rover-sim terminates the viewer on a stop signal; one that does not go is killed."""
    stubborn = tmp_path / "rerun"
    stubborn.write_text(STUBBORN_VIEWER.format(python=sys.executable))
    stubborn.chmod(0o755)
    port, grpc_port = free_ports()
    env = {**os.environ, "RERUN_CLI_PATH": str(stubborn)}
    with Viewer(run_dir, "--port", str(port), "--grpc-port", str(grpc_port), env=env) as viewer:
        (child,) = viewer.children()
        assert viewer.stop(signal.SIGTERM) == 0
        assert not alive(child)
        assert port_free(port) and port_free(grpc_port)


@needs_proc
def test_sigkill_of_rover_sim_still_ends_the_viewer(run_dir):
    port, grpc_port = free_ports()
    with Viewer(run_dir, "--port", str(port), "--grpc-port", str(grpc_port)) as viewer:
        (child,) = viewer.children()
        viewer.proc.kill()
        viewer.proc.wait()
        wait_for(lambda: not alive(child), STOP_TIMEOUT_S, f"the viewer {child} ends")
        wait_for(lambda: port_free(port) and port_free(grpc_port), STOP_TIMEOUT_S,
                 "its ports are free")


@pytest.mark.parametrize("which, holder", [("--port", "127.0.0.1"), ("--grpc-port", "0.0.0.0")])
def test_a_busy_port_is_one_line_naming_it(run_dir, which, holder):
    """Checked before the viewer starts, whoever holds it (here a listener on ``holder``)."""
    port, grpc_port = free_ports()
    busy = port if which == "--port" else grpc_port
    with socket.socket() as s:
        s.bind((holder, busy))
        s.listen()
        t0 = time.monotonic()
        proc = rover_sim("view", run_dir, "--web", "--port", port, "--grpc-port", grpc_port,
                         timeout=60)
    assert proc.returncode == 2 and time.monotonic() - t0 < 30
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert f"port {busy} on 127.0.0.1 is already in use" in lines[0] and which in lines[0]
    assert proc.stdout == ""


class Started:
    """Every process ``cli.viewer`` starts (a ``subprocess.Popen`` that remembers them)."""

    procs: list[subprocess.Popen] = []

    def __init__(self, real):
        self.real = real

    def __call__(self, *args, **kwargs):
        proc = self.real(*args, **kwargs)
        self.procs.append(proc)
        return proc


def _serve_after_the_check(monkeypatch, run_dir, address) -> tuple[str, list, float]:
    """``cli.viewer.serve_web`` as if the ports had been free at the check: its one line, the
    viewer processes it started, and how long it took (printed, never asserted)."""
    from cli import viewer

    started = Started(subprocess.Popen)
    started.procs = []
    monkeypatch.setattr(viewer, "check_ports", lambda address: None)
    monkeypatch.setattr(viewer.subprocess, "Popen", started)
    t0 = time.monotonic()
    with pytest.raises(OSError) as caught:
        viewer.serve_web(run_dir / "recording.rrd", address)
    return str(caught.value), started.procs, time.monotonic() - t0


@pytest.mark.parametrize("which", ["--port", "--grpc-port"])
def test_a_port_taken_after_the_check_is_named_from_the_viewers_own_error(run_dir, monkeypatch,
                                                                          which):
    """Between the check and the viewer's start another program may take a port. rerun 0.41
    does not bind with address reuse, nor wait: it writes its error (naming the page's port;
    the stream's only as "Address already in use") and exits. That becomes the one line naming
    the port and its option; the viewer is ended, never waited on, and holds no port after."""
    from cli.viewer import WebAddress

    for attempt in range(2):
        port, grpc_port = free_ports()
        held, other = (port, grpc_port) if which == "--port" else (grpc_port, port)
        with socket.socket() as s:
            s.bind(("127.0.0.1", held))
            s.listen()
            line, procs, took = _serve_after_the_check(monkeypatch, run_dir,
                                                       WebAddress("127.0.0.1", port, grpc_port))
        print(f"the viewer's failure took {took:.2f} s")
        # Rarely (twice seen, on fresh clones under the full suite) rerun's viewer neither
        # binds nor writes its error for the whole 60 s wait: serve_web then says so in one line
        # (its own words, asserted here) and ends it; the port-taken case is tried once more.
        if not line.startswith("the Rerun web viewer did not listen on 127.0.0.1 within"):
            break
        assert len(procs) == 1 and procs[0].poll() is not None and attempt == 0
    assert line == (f"port {held} on 127.0.0.1 is already in use: stop what holds it, or "
                    f"choose another with {which}")
    assert len(procs) == 1 and procs[0].poll() is not None
    assert port_free(other) and port_free(held)


STUCK_VIEWER = """#!{python}
import signal, sys, time
signal.signal(signal.SIGTERM, signal.SIG_IGN)
args = sys.argv[1:]
at = f"{{args[args.index('--bind') + 1]}}:{{args[args.index('--web-viewer-port') + 1]}}"
print(f"Error: Failed to create server: Address already in use (os error 98): ({{at}}): "
      "Address already in use (os error 98)", file=sys.stderr, flush=True)
while True:
    time.sleep(1)
"""


def test_a_viewer_that_says_its_port_is_taken_but_does_not_exit_is_ended(run_dir, monkeypatch,
                                                                         tmp_path):
    """What the review saw (the viewer still there at 60 s after a taken port): a viewer that
    writes its error and then neither exits nor heeds SIGTERM is killed, and the line is the
    same; rover-sim waits on it at most ``END_WAIT_S``, not on its exit."""
    from cli.viewer import WebAddress

    stuck = tmp_path / "rerun"
    stuck.write_text(STUCK_VIEWER.format(python=sys.executable))
    stuck.chmod(0o755)
    monkeypatch.setenv("RERUN_CLI_PATH", str(stuck))
    port, grpc_port = free_ports()
    line, procs, took = _serve_after_the_check(monkeypatch, run_dir,
                                               WebAddress("127.0.0.1", port, grpc_port))
    print(f"ended a stuck viewer in {took:.2f} s")
    assert line.startswith(f"port {port} on 127.0.0.1 is already in use") and "--port" in line
    assert len(procs) == 1 and procs[0].returncode == -signal.SIGKILL


def test_a_taken_stream_port_is_found_by_trying_both_ports():
    """rerun names the page's port, not the stream's: the port that is still taken once the
    viewer has ended is the one; neither or both is said as such."""
    from cli.viewer import WebAddress, web_failure

    address = WebAddress("127.0.0.1", 9100, 9101)
    warn = b"WARN rerun::commands::entrypoint: Address already in use (os error 98)\n"
    assert web_failure(warn, address, 1, in_use=lambda bind, p: p == 9101) == (
        "port 9101 on 127.0.0.1 is already in use: stop what holds it, or choose another with "
        "--grpc-port")
    assert web_failure(warn, address, 1, in_use=lambda bind, p: False) == (
        "port 9100 or 9101 on 127.0.0.1 was taken as the web viewer started: stop what holds "
        "it, or choose others with --port and --grpc-port")
    page = b"Error: Failed to create server: x: (127.0.0.1:9100): Address already in use\n"
    assert web_failure(page, address, None, in_use=lambda bind, p: True).endswith("--port")
    assert web_failure(b"Error: bad file\n", address, 1) == (
        "the Rerun web viewer exited with status 1: Error: bad file")


@pytest.mark.parametrize("args, says", [
    (["--web", "--bind", "localhost"], "not an IP address"),
    (["--web", "--bind", "10.0.0.300"], "not an IP address"),
    (["--web", "--port", "0"], "not a port"),
    (["--web", "--grpc-port", "70000"], "not a port"),
    (["--web", "--port", "x"], "not a port"),
    (["--web", "--port", "9000", "--grpc-port", "9000"], "both 9000"),
    (["--port", "9000"], "only with --web"),
    (["--save", "x.rrd", "--bind", "0.0.0.0"], "only with --web"),
])
def test_bad_web_options_are_one_line_exit_2(run_dir, args, says):
    proc = rover_sim("view", run_dir, *args, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0] and "Traceback" not in proc.stderr, proc.stderr


# ---------------------------------------------------------------------------------------------
# The printed address in a real browser


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="chromium is not installed (Debian: apt-get install -y chromium; "
    ".ci/run installs it): the web viewer was not opened in a browser")


class Chromium:
    """Headless chromium with software GL, driven over the DevTools protocol on a pipe
    (``--remote-debugging-pipe``: JSON messages ending in NUL, commands on its fd 3, replies on
    its fd 4), so that no WebSocket client is needed."""

    def __init__(self, profile: Path, log: Path) -> None:
        to_chromium, self._commands = os.pipe()
        self._replies, from_chromium = os.pipe()

        def as_fd_3_and_4() -> None:  # dup first: a pipe end may itself be fd 3 or 4
            a, b = os.dup(to_chromium), os.dup(from_chromium)
            os.dup2(a, 3)
            os.dup2(b, 4)

        # --no-sandbox: as root, or in a container without user namespaces, chromium will not
        # start with its sandbox; it only opens the page this test serves on 127.0.0.1.
        args = [CHROMIUM, "--headless", "--remote-debugging-pipe", "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader", "--disable-dev-shm-usage", "--no-sandbox",
                "--no-first-run", "--no-default-browser-check", f"--user-data-dir={profile}",
                f"--window-size={WINDOW[0]},{WINDOW[1]}", "about:blank"]
        with open(log, "wb") as err:
            self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=err, stderr=err,
                                         pass_fds=(3, 4), preexec_fn=as_fd_3_and_4)
        os.close(to_chromium)
        os.close(from_chromium)
        self._buffer, self._id, self.session = b"", 0, None
        page = next(t for t in self.send("Target.getTargets")["targetInfos"]
                    if t["type"] == "page")
        self.session = self.send("Target.attachToTarget", targetId=page["targetId"],
                                 flatten=True)["sessionId"]

    def send(self, method: str, timeout: float = 60.0, **params):
        self._id += 1
        message = {"id": self._id, "method": method, "params": params}
        if self.session is not None:  # the page's session, once attached
            message["sessionId"] = self.session
        os.write(self._commands, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            reply = self._next(deadline)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def _next(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._replies], [], [], left)[0]:
                raise TimeoutError("chromium did not answer")
            chunk = os.read(self._replies, 1 << 20)
            if not chunk:
                raise EOFError("chromium exited")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def evaluate(self, expression: str, timeout: float = 60.0):
        """The value of a JavaScript expression in the page (promises awaited)."""
        result = self.send("Runtime.evaluate", timeout, expression=expression,
                           returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in result:
            return None
        return result["result"].get("value")

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._commands)
        os.close(self._replies)


# The bytes of a Uint8Array, base64 (in slices: String.fromCharCode takes so many arguments).
BASE64 = ("(b => { let s = ''; for (let i = 0; i < b.length; i += 8192) "
          "s += String.fromCharCode.apply(null, b.subarray(i, i + 8192)); return btoa(s); })")
# The viewer's own handle (window._handle, set by the page once the app runs): the active
# recording encoded as .rrd, and egui's AccessKit tree (egui_inspection: a MessagePack request,
# here the unit variant "GetTree", answered in MessagePack).
ACTIVE_RECORDING = f"(() => {{ try {{ return {BASE64}(window._handle.save_recording()); }} " \
                   "catch (e) { return null; } })()"
GET_TREE = b"\xa7GetTree"
ACCESS_TREE = (f"window._handle.inspect(new Uint8Array({list(GET_TREE)})).then({BASE64})")


def entities_and_rows(rrd: bytes | Path) -> tuple[str | None, dict[str, int]]:
    """A recording's id and its entities with their rows on the timeline."""
    reader = RrdReader(rrd)
    rows: dict[str, int] = {}
    for chunk in reader.stream().to_chunks():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + (
            0 if chunk.is_static else chunk.num_rows)
    recordings = reader.recordings()
    return (recordings[0].recording_id if recordings else None), rows


@pytest.fixture(scope="module")
def page(run_dir, tmp_path_factory):
    """The address `view --web` prints, open in chromium until the page holds the recording
    (its id, entities and rows those of the served file); yields (browser, served .rrd, the
    page's copy of the recording)."""
    if CHROMIUM is None:
        pytest.skip("chromium is not installed")
    tmp = tmp_path_factory.mktemp("chromium")
    rrd = run_dir / "recording.rrd"
    served = entities_and_rows(rrd)
    port, grpc_port = free_ports()
    with Viewer(run_dir, "--port", str(port), "--grpc-port", str(grpc_port)) as viewer:
        browser = Chromium(tmp / "profile", tmp / "chromium.log")
        try:
            browser.send("Page.navigate", url=viewer.url)
            deadline, shown = time.monotonic() + PAGE_TIMEOUT_S, (None, {})
            while shown != served:
                assert time.monotonic() < deadline, (
                    f"the page did not show the recording: {len(shown[1])} of "
                    f"{len(served[1])} entities (chromium's log: {tmp / 'chromium.log'})")
                time.sleep(2.0)
                data = browser.evaluate(ACTIVE_RECORDING)
                if data:
                    (tmp / "page.rrd").write_bytes(base64.b64decode(data))
                    try:
                        shown = entities_and_rows(tmp / "page.rrd")
                    except ValueError:  # still loading: the page holds no recording store yet
                        shown = (None, {})
            yield browser, rrd, shown
        finally:
            browser.close()


def access_nodes(tree) -> list[tuple[str, dict]]:
    """(role, properties) of every AccessKit node in a decoded ``GetTree`` answer (nodes are
    [id, [role, ..., {label, bounds, ...}]] in egui_inspection's compact MessagePack)."""
    out = []
    if isinstance(tree, list):
        if (len(tree) == 2 and isinstance(tree[0], int) and isinstance(tree[1], list)
                and tree[1] and isinstance(tree[1][0], str) and isinstance(tree[1][-1], dict)):
            out.append((tree[1][0], tree[1][-1]))
        for item in tree:
            out += access_nodes(item)
    elif isinstance(tree, dict):
        for item in tree.values():
            out += access_nodes(item)
    return out


def views_of(container) -> list:
    if hasattr(container, "origin"):
        return [container]
    return [v for child in container.contents for v in views_of(child)]


def plotted(view, entities) -> set[str]:
    """The entities a time series view of ``rerun_log.blueprint`` plots (its legend's rows)."""
    contents = view.contents if isinstance(view.contents, list | tuple) else [view.contents]
    prefixes = [c.replace("$origin", view.origin).removesuffix("/**") + "/" for c in contents]
    return {e for e in entities if any(e.startswith(p) for p in prefixes)}


@needs_chromium
def test_the_printed_address_shows_this_runs_recording_in_chromium(page):
    """The page holds the served recording itself (same id, every entity, every row), not
    Rerun's welcome page; and the 3D view draws the sand track."""
    browser, rrd, shown = page
    served_id, served_rows = entities_and_rows(rrd)
    assert shown == (served_id, served_rows)
    assert {"/world/track", "/world/chassis", "/world/paths/true", "/counts/lf"} <= set(shown[1])
    nodes = access_nodes(_tree(browser))
    (scene,) = [p["bounds"] for role, p in nodes if role == "pane" and p.get("label") ==
                "Sand track"]
    png = base64.b64decode(browser.send("Page.captureScreenshot", format="png")["data"])
    from io import BytesIO

    from PIL import Image

    image = np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=float)
    x0, y0, x1, y1 = (int(v) for v in scene)
    pixels = image[y0:y1, x0:x1].reshape(-1, 3)
    sand = np.linalg.norm(pixels / np.linalg.norm(pixels, axis=1, keepdims=True).clip(1)
                          - SAND_RGB / np.linalg.norm(SAND_RGB), axis=1) < 0.03
    assert sand.mean() > 0.01, f"the sand track covers {sand.mean():.1%} of the 3D view"


def _tree(browser: Chromium):
    msgpack = pytest.importorskip("msgpack", reason="msgpack reads the AccessKit tree")
    answer = browser.evaluate(ACCESS_TREE)
    assert answer, "the viewer gave no AccessKit tree"
    return msgpack.unpackb(base64.b64decode(answer), strict_map_key=False)


@needs_chromium
def test_every_plot_of_the_real_page_has_room_for_its_whole_legend(page):
    """At a laptop's window size every plot's pane is tall enough for one legend row per
    series (the issue: 3 of 4 wheels, 3 of 8 rates). Of the soil tabs only the open one shows."""
    browser, _rrd, (_id, rows) = page
    series = {e for e, n in rows.items() if n > 0 and not e.startswith("/world")}
    views = [v for v in views_of(blueprint().root_container) if v.origin != "/world"]
    panes = {p["label"]: p["bounds"] for role, p in access_nodes(_tree(browser))
             if role == "pane" and "bounds" in p and "label" in p}
    shown = [v for v in views if str(v.name) in panes]
    assert {str(v.name) for v in views if not str(v.origin).startswith("/soil")} <= panes.keys()
    assert any(str(v.origin).startswith("/soil") for v in shown)
    for view in shown:
        legend = len(plotted(view, series))
        x0, y0, x1, y1 = panes[str(view.name)]
        assert y1 - y0 >= legend * LEGEND_ROW_PX + LEGEND_MARGIN_PX, (
            f"{view.name}: {y1 - y0:.0f} px high for a legend of {legend}")
