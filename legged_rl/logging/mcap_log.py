"""Training logs as a single MCAP file of JSON messages.

One file per run holds scalar curves (one channel per tag), the run config and any other JSON
messages, so a run can be inspected with Foxglove / the ``mcap`` CLI or read back with
:func:`read_scalars` / :func:`read_topic` without TensorBoard.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import struct
import time
from collections import defaultdict
from collections.abc import Iterator, Mapping
from enum import Enum
from pathlib import Path, PurePath
from types import TracebackType
from typing import Any, BinaryIO

from mcap.exceptions import EndOfFile, McapError
from mcap.reader import NonSeekingReader
from mcap.writer import MCAP0_MAGIC, Writer

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
SCALAR_SCHEMA_NAME = "legged_rl.Scalar"
# Non-finite values are stored as null (JSON has no NaN/inf), hence the nullable value.
SCALAR_SCHEMA: dict[str, Any] = {
    "title": SCALAR_SCHEMA_NAME,
    "type": "object",
    "properties": {"step": {"type": "integer"}, "value": {"type": ["number", "null"]}},
    "required": ["step", "value"],
    "additionalProperties": False,
}
OBJECT_SCHEMA: dict[str, Any] = {"type": "object"}
RUN_FILENAME = "train.mcap"


def to_jsonable(obj: Any, _stack: frozenset[int] = frozenset()) -> Any:
    """Convert configs and metrics into plain JSON values (non-finite floats become None)."""
    if obj is None or isinstance(obj, bool | int | str):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Enum):
        return to_jsonable(obj.value, _stack)
    if isinstance(obj, PurePath):
        return str(obj)
    if id(obj) in _stack:  # self-referencing containers would recurse forever
        return "<cycle>"
    stack = _stack | {id(obj)}
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v, stack) for k, v in obj.items()}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        # Walk fields instead of dataclasses.asdict: asdict deep-copies and fails on uncopyable members.
        return {f.name: to_jsonable(getattr(obj, f.name), stack) for f in dataclasses.fields(obj)}
    if isinstance(obj, list | tuple | set | frozenset):
        return [to_jsonable(v, stack) for v in obj]
    tolist = getattr(obj, "tolist", None)  # numpy arrays/scalars and torch tensors
    if callable(tolist):
        try:
            return to_jsonable(tolist(), stack)
        except Exception:
            pass
    if type(obj).__repr__ is object.__repr__ and hasattr(obj, "__dict__"):
        # Plain config classes have a useless default repr; their attributes are what matters.
        return {k: to_jsonable(v, stack) for k, v in vars(obj).items() if not k.startswith("_")}
    return repr(obj)


def _encode(message: Mapping[str, Any]) -> bytes:
    # allow_nan=False guarantees strictly valid JSON; to_jsonable already removed non-finite floats.
    return json.dumps(to_jsonable(message), allow_nan=False, separators=(",", ":")).encode()


class LogError(ValueError):
    """A log file that is not an MCAP log this module wrote (or one damaged past reading)."""


class McapLog:
    """Writes one ``.mcap`` file of JSON messages; scalars get one channel per tag."""

    def __init__(self, path: str | os.PathLike[str], flush_interval_s: float = 10.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115 - lives until close()
        self._writer = Writer(self._file)
        self._writer.start(profile="", library="legged_rl")
        self._schema_ids: dict[str, int] = {}  # canonical schema JSON -> schema id
        self._channels: dict[str, tuple[int, dict[str, Any]]] = {}  # topic -> (channel id, schema)
        self._sequence: dict[int, int] = defaultdict(int)
        self._last_ns = 0
        self._flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()
        self._closed = False

    @property
    def closed(self) -> bool:
        return self._closed

    def scalar(self, tag: str, value: float, step: int) -> None:
        """Log ``value`` at iteration ``step`` on topic ``"/" + tag``."""
        value = float(value)
        message = {"step": int(step), "value": value if math.isfinite(value) else None}
        self._write("/" + tag, message, SCALAR_SCHEMA, None)

    def record(
        self,
        topic: str,
        message: Mapping[str, Any],
        schema: dict[str, Any] | None = None,
        log_time_ns: int | None = None,
    ) -> None:
        """Log a generic JSON object on ``topic``; ``schema`` defaults to a permissive object schema.

        ``log_time_ns`` must not be earlier than the previous message's log time in this file.
        """
        if not isinstance(message, Mapping):
            raise TypeError(f"MCAP JSON messages must be objects (dicts), got {type(message).__name__}")
        self._write(topic, message, schema, log_time_ns)

    def flush(self) -> None:
        """Write buffered messages to disk so a crashed or running job stays readable."""
        self._check_open()
        self._writer.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Finish the file (summary + footer); safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self) -> McapLog:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"McapLog {self.path} is closed")

    def _write(
        self, topic: str, message: Mapping[str, Any], schema: dict[str, Any] | None, log_time_ns: int | None
    ) -> None:
        self._check_open()
        # Validate everything before registering, so a rejected message leaves no empty channel behind.
        data = _encode(message)
        stamp = self._stamp(log_time_ns)
        channel_id = self._channel(topic, schema)
        self._last_ns = stamp
        sequence = self._sequence[channel_id]
        self._sequence[channel_id] = sequence + 1
        self._writer.add_message(channel_id, log_time=stamp, data=data, publish_time=stamp, sequence=sequence)
        if time.monotonic() - self._last_flush >= self._flush_interval_s:
            self.flush()

    def _stamp(self, log_time_ns: int | None) -> int:
        if log_time_ns is None:
            # Wall clock can step back (NTP); +1 keeps times strictly increasing, so time order == file order.
            stamp = max(time.time_ns(), self._last_ns + 1)
        else:
            stamp = int(log_time_ns)
            if stamp < self._last_ns:
                raise ValueError(f"log_time_ns {stamp} is earlier than the last message ({self._last_ns})")
        return stamp

    def _channel(self, topic: str, schema: dict[str, Any] | None) -> int:
        known = self._channels.get(topic)
        if known is not None:
            channel_id, registered = known
            # schema=None means "whatever the topic has"; an explicit one must match what was registered.
            if schema is not None and schema != registered:
                raise ValueError(f"topic {topic!r} was registered with a different schema")
            return channel_id
        effective = schema if schema is not None else OBJECT_SCHEMA
        channel_id = self._writer.register_channel(topic, MESSAGE_ENCODING, self._schema_id(topic, effective))
        self._channels[topic] = (channel_id, effective)
        return channel_id

    def _schema_id(self, topic: str, schema: dict[str, Any]) -> int:
        # Identical schemas (e.g. every scalar tag) share one schema record.
        key = json.dumps(schema, sort_keys=True)
        if key not in self._schema_ids:
            name = str(schema.get("title") or topic.lstrip("/") or "json")
            self._schema_ids[key] = self._writer.register_schema(name, SCHEMA_ENCODING, key.encode())
        return self._schema_ids[key]


def _iter_json(path: str | os.PathLike[str], topics: list[str] | None = None) -> Iterator[tuple[str, Any]]:
    """Yield ``(topic, decoded message)`` in file order.

    Reads linearly rather than via the summary so a file that is still being written (or whose
    writer crashed before the footer) is readable up to its last complete chunk.
    """
    with open(path, "rb") as f:
        # Only an unfinished file may end mid-record; in a finished one that is real corruption.
        finished = _ends_with_magic(f)
        try:
            for _, channel, message in NonSeekingReader(f).iter_messages(topics=topics, log_time_order=False):
                if channel.message_encoding == MESSAGE_ENCODING:
                    yield channel.topic, json.loads(message.data)
        except (EndOfFile, struct.error) as err:
            if finished:
                raise LogError(f"{path}: a damaged MCAP log ({type(err).__name__})") from None
        except (McapError, ValueError) as err:  # not MCAP at all, or a message that is not JSON
            raise LogError(f"{path}: not a readable MCAP log ({str(err).splitlines()[0]})") from None


def _ends_with_magic(f: BinaryIO) -> bool:
    f.seek(0, os.SEEK_END)
    # A finished file has a magic at each end; a writer killed right after its opening magic
    # leaves one alone, which is an unfinished file, not a finished empty one.
    if f.tell() <= len(MCAP0_MAGIC):
        f.seek(0)
        return False
    f.seek(-len(MCAP0_MAGIC), os.SEEK_END)
    finished = f.read() == MCAP0_MAGIC
    f.seek(0)
    return finished


def _is_scalar(message: Any) -> bool:
    if not isinstance(message, dict) or message.keys() != {"step", "value"}:
        return False
    step, value = message["step"], message["value"]
    number = isinstance(value, int | float) and not isinstance(value, bool)
    return isinstance(step, int) and not isinstance(step, bool) and (value is None or number)


def read_scalars(path: str | os.PathLike[str]) -> dict[str, list[tuple[int, float]]]:
    """Every scalar tag (topic without the leading "/") -> ``[(step, value)]`` sorted by step.

    Values stored as null (non-finite at write time) come back as NaN.
    """
    curves: dict[str, list[tuple[int, float]]] = defaultdict(list)
    for topic, message in _iter_json(path):
        if _is_scalar(message):
            value = math.nan if message["value"] is None else float(message["value"])
            curves[topic.removeprefix("/")].append((message["step"], value))
    # sort is stable: repeated steps (e.g. a resumed run) keep their write order.
    return {tag: sorted(points, key=lambda point: point[0]) for tag, points in curves.items()}


def read_topic(path: str | os.PathLike[str], topic: str) -> list[dict[str, Any]]:
    """All JSON messages on ``topic`` in write order (empty if the topic was never written)."""
    return [message for _, message in _iter_json(path, [topic])]


def run_segments(run_dir: str | os.PathLike[str]) -> list[Path]:
    """A run's MCAP files in order: `train.mcap`, then `train.1.mcap`, ... (one per resume)."""
    run = Path(run_dir)
    stem, suffix = Path(RUN_FILENAME).stem, Path(RUN_FILENAME).suffix
    segments = [run / RUN_FILENAME] if (run / RUN_FILENAME).is_file() else []
    k = 1
    while (run / f"{stem}.{k}{suffix}").is_file():
        segments.append(run / f"{stem}.{k}{suffix}")
        k += 1
    return segments


def next_segment(run_dir: str | os.PathLike[str]) -> Path:
    """Where a (resumed) run's next MCAP goes, so a resume never overwrites earlier logs."""
    segments = run_segments(run_dir)
    if not segments:
        return Path(run_dir) / RUN_FILENAME
    stem, suffix = Path(RUN_FILENAME).stem, Path(RUN_FILENAME).suffix
    return Path(run_dir) / f"{stem}.{len(segments)}{suffix}"


def read_run_scalars(paths: list[Path]) -> dict[str, list[tuple[int, float]]]:
    """Scalars of several segments merged into one curve per tag, sorted by step.

    A resumed segment starts at its checkpoint's iteration; what a killed segment logged past that
    checkpoint was trained again, so the later segment's values replace it (each iteration once).
    """
    merged: dict[str, list[tuple[int, float]]] = defaultdict(list)
    for path in paths:
        curves = read_scalars(path)
        start = _first_iteration(curves)
        for tag in list(merged):
            if not _against_time(tag):
                merged[tag] = [point for point in merged[tag] if point[0] < start]
        for tag, points in curves.items():
            merged[tag].extend(points)
    return {tag: sorted(points, key=lambda p: p[0]) for tag, points in merged.items()}


def _against_time(tag: str) -> bool:
    # rsl-rl logs ".../time" tags against seconds elapsed in the segment, not against the iteration.
    return tag.endswith("/time")


def _first_iteration(curves: dict[str, list[tuple[int, float]]]) -> float:
    steps = [points[0][0] for tag, points in curves.items() if points and not _against_time(tag)]
    return min(steps, default=math.inf)
