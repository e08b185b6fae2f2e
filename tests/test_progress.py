"""A first run that compiles numba kernels says so on stderr (and a cached one prints nothing)."""

from __future__ import annotations

import io

from rlpomcp.progress import PROGRESS_ENV, CompileNotices, _register, progress_enabled


def test_a_compilation_prints_one_start_line_and_the_compiled_kernel(monkeypatch):
    import numba
    from numba.core import event

    monkeypatch.setattr("rlpomcp.progress.QUIET_BELOW_S", 0.0)
    stream = io.StringIO()
    listener = _register(CompileNotices(stream))

    @numba.njit
    def inner(x):
        return x + 1

    @numba.njit
    def outer(n):
        total = 0
        for i in range(n):
            total += inner(i)
        return total

    try:
        assert outer(4) == 10
        assert outer(5) == 15  # same signature: no second compilation
    finally:
        event.unregister("numba:compile", listener)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("rlpomcp: compiling the numba kernels on first use")
    assert lines[1:] == [lines[1]] and ".outer in " in lines[1]  # the nested one folds into its caller


def test_progress_lines_go_to_a_terminal_or_where_the_environment_says(monkeypatch):
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.delenv(PROGRESS_ENV, raising=False)
    assert progress_enabled(Terminal()) and not progress_enabled(io.StringIO())  # a captured stderr: no
    monkeypatch.setenv(PROGRESS_ENV, "1")
    assert progress_enabled(io.StringIO())
    monkeypatch.setenv(PROGRESS_ENV, "0")
    assert not progress_enabled(Terminal())
