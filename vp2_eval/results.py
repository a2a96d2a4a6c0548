"""Results files: one JSON line per finished episode, appended and flushed as each ends, so a killed run loses at most
the episode in flight and a table can be rebuilt from the files alone.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import platform

PROTOCOL_VERSION = 1  # bump when the episode, the success judgement or the record's meaning changes
RECORD_KEYS = ("protocol_version", "task", "instance", "seed", "success", "final_score", "best_score", "model",
               "checkpoint_hash", "config_hash", "task_set_version", "instance_hash", "package_version")


class ResultsError(ValueError):
    pass


def stable_hash(value) -> str:
    """Short hash of any JSON-serialisable value, independent of key order."""
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()[:16]


def file_hash(path: str) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()[:16]


def read_records(path: str, allow_partial: bool = False, skipped: list[str] | None = None,
                 line_numbers: list[int] | None = None) -> list[dict]:
    """Every record of a results file; anything unreadable is an error naming the line. A last line cut short (a
    writer killed mid-line, a copy in progress) is an error too, unless ``allow_partial``: then it is left out and
    named in ``skipped``. The file is never changed here: only the writer repairs it (``repair_tail``).
    ``line_numbers`` receives each record's line."""
    if not os.path.exists(path):
        return []
    with open(path, "rb") as f:
        data = f.read()
    lines = data.split(b"\n")
    records = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            if number == len(lines):  # the unterminated last line of an interrupted append
                if not allow_partial:
                    raise ResultsError(f"{path}: line {number} is cut short (a writer killed mid-line, or a copy in "
                                       "progress): rerun its vp2-eval run command to repair it, or pass "
                                       "--allow-partial to leave it out") from None
                if skipped is not None:
                    skipped.append(f"{path} line {number}")
                break
            raise ResultsError(f"{path}: line {number} is not a JSON record") from None
        missing = [key for key in RECORD_KEYS if key not in record]
        if missing == ["instance_hash"]:
            raise ResultsError(f"{path}: line {number} is from before records named their task instance "
                               "(instance_hash, 2026-12-17): rerun it, or add the instance's "
                               "data_gen.task_sets.load_task_file(<its task file>)[instance].fingerprint()")
        if missing:
            raise ResultsError(f"{path}: line {number} is not a vp2-eval episode record (missing {', '.join(missing)})")
        if record["protocol_version"] != PROTOCOL_VERSION:
            raise ResultsError(f"{path}: line {number} is from protocol version {record['protocol_version']}; this "
                               f"package runs version {PROTOCOL_VERSION}")
        records.append(record)
        if line_numbers is not None:
            line_numbers.append(number)
    return records


def repair_tail(path: str) -> None:
    """Before appending: a last line without its newline would glue the next record onto it. An unterminated
    fragment (a kill mid-append) is cut away; a whole record that only lacks the newline (a hand-edited file) keeps
    it and gets one."""
    if not os.path.exists(path):
        return
    with open(path, "rb") as f:
        data = f.read()
    if not data or data.endswith(b"\n"):
        return
    start = data.rfind(b"\n") + 1
    try:
        json.loads(data[start:])
    except json.JSONDecodeError:
        with open(path, "r+b") as f:
            f.truncate(start)
    else:
        with open(path, "ab") as f:
            f.write(b"\n")


def append_record(path: str, record: dict) -> None:
    """One line, flushed and fsynced: a kill leaves either the whole line or an unterminated fragment."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    line = json.dumps(record, sort_keys=True) + "\n"
    with open(path, "a") as f:
        start = f.tell()
        try:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())
        except OSError as error:  # a full disk: cut the partial line away, keep every whole record before it
            f.truncate(start)
            raise OSError(error.errno, f"{error.strerror}; {start} bytes of whole records kept", path) from None


@functools.cache
def cpu_model() -> str:
    """The processor for each record (read once per process): timings, and whether bf16 is native, depend on it."""
    try:
        with open("/proc/cpuinfo") as f:
            named = cpu_from_cpuinfo(f.read())
    except OSError:
        named = ""
    return named or platform.processor() or platform.machine()


def cpu_from_cpuinfo(text: str) -> str:
    """The first processor's model name, with its family and model numbers where ``/proc/cpuinfo`` gives them: a
    cloud's name can be just "AMD EPYC" for two generations of different speed (families 25 and 26)."""
    fields: dict[str, str] = {}
    for line in text.splitlines():
        if not line.strip():
            break  # the first processor's block ends here
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    name = fields.get("model name", "")
    if name and fields.get("cpu family") and fields.get("model"):
        return f"{name} (family {fields['cpu family']}, model {fields['model']})"
    return name


def episode_key(record: dict) -> tuple[str, int, int]:
    return record["task"], int(record["instance"]), int(record["seed"])


def writer_lock(out: str):
    """One ``vp2-eval run`` per results file, for the whole run (``sim_envs.files.OutputLock`` on ``<out>.lock``)."""
    from sim_envs.files import OutputLock

    return OutputLock(out, "vp2-eval run", "wait for it to end, or give this run another --out", ResultsError)


def check_unique_episodes(path: str, records: list[dict], line_numbers: list[int]) -> None:
    """One record per (task, instance, seed, configuration): a repeat means two writers, and counting both would
    weigh that episode twice."""
    seen: dict[tuple, int] = {}
    for number, record in zip(line_numbers, records):
        key = (*episode_key(record), record.get("config_hash"))
        if key in seen:
            raise ResultsError(f"{path}: line {number} repeats line {seen[key]} ({record['task']} instance "
                               f"{record['instance']} seed {record['seed']}, the same configuration): two runs wrote "
                               "this file; keep one of the two lines")
        seen[key] = number
