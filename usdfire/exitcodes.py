"""Exit codes of every ``usdfire`` command (``check``, ``info``, ``simulate``, ``render``).

=====  =============  ==========================================================
code   name           meaning
=====  =============  ==========================================================
0      OK             success
1      STAGE_ERRORS   the input has errors (the stage, its fire setup or a file
                      it names): each problem is printed with prim and attribute
2      USAGE          the command line is wrong (unknown flag, bad value such as
                      ``--frames 1:x`` or ``--resolution 96x``); argparse's code
3      FAILED         the run failed while working (a solver stopped, a file
                      could not be written); nothing was written
4      OUTPUT_BUSY    another run is writing the same output (its lock is held)
5      SCHEDULER      ``--scheduler`` cannot be used: the scheduler is down, speaks
                      another protocol, or refused this client's TLS
                      certificate (none, another CA's, expired, a key that does
                      not match); nothing was run or written
130    INTERRUPTED    stopped by Ctrl-C (SIGINT); nothing was written
=====  =============  ==========================================================

A farm or a script can retry on 4, fix the scene on 1, fix its own
command line on 2, and fix its certificates or wait for the scheduler on 5.
"""
from __future__ import annotations

OK = 0
STAGE_ERRORS = 1
USAGE = 2
FAILED = 3
OUTPUT_BUSY = 4
SCHEDULER = 5
INTERRUPTED = 130

MEANINGS = {OK: "success", STAGE_ERRORS: "the input has errors", USAGE: "bad command line",
            FAILED: "the run failed; nothing written", OUTPUT_BUSY: "the output is being written by another run",
            SCHEDULER: "the scheduler cannot be used; nothing run or written",
            INTERRUPTED: "interrupted"}
