"""A small C lexer and cleaner for the C that :class:`casadi.CodeGenerator` writes.

CasADi's generated C does not compile under ``-Wall -Wextra -Werror``: some
parameters are never read and internal helpers keep external linkage.
:func:`clean_generated_c` fixes both without silencing a warning by a pragma
or a flag. The source is parsed, not pattern-matched: comments, string and
character literals and preprocessor lines are masked (:func:`mask_c`), and the
top-level definitions are found by brace matching (``extern "C" { ... }``
blocks are transparent).

The helpers here know C and CasADi's conventions (``CASADI_SYMBOL_EXPORT``),
nothing about what the Functions compute.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = [
    "C_KEYWORDS",
    "CFunction",
    "clean_generated_c",
    "exported_definitions",
    "function_bodies",
    "mask_c",
    "mutable_statics",
    "scan_functions",
]


@dataclass(frozen=True)
class CFunction:
    """A top-level C function definition (or prototype) found in a source.

    Indices are offsets into the source (and into its :func:`mask_c` mask).
    """

    name: str
    start: int  # start of the declaration (first token)
    name_pos: int
    params: tuple[str, ...]  # parameter names, "" where none could be read
    body_open: int  # index of "{" (-1 for a prototype)
    end: int  # index past "}" (or past ";")
    qualifiers: tuple[str, ...]


def mask_c(code: str) -> str:
    """Copy of ``code`` with comments, literals and preprocessor lines blanked.

    Every blanked character becomes a space (newlines stay), so indices into
    the mask are indices into ``code``.
    """
    out = list(code)
    n = len(code)
    i = 0
    line_start = True

    def blank(a: int, b: int) -> None:
        for k in range(a, min(b, n)):
            if out[k] != "\n":
                out[k] = " "

    while i < n:
        c = code[i]
        if c == "\n":
            line_start = True
            i += 1
            continue
        if line_start and c in " \t":
            i += 1
            continue
        if line_start and c == "#":
            j = i
            while j < n and code[j] != "\n":
                if code[j] == "\\" and j + 1 < n and code[j + 1] == "\n":
                    j += 2
                    continue
                if code.startswith("/*", j):
                    k = code.find("*/", j + 2)
                    j = n if k < 0 else k + 2
                    continue
                j += 1
            blank(i, j)
            i = j
            continue
        line_start = False
        if code.startswith("/*", i):
            j = code.find("*/", i + 2)
            j = n if j < 0 else j + 2
            blank(i, j)
            i = j
        elif code.startswith("//", i):
            j = code.find("\n", i)
            j = n if j < 0 else j
            blank(i, j)
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and code[j] != c and code[j] != "\n":
                j += 2 if code[j] == "\\" else 1
            blank(i, j + 1)
            i = j + 1
        else:
            i += 1
    return "".join(out)


_IDENT = re.compile(r"[A-Za-z_]\w*")
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto "
    "if inline int long register restrict return short signed sizeof static struct switch "
    "typedef union unsigned void volatile while".split()
)


def _parse_declarator(
    masked: str, start: int, stop: int
) -> tuple[str, int, tuple[str, ...], tuple[str, ...]] | None:
    """Read ``quals name(params)`` from ``masked[start:stop]``; None if it is not one."""
    text = masked[start:stop].rstrip()
    if not text.endswith(")") or "=" in text:
        return None
    close = start + len(text) - 1
    depth = 0
    k = close
    while k >= start:
        if masked[k] == ")":
            depth += 1
        elif masked[k] == "(":
            depth -= 1
            if depth == 0:
                break
        k -= 1
    if k < start:
        return None
    m = re.search(r"([A-Za-z_]\w*)\s*$", masked[start:k])
    if not m:
        return None
    name = m.group(1)
    name_pos = start + m.start(1)
    qualifiers = tuple(_IDENT.findall(masked[start:name_pos]))
    if not qualifiers or name in C_KEYWORDS:
        return None
    params: list[str] = []
    inner = masked[k + 1 : close]
    pieces: list[str] = []
    cur: list[str] = []
    depth = 0
    for ch in inner:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        if ch == "," and depth == 0:
            pieces.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    pieces.append("".join(cur))
    for piece in pieces:
        piece = piece.strip()
        if not piece or piece == "void" or piece == "...":
            continue
        if "(" in piece:  # function pointer: leave it alone
            params.append("")
            continue
        pm = re.search(r"([A-Za-z_]\w*)\s*(\[[^\]]*\]\s*)*$", piece)
        ident = pm.group(1) if pm else ""
        params.append("" if ident in C_KEYWORDS else ident)
    return name, name_pos, tuple(params), qualifiers


def _top_level(code: str, masked: str) -> list[tuple[int, int, int]]:
    """Top-level declarations as ``(start, brace, end)``, in file order.

    ``start`` is the first non-blank character, ``brace`` the index of the
    opening ``{`` of a body or initializer (-1 for a plain ``...;``) and
    ``end`` the index past its ``}`` or ``;``. ``extern "C" {`` blocks are
    transparent: their contents count as top level.
    """
    out: list[tuple[int, int, int]] = []
    depth = 0
    seg = 0  # start of the current top-level segment
    brace = -1
    linkage = 0  # open `extern "C" {` blocks

    def first(a: int, b: int) -> int:
        return a + (len(masked[a:b]) - len(masked[a:b].lstrip()))

    for i, ch in enumerate(masked):
        if ch == "{":
            if depth == 0:
                if masked[seg:i].split() == ["extern"] and '"C"' in code[seg:i]:
                    linkage += 1
                    seg = i + 1
                    continue
                brace = i
            depth += 1
        elif ch == "}":
            if depth == 0:
                if linkage:
                    linkage -= 1
                    seg = i + 1
                    continue
                raise ValueError(f"unbalanced '}}' at offset {i} of the generated C")
            depth -= 1
            if depth == 0:
                out.append((first(seg, brace), brace, i + 1))
                seg = i + 1
        elif ch == ";" and depth == 0:
            if masked[seg:i].strip():
                out.append((first(seg, i), -1, i + 1))
            seg = i + 1
    if depth != 0:
        raise ValueError("unbalanced '{' in the generated C")
    return out


def scan_functions(code: str, masked: str) -> list[CFunction]:
    """Top-level function definitions and prototypes, in file order."""
    found: list[CFunction] = []
    for start, brace, end in _top_level(code, masked):
        decl = _parse_declarator(masked, start, brace if brace >= 0 else end - 1)
        if decl is not None:
            name, name_pos, params, quals = decl
            found.append(CFunction(name, start, name_pos, params, brace, end, quals))
    return found


def mutable_statics(code: str) -> list[str]:
    """Top-level ``static`` variables that are not ``const`` (state kept between calls)."""
    masked = mask_c(code)
    found: list[str] = []
    for start, brace, end in _top_level(code, masked):
        head = masked[start : brace if brace >= 0 else end - 1]
        words = _IDENT.findall(head)
        is_function = (brace >= 0 and "=" not in head) or (brace < 0 and "(" in head)
        if "static" in words and "const" not in words and not is_function:
            found.append(" ".join(head.split()))
    return found


# Tokens that can start a declaration in CasADi's generated bodies.
_DECL_START = frozenset(
    "casadi_real casadi_int const volatile static register int long short char double float "
    "unsigned signed void struct union enum size_t".split()
)


def _declarations_end(body: str) -> int:
    """Offset in a (masked) function body just past its leading declarations.

    The ``(void)`` casts go there, so that declarations still come first
    (C89 style, clean under ``-Wdeclaration-after-statement`` too). A
    statement counts as a declaration when its first token is a type or a
    qualifier; anything else (an assignment, a call, ``return``, a block)
    ends the scan. A misjudged statement only moves the casts, which are valid
    C99 anywhere.
    """
    pos = 0
    end = 0
    n = len(body)
    while pos < n:
        stmt_start = pos
        depth = 0
        while pos < n and not (body[pos] == ";" and depth == 0):
            if body[pos] in "([":
                depth += 1
            elif body[pos] in ")]":
                depth -= 1
            elif body[pos] == "{" and depth == 0:
                return end
            pos += 1
        if pos >= n:
            return end
        m = re.match(r"\s*([A-Za-z_]\w*)", body[stmt_start:pos])
        if not m or m.group(1) not in _DECL_START:
            return end
        pos += 1
        end = pos
    return end


def clean_generated_c(code: str, export_macro: str = "CASADI_SYMBOL_EXPORT") -> str:
    """Make CasADi's generated C compile cleanly under ``-Wall -Wextra -Werror``.

    The source is parsed (comments, literals and preprocessor lines masked;
    top-level definitions found by brace matching), then:

    * every parameter that a function body never names gets ``(void)name;``
      right after the body's leading declarations;
    * every function defined without ``export_macro`` and without ``static``
      (CasADi's helpers such as ``casadi_sq``) becomes ``static``, and so do
      its prototypes; one that nothing calls is removed, since a static
      function nobody calls is a warning of its own.

    Exported definitions (with ``export_macro``) keep external linkage.

    Parameters
    ----------
    code : str
        C source as written by :class:`casadi.CodeGenerator`.
    export_macro : str
        The token that marks exported definitions.

    Returns
    -------
    str
        The cleaned source.
    """
    masked = mask_c(code)
    funcs = scan_functions(code, masked)
    defined = {f.name for f in funcs if f.body_open >= 0}
    internal = {
        f.name
        for f in funcs
        if f.body_open >= 0 and export_macro not in f.qualifiers and "static" not in f.qualifiers
    }
    # Ranges of each definition, to count uses outside it.
    spans = {f.name: (f.start, f.end) for f in funcs if f.body_open >= 0}
    unused: set[str] = set()
    statics = {f.name for f in funcs if "static" in f.qualifiers} & defined
    for name in internal | statics:
        a, b = spans[name]
        outside = masked[:a] + masked[b:]
        uses = len(re.findall(rf"\b{re.escape(name)}\b", outside))
        # Prototypes of the function itself do not count as uses.
        protos = sum(1 for f in funcs if f.name == name and f.body_open < 0)
        if uses <= protos:
            unused.add(name)

    edits: list[tuple[int, int, str]] = []  # (start, end, replacement)
    for f in funcs:
        if f.name in unused:
            edits.append((f.start, f.end, ""))
            continue
        if f.name in internal and "static" not in f.qualifiers:
            edits.append((f.start, f.start, "static "))
        if f.body_open < 0:
            continue
        body = masked[f.body_open + 1 : f.end - 1]
        casts = [p for p in f.params if p and not re.search(rf"\b{re.escape(p)}\b", body)]
        if casts:
            text = "".join(f"\n  (void){p};" for p in casts)
            at = f.body_open + 1 + _declarations_end(body)
            edits.append((at, at, text))
    out = code
    for a, b, text in sorted(edits, key=lambda e: (e[0], e[1]), reverse=True):
        out = out[:a] + text + out[b:]
    return out


def exported_definitions(code: str, export_macro: str = "CASADI_SYMBOL_EXPORT") -> list[str]:
    """Prototypes (``...;``) of the functions defined with ``export_macro``, in file order."""
    masked = mask_c(code)
    protos: list[str] = []
    for f in scan_functions(code, masked):
        if f.body_open >= 0 and export_macro in f.qualifiers:
            sig = masked[f.start : f.body_open]
            sig = " ".join(tok for tok in sig.split() if tok != export_macro)
            sig = re.sub(r"\s*\*\s*", "* ", sig).replace("* *", "**")
            sig = re.sub(r"\(\s+", "(", re.sub(r"\s+\)", ")", sig))
            protos.append(sig + ";")
    return protos


def function_bodies(code: str) -> dict[str, str]:
    """Body text (between the braces, comments kept) of every top-level definition."""
    masked = mask_c(code)
    return {
        f.name: code[f.body_open + 1 : f.end - 1]
        for f in scan_functions(code, masked)
        if f.body_open >= 0
    }
