"""Reading the files a user names, as untrusted input: regular files only, bounded in size.

Every file parameter of the project (a vehicle file, an aerodynamic model file, a thrust curve,
a scenario file, a fit database, and the same parameters of the FMUs) is read through
:func:`read_bytes` or :func:`read_text`, which

- open the path without blocking (``O_NONBLOCK``: a FIFO named as a vehicle file does not wait
  for a writer) and then refuse anything that is not a regular file (a FIFO, a device such as
  ``/dev/zero``, a folder, a socket), checked on the opened descriptor (``fstat``), so that a
  path swapped between a check and the open cannot slip through;
- refuse a file larger than its limit before reading it, and never read more than the limit
  (a file that grows while it is read is cut off and refused).

:func:`parse_json` turns JSON text into Python objects with a bound on the nesting depth
(deeply nested arrays would otherwise raise ``RecursionError`` inside the parser or in any code
that walks the result).

Errors are :class:`~flexvehicle.errors.InputError` with one line that names what the file is
(``vehicle file 'x.json'``) and why it is refused.
"""

from __future__ import annotations

import json
import math
import os
import stat

from .errors import InputError

MIB = 1024 * 1024

#: Size limit [bytes] of a JSON input file (vehicle, aerodynamic model set, scenario). Vehicle A's
#: file is 3 kB and a GANAM model set 10 kB; 16 MiB is a table of about 10^5 stations.
MAX_JSON_BYTES = 16 * MIB
#: Size limit [bytes] of a thrust curve file (CSV ``time_s,thrust_N`` or RASP ``.eng``).
MAX_THRUST_CURVE_BYTES = 16 * MIB
#: Deepest nesting of arrays and objects accepted in a JSON input (the project's formats need 5).
MAX_JSON_DEPTH = 64


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def regular_file_size(path: str | os.PathLike, what: str) -> int:
    """Size [bytes] of ``path`` after checking (without opening it) that it is a regular file.

    For callers that hand the path to a library which opens it itself; :func:`read_bytes` does
    the same check on the opened descriptor.
    """
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{what}: not found") from None
    except OSError as error:
        raise InputError(f"{what}: cannot be read: {error.strerror or error}") from None
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{what}: is {_kind(info.st_mode)}; only regular files are read")
    return info.st_size


def _limit_text(limit: int) -> str:
    return f"{limit / MIB:g} MiB" if limit >= MIB else f"{limit} bytes"


def _open_regular(path, what: str, missing: str) -> tuple[int, os.stat_result]:
    """A descriptor of a regular file, opened without blocking, and its ``fstat``."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        descriptor = os.open(path, flags)
    except FileNotFoundError:
        raise InputError(f"{what}{missing}") from None
    except IsADirectoryError:
        raise InputError(f"{what}: is a folder; only regular files are read") from None
    except OSError as error:
        raise InputError(f"{what}: cannot be read: {error.strerror or error}") from None
    try:
        info = os.fstat(descriptor)
        if not stat.S_ISREG(info.st_mode):
            raise InputError(f"{what}: is {_kind(info.st_mode)}; only regular files are read")
        # kept non-blocking: a "regular" file that blocks (/proc/kmsg) fails with EAGAIN
    except BaseException:
        os.close(descriptor)
        raise
    return descriptor, info


def open_text(path: str | os.PathLike, what: str, missing: str = ": not found", encoding: str = "utf-8",
              newline: str | None = None):
    """A text file object of a regular file (checked as :func:`read_bytes` does) and its size [bytes].

    For readers that stream a large file (the fit database) instead of reading it whole.
    """
    descriptor, info = _open_regular(path, what, missing)
    return os.fdopen(descriptor, "r", encoding=encoding, newline=newline), info.st_size


def read_bytes(path: str | os.PathLike, what: str, max_bytes: int, missing: str = ": not found") -> bytes:
    """The content of a regular file of at most ``max_bytes`` bytes.

    Parameters
    ----------
    path : path
        The file.
    what : str
        How the message names the file, e.g. ``"vehicle file 'v.json'"``.
    max_bytes : int
        Size limit [bytes].
    missing : str
        The end of the message for a file that does not exist (after ``what``).

    Raises
    ------
    InputError
        Missing, unreadable, not a regular file (FIFO, device, folder, ...), or larger than
        the limit.
    """
    descriptor, info = _open_regular(path, what, missing)
    try:
        if info.st_size > max_bytes:
            raise InputError(f"{what}: {_limit_text(info.st_size) if info.st_size < MIB else f'{info.st_size / MIB:.1f} MiB'} is larger than the limit of "
                             f"{_limit_text(max_bytes)}")
        chunks, total = [], 0
        while total <= max_bytes:
            chunk = os.read(descriptor, min(MIB, max_bytes + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > max_bytes:
            raise InputError(f"{what}: grew beyond the limit of {_limit_text(max_bytes)} while read")
        return b"".join(chunks)
    except BlockingIOError:
        raise InputError(f"{what}: cannot be read without waiting (not a plain file)") from None
    except OSError as error:
        raise InputError(f"{what}: cannot be read: {error.strerror or error}") from None
    finally:
        os.close(descriptor)


def read_text(path: str | os.PathLike, what: str, max_bytes: int, encoding: str = "utf-8",
              missing: str = ": not found") -> str:
    """:func:`read_bytes` decoded; undecodable bytes are an :class:`InputError` too."""
    data = read_bytes(path, what, max_bytes, missing)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as error:
        raise InputError(f"{what}: cannot be read as {encoding} text (byte {error.start})") from None


def json_depth(value) -> int:
    """Nesting depth of parsed JSON (a scalar is 0, ``[]`` is 1), without recursion."""
    deepest = 0
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children = item.values()
        elif isinstance(item, list):
            children = item
        else:
            continue
        deepest = max(deepest, depth)
        if deepest > MAX_JSON_DEPTH:
            return deepest
        stack.extend((child, depth + 1) for child in children)
    return deepest


class _LongInteger(Exception):
    """An integer literal longer than :data:`flexvehicle.limits.MAX_JSON_INTEGER_DIGITS` digits."""


def parse_json(text: str, what: str):
    """Parse JSON text; nesting deeper than :data:`MAX_JSON_DEPTH` is an :class:`InputError`.

    ``json.JSONDecodeError`` is passed on (callers word it with line and column).
    """
    from .limits import MAX_JSON_INTEGER_DIGITS

    def parse_int(digits: str) -> int:
        if len(digits.lstrip("-")) > MAX_JSON_INTEGER_DIGITS:
            raise _LongInteger(len(digits.lstrip("-")))
        return int(digits)

    try:
        content = json.loads(text, parse_int=parse_int)
    except RecursionError:
        raise InputError(f"{what}: nested more than {MAX_JSON_DEPTH} levels deep") from None
    except _LongInteger as error:
        raise InputError(f"{what}: an integer of {error.args[0]} digits, more than the "
                         f"{MAX_JSON_INTEGER_DIGITS} read (write a large number as a float, 1e40)") from None
    if json_depth(content) > MAX_JSON_DEPTH:
        raise InputError(f"{what}: nested more than {MAX_JSON_DEPTH} levels deep")
    return content


def available_memory_bytes() -> float:
    """Memory [bytes] this process can still allocate: the smaller of the system's available
    memory (``MemAvailable`` of ``/proc/meminfo``) and what the address-space limit
    (``RLIMIT_AS``) leaves above the current size; ``inf`` where neither is known."""
    available = math.inf
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    available = float(line.split()[1]) * 1024.0
                    break
    except (OSError, ValueError, IndexError):
        pass
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            with open("/proc/self/status", encoding="ascii") as handle:
                size = next(float(line.split()[1]) * 1024.0 for line in handle if line.startswith("VmSize:"))
            available = min(available, max(0.0, soft - size))
    except (ImportError, OSError, ValueError, IndexError, StopIteration):
        pass
    return available
