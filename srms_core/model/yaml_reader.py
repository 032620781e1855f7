"""Bounded YAML reading: the one reader of parameter and measurement files.

A file is refused with a ValueError naming it (and the parameter path where one is to
blame), before any expansion or deep recursion can happen, when it

- is not a regular readable file of at most :data:`MAX_BYTES` (streams such as
  /dev/zero are read only that far);
- is not UTF-8 text (binary, UTF-16/32, undecodable bytes);
- uses YAML anchors or aliases (``&a``, ``*a``: the "billion laughs" expansion),
  nests deeper than :data:`MAX_DEPTH`, has a list or mapping of more than
  :data:`MAX_ITEMS` entries, a scalar longer than :data:`MAX_SCALAR` characters,
  more than one document, or is not valid YAML;
- holds an integer beyond the range of a float.

The structure is checked on the parser's event stream (libyaml when available), and
only then built with the safe constructor.  Error messages quote at most
:data:`EXCERPT` characters of a value (:func:`excerpt`).
"""
from __future__ import annotations

import errno
import json
import os
import re
import stat
import sys

import yaml

__all__ = ["load_yaml", "load_json", "read_bounded", "read_bounded_text", "check_output_path", "excerpt", "MAX_BYTES", "MAX_DEPTH", "MAX_ITEMS", "MAX_SCALAR", "EXCERPT"]

MAX_BYTES = 256 * 1024
MAX_DEPTH = 32
MAX_ITEMS = 10_000
MAX_SCALAR = 4096
MAX_EVENTS = 200_000
EXCERPT = 40

_BaseLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
SEXAGESIMAL_TAG = "tag:srms,2024:sexagesimal"
#: YAML 1.1 base-60 numbers (``1:30`` = 90, ``1:30.5`` = 90.5): PyYAML reads them as
#: numbers, the ROS 2 parameter parser (YAML 1.2 rules) as strings
_SEXAGESIMAL = re.compile(r"^[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?$")


class Sexagesimal(str):
    """A plain scalar that YAML 1.1 would read as a base-60 number (refused by :func:`load_yaml`)."""


class _Loader(_BaseLoader):  # type: ignore[misc,valid-type]
    """The safe loader with YAML 1.1's base-60 numbers set apart (:class:`Sexagesimal`)."""


_Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag not in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")]
    + [(SEXAGESIMAL_TAG, _SEXAGESIMAL)] * (k is not None and k in "+-0123456789")
    + [(tag, rx) for tag, rx in v if tag in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")]
    for k, v in _BaseLoader.yaml_implicit_resolvers.items()}
_Loader.add_constructor(SEXAGESIMAL_TAG, lambda loader, node: Sexagesimal(loader.construct_scalar(node)))
_FLOAT_MAX = sys.float_info.max
_MAX_INT_DIGITS = 1000  # far beyond a float's 309; below int()'s own limit of 4300


def excerpt(value, limit: int = EXCERPT) -> str:
    """repr of ``value`` cut to about ``limit`` characters, without building the repr of
    a large container or string in full (``[1.0, 2.0, ... (1000000 items)]``)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**limit:
        return f"<integer of {len(str(abs(value))) if value.bit_length() < 14000 else 'many'} digits>"
    if isinstance(value, (str, bytes)):
        text = repr(value[: limit + 1])
        return text if len(value) <= limit else f"{text[:limit]}... ({len(value)} characters)"
    if isinstance(value, (list, tuple, dict, set, frozenset)) and not hasattr(value, "_fields"):
        items = [x for _, x in zip(range(8), value.items() if isinstance(value, dict) else value)]
        parts, used = [], 0
        for it in items:
            p = f"{excerpt(it[0], 12)}: {excerpt(it[1], 12)}" if isinstance(value, dict) else excerpt(it, 16)
            used += len(p) + 2
            if used > limit:
                break
            parts.append(p)
        open_, close = {dict: "{}", tuple: "()"}.get(type(value), "[]")
        more = "" if len(parts) == len(value) else f", ... ({len(value)} items)"
        return f"{open_}{', '.join(parts)}{more}{close}"
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def _not_regular(st) -> str:
    kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
            else "a character device" if stat.S_ISCHR(st.st_mode) else "a block device"
            if stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a file")
    return f"not a regular file ({kind})"


def read_bounded(path, what: str, max_bytes: int = MAX_BYTES) -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    The file is checked with ``os.stat`` before it is opened (a FIFO, device, socket or
    directory is refused, so that nothing can block or stream for ever), opened without
    blocking, checked again on the open descriptor, and read no further than
    ``max_bytes`` + 1 bytes (a file that grows meanwhile is refused too).  Every error is
    a ValueError ``'<what> <path>: <reason>'``."""
    try:
        name = os.fspath(path)
        st = os.stat(name)
    except OSError as e:
        raise ValueError(f"{what} {path!s}: {e.strerror}") from None
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what} {excerpt(str(path))}: not a file name ({e})") from None
    limit = f"larger than {_size(max_bytes)}"
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{what} {path!s}: {_not_regular(st)}")
    if st.st_size > max_bytes:
        raise ValueError(f"{what} {path!s}: {limit} ({st.st_size} bytes)")
    try:
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as e:
        raise ValueError(f"{what} {path!s}: {e.strerror}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):  # replaced between the two looks
            raise ValueError(f"{what} {path!s}: {_not_regular(st)}")
        chunks, total = [], 0
        while total <= max_bytes:
            try:
                b = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            except OSError as e:
                if e.errno == errno.EISDIR:
                    raise ValueError(f"{what} {path!s}: is a directory") from None
                raise ValueError(f"{what} {path!s}: {e.strerror}") from None
            if not b:
                break
            chunks.append(b)
            total += len(b)
        if total > max_bytes:
            raise ValueError(f"{what} {path!s}: {limit} (it grew while being read)")
        return b"".join(chunks)
    finally:
        os.close(fd)


def check_output_path(path, what: str, resumable: bool = False) -> None:
    """Refuse, before any work, an output path that cannot take the file: a folder, a
    FIFO or a socket (opening one for writing blocks until a reader comes: use ``-`` for
    stdout), a path in a folder that does not exist.  ``-`` and character devices
    (``/dev/null``) are taken, except for a ``resumable`` output (continued from its
    bytes and a record beside it: a regular file only).  ValueError ``'<what> <path>: <reason>'``."""
    if path is None or path == "-":
        return
    try:
        st = os.stat(os.fspath(path))
    except FileNotFoundError:
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise ValueError(f"{what} {path!s}: no such folder {folder}") from None
        return
    except OSError as e:
        raise ValueError(f"{what} {path!s}: {e.strerror}") from None
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what} {excerpt(str(path))}: not a file name ({e})") from None
    if stat.S_ISREG(st.st_mode) or (stat.S_ISCHR(st.st_mode) and not resumable):
        return
    hint = "; use - for stdout" if stat.S_ISFIFO(st.st_mode) and not resumable else \
        "; a resumable output must be a regular file" if resumable and not stat.S_ISDIR(st.st_mode) else ""
    raise ValueError(f"{what} {path!s}: {_not_regular(st)}{hint}")


def _size(n: int) -> str:
    return f"{n // (1 << 20)} MiB" if n >= 1 << 20 and n % (1 << 20) == 0 else \
        f"{n // 1024} KiB" if n % 1024 == 0 else f"{n} bytes"


def read_bounded_text(path, what: str, max_bytes: int = MAX_BYTES, kind: str = "text") -> str:
    """The UTF-8 text of the regular file ``path`` (:func:`read_bounded`): refused, with a
    ValueError naming the file, when it is not a regular file, larger than ``max_bytes``,
    UTF-16/32, binary (a NUL byte) or not UTF-8.  A UTF-8 byte-order mark is dropped.
    ``kind`` names what the text should be (``'YAML'``, ``'CSV'``) in the messages."""
    return _decode(read_bounded(path, what, max_bytes), path, what, kind)


def load_json(path, what: str, max_bytes: int = MAX_BYTES):
    """The parsed JSON of the regular file ``path``, bounded as :func:`load_yaml`: at most
    ``max_bytes``, UTF-8, nested at most :data:`MAX_DEPTH` levels (checked on the text
    before parsing, so a deep document cannot reach the recursion limit), no
    ``NaN``/``Infinity`` tokens.  ValueError ``'<what> <path>: <reason>'``."""
    text = read_bounded_text(path, what, max_bytes, "JSON")
    depth = _json_depth(text)
    if depth > MAX_DEPTH:
        raise ValueError(f"{what} {path!s}: nested deeper than {MAX_DEPTH} levels")

    def constant(name):
        raise ValueError(f"{what} {path!s}: {name} is not JSON (non-finite numbers are not allowed)")

    def integer(digits):  # int() refuses more than 4300 digits with a message naming nothing
        if len(digits) > _MAX_INT_DIGITS:
            raise ValueError(f"{what} {path!s}: an integer of {len(digits)} digits is beyond the range of a "
                             f"float (|x| <= {_FLOAT_MAX:.4g})")
        return int(digits)
    try:
        doc = json.loads(text, parse_constant=constant, parse_int=integer)
    except json.JSONDecodeError as e:
        raise ValueError(f"{what} {path!s}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") \
            from None
    except RecursionError:  # not reachable within MAX_DEPTH; kept as a last guard
        raise ValueError(f"{what} {path!s}: nested too deeply") from None
    _check_numbers(doc, path, what)  # an integer beyond a float, named by its path
    return doc


_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_JSON_BRACKETS = re.compile(r"[\[\]{}]")


def _json_depth(text: str) -> int:
    """Deepest nesting of brackets outside strings (an upper bound for invalid JSON)."""
    depth = deepest = 0
    for m in _JSON_BRACKETS.finditer(_JSON_STRING.sub("", text)):
        depth += 1 if m.group() in "[{" else -1
        deepest = max(deepest, depth)
    return deepest


def _decode(data: bytes, path, what: str, kind: str = "YAML") -> str:
    for bom, name in ((b"\x00\x00\xfe\xff", "UTF-32"), (b"\xff\xfe\x00\x00", "UTF-32"),
                      (b"\xfe\xff", "UTF-16"), (b"\xff\xfe", "UTF-16")):
        if data.startswith(bom):
            raise ValueError(f"{what} {path!s}: {name} text; save it as UTF-8")
    nul = data.find(b"\x00")
    if nul >= 0:
        raise ValueError(f"{what} {path!s}: a binary file, not {kind} text (NUL byte at offset {nul})")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise ValueError(f"{what} {path!s}: not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start})") \
            from None


def _where(event) -> str:
    m = getattr(event, "start_mark", None)
    return f" (line {m.line + 1}, column {m.column + 1})" if m is not None else ""


def _check_events(text: str, path, what: str) -> None:
    """Refuse anchors, aliases, deep nesting, long containers and scalars on the event stream."""
    sizes: list[int] = []
    docs = events = 0
    for ev in yaml.parse(text, Loader=_Loader):
        events += 1
        if events > MAX_EVENTS:
            raise ValueError(f"{what} {path!s}: more than {MAX_EVENTS} YAML nodes")
        if isinstance(ev, yaml.DocumentStartEvent):
            docs += 1
            if docs > 1:
                raise ValueError(f"{what} {path!s}: more than one YAML document{_where(ev)}")
            continue
        if isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            sizes.pop()
            continue
        if not isinstance(ev, yaml.NodeEvent):
            continue
        if isinstance(ev, yaml.AliasEvent):
            raise ValueError(f"{what} {path!s}: YAML aliases (*{excerpt(ev.anchor, 20)[1:-1]}) are not "
                             f"allowed{_where(ev)}")
        if ev.anchor is not None:
            raise ValueError(f"{what} {path!s}: YAML anchors (&{excerpt(ev.anchor, 20)[1:-1]}) are not "
                             f"allowed{_where(ev)}")
        if sizes:
            sizes[-1] += 1
            if sizes[-1] > 2 * MAX_ITEMS:
                raise ValueError(f"{what} {path!s}: a list or mapping with more than {MAX_ITEMS} "
                                 f"entries{_where(ev)}")
        if isinstance(ev, yaml.ScalarEvent) and len(ev.value) > MAX_SCALAR:
            raise ValueError(f"{what} {path!s}: a value longer than {MAX_SCALAR} characters{_where(ev)}")
        if isinstance(ev, yaml.CollectionStartEvent):
            # one counter per open container, refused above 2 MAX_ITEMS: a mapping counts
            # its keys and values (2 per entry), a list starts at MAX_ITEMS
            sizes.append(0 if isinstance(ev, yaml.MappingStartEvent) else MAX_ITEMS)
            if len(sizes) > MAX_DEPTH:
                raise ValueError(f"{what} {path!s}: nested deeper than {MAX_DEPTH} levels{_where(ev)}")


def _label(parts: list) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    for wrapper in ("ros__parameters.",):
        i = out.find(wrapper)
        if i >= 0:
            out = out[i + len(wrapper):]
    return out


def _check_numbers(doc, path, what: str) -> None:
    """Integers beyond the range of a float, and YAML 1.1 base-60 numbers, are an error
    naming where they are."""
    stack = [(doc, [])]
    while stack:
        node, parts = stack.pop()
        if isinstance(node, dict):
            stack.extend((v, parts + [k if isinstance(k, (str, int)) else excerpt(k, 20)]) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, parts + [i]) for i, v in enumerate(node))
        elif isinstance(node, Sexagesimal):
            raise ValueError(f"{what} {path!s}: {_label(parts) or 'value'}: {excerpt(str(node))} is a YAML 1.1 "
                             "base-60 number, which the ROS 2 parameter parser reads as a string: write it in "
                             "decimal (or quote it if a string is meant)")
        elif isinstance(node, int) and not isinstance(node, bool) and abs(node) > _FLOAT_MAX:
            raise ValueError(f"{what} {path!s}: {_label(parts) or 'value'}: {excerpt(node)} is beyond the "
                             f"range of a float (|x| <= {_FLOAT_MAX:.4g})")


def load_yaml(path, what: str = "params file"):
    """The parsed YAML of ``path`` within the bounds of this module.

    Parameters
    ----------
    path : str or path-like
    what : str
        Start of every error message (``'params file'``, ``'measurement file'``).

    Returns
    -------
    object
        The document (None for an empty file).

    Raises
    ------
    ValueError
        One line naming the file and what is wrong (module docstring).
    """
    text = read_bounded_text(path, what, MAX_BYTES, "YAML")
    try:
        _check_events(text, path, what)
        doc = yaml.load(text, Loader=_Loader)  # noqa: S506 -- a safe loader
    except yaml.YAMLError as e:
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ValueError(f"{what} {path!s}: not valid YAML ({excerpt(problem, 120)[1:-1]}{where})") from None
    except RecursionError:  # not reachable within MAX_DEPTH; kept as a last guard
        raise ValueError(f"{what} {path!s}: nested too deeply") from None
    _check_numbers(doc, path, what)
    return doc
