"""`make demo`'s step runner: steps side by side, each with its own wall and CPU time, failures named."""
import subprocess
import sys

import pytest

from synthesis.demo import _start, _wait

BUSY = "import time; t = time.process_time()\nwhile time.process_time() - t < 0.3: pass"


def test_side_by_side_steps_each_get_their_own_wall_and_cpu_time(tmp_path):
    log = []
    slow = _start("slow", [sys.executable, "-c", "import time; time.sleep(1.0)"])
    busy = _start("busy", [sys.executable, "-c", BUSY + "\nprint('last line')"], log_path=tmp_path / "busy.log")
    _wait(slow, busy, log=log)
    times = {name: (wall, cpu) for name, wall, cpu in log}
    assert set(times) == {"slow", "busy"}
    assert times["slow"][0] >= 1.0 and times["slow"][1] < 0.5  # sleeping costs no CPU
    assert times["busy"][1] >= 0.3  # its CPU time, not its neighbour's
    assert (tmp_path / "busy.log").read_text().strip() == "last line"


def test_a_failed_step_raises_after_the_others_and_names_its_log(tmp_path):
    log = []
    ok = _start("ok", [sys.executable, "-c", "pass"])
    bad = _start("bad", [sys.executable, "-c", "raise SystemExit(3)"], log_path=tmp_path / "bad.log")
    with pytest.raises(subprocess.CalledProcessError) as e:
        _wait(ok, bad, log=log)
    assert e.value.returncode == 3 and str(tmp_path / "bad.log") in e.value.output
    assert [name for name, _, _ in log] == ["ok", "bad"]  # both waited for and timed
