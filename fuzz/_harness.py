"""The machinery shared by the fuzz campaigns: a supervisor, the child's loop and its watchdog.

The supervisor runs one child process at a time. The child generates input ``i`` from
``random.Random(f"{seed}:{i}")`` (so every input is replayable from its seed and index), writes it
to the work directory, records ``i`` in ``current``, then runs the target's oracle under a
``faulthandler`` watchdog that kills the process after ``--hang`` seconds. An oracle violation
(wrong exception type, wrong value) is appended to ``violations.jsonl`` and the loop goes on; a
crash (signal, abort) or a hang ends the child, and the supervisor copies the culprit (the files
on disk and its index) to ``crashes/`` and restarts the child at ``i + 1``.

A target module provides ``NAME``, ``generate(rng) -> case``, ``write(case, workdir)``,
``describe(case) -> str`` and ``check(case, workdir) -> outcome``, which raises ``Violation`` on a
failure and otherwise names what happened (e.g. ``"loaded"``, ``"ValueError"``) for the summary.
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import os
import random
import re
import resource
import shutil
import subprocess
import sys
import time
import traceback
import warnings
from pathlib import Path

#: Per-input time limit in seconds; the brief's bound for a hang.
HANG_S = 10.0
#: Address-space limit of the child (bytes): a tiny input that asks for gigabytes is a finding,
#: and the machine is shared with benchmarks.
MEMORY_LIMIT = 4 << 30
#: Inputs kept on disk per distinct violation signature.
KEEP_PER_SIGNATURE = 5


class Violation(Exception):
    """The oracle rejected an outcome: ``signature`` groups like failures, ``detail`` says what happened."""

    def __init__(self, signature: str, detail: str) -> None:
        super().__init__(f"{signature}: {detail}")
        self.signature = signature
        self.detail = detail


def signature_of(kind: str, exc: BaseException) -> str:
    """A grouping key for an exception: its type and its message with numbers and quotes blanked."""
    message = str(exc).splitlines()[0] if str(exc) else ""
    message = re.sub(r"'[^']*'|\"[^\"]*\"", "'…'", message)
    message = re.sub(r"[-+]?\d[\d.e+-]*", "N", message)[:100]
    return f"{kind}: {type(exc).__module__}.{type(exc).__qualname__}: {message}"


def rng_for(seed: int, index: int) -> random.Random:
    """The generator of input ``index`` of campaign ``seed`` (string seeding is stable across runs)."""
    return random.Random(f"{seed}:{index}")


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text)[:80].strip("_")


def child_loop(target, seed: int, start: int, deadline: float, workdir: Path, outdir: Path, hang_s: float) -> None:
    """Runs inputs ``start, start + 1, ...`` until ``deadline`` (epoch seconds); prints progress."""
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    warnings.simplefilter("ignore")
    current = os.open(workdir / "current", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    watchdog = open(workdir / "watchdog.log", "w")  # noqa: SIM115 - held for the process lifetime
    kept: dict[str, int] = {}
    outcomes: dict[str, int] = {}
    log = open(outdir / "violations.jsonl", "a")  # noqa: SIM115
    index, done, last = start, 0, time.monotonic()
    while time.time() < deadline:
        case = target.generate(rng_for(seed, index))
        target.write(case, workdir)
        os.pwrite(current, b"%20d\n" % index, 0)
        faulthandler.dump_traceback_later(hang_s, exit=True, file=watchdog)
        try:
            outcome = target.check(case, workdir)
        except Violation as v:
            outcome = "violation"
            n = kept.get(v.signature, 0)
            kept[v.signature] = n + 1
            record = {"index": index, "signature": v.signature, "detail": v.detail[:4000]}
            if n < KEEP_PER_SIGNATURE:
                record["input"] = target.describe(case)[:20000]
            log.write(json.dumps(record) + "\n")
            log.flush()
        finally:
            faulthandler.cancel_dump_traceback_later()
        outcomes[outcome] = outcomes.get(outcome, 0) + 1
        index += 1
        done += 1
        if time.monotonic() - last > 1.0:
            print(f"progress {index} {done} {json.dumps(outcomes)}", flush=True)
            last = time.monotonic()
    print(f"done {index} {done} {json.dumps(outcomes)}", flush=True)


def _run_child(script: Path, seed: int, start: int, deadline: float, workdir: Path, outdir: Path, hang_s: float):
    """One child process; returns (return code, next index, inputs run, outcome counts, stderr tail)."""
    cmd = [sys.executable, str(script), "--child", "--seed", str(seed), "--start", str(start)]
    cmd += ["--deadline", repr(deadline), "--workdir", str(workdir), "--out", str(outdir), "--hang", repr(hang_s)]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", PYTHONFAULTHANDLER="1")
    errfile = open(workdir / "child.stderr", "w+")  # noqa: SIM115
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=errfile, text=True, env=env)
    next_index, ran, outcomes = start, 0, {}
    assert proc.stdout is not None
    for line in proc.stdout:
        parts = line.split(maxsplit=3)
        if len(parts) == 4 and parts[0] in ("progress", "done"):
            next_index, ran, outcomes = int(parts[1]), int(parts[2]), json.loads(parts[3])
    rc = proc.wait()
    errfile.seek(0)
    tail = errfile.read()[-3000:]
    errfile.close()
    return rc, next_index, ran, outcomes, tail


def supervise(target, script: Path, seed: int, duration_s: float, workdir: Path, outdir: Path, hang_s: float) -> dict:
    """Runs the campaign for ``duration_s`` seconds, restarting the child after each crash or hang."""
    workdir.mkdir(parents=True, exist_ok=True)
    outdir.mkdir(parents=True, exist_ok=True)
    (outdir / "violations.jsonl").unlink(missing_ok=True)
    started = time.time()
    deadline = started + duration_s
    start, total, crashes, outcomes = 0, 0, [], {}
    while time.time() < deadline:
        (workdir / "current").unlink(missing_ok=True)
        rc, next_index, ran, counts, tail = _run_child(script, seed, start, deadline, workdir, outdir, hang_s)
        for k, n in counts.items():
            outcomes[k] = outcomes.get(k, 0) + n
        if rc == 0:
            total += ran
            start = next_index
            continue
        # The child died: the input it was running is the one recorded in `current`.
        culprit = int((workdir / "current").read_text()) if (workdir / "current").exists() else start
        total += culprit - start + 1
        hang = "Timeout (" in (workdir / "watchdog.log").read_text(errors="replace")
        kind = "hang" if hang else f"crash (return code {rc})"
        keep = outdir / "crashes" / f"{culprit}"
        keep.mkdir(parents=True, exist_ok=True)
        for f in workdir.iterdir():
            if f.is_file() and f.name not in ("current",):
                shutil.copy(f, keep / f.name)
        case = target.generate(rng_for(seed, culprit))
        (keep / "input.txt").write_text(target.describe(case))
        crashes.append({"index": culprit, "kind": kind, "stderr": tail[-1500:]})
        print(f"[{target.NAME}] {kind} at input {culprit}; kept in {keep}", flush=True)
        start = culprit + 1
    elapsed = time.time() - started
    violations: dict[str, dict] = {}
    path = outdir / "violations.jsonl"
    if path.exists():
        for line in path.read_text().splitlines():
            r = json.loads(line)
            v = violations.setdefault(r["signature"], {"count": 0, "first_index": r["index"], "detail": r["detail"]})
            v["count"] += 1
    summary = {
        "target": target.NAME,
        "seed": seed,
        "duration_s": round(elapsed, 1),
        "inputs": total,
        "inputs_per_s": round(total / max(elapsed, 1e-9), 1),
        "outcomes": dict(sorted(outcomes.items(), key=lambda kv: -kv[1])),
        "crashes_and_hangs": crashes,
        "violations": violations,
    }
    (outdir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def main(target, script: str, argv: list[str] | None = None) -> int:
    """Command line shared by the campaigns (see fuzz/README.md)."""
    p = argparse.ArgumentParser(description=f"phongtrace fuzz campaign: {target.NAME}")
    p.add_argument("--duration", type=float, default=600.0, help="seconds to run (default 600)")
    p.add_argument("--seed", type=int, default=0, help="campaign seed; input i is random.Random(f'{seed}:{i}')")
    p.add_argument("--workdir", type=Path, default=Path(f"/tmp/phongtrace-fuzz/{target.NAME}/work"))
    p.add_argument("--out", type=Path, default=Path(f"/tmp/phongtrace-fuzz/{target.NAME}/out"))
    p.add_argument("--hang", type=float, default=HANG_S, help="per-input time limit, seconds")
    p.add_argument("--replay", type=int, metavar="INDEX", help="run one input in this process and print it")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--start", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--deadline", type=float, default=0.0, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        child_loop(target, args.seed, args.start, args.deadline, args.workdir, args.out, args.hang)
        return 0
    if args.replay is not None:
        args.workdir.mkdir(parents=True, exist_ok=True)
        case = target.generate(rng_for(args.seed, args.replay))
        target.write(case, args.workdir)
        print(target.describe(case))
        try:
            outcome = target.check(case, args.workdir)
        except Violation as v:
            print("VIOLATION", v.signature, "\n", v.detail)
            return 1
        except BaseException:
            traceback.print_exc()
            return 1
        print("ok:", outcome)
        return 0
    summary = supervise(target, Path(script).resolve(), args.seed, args.duration, args.workdir, args.out, args.hang)
    print(json.dumps(summary, indent=2))
    return 0
