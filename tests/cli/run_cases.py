"""Run CLI cases each in a forked process of this one (which imports the commands once).

    python tests/cli/run_cases.py < cases.json > results.json

stdin: a JSON list of {"argv": [...], "cwd": folder, "err": file} with optionally
"kill_after_s" (SIGKILL the child then, if it still runs), "kill_after_path": [path, seconds]
(SIGKILL it that long after the path appears: a moment inside a given stage) and "max_file_bytes" (RLIMIT_FSIZE in
the child: a disk that fills up); stdout: a JSON list of {"code": exit code, -9 if killed, or
null (killed after the timeout), "seconds": wall time}. Each child runs the command as the entry
point does, with stderr (Python's and native libraries') in its "err" file.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time

TIMEOUT_S = 60.0


def _child(argv: list[str], cwd: str, err_path: str, max_file_bytes: int | None) -> None:
    os.chdir(cwd)
    if max_file_bytes is not None:
        import resource

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG) instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (max_file_bytes, max_file_bytes))
    sys.stdout = open(os.devnull, "w")
    sys.stderr = open(err_path, "w", buffering=1)
    os.dup2(sys.stderr.fileno(), 2)
    from egoman_robot.cli.main import main

    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # what an uncaught exception does to the entry point
        import traceback

        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _wait(pid: int, kill_after_s: float | None, kill_after_path: list | None = None) -> int | None:
    start = time.monotonic()
    deadline = start + TIMEOUT_S
    while time.monotonic() < deadline:
        if kill_after_path is not None and kill_after_s is None and os.path.exists(kill_after_path[0]):
            kill_after_s = time.monotonic() - start + float(kill_after_path[1])
        if kill_after_s is not None and time.monotonic() - start >= kill_after_s:
            os.kill(pid, signal.SIGKILL)
            return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        time.sleep(0.005)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    return None


def main() -> None:
    import egoman_robot.cli.main as cli

    for name in cli.COMMANDS:  # every command's imports, once, before the forks
        cli._options(name)
        cli._job(name)
    results = []
    for case in json.load(sys.stdin):
        start = time.perf_counter()
        pid = os.fork()
        if pid == 0:
            _child(case["argv"], case["cwd"], case["err"], case.get("max_file_bytes"))
        results.append({"code": _wait(pid, case.get("kill_after_s"), case.get("kill_after_path")),
                        "seconds": time.perf_counter() - start})
    json.dump(results, sys.stdout)


if __name__ == "__main__":
    main()
