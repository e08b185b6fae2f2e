"""Lines on stderr while a user waits: numba compiling the kernels on first use, and one-off set-up steps.

numba compiles a kernel the first time it is called with a new signature and keeps the result on disk
(every kernel is ``cache=True``: ``__pycache__`` beside its source, or numba's user cache directory when that
is not writable), so only the first run after an install or a code change waits for it. That first run
should say so rather than print nothing for minutes: :func:`announce_compilation` listens for numba's
``numba:compile`` events (which fire on a real compilation only, never on a cache hit) and prints one line
when compiling starts and one per compiled kernel. It hooks in when numba is first imported, so commands
that never plan do not pay for importing numba. Progress lines go to stderr when it is a terminal
(``RLPOMCP_PROGRESS=1`` also for a log file, ``0`` never), so a script reading stderr still gets one
``rlpomcp: error:`` line for a bad input.

Layer 0 of :data:`rlpomcp.layers.LAYERS`: imports nothing of the package.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import os
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, TextIO

#: Compilations shorter than this print no line of their own (seconds).
QUIET_BELOW_S = 0.5
#: ``1`` prints progress lines on stderr when it is not a terminal too (a log file), ``0`` never.
PROGRESS_ENV = "RLPOMCP_PROGRESS"


def progress_enabled(stream: TextIO) -> bool:
    """Whether progress lines go to ``stream``: ``$RLPOMCP_PROGRESS`` if set, else when it is a terminal
    (where someone waits; a captured or piped stderr keeps its one ``rlpomcp: error:`` line)."""
    setting = os.environ.get(PROGRESS_ENV, "").strip()
    if setting:
        return setting != "0"
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def note(text: str, stream: TextIO | None = None, *, always: bool = False) -> None:
    """Print ``rlpomcp: text`` at once: on ``stream`` if given, else on stderr when progress lines are on
    there (:func:`progress_enabled`) or ``always`` (what was done, as opposed to what is being done)."""
    out = stream or sys.stderr
    if stream is None and not always and not progress_enabled(out):
        return
    out.write(f"rlpomcp: {text}\n")
    out.flush()


class _AfterImport(importlib.abc.MetaPathFinder):
    """Runs ``hook`` right after module ``name`` is first imported (then leaves ``sys.meta_path``)."""

    def __init__(self, name: str, hook: Callable[[], None]) -> None:
        self.name = name
        self.hook = hook

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        if fullname != self.name:
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        loader = getattr(spec, "loader", None)
        if spec is None or loader is None or not hasattr(loader, "exec_module"):
            return spec
        exec_module = loader.exec_module

        def exec_then_hook(module: Any) -> None:
            exec_module(module)
            self.hook()

        loader.exec_module = exec_then_hook
        return spec


class CompileNotices:
    """numba event listener: a line when compiling starts, and one per kernel that took a while."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream
        self.announced = False
        self.local = threading.local()

    def _stack(self) -> list[float]:
        if not hasattr(self.local, "stack"):
            self.local.stack = []
        return self.local.stack

    def on_start(self, event: Any) -> None:
        """A compilation starts (nested ones: a kernel compiling the kernels it calls)."""
        stack = self._stack()
        if not stack and not self.announced:
            self.announced = True
            note(
                "compiling the numba kernels on first use (once after an install or a code change; "
                f"cached{_cache_place(event)} for the next runs) ...",
                self.stream,
            )
        stack.append(time.monotonic())

    def on_end(self, event: Any) -> None:
        """A compilation ends: the outermost one prints its kernel and time."""
        stack = self._stack()
        if not stack:
            return
        took = time.monotonic() - stack.pop()
        if not stack and took >= QUIET_BELOW_S:
            note(f"compiled {_kernel_name(event)} in {took:.0f} s", self.stream)


def _kernel_name(event: Any) -> str:
    dispatcher = (getattr(event, "data", None) or {}).get("dispatcher")
    func = getattr(dispatcher, "py_func", None)
    return f"{getattr(func, '__module__', '?')}.{getattr(func, '__qualname__', '?')}"


def _cache_place(event: Any) -> str:
    dispatcher = (getattr(event, "data", None) or {}).get("dispatcher")
    path = getattr(getattr(dispatcher, "_cache", None), "_cache_path", None)
    return f" in {path}" if path else ""


_installed: list[CompileNotices] = []


def _register(notices: CompileNotices) -> Any:
    """Register ``notices`` for numba's ``numba:compile`` events; returns the listener."""
    from numba.core import event

    class _Listener(event.Listener):
        def on_start(self, ev: Any) -> None:
            notices.on_start(ev)

        def on_end(self, ev: Any) -> None:
            notices.on_end(ev)

    listener = _Listener()
    event.register("numba:compile", listener)
    return listener


def announce_compilation(stream: TextIO | None = None) -> CompileNotices:
    """Print numba's compilations in this process on stderr (once per process; see the module docstring)."""
    if _installed:
        return _installed[0]
    notices = CompileNotices(stream)
    _installed.append(notices)
    if "numba" in sys.modules:
        _register(notices)
    else:
        sys.meta_path.insert(0, _AfterImport("numba", lambda: _register(notices)))
    return notices
