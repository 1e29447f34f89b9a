"""Make a feedback page safe to open: no script from the student, no event handler, no
``javascript:`` URL.

nbgrader's feedback is an HTML page of the autograded notebook: its markdown cells and the
HTML, SVG and markdown outputs of its code cells are the student's, and reach the page
verbatim (a ``<script>`` in a markdown cell runs when the student, or the instructor who
opens the page, reads it). :func:`sanitize_page` rewrites the page with the standard
library's :class:`html.parser.HTMLParser`:

* everything before the page's first ``<body>`` tag is the template's (the CSS, MathJax and
  its configuration) and is kept byte for byte; nothing of a notebook comes before it;
* from there on, every tag is written anew from what the parser read: elements that run
  code or load other documents (``script``, ``iframe``, ``object``, ``embed``, ``base``,
  ``meta``, ``link``, SVG animations, ...) are dropped, ``script``, ``iframe`` and the like
  with their content; attributes named ``on...`` are dropped, and so is every attribute
  whose value is a ``javascript:``/``vbscript:`` URL, or a ``data:`` URL other than an
  image in a URL attribute; a ``style`` element or attribute that could run or load
  anything (``<``, ``expression(``, ``@import``, ``javascript:``) is dropped;
* text is written escaped, so nothing the parser read as text can become a tag in a
  browser; comments and declarations of the body are left out.

Tables, figures (PNG and SVG), formulas, code and tracebacks look as before.
"""

from __future__ import annotations

import html
import re
from html.parser import HTMLParser

#: Dropped with everything inside them.
DROP_WITH_CONTENT = frozenset(
    {"script", "iframe", "object", "applet", "noscript", "template", "noembed", "noframes"}
)
#: Dropped, their content kept (escaped text and allowed tags).
DROP_TAG = frozenset(
    {
        "embed",
        "frame",
        "frameset",
        "base",
        "meta",
        "link",
        "form",
        "plaintext",
        "xmp",
        "title",
        "animate",
        "animatemotion",
        "animatetransform",
        "animatecolor",
        "set",
        "handler",
        "listener",
        "discard",
    }
)
#: Attributes whose value is a URL (a ``data:`` URL is kept only for images there).
URL_ATTRIBUTES = frozenset(
    {
        "href",
        "src",
        "xlink:href",
        "action",
        "formaction",
        "data",
        "background",
        "poster",
        "codebase",
        "cite",
        "longdesc",
        "usemap",
        "manifest",
        "ping",
        "srcset",
        "lowsrc",
        "dynsrc",
        "profile",
    }
)
DROP_ATTRIBUTES = frozenset({"srcdoc", "formaction", "http-equiv"})
_SCHEMES = ("javascript:", "vbscript:", "livescript:", "mocha:")
_CSS_DANGER = ("<", "expression(", "@import", "javascript:", "vbscript:", "behavior:", "binding")
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9:_.-]*\Z")
_ATTRIBUTE = re.compile(r"[A-Za-z_:][A-Za-z0-9:_.-]*\Z")


def _squeezed(value: str) -> str:
    """``value`` lowercased without whitespace and control characters (as a browser reads a
    URL's scheme: ``java\\tscript:`` is ``javascript:``)."""
    return "".join(ch for ch in value if ord(ch) > 32 and ch != "\x7f").lower()


def safe_attribute(name: str, value: str | None) -> bool:
    """Whether attribute ``name="value"`` may stay (see the module docstring)."""
    if not _ATTRIBUTE.match(name):
        return False
    name = name.lower()
    if name.startswith("on") or name in DROP_ATTRIBUTES:
        return False
    if value is None:
        return True
    flat = _squeezed(value)
    if any(scheme in flat for scheme in _SCHEMES):
        return False
    if name in URL_ATTRIBUTES and flat.startswith("data:") and not flat.startswith("data:image/"):
        return False
    return not (name == "style" and any(d in flat for d in _CSS_DANGER))


class _Body(HTMLParser):
    """Writes what it reads back, without the dangerous parts (the module docstring)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.out: list[str] = []
        self.skip: list[str] = []  # open elements dropped with their content
        self.style: list[str] | None = None  # text of an open <style> element

    # --------------------------------------------------------------------- tags
    def _tag(self, tag: str, attrs, close: bool) -> None:
        if self.skip:
            if tag in DROP_WITH_CONTENT and not close:
                self.skip.append(tag)
            return
        if not _NAME.match(tag) or tag in DROP_TAG:
            return
        if tag in DROP_WITH_CONTENT:
            if not close:
                self.skip.append(tag)
            return
        kept = []
        for name, value in attrs:
            if safe_attribute(name, value):
                kept.append(name if value is None else f'{name}="{html.escape(value)}"')
        text = "<" + " ".join([tag, *kept]) + (" />" if close else ">")
        if tag == "style" and not close:
            self.style = [text]
            return
        self.out.append(text)

    def handle_starttag(self, tag, attrs):  # noqa: D102 - HTMLParser's API
        self._tag(tag, attrs, close=False)

    def handle_startendtag(self, tag, attrs):  # noqa: D102 - HTMLParser's API
        self._tag(tag, attrs, close=True)

    def handle_endtag(self, tag):  # noqa: D102 - HTMLParser's API
        if self.skip:
            if tag == self.skip[-1]:
                self.skip.pop()
            return
        if tag == "style" and self.style is not None:
            opening, *body = self.style
            css = "".join(body)
            if not any(d in _squeezed(css) for d in _CSS_DANGER):
                self.out.append(opening + css + "</style>")
            self.style = None
            return
        if not _NAME.match(tag) or tag in DROP_TAG or tag in DROP_WITH_CONTENT:
            return
        self.out.append(f"</{tag}>")

    # --------------------------------------------------------------------- text
    def handle_data(self, data):  # noqa: D102 - HTMLParser's API
        if self.skip:
            return
        if self.style is not None:  # CSS is not HTML: kept as read, checked at </style>
            self.style.append(data)
            return
        self.out.append(html.escape(data, quote=False))

    def handle_comment(self, data):  # noqa: D102 - left out
        return

    def handle_decl(self, decl):  # noqa: D102 - left out
        return

    def handle_pi(self, data):  # noqa: D102 - left out
        return

    def unknown_decl(self, data):  # noqa: D102 - <![CDATA[...]]>: kept as text
        if data.upper().startswith("CDATA["):
            self.handle_data(data[len("CDATA[") :])

    def result(self) -> str:
        self.close()
        return "".join(self.out)


def sanitize_fragment(text: str) -> str:
    """An HTML fragment without scripts, event handlers and script URLs (module docstring)."""
    parser = _Body()
    parser.feed(text)
    return parser.result()


class _FindBody(HTMLParser):
    """Finds where the first ``<body>`` tag of a page starts (line, column)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=False)
        self.at: tuple[int, int] | None = None

    def handle_starttag(self, tag, attrs):  # noqa: D102 - HTMLParser's API
        if tag == "body" and self.at is None:
            self.at = self.getpos()
            raise _Found


class _Found(Exception):
    pass


def _offset(text: str, line: int, column: int) -> int:
    start = 0
    for _ in range(line - 1):
        start = text.index("\n", start) + 1
    return start + column


def sanitize_page(text: str) -> str:
    """A feedback page whose body is :func:`sanitize_fragment`-ed; the head is the template's.

    A page without a ``<body>`` tag is sanitised whole (its scripts go too).
    """
    finder = _FindBody()
    try:
        finder.feed(text)
        finder.close()
    except _Found:
        pass
    if finder.at is None:
        return sanitize_fragment(text)
    cut = _offset(text, *finder.at)
    return text[:cut] + sanitize_fragment(text[cut:])
