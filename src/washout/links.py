"""Endpoints of the real-time loop: where telemetry comes from and where commands go.

Inputs (:func:`open_input`): ``udp://HOST:PORT`` (bind there and receive datagrams; use
``0.0.0.0`` to accept from other machines), ``-`` (standard input, one packet per line) or a
file path (one packet per line, replayed at the pace of its own time stamps, or one line per
tick when the format has none). Outputs (:func:`open_output`): ``udp://HOST:PORT`` (one
datagram per command), ``serial:///dev/ttyUSB0?baud=115200`` (pyserial; any pyserial URL after
``serial://``, e.g. ``serial://loop://`` for a loop-back test) or ``-`` (standard output).

Every input has ``poll(now) -> [(payload, arrival), ...]`` (what has arrived, never blocking),
``wait(timeout)`` (block until something may have arrived or ``timeout`` s passed) and ``eof``
(the source ended; UDP never ends). Every output has ``write(bytes)`` and ``close()``.
"""

from __future__ import annotations

import collections
import select
import socket
import sys
import threading
import time
from urllib.parse import parse_qs, urlsplit

from washout.errors import WashoutError

__all__ = ["LinkError", "open_input", "open_output", "parse_udp", "UdpInput", "UdpOutput"]

#: Largest datagram read (F1's motion packet is 1464 bytes; X-Plane with many rows more).
MAX_DATAGRAM = 65535
#: Longest line read from a file or a stream (bytes; a telemetry line is about a hundred). A
#: longer one (``/dev/zero``, a binary file) is handed on as one bad payload, its bytes dropped
#: as they are read up to its newline, so memory stays bounded.
MAX_LINE = 65536
#: The payload an over-long line becomes: no format parses it.
TOO_LONG = b"\0line longer than 64 kB"


def _bounded_lines(fh):
    """The non-blank lines of the binary file ``fh``, each at most :data:`MAX_LINE` bytes: an
    over-long line is :data:`TOO_LONG`, the rest of it skipped."""
    while True:
        line = fh.readline(MAX_LINE + 1)
        if not line:
            return
        if len(line) > MAX_LINE and not line.endswith(b"\n"):
            yield TOO_LONG
            while line and not line.endswith(b"\n"):
                line = fh.readline(MAX_LINE + 1)
        elif line.strip():
            yield line


class LinkError(WashoutError, ValueError):
    """An endpoint that cannot be parsed or opened."""


def parse_udp(spec: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` -> ``(host, port)``, or LinkError naming the problem."""
    u = urlsplit(spec)
    try:
        port = u.port
    except ValueError:
        port = None
    if u.scheme != "udp" or not u.hostname or port is None:
        raise LinkError(f"{spec!r}: expected udp://HOST:PORT (e.g. udp://127.0.0.1:5300)")
    return u.hostname, port


class UdpInput:
    """Receive datagrams on ``(host, port)`` (bound; non-blocking)."""

    eof = False

    def __init__(self, host: str, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"udp://{host}:{port}: cannot listen there ({exc.strerror})") from None
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()

    def poll(self, now: float):
        out = []
        while True:
            try:
                data = self.sock.recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:  # e.g. ICMP errors surfaced on some systems: nothing to read
                return out
            out.append((data, now))

    def wait(self, timeout: float) -> None:
        if timeout > 0:
            try:
                select.select([self.sock], [], [], timeout)
            except InterruptedError:
                pass

    def close(self) -> None:
        self.sock.close()


class StreamInput:
    """Lines from a binary stream (standard input), read by a thread as they arrive.

    Lines that carry a time (``time_of(line)``, as for :class:`FileInput`) are released at the
    pace of their time stamps, so a recorded file piped in plays back in real time while a live
    producer (whose stamps keep pace with the clock) is not delayed; lines without one are
    released as they arrive.
    """

    def __init__(self, stream, clock=time.monotonic, *, time_of=None, speed: float = 1.0,
                 owned: bool = False):
        self._owned = owned  # close the stream with the input (a FIFO we opened)
        self._q = collections.deque()
        self._clock = clock
        self._ready = threading.Event()
        self._time_of = time_of or (lambda line: None)
        self.speed = float(speed)
        self._t0 = None
        self._start = None
        self.eof = False
        self._done = False
        self._first = True
        self._stream = stream
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        try:
            for line in _bounded_lines(self._stream):
                self._q.append((line, self._clock()))
                self._ready.set()
        except (OSError, ValueError):
            pass
        self._done = True
        self._ready.set()

    def poll(self, now: float):
        if self._start is None:
            self._start = now
        out = []
        while self._q:
            line, arrival = self._q[0]
            t = self._time_of(line)
            if t is not None:
                if self._t0 is None:
                    self._t0 = t - (now - self._start) * self.speed
                if now - self._start < (t - self._t0) / self.speed:
                    break
            self._q.popleft()
            out.append((line, max(arrival, now) if t is not None else arrival))
            if self._first:  # a header line may set how the next ones read: alone
                self._first = False
                break
        if self._done and not self._q:
            self.eof = True
        self._ready.clear()
        return out

    def wait(self, timeout: float) -> None:
        if timeout > 0 and not self._q:
            self._ready.wait(timeout)
        elif timeout > 0:
            time.sleep(timeout)

    def close(self) -> None:
        if self._owned and self._done:  # (a reader still blocked holds the stream's lock:
            self._stream.close()  # leave it to the end of the process)


class FileInput:
    """Lines of a file, released at the pace of their own time stamps.

    ``time_of(line) -> float | None`` reads a line's time (None: the line has none, or cannot
    be read). Lines with a time are released when ``now - start >= (t - t0) / speed``; lines
    without one are released one per :meth:`poll` (one per tick of the loop).
    """

    def __init__(self, path: str, time_of, *, speed: float = 1.0):
        try:
            self._fh = open(path, "rb")  # noqa: SIM115 - closed by close()
        except OSError as exc:
            raise LinkError(f"{path}: cannot read ({exc.strerror})") from None
        self._time_of = time_of
        self.speed = float(speed)
        self._pending = None
        self._t0 = None
        self._start = None
        self.eof = False
        self._lines = _bounded_lines(self._fh)

    def _next(self):
        return next(self._lines, None)

    def poll(self, now: float):
        if self._start is None:
            self._start = now
        out = []
        while not self.eof:
            if self._pending is None:
                self._pending = self._next()
                if self._pending is None:
                    self.eof = True
                    break
            t = self._time_of(self._pending)
            if t is not None:
                if self._t0 is None:
                    self._t0 = t - (now - self._start) * self.speed
                if now - self._start < (t - self._t0) / self.speed:
                    break
            out.append((self._pending, now))
            self._pending = None
            if t is None:
                break
        return out

    def wait(self, timeout: float) -> None:
        if timeout > 0:
            time.sleep(timeout)

    def close(self) -> None:
        self._fh.close()


def open_input(spec: str, *, time_of=None, speed: float = 1.0):
    """An input endpoint for ``spec`` (see the module docstring)."""
    if spec.startswith("udp:"):
        return UdpInput(*parse_udp(spec))
    if spec == "-":
        return StreamInput(sys.stdin.buffer, time_of=time_of, speed=speed)
    if "://" in spec:
        raise LinkError(f"--input {spec!r}: expected udp://HOST:PORT, - or a file")
    if _is_stream(spec):  # a FIFO or a device: read by a thread, as standard input, so that
        try:  # a read waiting for the writer never holds up the loop
            fh = open(spec, "rb")  # noqa: SIM115 - lives as long as the process reads it
        except OSError as exc:
            raise LinkError(f"{spec}: cannot read ({exc.strerror})") from None
        return StreamInput(fh, time_of=time_of, speed=speed, owned=True)
    return FileInput(spec, time_of or (lambda line: None), speed=speed)


def _is_stream(path: str) -> bool:
    """Whether ``path`` exists and is neither a regular file nor a folder (a FIFO, a device,
    a socket): reading it may block."""
    import os
    import stat

    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


class UdpOutput:
    """Send each write as one datagram to ``(host, port)``."""

    def __init__(self, host: str, port: int):
        # resolved once (sendto with a host name looks it up at every tick) and here, so that
        # a bad name is one error before the loop starts, not an exception in it
        try:
            infos = socket.getaddrinfo(host, port, 0, socket.SOCK_DGRAM)
        except (socket.gaierror, UnicodeError) as exc:
            why = getattr(exc, "strerror", None) or exc
            raise LinkError(f"udp://{host}:{port}: cannot resolve {host!r} ({why})") from None
        family, _, _, _, self.target = infos[0]
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        if family == socket.AF_INET:  # a rig may listen on the LAN's broadcast address
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        self.sock.setblocking(False)

    def write(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.target)
        except (BlockingIOError, ConnectionRefusedError, InterruptedError):
            pass  # nobody listening, or a full buffer: the next tick sends a fresher command

    def close(self) -> None:
        self.sock.close()


class StdoutOutput:
    """Write to standard output, flushed per command."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stdout.buffer

    def write(self, data: bytes) -> None:
        self.stream.write(data)
        self.stream.flush()

    def close(self) -> None:
        try:
            self.stream.flush()
        except (BrokenPipeError, ValueError):
            pass


class SerialOutput:
    """A serial port through pyserial: ``serial:///dev/ttyUSB0?baud=115200``.

    ``write_timeout`` (s, default 0): how long a write may block; 0 never blocks the loop, and
    a frame the port cannot take at once is dropped (the next tick's is fresher). Choose a baud
    rate that carries a frame per tick: 10 bits a byte, so 16 bytes at 1 kHz need 160 000 baud.
    """

    def __init__(self, spec: str):
        rest = spec[len("serial://"):]
        port, _, query = rest.partition("?")
        q = parse_qs(query)
        unknown = sorted(set(q) - {"baud", "write_timeout"})
        if unknown:
            raise LinkError(f"{spec!r}: unknown option {unknown[0]!r} (expected baud, "
                            f"write_timeout)")
        try:
            baud = int(q.get("baud", ["115200"])[0])
        except ValueError:
            raise LinkError(f"{spec!r}: baud must be an integer") from None
        try:
            wto = float(q.get("write_timeout", ["0"])[0])
        except ValueError:
            raise LinkError(f"{spec!r}: write_timeout must be a number of seconds") from None
        if not port:
            raise LinkError(f"{spec!r}: expected serial:///dev/ttyX?baud=115200")
        try:
            import serial
        except ImportError:  # pragma: no cover - pyserial is a dependency
            raise LinkError("serial output needs pyserial (pip install pyserial)") from None
        try:
            self.port = serial.serial_for_url(port, baudrate=baud, timeout=0, write_timeout=wto)
        except (serial.SerialException, ValueError) as exc:
            raise LinkError(f"{spec!r}: cannot open ({exc})") from None

    def write(self, data: bytes) -> None:
        import serial

        try:
            self.port.write(data)
        except serial.SerialTimeoutException:
            pass  # the controller is behind: drop this command, the next one is fresher

    def close(self) -> None:
        self.port.close()


def open_output(spec: str):
    """An output endpoint for ``spec`` (see the module docstring)."""
    if spec == "-":
        return StdoutOutput()
    if spec.startswith("udp:"):
        return UdpOutput(*parse_udp(spec))
    if spec.startswith("serial://"):
        return SerialOutput(spec)
    raise LinkError(f"--output {spec!r}: expected udp://HOST:PORT, "
                    f"serial:///dev/ttyX?baud=115200 or -")
