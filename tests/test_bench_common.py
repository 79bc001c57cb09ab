"""The benchmarks' CPU-time reading of another process: it matches what that process reports of itself, and a
process that is gone has no reading (each benchmark then applies its own rule)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from _common import cpu_seconds_of  # noqa: E402

# The child burns ~0.3 s of CPU, prints the user + system seconds os.times() gives it, then waits for a line.
_CHILD = """
import os, sys, time
end = time.process_time() + 0.3
while time.process_time() < end:
    pass
t = os.times()
print(t.user + t.system, flush=True)
sys.stdin.readline()
"""


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
def test_cpu_seconds_of_a_live_process_is_what_it_reports_of_itself_and_none_once_it_is_gone():
    child = subprocess.Popen([sys.executable, "-c", _CHILD], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             text=True)
    try:
        reported = float(child.stdout.readline())
        measured = cpu_seconds_of(child.pid)
    finally:
        child.communicate("\n")
    tick = 1 / os.sysconf("SC_CLK_TCK")  # both read the kernel's tick-resolution counters
    assert reported >= 0.3 - tick
    assert measured == pytest.approx(reported, abs=2 * tick)
    assert cpu_seconds_of(child.pid) is None  # reaped: /proc has no entry for it
