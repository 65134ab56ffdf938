"""tests/shared_results.py: a result is computed once per key, also by processes asking at once,
and a failed computation leaves nothing behind."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from fmu_support import TESTS_DIR
from shared_results import SharedResults

#: Asks for key "k" and counts its computations in count.txt (each takes 0.5 s, so the two
#: processes started together overlap).
ASK = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, sys.argv[1])
    from pathlib import Path
    from shared_results import SharedResults
    root = Path(sys.argv[2])

    def compute(folder):
        with open(root / "count.txt", "a") as handle:
            handle.write("x")
        time.sleep(0.5)
        (folder / "value.txt").write_text("42")

    folder = SharedResults(root / "shared").folder("k", compute)
    print((folder / "value.txt").read_text())
""")


def test_two_processes_asking_at_once_compute_the_result_once(tmp_path):
    processes = [subprocess.Popen([sys.executable, "-c", ASK, str(TESTS_DIR), str(tmp_path)],
                                  stdout=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [process.communicate(timeout=60)[0] for process in processes]
    assert [process.returncode for process in processes] == [0, 0]
    assert outputs == ["42\n", "42\n"]
    assert (tmp_path / "count.txt").read_text() == "x"


def test_a_failed_computation_is_not_kept_and_other_keys_are_apart(tmp_path):
    shared = SharedResults(tmp_path)

    def fail(folder):
        (folder / "half.txt").write_text("half")
        raise RuntimeError("no")

    with pytest.raises(RuntimeError, match="no"):
        shared.folder("k", fail)
    calls = []

    def compute(folder):
        calls.append(folder)
        (folder / "value.txt").write_text("1")

    first = shared.folder("k", compute)
    assert shared.folder("k", compute) == first and len(calls) == 1
    assert sorted(p.name for p in first.iterdir()) == ["key.txt", "value.txt"]
    assert (first / "key.txt").read_text() == "k"
    assert shared.folder("other", compute) != first and len(calls) == 2
    assert not [p for p in tmp_path.iterdir() if ".partial-" in p.name]
