"""Parse the HIERARCHY section of a BVH file: joints, offsets, channels and end sites, strictly.

Its one-line errors ("bvh: ...") are the parser's; tasks.motion.bvh reads the MOTION section and
builds the `Bvh` record from what this parser found.
"""

from __future__ import annotations

import re

from spinup.errors import InputError, shown

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_BY_LOWER = {c.lower(): c for c in CHANNEL_NAMES}
_TOKEN_RE = re.compile(r"[{}]|[^\s{}]+")
MAX_DEPTH = 200  # joints nested deeper than this are refused (the parser recurses once per level)


def quote(s: str, limit: int = 40) -> str:
    """Quote a piece of the file for a one-line message: printable, short (the one echo helper)."""
    return shown(s, limit)


def bvh_error(msg: str) -> InputError:
    """Make the InputError for a BVH problem: "bvh: " and `msg` on one line."""
    return InputError("bvh: " + " ".join(msg.split()))


class Cursor:
    """Token reader over the lines of the HIERARCHY; ``line`` is the 1-based line of the last token read."""

    def __init__(self, lines: list[str]):
        self.lines = lines
        self.li = -1  # index of the line the pending tokens come from
        self.pending: list[str] = []
        self.pos = 0
        self.line = 0
        self.cut_mid_token = False  # the text ends without whitespace: its last token may be cut short

    def _fill(self) -> bool:
        while self.pos >= len(self.pending):
            if self.li + 1 >= len(self.lines):
                return False
            self.li += 1
            self.pending = _TOKEN_RE.findall(self.lines[self.li])
            self.pos = 0
        return True

    def peek(self) -> str | None:
        return self.pending[self.pos] if self._fill() else None

    def next(self) -> str | None:
        tok = self.peek()
        if tok is not None:
            self.pos += 1
            self.line = self.li + 1
        return tok

    def rest_of_line(self) -> list[str]:
        """Tokens left on the line of the last token read (consumed)."""
        out = self.pending[self.pos:]
        self.pos = len(self.pending)
        return out

    def at_end(self) -> bool:
        return self.peek() is None


def decode_text(data: bytes | str) -> str:
    """Decode a BVH file's bytes as text (UTF-8, else Latin-1); refuse binary data."""
    if isinstance(data, str):
        text = data
    else:
        if b"\0" in data[:4096]:
            raise bvh_error(f"not a BVH file: binary data (starts with {data[:8]!r}), expected text starting with 'HIERARCHY'")
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            text = data.decode("latin-1")
    return text.lstrip("\ufeff")


class HierarchyParser:
    """Recursive-descent parser of the HIERARCHY section."""

    def __init__(self, cur: Cursor):
        self.cur = cur
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[tuple[float, float, float]] = []
        self.channels: list[tuple[str, ...]] = []
        self.end_parents: list[int] = []
        self.end_offsets: list[tuple[float, float, float]] = []
        self.seen: dict[str, int] = {}
        self.stack: list[str] = []  # what each open '{' belongs to, for truncation messages
        self.depth = 0

    # -- helpers
    def truncated(self) -> InputError:
        where = f" (unclosed '{{' of {self.stack[-1]})" if self.stack else ""
        return bvh_error(f"file ends inside the HIERARCHY{where}")

    def bad(self, msg: str) -> InputError:
        """An error at the last token read; a file cut in the middle of that token is reported as truncated."""
        if self.cur.at_end() and self.cur.cut_mid_token:
            return self.truncated()
        return bvh_error(f"line {self.cur.line}: {msg}")

    def take(self) -> str:
        tok = self.cur.next()
        if tok is None:
            raise self.truncated()
        return tok

    def number(self, ctx: str) -> float:
        tok = self.take()
        try:
            v = float(tok)
        except ValueError:
            raise self.bad(f"'{quote(tok)}' in {ctx} is not a number") from None
        if v != v or v in (float("inf"), float("-inf")):
            raise self.bad(f"{ctx} has non-finite value '{quote(tok)}'")
        return v

    def offset(self, ctx: str) -> tuple[float, float, float]:
        c = f"OFFSET of {ctx}"
        return (self.number(c), self.number(c), self.number(c))

    def open_brace(self, ctx: str) -> None:
        tok = self.take()
        if tok != "{":
            raise self.bad(f"expected '{{' after {ctx}, found '{quote(tok)}'")
        self.stack.append(ctx)

    def channel_list(self, ctx: str) -> tuple[str, ...]:
        tok = self.take()
        try:
            n = int(tok)
        except ValueError:
            raise self.bad(f"CHANNELS count '{quote(tok)}' of {ctx} is not an integer") from None
        if not 0 <= n <= 6:
            raise self.bad(f"CHANNELS {n} in {ctx}, expected 0 to 6 channels")
        out: list[str] = []
        for _ in range(n):
            t = self.take()
            c = _CHANNEL_BY_LOWER.get(t.lower())
            if c is None:
                raise self.bad(f"unknown channel '{quote(t)}' in {ctx} (CHANNELS {n}), expected one of {' '.join(CHANNEL_NAMES)}")
            if c in out:
                raise self.bad(f"channel {c} listed twice in {ctx}")
            out.append(c)
        return tuple(out)

    # -- grammar
    def joint(self, parent: int, keyword: str) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise bvh_error(f"line {self.cur.line}: joints nested more than {MAX_DEPTH} levels deep")
        try:
            self._joint(parent, keyword)
        finally:
            self.depth -= 1

    def _joint(self, parent: int, keyword: str) -> None:
        cur = self.cur
        kw_line = cur.line
        name_toks: list[str] = []
        while cur.pos < len(cur.pending) and cur.pending[cur.pos] != "{":
            name_toks.append(cur.pending[cur.pos])
            cur.pos += 1
        name = " ".join(name_toks)
        if not name:
            if cur.at_end():
                raise self.truncated()
            raise bvh_error(f"line {kw_line}: {keyword} without a name")
        if name in self.seen:
            if cur.at_end() and cur.cut_mid_token:
                raise self.truncated()
            raise bvh_error(f"line {kw_line}: duplicate joint name '{quote(name)}' (first defined on line {self.seen[name]})")
        self.seen[name] = kw_line
        ctx = f"joint {quote(name)}"
        self.open_brace(ctx)
        j = len(self.names)
        self.names.append(name)
        self.parents.append(parent)
        self.offsets.append((0.0, 0.0, 0.0))
        self.channels.append(())
        has_offset = has_channels = has_children = False
        while True:
            tok = self.take()
            up = tok.upper()
            if up == "OFFSET":
                if has_offset:
                    raise self.bad(f"second OFFSET in {ctx}")
                self.offsets[j] = self.offset(ctx)
                has_offset = True
            elif up == "CHANNELS":
                if has_channels:
                    raise self.bad(f"second CHANNELS in {ctx}")
                if has_children:
                    raise self.bad(f"CHANNELS of {ctx} after its children, expected them before")
                self.channels[j] = self.channel_list(ctx)
                has_channels = True
            elif up in ("JOINT", "END", "}"):
                if not has_offset:
                    raise self.bad(f"{ctx} has no OFFSET before '{quote(tok)}'")
                if up == "JOINT":
                    has_children = True
                    self.joint(j, "JOINT")
                elif up == "END":
                    has_children = True
                    self.end_site(j, name)
                else:
                    self.stack.pop()
                    return
            else:
                raise self.bad(f"unexpected '{quote(tok)}' in {ctx}, expected OFFSET, CHANNELS, JOINT, End Site or '}}'")

    def end_site(self, j: int, name: str) -> None:
        if (self.cur.peek() or "").upper() == "SITE":
            self.cur.next()
        ctx = f"End Site of joint {quote(name)}"
        self.open_brace(ctx)
        kw = self.take()
        if kw.upper() != "OFFSET":
            raise self.bad(f"expected OFFSET in {ctx}, found '{quote(kw)}'")
        off = self.offset(ctx)
        close = self.take()
        if close != "}":
            raise self.bad(f"expected '}}' closing {ctx}, found '{quote(close)}'")
        self.stack.pop()
        self.end_parents.append(j)
        self.end_offsets.append(off)
