"""Run case jobs on a SLURM cluster: one job array per rank count, results in the cache.

Cases are rendered here (on the login node, into a folder the compute nodes share), keyed
as a local run keys them (:mod:`dpmval.execution.key`), and cases already in the cache are not
submitted at all. Each array task runs ``python -m dpmval exec-case CASE_DIR`` which stores
its result in the same :class:`~dpmval.cache.ResultCache` (which must be on a shared
file system), so ``collect`` only reads the cache. Long runs split into ``segments``
chained jobs (``--dependency=aftercorr``, task k waits for task k of the previous array)
that resume from the last written time.

Everything the submission needs later is in a *job record* folder::

    record.json          cases (scene, case_dir, np, key), array job ids per segment
    job-np<N>.sh         the batch script (readable, resubmittable by hand)
    logs/%A_%a.out       SLURM output of each task
    status/<i>.json      what each case's exec-case last reported (running/segment/done/failed)
"""

from __future__ import annotations

import json
import logging
import re
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from subprocess import CompletedProcess, TimeoutExpired
from typing import Any

from dpmval.cache import ResultCache
from dpmval.errors import HarnessError
from dpmval.execution.jobs import CaseJob, Executor, Pending, dump_json
from dpmval.execution.key import rendered_key
from dpmval.foam.runner import run_command
from dpmval.scenes import get_scene

log = logging.getLogger(__name__)

RECORD = "record.json"
# SLURM job states after which a task will not produce anything more
FINAL_STATES = {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "PREEMPTED",
                "OUT_OF_MEMORY", "BOOT_FAIL", "DEADLINE", "REVOKED"}


class SlurmError(HarnessError):
    """sbatch/squeue/scancel failed or a job ended without a result."""


@dataclass
class SlurmOptions:
    """What goes on the sbatch line; ``time_limit`` is per job (per segment when chained)."""

    partition: str | None = None
    time_limit: str | None = None
    account: str | None = None
    qos: str | None = None
    segments: int = 1
    wait: bool = True
    record_dir: Path | None = None
    array_throttle: int | None = None
    poll_s: float = 2.0
    sbatch_args: list[str] = field(default_factory=list)
    job_name: str = "dpmval"
    # seconds kept free at the end of a segment for writing, collecting and exiting
    segment_margin_s: float | None = None


def time_to_seconds(text: str) -> int:
    """SLURM time formats: M, M:S, H:M:S, D-H, D-H:M, D-H:M:S."""
    text = text.strip()
    days = 0
    if "-" in text:
        d, text = text.split("-", 1)
        days = int(d)
        parts = [int(p) for p in text.split(":")]
        parts += [0] * (3 - len(parts))
        h, m, s = parts
    else:
        parts = [int(p) for p in text.split(":")]
        if len(parts) == 1:
            h, m, s = 0, parts[0], 0
        elif len(parts) == 2:
            h, (m, s) = 0, parts
        else:
            h, m, s = parts
    return ((days * 24 + h) * 60 + m) * 60 + s


def _run(cmd: Sequence[str], check: bool = True) -> CompletedProcess[str]:
    try:
        proc = run_command(cmd, timeout=60)
    except FileNotFoundError as exc:
        raise SlurmError(f"{cmd[0]} not found: is this a SLURM login node? "
                         "(tools/slurm-single-node starts a one-node SLURM here)") from exc
    if check and proc.returncode != 0:
        raise SlurmError(f"{shlex.join(cmd)} failed ({proc.returncode}): "
                         f"{proc.stderr.strip() or proc.stdout.strip()}")
    return proc


def _new_record_dir(base: Path | None, name: str) -> Path:
    base = Path(base) if base else Path("runs") / "slurm"
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for n in range(1000):
        path = base / (f"{name}-{stamp}" + (f"-{n}" if n else ""))
        try:
            path.mkdir(parents=True)
            return path.resolve()
        except FileExistsError:
            continue
    raise SlurmError(f"cannot create a record folder under {base}")


def batch_script(tasks: list[dict[str, Any]], record: Path, cache_root: Path,
                 segment_s: float | None) -> str:
    """The bash script every array task runs: pick its case, exec ``dpmval exec-case``."""
    py = shlex.quote(sys.executable)
    lines = [
        "#!/bin/bash",
        "# Written by dpmval: each array task runs one already-rendered case.",
        "set -euo pipefail",
        f"export DPMVAL_CACHE={shlex.quote(str(cache_root))}",
        f"export PYTHONPATH={shlex.quote(str(Path(__file__).resolve().parents[2]))}"
        "${PYTHONPATH:+:$PYTHONPATH}",
        'case "${SLURM_ARRAY_TASK_ID:-0}" in',
    ]
    for t, task in enumerate(tasks):
        lines.append(f"  {t}) CASE={shlex.quote(task['case_dir'])}; NP={task['np']}; "
                     f"IDX={task['index']}; BACKEND={shlex.quote(task['backend'])}; "
                     f"TIMEOUT={task['timeout'] if task.get('timeout') else ''}; "
                     f"FORCE={'--force' if task['force'] else ''} ;;")
    lines += [
        '  *) echo "no case for array task $SLURM_ARRAY_TASK_ID" >&2; exit 2 ;;',
        "esac",
        f"exec {py} -m dpmval exec-case \"$CASE\" --np \"$NP\" --backend \"$BACKEND\" "
        f"--cache {shlex.quote(str(cache_root))} "
        f"--status {shlex.quote(str(record / 'status'))}/\"$IDX\".json"
        + (f" --segment-seconds {segment_s:g}" if segment_s else "")
        + ' ${TIMEOUT:+--timeout "$TIMEOUT"} ${FORCE}',
        "",
    ]
    return "\n".join(lines)


class SlurmExecutor(Executor):
    """Submits cases as SLURM job arrays; waits with a progress line or returns at once."""

    name = "slurm"

    def __init__(self, cache: ResultCache | None = None, progress: bool = True,
                 options: SlurmOptions | None = None):
        super().__init__(cache, progress)
        self.options = options or SlurmOptions()
        self.last_record: Path | None = None

    # -- submission --------------------------------------------------------------------
    def submit(self, jobs: Sequence[CaseJob]) -> Path:
        """Render, key, skip cached cases, sbatch the rest; returns the record folder."""
        jobs = list(jobs)
        self.check_jobs(jobs)
        opt = self.options
        record = _new_record_dir(opt.record_dir, opt.job_name)
        (record / "logs").mkdir()
        (record / "status").mkdir()
        cache_root = self.cache.root.resolve()
        cases: list[dict[str, Any]] = []
        for i, job in enumerate(jobs):
            scene = get_scene(job.scene)
            scene.render(job.params, job.case_dir)
            key = rendered_key(job.case_dir, scene, job.np, job.backend)
            cached = not job.force and self.cache.get(key) is not None
            cases.append({**job.to_json(), "index": i, "key": key, "cached": cached,
                          "job_ids": [], "task": None})
        segment_s = None
        if opt.segments > 1:
            if not opt.time_limit:
                raise SlurmError("chained segments need a time limit (--time-limit) so "
                                 "each job knows when to stop and hand over")
            limit = time_to_seconds(opt.time_limit)
            margin = (opt.segment_margin_s if opt.segment_margin_s is not None
                      else min(300.0, max(15.0, 0.1 * limit)))
            segment_s = max(limit - margin, 1.0)
        arrays: list[dict[str, Any]] = []
        todo = [c for c in cases if not c["cached"]]
        for np_ranks in sorted({c["np"] for c in todo}):
            tasks = [c for c in todo if c["np"] == np_ranks]
            for t, c in enumerate(tasks):
                c["task"] = t
            script = record / f"job-np{np_ranks}.sh"
            script.write_text(batch_script(tasks, record, cache_root, segment_s), encoding="utf-8")
            script.chmod(0o755)
            ids: list[str] = []
            for seg in range(opt.segments):
                ids.append(self._sbatch(script, record, np_ranks, len(tasks),
                                        after=ids[-1] if ids else None, segment=seg))
            for c in tasks:
                c["job_ids"] = ids
            arrays.append({"np": np_ranks, "job_ids": ids, "script": str(script),
                           "cases": [c["index"] for c in tasks]})
        dump_json(record / RECORD, {
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "cache": str(cache_root),
            "segments": opt.segments, "segment_s": segment_s, "arrays": arrays,
            "cases": cases, "submitted_at": time.time()})
        self.last_record = record
        n_sub = len(todo)
        log.info("submitted %d case(s) in %d array(s) x %d segment(s), %d cached; record %s",
                 n_sub, len(arrays), opt.segments, len(cases) - n_sub, record)
        return record

    def _sbatch(self, script: Path, record: Path, np_ranks: int, n_tasks: int,
                after: str | None, segment: int) -> str:
        opt = self.options
        array = f"0-{n_tasks - 1}" + (f"%{opt.array_throttle}" if opt.array_throttle else "")
        cmd = ["sbatch", "--parsable", f"--job-name={opt.job_name}-np{np_ranks}",
               f"--array={array}", "--nodes=1", f"--ntasks={np_ranks}",
               "--cpus-per-task=1", f"--chdir={record}",
               f"--output={record / 'logs'}/%A_%a.out", "--export=ALL"]
        for flag, value in (("--partition", opt.partition), ("--time", opt.time_limit),
                            ("--account", opt.account), ("--qos", opt.qos)):
            if value:
                cmd.append(f"{flag}={value}")
        if after:
            # task k of this segment resumes task k of the previous one
            cmd += [f"--dependency=aftercorr:{after}", "--kill-on-invalid-dep=yes"]
        cmd += list(opt.sbatch_args)
        cmd.append(str(script))
        out = _run(cmd).stdout.strip()
        job_id = out.split(";")[0]
        if not re.fullmatch(r"\d+", job_id):
            raise SlurmError(f"sbatch printed {out!r}, expected a job id")
        log.debug("segment %d: sbatch %s -> %s", segment, shlex.join(cmd), job_id)
        return job_id

    def run(self, jobs: Sequence[CaseJob]) -> list[dict[str, Any]]:
        record = self._submit_or_pending(jobs)
        return collect(record, wait=True, progress=self.progress, poll_s=self.options.poll_s)

    def _submit_or_pending(self, jobs: Sequence[CaseJob]) -> Path:
        """Submit; raise :class:`Pending` when not waiting for what was queued (with every
        case already cached there is nothing to wait for)."""
        record = self.submit(jobs)
        _, data = load_record(record)
        if not self.options.wait and any(not c["cached"] for c in data["cases"]):
            raise Pending(record)
        return record

    def run_each(self, jobs: Sequence[CaseJob]) -> list[dict[str, Any] | BaseException]:
        """One array for all jobs; per case its cached result or a :class:`SlurmError`
        whose first line is the node's error message (what a local run would raise)."""
        record = self._submit_or_pending(jobs)
        states = wait_for(record, progress=self.progress, poll_s=self.options.poll_s)
        _, data = load_record(record)
        out: list[dict[str, Any] | BaseException] = []
        for s, c in zip(states, data["cases"], strict=True):
            hit = _result(self.cache, c) if s["state"] == "done" else None
            if hit is not None:
                out.append(hit)
                continue
            path, tail = _log_tail(record, c)
            out.append(SlurmError(_why(s, typed=False)
                                  + (f"\n  [SLURM task {c['label']}, log {path}]{tail}"
                                     if path else "")))
        return out


# -- watching and collecting ------------------------------------------------------------

def load_record(record: Path | str) -> tuple[Path, dict[str, Any]]:
    record = Path(record)
    if record.is_file():
        record = record.parent
    path = record / RECORD
    if not path.is_file():
        raise SlurmError(f"{record}: no {RECORD} (not a dpmval job record folder)")
    return record.resolve(), json.loads(path.read_text(encoding="utf-8"))


def queue_states(job_ids: Sequence[str]) -> dict[str, str]:
    """``{"<array>_<task>": STATE}`` for every task SLURM still knows about."""
    if not job_ids:
        return {}
    proc = _run(["squeue", "-h", "-r", "-j", ",".join(job_ids), "-o", "%i|%T"], check=False)
    states: dict[str, str] = {}
    for line in proc.stdout.splitlines():
        if "|" in line:
            jid, state = line.strip().split("|", 1)
            states[jid] = state
    # squeue forgets finished jobs; scontrol remembers them for MinJobAge
    for jid in job_ids:
        if any(k.split("_")[0] == jid for k in states):
            continue
        sc = _run(["scontrol", "-o", "show", "job", jid], check=False)
        for line in sc.stdout.splitlines():
            m_state = re.search(r"JobState=(\S+)", line)
            m_task = re.search(r"ArrayTaskId=(\S+)", line)
            if m_state and m_task and m_task.group(1).isdigit():
                states[f"{jid}_{m_task.group(1)}"] = m_state.group(1)
    return states


def case_states(record: Path, data: dict[str, Any],
                cache: ResultCache) -> list[dict[str, Any]]:
    """Each case's state: done (result in cache), pending, running, segment, failed."""
    job_ids = sorted({j for c in data["cases"] for j in c["job_ids"]})
    queue = queue_states(job_ids)
    out = []
    for c in data["cases"]:
        status_file = record / "status" / f"{c['index']}.json"
        status = (json.loads(status_file.read_text(encoding="utf-8")) if status_file.is_file()
                  else {})
        entry = {"index": c["index"], "label": c["label"], "key": c["key"],
                 "status": status}
        states = [queue.get(f"{j}_{c['task']}") for j in c["job_ids"]]
        live = [s for s in states if s and s not in FINAL_STATES]
        in_cache = (cache.path(c["key"]) / "result.json").is_file()
        if in_cache and (c["cached"] or status.get("state") == "done" or not live):
            entry["state"] = "done"
        else:
            dead = [s for s in states if s in ("FAILED", "CANCELLED", "TIMEOUT",
                                               "NODE_FAIL", "OUT_OF_MEMORY", "BOOT_FAIL",
                                               "DEADLINE", "REVOKED", "PREEMPTED")]
            if status.get("state") == "failed":
                entry["state"] = "failed"
            elif dead and not any(s == "RUNNING" for s in live):
                entry["state"] = "failed"
                entry["slurm_state"] = dead[0]
            elif any(s in ("RUNNING", "COMPLETING") for s in live):
                entry["state"] = "running"
            elif live:  # a later segment waiting on an earlier one is still under way
                entry["state"] = ("running" if status.get("state") == "segment"
                                  else "pending")
            elif status.get("state") == "segment":
                entry["state"] = "failed"
                entry["slurm_state"] = (
                    f"out of segments at t={status.get('reached', '?')} after "
                    f"{status.get('segments', '?')} segment(s): submit again (it resumes) "
                    "with more --segments or a longer --time-limit")
            elif status.get("state") == "running":
                # the queue forgot the job and no result arrived: it died
                entry["state"] = "failed"
                entry["slurm_state"] = "LOST"
            else:
                entry["state"] = "failed" if states and all(states) else "unknown"
        out.append(entry)
    return out


def _progress_line(states: list[dict[str, Any]], t0: float) -> str:
    counts: dict[str, int] = {}
    for s in states:
        counts[s["state"]] = counts.get(s["state"], 0) + 1
    order = ("done", "running", "pending", "failed", "unknown")
    parts = [f"{counts[k]} {k}" for k in order if counts.get(k)]
    return f"slurm: {len(states)} case(s): " + ", ".join(parts) + \
        f"  [{time.monotonic() - t0:.0f} s]"


def wait_for(record: Path | str, *, progress: bool = True, poll_s: float = 2.0,
             timeout: float | None = None) -> list[dict[str, Any]]:
    """Poll until every case is done or failed; a progress line on stderr meanwhile."""
    record, data = load_record(record)
    cache = ResultCache(data["cache"])
    t0 = time.monotonic()
    tty = sys.stderr.isatty()
    last_line, last_emit, unknown_since = "", 0.0, None
    while True:
        states = case_states(record, data, cache)
        line = _progress_line(states, t0)
        now = time.monotonic()
        if progress and (tty or (line.split("[")[0] != last_line.split("[")[0])
                         or now - last_emit > 60):
            sys.stderr.write(("\r" + line) if tty else (line + "\n"))
            sys.stderr.flush()
            last_line, last_emit = line, now
        remaining = [s for s in states if s["state"] not in ("done", "failed")]
        # "unknown" right after submission can be scheduler lag; give it a while
        if remaining and all(s["state"] == "unknown" for s in remaining):
            unknown_since = unknown_since or now
            if now - unknown_since > 60:
                break
        else:
            unknown_since = None
        if not remaining:
            break
        if timeout is not None and now - t0 > timeout:
            raise SlurmError(f"{record}: still {len(remaining)} case(s) unfinished after "
                             f"{timeout:g} s")
        time.sleep(poll_s)
    if progress and tty:
        sys.stderr.write("\n")
    return states


def _why(state: dict[str, Any], typed: bool = True) -> str:
    """Why a case has no result: the node's error (``typed``: with the exception's
    class), else SLURM's verdict (TIMEOUT, CANCELLED, out of segments...)."""
    status = state["status"]
    message = status.get("error") if typed else (status.get("message")
                                                 or status.get("error"))
    return message or state.get("slurm_state") or state["state"]


def _log_tail(record: Path, case: dict[str, Any], lines: int = 8) -> tuple[Path | None, str]:
    """The case's latest SLURM output file and its last lines (indented), if any."""
    logs = [record / "logs" / f"{j}_{case['task']}.out" for j in case["job_ids"]]
    logs = [p for p in logs if p.is_file()]
    if not logs:
        return None, ""
    tail = logs[-1].read_text(errors="replace", encoding="utf-8").splitlines()[-lines:]
    return logs[-1], "".join("\n    " + line for line in tail)


def collect(record: Path | str, *, wait: bool = True, progress: bool = True,
            poll_s: float = 2.0, timeout: float | None = None) -> list[dict[str, Any]]:
    """The cached results of a job record, in submission order (waits when ``wait``).

    Raises :class:`SlurmError` naming the failed cases and their log tails, or
    :class:`Pending` when not waiting and some case is still queued or running.
    """
    record, data = load_record(record)
    cache = ResultCache(data["cache"])
    if wait:
        states = wait_for(record, progress=progress, poll_s=poll_s, timeout=timeout)
    else:
        states = case_states(record, data, cache)
    unfinished = [s for s in states if s["state"] in ("pending", "running")]
    if unfinished:
        raise Pending(record, f"{len(unfinished)} of {len(states)} case(s) still queued or "
                              f"running; collect later with `dpmval collect {record}`")
    failed = [s for s in states if s["state"] != "done"]
    if failed:
        lines = []
        for s in failed:
            path, tail = _log_tail(record, data["cases"][s["index"]])
            lines.append(f"  {s['label']}: {_why(s)}" + (f" (log {path})" if path else "")
                         + tail)
        raise SlurmError(f"{len(failed)} of {len(states)} case(s) have no result:\n"
                         + "\n".join(lines))
    results = []
    for c in data["cases"]:
        hit = _result(cache, c)
        if hit is None:  # pragma: no cover - state said done
            raise SlurmError(f"{c['label']}: result {c['key'][:12]} vanished from the cache")
        results.append(hit)
    return results


def _result(cache: ResultCache, case: dict[str, Any]) -> dict[str, Any] | None:
    """A case's stored result; ``cached`` as a local run says it: true only when it was
    in the cache before submission (a result a node computed for us is fresh)."""
    hit = cache.get(case["key"])
    if hit is not None:
        hit["cached"] = bool(case["cached"])
    return hit


def cancel(record: Path | str, wait_s: float = 60.0) -> list[str]:
    """scancel every job of a record and wait until SLURM has no task of it left."""
    record, data = load_record(record)
    ids = sorted({j for c in data["cases"] for j in c["job_ids"]})
    if not ids:
        return []
    _run(["scancel", *ids])
    t0 = time.monotonic()
    while time.monotonic() - t0 < wait_s:
        live = [s for s in queue_states(ids).values() if s not in FINAL_STATES]
        if not live:
            break
        time.sleep(0.5)
    return ids


def slurm_available() -> bool:
    """True when sinfo answers (a SLURM controller is reachable)."""
    try:
        return run_command(["sinfo", "-h"], timeout=20).returncode == 0
    except (OSError, TimeoutExpired):
        return False
