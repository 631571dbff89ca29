"""Run a command on a pseudo-terminal of a given size and collect what it wrote."""

from __future__ import annotations

import fcntl
import os
import pty
import select
import struct
import termios
import time


def run_in_pty(command: list[str], columns: int = 80, rows: int = 24,
               timeout: float = 180.0) -> tuple[int, str]:
    """Run ``command`` with stdin, stdout and stderr on a pseudo-terminal of ``columns`` x
    ``rows``; returns ``(exit code, everything written, decoded)``."""
    pid, fd = pty.fork()
    if pid == 0:  # the child: its terminal is the pty
        try:
            os.execvp(command[0], command)
        finally:
            os._exit(127)
    fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", rows, columns, 0, 0))
    chunks, deadline, status = [], time.monotonic() + timeout, None
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.5)
        if not ready:
            finished, code = os.waitpid(pid, os.WNOHANG)
            if finished:
                status = code
                break
            continue
        try:
            data = os.read(fd, 65536)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    else:
        os.kill(pid, 9)
    if status is None:
        _, status = os.waitpid(pid, 0)
    os.close(fd)
    return os.waitstatus_to_exitcode(status), b"".join(chunks).decode("utf-8", "replace")


def screen_lines(text: str) -> list[str]:
    """Every stretch of output between carriage returns and newlines (each a rewrite of a
    terminal line), without empty ones."""
    return [part for part in text.replace("\r\n", "\n").replace("\r", "\n").split("\n") if part]
