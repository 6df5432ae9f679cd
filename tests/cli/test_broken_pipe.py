"""A reader that closes standard output early (``contact-viewer info BAG | head``) ends the
command quietly: no traceback, the shell's status for a broken pipe."""

from __future__ import annotations

import subprocess
import sys

from contact_viewer.cli import BROKEN_PIPE_STATUS
from contact_viewer.synthetic import BagTruth

CLI = [sys.executable, "-m", "contact_viewer.cli"]


def test_info_into_a_closed_pipe_ends_without_a_traceback(ros1_bag: BagTruth) -> None:
    proc = subprocess.Popen([*CLI, "info", str(ros1_bag.path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before the command prints anything
    err = proc.stderr.read().decode()
    code = proc.wait(timeout=120)
    assert "Traceback" not in err, err
    assert "BrokenPipeError" not in err, err
    assert code == BROKEN_PIPE_STATUS, (code, err)
