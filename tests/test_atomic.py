"""Atomic writes: a writer killed with SIGKILL while it overwrites a file leaves the old file intact;
finished writes have ordinary permissions."""

import os
import signal
import subprocess
import sys
import time

from ssagcn.io.atomic import atomic_write_text

KILLED_WRITER = r"""
import sys, time
from ssagcn.io.atomic import atomic_open
with atomic_open(sys.argv[1], "w") as fh:
    for i in range(10_000):
        fh.write("new line %d\n" % i)
        fh.flush()
        if i == 100:
            print("WRITING", flush=True)
        time.sleep(0.001)
"""


def test_a_killed_writer_leaves_the_old_file(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("the old content\n")
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(target)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "WRITING"  # mid-write, with a partial temporary file on disk
    time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert target.read_text() == "the old content\n"
    partial = [p for p in tmp_path.iterdir() if p != target]
    assert partial and all(p.name.startswith(".out.csv.") for p in partial)  # only a hidden temporary is left


def test_written_files_are_readable_by_others(tmp_path):
    path = atomic_write_text(tmp_path / "a.json", "{}")
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
