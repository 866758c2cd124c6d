"""What the FMUs of this process log: the newest messages per instance, and a sink.

Every FMU instance, FMI 2.0 or 3.0, logs into the one ``FmuMessages`` of the process
(``fmu_logger()``; the callbacks that reach it are bound in ``native``). It keeps the
newest ``LOG_TAIL`` messages per instance, so an FMU that logs at every step does not
fill the memory; the newest discard, error or fatal message is what a failed call's
error quotes (``last_problem``), in one line.
"""
from __future__ import annotations

import ast
import collections
import logging
import re
from typing import Callable, Deque, Dict, List, Optional, Tuple

from .model import Status

__all__ = ["FmuMessages", "LOG_TAIL", "fmu_logger", "fmu_messages", "one_line"]

log = logging.getLogger(__name__)

#: messages kept per instance (the newest); older ones are only logged
LOG_TAIL = 200

# pythonfmu's wrapping of a Python exception: ``[call] ...`` and, on the next line,
# the exception (``Error('text')``) or only its text (``'text'``)
_PY_EXC = re.compile(r"^Fatal py exception encountered: \[[^\]]*\][^\n]*\n(.*)$", re.S)
_EXC = re.compile(r"^(\w+)\((.*)\)$", re.S)


def one_line(text: str) -> str:
    """``text`` with its lines joined by ``; `` (an FMU's message in an error, a
    ``reason``: one line)."""
    return "; ".join(line.strip() for line in text.splitlines() if line.strip())


def _unwrapped(text: str) -> str:
    """An FMU's message without pythonfmu's wrapping of a Python exception."""
    m = _PY_EXC.match(text)
    if not m:
        return text
    body = m.group(1).strip()
    exc = _EXC.match(body)
    try:
        if exc:
            return f"{exc.group(1)}: {ast.literal_eval(exc.group(2))}"
        value = ast.literal_eval(body)
        return value if isinstance(value, str) else text
    except (ValueError, SyntaxError):
        return text


class FmuMessages:
    """The newest ``LOG_TAIL`` messages of each FMU instance, by instance name."""

    def __init__(self) -> None:
        self.messages: Dict[str, Deque[Tuple[int, str]]] = {}
        #: where every message also goes (``running.job``: the output folder's log)
        self.sink: Optional[Callable[[str], None]] = None

    def record(self, env, name, status, category, message) -> None:
        """Keep one message (the arguments of FMI's logger, the message formatted)."""
        inst = name.decode("utf-8", "replace") if name else "?"
        text = message.decode("utf-8", "replace") if message else ""
        tail = self.messages.get(inst)
        if tail is None:
            tail = self.messages[inst] = collections.deque(maxlen=LOG_TAIL)
        tail.append((status, text))
        if self.sink is not None:
            self.sink(f"[{Status.label(status)}] {inst}: {text}\n")
        # discard and worse become the error the master raises: log them quietly
        level = logging.WARNING if status == Status.WARNING else logging.DEBUG
        log.log(level, "[%s] %s: %s", Status.label(status), inst, text)

    def forget(self, inst: str) -> None:
        self.messages.pop(inst, None)

    def last_problem(self, inst: str) -> str:
        """The newest discard/error/fatal message of ``inst`` in one line, without
        pythonfmu's wrapping (``Fatal py exception encountered: [call] ...\\nError('text')``
        or ``...\\n'text'``)."""
        for status, text in reversed(self.messages.get(inst, ())):
            if status >= Status.DISCARD:
                return one_line(_unwrapped(text.strip()))
        return ""


_MESSAGES = FmuMessages()


def fmu_logger() -> FmuMessages:
    """The one store every FMU instance of this process logs into."""
    return _MESSAGES


def fmu_messages(instance: str) -> List[Tuple[int, str]]:
    """The newest messages (at most ``LOG_TAIL``) an FMU instance logged: (status, text)."""
    return list(_MESSAGES.messages.get(instance, ()))
