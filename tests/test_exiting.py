"""How a command line's own process ends: its exit code, its atexit handlers and its buffered
output, without the interpreter's teardown unless a thread still runs."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

ENDING = textwrap.dedent("""
    import atexit, sys, threading, time
    from museum_lab.exiting import end_process

    class TornDown:
        def __del__(self):
            print("torn down", flush=True)

    kept = TornDown()
    atexit.register(lambda: print("atexit ran"))
    print("buffered", end="")
    if sys.argv[1] == "thread":
        threading.Thread(target=time.sleep, args=(0.2,)).start()
    end_process(None if sys.argv[2] == "None" else int(sys.argv[2]))
    """)


def _end(how: str, code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", ENDING, how, code], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("code, expected", [("3", 3), ("None", 0)])
def test_a_command_line_ends_with_its_code_its_atexit_handlers_and_its_output_but_no_teardown(code, expected):
    done = _end("plain", code)
    assert done.returncode == expected
    assert done.stdout == "bufferedatexit ran\n"  # not "torn down": no teardown
    assert done.stderr == ""


def test_while_a_thread_runs_a_command_line_ends_as_sys_exit_would():
    done = _end("thread", "4")
    assert done.returncode == 4
    assert done.stdout == "bufferedatexit ran\ntorn down\n"
