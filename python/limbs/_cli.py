"""The ``limbs`` command of the Python package: the Rust command line itself (the same code
as the ``limbs`` binary, through ``limbs._limbs.cli_main``), with the package's shipped models
and training configs found by name (``limbs eval --model standup/dgn/seed0``,
``limbs train --config standup/dgn``)."""

from __future__ import annotations

import signal
import sys
from typing import Optional, Sequence

from . import _limbs
from .shipped import configs_dir, models_dir


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Runs ``limbs`` with ``argv`` (default: this process's arguments); returns (and, as a
    console script, exits with) its status: 0 done, 1 the command failed, 2 a usage error."""
    args = list(sys.argv[1:] if argv is None else argv)
    if argv is None:
        # The process is the command: Ctrl-C and a closed pipe end it as they end the binary
        # (Python's own handlers would wait for the Rust code to return).
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if hasattr(signal, "SIGPIPE"):
            signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    sys.stdout.flush()
    return _limbs.cli_main(["limbs", *args], str(models_dir()), str(configs_dir()))


def console() -> None:
    """The console-script entry point (``limbs`` on the PATH)."""
    sys.exit(main())
