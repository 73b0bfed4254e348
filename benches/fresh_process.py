"""Runs benchmark cases each in a fresh interpreter, so that a case's peak memory
(ru_maxrss) is its own."""

from __future__ import annotations

import json
import subprocess
import sys


def run_case(script: str, *args: str) -> dict | None:
    """`python script --case *args`: the JSON record on its last line of output, or None
    (with its stderr printed) when the case failed."""
    r = subprocess.run([sys.executable, script, "--case", *args], capture_output=True, text=True)
    if r.returncode != 0:
        print(r.stderr, file=sys.stderr)
        return None
    row = json.loads(r.stdout.strip().splitlines()[-1])
    print(json.dumps(row), file=sys.stderr, flush=True)
    return row


def answer_case(argv: list[str], case) -> bool:
    """The other side of `run_case`: for `argv` = `--case what N`, prints the JSON record of
    `case(what, int(N))` as the last line of output and returns True; else False."""
    if argv[:1] != ["--case"]:
        return False
    print(json.dumps(case(argv[1], int(argv[2]))), flush=True)
    return True
