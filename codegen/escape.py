"""Escaping of strings from the user (paths, names, descriptions) where they enter generated text.

c_comment: inside a C block comment. The text can neither end the comment (`*/`), open a nested
one (`/*`, which -Wcomment turns into an error under -Werror), form a trigraph (`??/` is a
backslash in C99 and can splice lines), nor break the line: control characters, backslashes and
non-ASCII characters are written as Python-style escapes (\\n, \\x1b, \\u00e9), so the comment
stays one line of plain ASCII.

md_text / md_code: in Markdown, as plain text (every character Markdown could read as markup is
backslash-escaped, `|` included for table cells) or as a code span (fenced with more backticks
than the text holds). Newlines and other control characters become escapes there too, so a value
cannot start a new paragraph, heading or table row.
"""
import re

_MD_SPECIAL = re.compile(r"([\\`*_\[\]<>|#~!{}])")
_C_COMMENT_BREAKS = re.compile(r"(?<=/)(?=\*)|(?<=\*)(?=/)|(?<=\?)(?=\?)")


def _controls(text, *, ascii_only, double_backslash=True):
    if text.isascii() and text.isprintable() and not (double_backslash and "\\" in text):
        return text  # nothing to escape (most text; the loop was 5 % of a warm generate)
    out = []
    for ch in text:
        code = ord(ch)
        if ch == "\\" and double_backslash:
            out.append("\\\\")
        elif code < 0x20 or code == 0x7f or (ascii_only and code > 0x7e) or 0x80 <= code < 0xa0:
            out.append(ch.encode("unicode_escape").decode("ascii"))
        else:
            out.append(ch)
    return "".join(out)


def c_comment(text):
    """text as one line of ASCII that is safe inside /* ... */."""
    text = _controls(str(text), ascii_only=True)
    # a backslash between every "*" and "/" that touch (either order) and between two "?": an
    # insertion at each boundary, not a replacement of each match, so overlapping sequences
    # ("a/*/b", "*//*", "???/") are all broken and no insertion can form a new one
    return _C_COMMENT_BREAKS.sub("\\\\", text)


def md_text(text):
    """text as one line of Markdown plain text, markup characters escaped."""
    return _MD_SPECIAL.sub(r"\\\1", _controls(str(text), ascii_only=False, double_backslash=False))


def md_code(text):
    """text as a Markdown code span (one line)."""
    text = _controls(str(text), ascii_only=False)
    longest = max((len(run) for run in re.findall(r"`+", text)), default=0)
    fence = "`" * (longest + 1)
    pad = " " if text.startswith("`") or text.endswith("`") or not text.strip() else ""
    return f"{fence}{pad}{text}{pad}{fence}"
