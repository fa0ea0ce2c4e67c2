"""USD's error texts (``Tf.ErrorException``) condensed into one line each: a parse error as a
:class:`~scenecompiler.util.errors.SceneError` naming the file, line, column, prim and attribute
(:func:`parse_error`), any other error as its last quoted message without C++ names
(:func:`usd_message`)."""
from __future__ import annotations

import os
import re

from pxr import Sdf

from ..util.errors import SceneError


def error_text(e: Exception, fname: str) -> str:
    """``str(e)``; USD's message may hold invalid UTF-8 (copied from the file), which str() cannot decode."""
    try:
        return str(e)
    except UnicodeDecodeError:
        try:
            with open(fname, "rb") as f:
                data = f.read()
            data.decode("utf-8")
        except UnicodeDecodeError as u:
            line = data[:u.start].count(b"\n") + 1
            return f"Error in 'Sdf_TextFileFormatParser' at line 1 in file x : '{fname}:{line}:1: the file is not " \
                   f"UTF-8 text (byte 0x{data[u.start]:02x}); usda files must be UTF-8'"
        except OSError:
            pass
        return "USD could not open the file (its error message is not readable text)"


_TF_MSG = re.compile(r"\bat line \d+ in file [^:]+ : '(.*)'\s*$", re.S)
_IN_PATH = re.compile(r"in <(/[^>]*)>")


_LOC = re.compile(r"(?:^|\s)(\S+?):(\d+):(\d+):\s*")
# pegtl's grammar rule (C++ template text with spaces) up to " at '<text>'" or " in <path>"
_PEGTL_NOISE = re.compile(r"parse error matching .*?(?=\s+at '|\s+in <|$)", re.S)


def parse_error(fname: str, text: str) -> SceneError:
    """Condense a ``Tf.ErrorException`` text into one SceneError line.

    USD reports a parse error as several messages (the specific one, then a
    generic "parse error matching <grammar rule>", then "Failed to open
    layer"); we keep the first, add the line/column found in any of them, and
    move the ``in </Prim.attr>`` path into the error's prim and attribute.
    """
    msgs = []
    for chunk in re.split(r"\n\s*Error in ", text):
        m = _TF_MSG.search(chunk.strip())
        if m:
            msgs.append(" ".join(m.group(1).split()))
    if not msgs:
        msgs = [" ".join(text.split()) or "USD could not open the file"]
    joined = " ".join(msgs)
    syntax = "TextFileFormatParser" in text or "parse error" in joined
    loc = None
    for mm in msgs:
        lm = _LOC.search(mm)
        if lm:
            loc = f"line {lm.group(2)}, column {lm.group(3)}"
            break
    prim = attribute = None
    for mm in msgs:
        pm = _IN_PATH.search(mm)
        if pm:
            try:
                sp = Sdf.Path(pm.group(1))
                if sp.IsPropertyPath():
                    prim, attribute = str(sp.GetPrimPath()), sp.name
                else:
                    prim = str(sp)
            except Exception:  # an unparsable path in the message: keep the message only
                pass
            break
    msg = _IN_PATH.sub("", msgs[0])
    msg = _LOC.sub(" ", msg)
    rule = _PEGTL_NOISE.search(msg)
    hint = ("parse error: unterminated string or asset path (no closing quote or @)"
            if rule and "until<" in rule.group(0) and any(q in rule.group(0) for q in ("'\\\"'", "'\"'", "'@'"))
            else "parse error")
    msg = _PEGTL_NOISE.sub(hint, msg)
    for name in (os.path.realpath(fname), os.path.abspath(fname), fname):
        msg = msg.replace(name, "")
    msg = msg.replace("@@", "").replace("<> ", "the file ").strip(" :")
    msg = re.sub(r"\s+at ''$", "", msg)
    if syntax:
        msg = "syntax error" + (f" at {loc}" if loc else "") + (f": {msg}" if msg else "")
    msg = re.sub(r"\S*(?:pxrInternal|pegtl)\S*", "", msg).strip()  # never C++ grammar or namespace names
    if len(msg) > 240:
        msg = msg[:237] + "..."
    return SceneError(msg or "USD could not open the file", file=fname, prim=prim, attribute=attribute)


def usd_message(e: BaseException) -> str:
    """The last quoted message of a ``Tf.ErrorException``, on one line, without C++ names."""
    try:
        text = str(e)
    except UnicodeDecodeError:
        return "USD could not read a value (not UTF-8 text)"
    quoted = re.findall(r" : '(.*?)'\s*(?:\n|$)", text, re.S)
    msg = " ".join((quoted[-1] if quoted else text).split())
    return re.sub(r"\S*(?:pxrInternal|pegtl)\S*", "", msg).strip()[:240]
