"""Executors run sessions: in-process, on a local process pool, or on a Dask cluster.

The local pool is written here rather than taken from :mod:`concurrent.futures` because a
study needs what ``ProcessPoolExecutor`` cannot do: stop one hung session (a per-session
time limit), survive a worker killed by the operating system (its session fails as "worker
died", a new worker takes its place and the other sessions finish), and leave no worker
behind when the main process is interrupted or killed.

Workers are started with an explicit start method, so a new default of Python's changes
nothing: ``fork`` where it is safe (Linux, no other thread in this process, no library
loaded whose thread pool a fork breaks), which makes a worker ready in milliseconds instead
of the fork server's half second of imports; else ``forkserver`` where the platform has it,
else ``spawn``. Each worker builds its plugins once from the run's :class:`PluginConfig`
(read in the main process, so the workers' environment does not matter) and checks they
are the main process's. Results come
back to the main process, which alone writes files and shows progress. Sessions are
deterministic functions of their specification, so every executor produces the same
results.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait
from types import ModuleType
from typing import Any

from .registry import PluginConfig, Plugins
from .session import SessionResult, run_session
from .spec import SessionSpec

__all__ = ["ExecutorConfig", "PluginConfig", "WorkerError", "execute", "fork_is_safe"]

# Seconds a worker gets to exit after being asked before it is killed.
_GRACE = 1.0
# Sessions sent to a worker ahead of the one it runs: it starts the next one while the main
# process stores the last result, instead of waiting for it (short sessions stay parallel).
_AHEAD = 1


class WorkerError(RuntimeError):
    """Workers cannot start (e.g. a plugin fails to import in the worker)."""


@dataclass(frozen=True)
class ExecutorConfig:
    """Which executor runs the sessions.

    Attributes
    ----------
    kind : str
        ``"local"`` (process pool; in-process when ``workers == 1`` and there is no time
        limit) or ``"dask"``.
    workers : int | None
        Local workers (default: the machine's cores), or local Dask workers.
    scheduler : str | None
        Dask scheduler address; None starts a local Dask cluster.
    chunk : int | None
        Sessions per Dask task; default: about sixteen tasks per worker.
    session_timeout : float | None
        Seconds a session may take on the local pool; a session over it is stopped and
        fails with "timed out after N s".
    start_method : str | None
        ``multiprocessing`` start method of the local pool; default (None): ``fork`` while
        forking is safe (see :func:`fork_is_safe`; checked for every worker started), else
        ``forkserver`` where available, else ``spawn``.
    """

    kind: str = "local"
    workers: int | None = None
    scheduler: str | None = None
    chunk: int | None = None
    session_timeout: float | None = None
    start_method: str | None = None


def execute(
    sessions: Sequence[SessionSpec],
    plugins: Plugins,
    plugin_config: PluginConfig | None,
    config: ExecutorConfig,
) -> Iterator[tuple[SessionSpec, SessionResult]]:
    """Run ``sessions``; yield ``(spec, result)`` as each finishes (in completion order).

    ``plugins`` runs the sessions in this process; other processes build the same plugins
    from ``plugin_config`` (default: ``plugins.config``), and refuse to run when what they
    build differs from ``plugins``. The local pool's workers are started by this call (so a
    caller can start them before it starts threads of its own, e.g. a progress display,
    and they can be forked); ``close()`` on the returned iterator stops them.
    """
    if not sessions:
        return iter(())
    workers = config.workers or os.cpu_count() or 1
    plugin_config = (plugin_config or plugins.config or PluginConfig()).resolved()
    if config.kind == "dask":
        return _dask(sessions, plugin_config, config, workers)
    if (workers == 1 or len(sessions) == 1) and config.session_timeout is None:
        return _in_process(sessions, plugins)
    pool = _Pool(plugin_config, tuple(plugins.plugin_names()), workers, config)
    pool.preload = _preload(sessions, plugins)
    results = pool.run(sessions)
    next(results)  # starts the workers; from here close() stops them
    return results


def _in_process(
    sessions: Sequence[SessionSpec], plugins: Plugins
) -> Iterator[tuple[SessionSpec, SessionResult]]:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        for spec in sessions:
            yield spec, run_session(spec, plugins)


def _chunks(sessions: Sequence[SessionSpec], workers: int, chunk: int | None) -> list[list]:
    # Many small chunks: the last one to finish leaves the other workers idle for its length.
    size = chunk or max(1, len(sessions) // (16 * workers))
    return [list(sessions[i : i + size]) for i in range(0, len(sessions), size)]


# -- the local pool --------------------------------------------------------------------


# Libraries whose native thread pools do not survive a fork once used (torch's OpenMP pool):
# while one is loaded, workers start from the fork server instead.
_FORK_UNSAFE = ("torch",)


def fork_is_safe() -> bool:
    """Whether a worker may be forked from this process now.

    Only on Linux (on macOS system libraries are not fork-safe), only while no other Python
    thread runs (a lock one holds, e.g. of a stream, would stay held in the child forever)
    and none of the libraries in ``_FORK_UNSAFE`` is loaded. numpy's OpenBLAS threads are
    fork-safe (OpenBLAS re-creates its pool in the child).
    """
    return (
        sys.platform.startswith("linux")
        and threading.active_count() == 1
        and not any(name in sys.modules for name in _FORK_UNSAFE)
    )


def _start_method(config: ExecutorConfig) -> str:
    if config.start_method:
        return config.start_method
    if fork_is_safe():
        return "fork"
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


class _Worker:
    """One worker process and the session it is running."""

    def __init__(
        self, ctx: Any, config: PluginConfig, expected: tuple[str, ...], lifeline: Any
    ) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(
            target=_worker_main, args=(child, config, expected, lifeline), daemon=True
        )
        with _main_module_hidden():
            self.process.start()
        child.close()
        self.ready = False
        self.specs: deque[SessionSpec] = deque()  # the running one first, then those sent ahead
        self.started = 0.0

    @property
    def spec(self) -> SessionSpec | None:
        """The session the worker is running (None when idle)."""
        return self.specs[0] if self.specs else None

    def assign(self, spec: SessionSpec) -> bool:
        """Send ``spec``; False when the worker is gone (its death is handled by the pool)."""
        try:
            self.conn.send(spec)
        except (OSError, ValueError):  # e.g. BrokenPipeError: it died after its last result
            return False
        if not self.specs:
            self.started = time.monotonic()
        self.specs.append(spec)
        return True

    def finished(self) -> SessionSpec:
        """The running session is done: the next one sent ahead starts now."""
        spec = self.specs.popleft()
        self.started = time.monotonic()
        return spec

    def why_dead(self) -> str:
        self.process.join(_GRACE)
        code = self.process.exitcode
        if code is not None and code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            out_of_memory = " (out of memory?)" if -code == signal.SIGKILL else ""
            return f"worker died: killed by {name}{out_of_memory}"
        return f"worker died: exit status {code}"

    def stop(self) -> None:
        """Ask the worker to exit (it may be hung: it is killed after a grace period)."""
        with contextlib.suppress(OSError, ValueError):
            self.conn.send(None)
        with contextlib.suppress(OSError, ValueError):
            self.conn.close()

    def kill(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join(_GRACE)


class _Pool:
    def __init__(
        self,
        plugin_config: PluginConfig,
        expected: tuple[str, ...],
        workers: int,
        config: ExecutorConfig,
    ) -> None:
        self.config = config
        self.plugin_config = plugin_config
        self.expected = expected
        self.size = workers
        self.timeout = config.session_timeout
        # The workers see the reading end close when this process is gone, however it
        # ended (a fork server would keep them alive otherwise); a forked worker holds a
        # copy of the writing end too and watches its parent instead (_exit_with_parent).
        self.lifeline, self._lifeline_w = multiprocessing.Pipe(duplex=False)
        self.preload = list(_PRELOAD)

    def _spawn(self) -> _Worker:
        # Chosen per worker: a replacement started while a thread runs is not forked.
        ctx = multiprocessing.get_context(_start_method(self.config))
        if ctx.get_start_method() == "forkserver":
            # Imported once in the fork server, not in every worker (never __main__); takes
            # effect when this process starts its fork server, i.e. on its first pool.
            ctx.set_forkserver_preload(self.preload)
        return _Worker(ctx, self.plugin_config, self.expected, self.lifeline)

    def run(self, sessions: Sequence[SessionSpec]) -> Iterator[tuple[SessionSpec, SessionResult]]:
        """Start the workers, yield None, then ``(spec, result)`` pairs as sessions end."""
        queue = deque(sessions)
        pool = [self._spawn() for _ in range(min(self.size, len(sessions)))]
        failed_starts = 0
        try:
            yield None  # started: the caller's close() now reaches the finally below
            while queue or any(w.spec is not None for w in pool):
                _feed(pool, queue)
                ready = set(
                    wait(
                        [w.conn for w in pool] + [w.process.sentinel for w in pool],
                        self._wait_time(pool),
                    )
                )
                for i, w in enumerate(pool):
                    message = _receive(w) if w.conn in ready else None
                    if message is not None:
                        tag, body = message
                        if tag == "ready":
                            w.ready, failed_starts = True, 0
                        elif tag == "done":
                            spec = w.finished()
                            _feed(pool, queue)  # the next session, before storing this one
                            yield spec, body
                        else:
                            raise WorkerError(body)
                        continue
                    lost = ""
                    if w.conn in ready or w.process.sentinel in ready:
                        lost = w.why_dead()
                    elif w.spec is not None and self._late(w):
                        lost = f"timed out after {self.timeout:g} s (the session time limit)"
                    if not lost:
                        continue
                    w.kill()
                    if w.spec is not None:
                        spec = w.specs.popleft()
                        queue.extendleft(reversed(w.specs))  # sent ahead, never started
                        w.specs.clear()
                        yield spec, _failed(spec, lost, time.monotonic() - w.started)
                    elif not w.ready:
                        failed_starts += 1
                        if failed_starts > self.size:
                            raise WorkerError(f"workers cannot start: {lost}")
                    w.stop()
                    # The pool is rebuilt while there is work; the other sessions go on.
                    pool[i] = self._spawn() if queue else None
                pool = [w for w in pool if w is not None]
        finally:
            _shut_down(pool)
            self.lifeline.close()
            self._lifeline_w.close()

    def _late(self, w: _Worker) -> bool:
        return self.timeout is not None and time.monotonic() - w.started >= self.timeout

    def _wait_time(self, pool: list[_Worker]) -> float | None:
        if self.timeout is None:
            return None
        running = [w.started + self.timeout for w in pool if w.spec is not None]
        return max(0.0, min(running) - time.monotonic()) + 0.01 if running else None


# What every fork server imports: the session code (and with it numpy, pydantic, ...).
_PRELOAD = ("hristudy.core.session", "hristudy.core.registry")


def _preload(sessions: Sequence[SessionSpec], plugins: Plugins) -> list[str]:
    """Modules for the fork server to import once, so that no worker imports them again.

    The libraries the sessions' components hold (:meth:`Plugins.libraries`) that this
    process has loaded (a lazy library not yet used here stays lazy: it may never be
    needed), then hristudy's session code, then the plugin modules. The libraries come
    first: a plugin module imported before them would hold them as lazy modules, and every
    worker would import them again at first use. Only modules this process imported are
    named, so each imports in the fork server too (a failing one would end it).
    """
    libraries = [
        name
        for name in plugins.libraries(plugins.session_classes(sessions))
        if name in sys.modules and type(sys.modules[name]).__name__ != "_LazyModule"
    ]
    modules = [
        name
        for plugin in plugins.pm.get_plugins()
        if issubclass(type(plugin), ModuleType)
        and sys.modules.get(name := plugin.__name__) is plugin
    ]
    return list(dict.fromkeys([*libraries, *_PRELOAD, *modules]))


def _feed(pool: list[_Worker | None], queue: deque[SessionSpec]) -> None:
    """Send queued sessions to the workers that are ready: one to each idle worker, and
    one ahead of the running one while more sessions wait than there are workers (at the
    end of the queue a session sent ahead could wait behind a long one while another
    worker is idle)."""
    for w in pool:
        while w is not None and w.ready and queue:
            ahead = _AHEAD if len(queue) > len(pool) else 0
            if len(w.specs) > ahead or not w.assign(queue[0]):
                break
            queue.popleft()


@contextlib.contextmanager
def _main_module_hidden() -> Iterator[None]:
    """Start a worker without it importing the caller's ``__main__`` (spawn and forkserver
    would run a script again in every worker): workers need only hristudy and plugins."""
    main = sys.modules.get("__main__")
    if main is None:
        yield
        return
    saved = {k: main.__dict__[k] for k in ("__spec__", "__file__") if k in main.__dict__}
    main.__dict__["__spec__"] = None
    main.__dict__.pop("__file__", None)
    try:
        yield
    finally:
        main.__dict__.update(saved)


def _receive(w: _Worker) -> tuple[str, Any] | None:
    try:
        return w.conn.recv()
    except (EOFError, OSError):
        return None


def _failed(spec: SessionSpec, error: str, seconds: float) -> SessionResult:
    return SessionResult(key=spec.key, error=error, wall_time=seconds)


def _shut_down(pool: list[_Worker | None]) -> None:
    pool = [w for w in pool if w is not None]
    for w in pool:
        w.stop()
    deadline = time.monotonic() + _GRACE
    for w in pool:
        w.process.join(max(0.0, deadline - time.monotonic()))
    for w in pool:
        w.kill()


def _worker_main(conn: Any, config: PluginConfig, expected: tuple[str, ...], lifeline: Any) -> None:
    """A worker: build the plugins, then run the sessions sent until told to stop."""
    # A forked worker inherits the main process's SIGTERM handler: a worker just ends.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    # Ctrl-C reaches the whole process group: the main process alone decides what to do.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _exit_with_parent(lifeline)
    with contextlib.suppress(EOFError, OSError):  # the main process went away: just end
        _serve(conn, config, expected)


def _serve(conn: Any, config: PluginConfig, expected: tuple[str, ...]) -> None:
    try:
        plugins = config.load()
        names = tuple(plugins.plugin_names())
        if expected and names != expected:
            conn.send(
                (
                    "error",
                    f"the workers' plugins {list(names)} differ from the main process's "
                    f"{list(expected)}; register plugins by module name",
                )
            )
            return
    except Exception as exc:
        conn.send(("error", f"workers cannot load the plugins: {type(exc).__name__}: {exc}"))
        return
    from threadpoolctl import threadpool_limits

    conn.send(("ready", None))
    # Sessions are the parallel unit: BLAS threads on top only oversubscribe the cores.
    with threadpool_limits(limits=1):
        while (spec := conn.recv()) is not None:
            conn.send(("done", run_session(spec, plugins)))


def _exit_with_parent(lifeline: Any) -> None:
    """End this worker as soon as the main process is gone (even killed with SIGKILL)."""
    parent = os.getppid()
    try:  # Linux: the kernel kills us when our parent dies (the main process under fork)
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        # forkserver/spawn: the lifeline's writing end closes with the main process;
        # fork: we inherited that end too, but are re-parented when the main process ends.
        while not lifeline.poll(0.5):
            if os.getppid() != parent:
                break
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="hristudy-lifeline").start()


# -- Dask ------------------------------------------------------------------------------

# One plugin manager per Dask worker process and configuration.
_DASK_PLUGINS: dict[PluginConfig, Plugins] = {}


def _run_chunk(chunk: list[SessionSpec], config: PluginConfig) -> list[SessionResult]:
    from threadpoolctl import threadpool_limits

    if config not in _DASK_PLUGINS:
        _DASK_PLUGINS[config] = config.load()
    plugins = _DASK_PLUGINS[config]
    with threadpool_limits(limits=1):
        return [run_session(spec, plugins) for spec in chunk]


def _dask(
    sessions: Sequence[SessionSpec],
    plugin_config: PluginConfig,
    config: ExecutorConfig,
    workers: int,
) -> Iterator[tuple[SessionSpec, SessionResult]]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise RuntimeError(
            "--executor dask needs the 'dask' extra: pip install 'hristudy[dask]'"
        ) from exc
    cluster = None
    if config.scheduler:
        client = Client(config.scheduler)
    else:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    try:
        parts = _chunks(sessions, workers, config.chunk)
        futures = client.map(_run_chunk, parts, config=plugin_config, pure=False)
        index = {f.key: part for f, part in zip(futures, parts, strict=True)}
        for future in as_completed(futures):
            yield from zip(index[future.key], future.result(), strict=True)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
