"""Each chapter as a notebook: a Sphinx extension of the book build.

For every chapter page (``chapters/NN_topic.md``, a MyST Markdown notebook) the build
writes ``_sources/chapters/NN_topic.ipynb`` next to the page's source, and the page's
download button (sphinx-book-theme's ``ipynb_source``) offers it as ``.ipynb``. The
notebook holds the chapter's code cells unchanged and its Markdown cells turned into plain
Jupyter Markdown, so that it opens as a notebook in JupyterLab and runs top to bottom:

- ``{cite:p}`` and ``{cite:t}`` become "(Author, year)" and "Author (year)", with a list
  of the cited works at the end of the notebook;
- ``{numref}``, ``{ref}``, ``{doc}`` and ``{download}`` become the figure number, the
  section or page title, or the role's own text, as the book prints them;
- ``{glue:text}``, ``{glue:md}`` and ``{glue:figure}`` become the values the executed
  chapter glued (a figure as an attachment of the Markdown cell);
- ``dropdown`` and ``admonition`` blocks become HTML ``<details>`` and block quotes;
  ``(label)=`` targets and directive options are dropped.

The notebooks are made from the sources (jupytext) and the build environment (labels,
titles, figure numbers, the bibliography), at ``html-page-context`` of each chapter.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

CHAPTERS = "chapters/"
ROLE = re.compile(r"\{(cite:p|cite:t|numref|ref|doc|download|glue:text|eq|math)\}`([^`]*)`")
TARGET = re.compile(r"^\(([^)\s]+)\)=\s*$")
FENCE_OPEN = re.compile(r"^(\s*)(`{3,}|:{3,})\{([a-z:-]+)\}\s*(.*)$")
OPTION = re.compile(r"^\s*:[a-z-]+:.*$")
#: Any MyST role or directive left in a Markdown cell (the test looks for these).
RAW_MYST = re.compile(r"\{[a-z][a-z:-]*\}`|^\s*(`{3,}|:{3,})\{[a-z]|^\([^)\s]+\)=\s*$", re.M)


# ----------------------------------------------------------------------- bibliography
def _people(entry: Any) -> list[str]:
    return [" ".join(p.last_names) for p in entry.persons.get("author", [])] or [
        " ".join(p.last_names) for p in entry.persons.get("editor", [])
    ]


def _short_authors(entry: Any) -> str:
    names = _people(entry)
    if len(names) >= 3:
        return f"{names[0]} et al."
    return " and ".join(names) or entry.fields.get("title", "?")


def _plain(text: str) -> str:
    return re.sub(r"[{}]", "", text).replace("\\&", "&").replace("--", "–")


def _full_reference(key: str, entry: Any) -> str:
    people = []
    for p in entry.persons.get("author", []) or entry.persons.get("editor", []):
        first = " ".join(f"{n[0]}." for n in p.first_names + p.middle_names if n)
        people.append(" ".join([" ".join(p.last_names) + ",", first]).strip(" ,"))
    fields = entry.fields
    where = fields.get("journal") or fields.get("booktitle") or fields.get("publisher") or ""
    parts = [
        ", ".join(people),
        f"({fields.get('year', 'n.d.')}).",
        f"*{fields.get('title', key)}*.",
    ]
    if where:
        parts.append(f"{where}.")
    if fields.get("url"):
        parts.append(fields["url"])
    return _plain(" ".join(parts))


class Bibliography:
    def __init__(self, files: list[Path]):
        from pybtex.database import parse_file

        self.entries: dict[str, Any] = {}
        for path in files:
            self.entries.update(parse_file(str(path)).entries)
        self.cited: list[str] = []

    def cite(self, keys: str, textual: bool) -> str:
        out = []
        for key in (k.strip() for k in keys.split(",") if k.strip()):
            entry = self.entries.get(key)
            if entry is None:
                out.append(key)
                continue
            if key not in self.cited:
                self.cited.append(key)
            year = entry.fields.get("year", "n.d.")
            who = _plain(_short_authors(entry))
            out.append(f"{who} ({year})" if textual else f"{who}, {year}")
        return ", ".join(out) if textual else "(" + "; ".join(out) + ")"

    def reference_cell(self) -> str:
        lines = ["## References", ""]
        for key in self.cited:
            lines.append(f"- {_full_reference(key, self.entries[key])}")
        return "\n".join(lines)


# ----------------------------------------------------------------------- roles
def _text_and_target(content: str) -> tuple[str | None, str]:
    match = re.match(r"^(.*?)\s*<([^>]+)>$", content, re.S)
    if match:
        return " ".join(match.group(1).split()), match.group(2).strip()
    return None, " ".join(content.split())


class Resolver:
    """Turns the roles of one chapter into text, with the build's environment."""

    def __init__(self, app: Any, docname: str, bib: Bibliography, glue: dict[str, dict]):
        self.app, self.env, self.docname = app, app.env, docname
        self.bib, self.glue = bib, glue
        self.std = self.env.get_domain("std")

    def _doc_title(self, target: str) -> str:
        base = str(Path(self.docname).parent)
        path = target.lstrip("/") if target.startswith("/") else str(Path(base, target))
        path = str(Path(path)).replace("\\", "/")
        parts: list[str] = []
        for part in path.split("/"):
            if part == "..":
                parts = parts[:-1]
            elif part and part != ".":
                parts.append(part)
        name = "/".join(parts)
        title = self.env.titles.get(name)
        return title.astext() if title is not None else target

    def _number(self, label: str) -> str | None:
        found = self.std.labels.get(label) or self.std.anonlabels.get(label)
        if not found:
            return None
        docname, labelid = found[0], found[1]
        for figtype, ids in self.env.toc_fignumbers.get(docname, {}).items():
            if labelid in ids:
                number = ".".join(str(n) for n in ids[labelid])
                return figtype, number
        return None

    def role(self, match: re.Match) -> str:
        name, content = match.group(1), match.group(2)
        text, target = _text_and_target(content)
        if name in ("cite:p", "cite:t"):
            return self.bib.cite(target, textual=name == "cite:t")
        if name == "numref":
            found = self._number(target)
            if found is None:
                return text or target
            figtype, number = found
            fmt = text or self.app.config.numfig_format.get(figtype, "%s")
            return fmt.replace("{number}", number).replace("%s", number)
        if name == "ref":
            if text:
                return text
            found = self.std.labels.get(target)
            return found[2] if found and found[2] else target
        if name == "doc":
            return text or self._doc_title(target)
        if name == "download":
            return text or Path(target).name
        if name == "glue:text":
            key = target.split(":", 1)[0]
            value = self.glue.get(key, {}).get("text/plain", key)
            return value[1:-1] if value[:1] == value[-1:] and value[:1] in "'\"" else value
        if name == "math":
            return f"${content}$"
        return text or target  # eq

    def text(self, source: str) -> str:
        return ROLE.sub(self.role, source)


# ----------------------------------------------------------------------- directives
def _block_end(lines: list[str], start: int, fence: str) -> int:
    char, size = fence[0], len(fence)
    for i in range(start + 1, len(lines)):
        stripped = lines[i].strip()
        if stripped and set(stripped) == {char} and len(stripped) >= size:
            return i
    return len(lines)


def convert_markdown(source: str, resolve: Resolver, attachments: dict) -> str:
    """One Markdown cell of MyST as plain Jupyter Markdown."""
    lines = resolve.text(source).split("\n")  # roles first: their text may span lines
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if TARGET.match(line):
            i += 1
            continue
        opened = FENCE_OPEN.match(line)
        if not opened:
            out.append(line)
            i += 1
            continue
        indent, fence, kind, argument = opened.groups()
        end = _block_end(lines, i, fence)
        body = lines[i + 1 : end]
        options = {}
        while body and OPTION.match(body[0]):
            key, _, value = body.pop(0).strip()[1:].partition(":")
            options[key] = value.strip()
        inner = convert_markdown("\n".join(b[len(indent) :] for b in body), resolve, attachments)
        title = resolve.text(argument)
        if kind == "dropdown" or (kind == "admonition" and "dropdown" in options.get("class", "")):
            block = [
                f"<details><summary>{title or 'Details'}</summary>",
                "",
                inner,
                "",
                "</details>",
            ]
        elif kind in ("admonition", "note", "tip", "warning", "important", "hint", "seealso"):
            head = title or kind.capitalize()
            block = [f"> **{head}**", ">"] + [f"> {b}" if b else ">" for b in inner.split("\n")]
        elif kind == "glue:md":
            block = [resolve.glue.get(argument.strip(), {}).get("text/markdown", "")]
        elif kind == "glue:figure":
            data = resolve.glue.get(argument.strip(), {})
            caption = inner.strip()
            if "image/png" in data:
                name = f"{argument.strip()}.png"
                attachments[name] = {"image/png": data["image/png"]}
                block = [f"![{options.get('alt', caption)[:80]}](attachment:{name})", "", caption]
            else:
                block = [caption]
            number = resolve._number(options.get("name", ""))
            if number and block[-1]:
                block[-1] = (
                    f"*{resolve.app.config.numfig_format['figure'] % number[1]}* " + block[-1]
                )
        elif kind in ("math",):
            block = ["$$", inner, "$$"]
        else:  # any other directive: its content
            block = [inner]
        out.extend(f"{indent}{b}" if b else "" for b in "\n".join(block).split("\n"))
        i = end + 1
    return "\n".join(out)


# ----------------------------------------------------------------------- notebooks
#: Outside the book build there is no myst_nb: a ``glue`` that shows nothing (the glued
#: values are already in the notebook's text).
GLUE_STUB = """try:
    from myst_nb import glue
except ImportError:  # outside the book: the glued values are in the text already

    def glue(name, value, display=True):
        \"\"\"The book's glue: in this notebook it only shows the value if asked.\"\"\"
        if display:
            from IPython.display import display as show

            show(value)"""


def glued_values(executed: Path) -> dict[str, dict]:
    """``glue`` values of an executed chapter: name -> its mime bundle.

    myst-nb keeps them in ``<name>.glue.json`` next to the executed notebook (and older
    versions in outputs marked ``scrapbook``); both are read.
    """
    found: dict[str, dict] = {}
    store = executed.with_suffix(".glue.json")
    if store.is_file():
        for name, output in json.loads(store.read_text("utf-8")).items():
            found[name] = {
                mime: "".join(v) if isinstance(v, list) else v
                for mime, v in output.get("data", {}).items()
            }
    if not executed.is_file():
        return found
    nb = json.loads(executed.read_text("utf-8"))
    for cell in nb.get("cells", []):
        for output in cell.get("outputs", []):
            name = output.get("metadata", {}).get("scrapbook", {}).get("name")
            if name:
                data = {}
                for mime, value in output.get("data", {}).items():
                    data[mime.rsplit("+", 1)[0].replace("application/papermill.record/", "")] = (
                        "".join(value) if isinstance(value, list) else value
                    )
                found[name] = data
    return found


def chapter_notebook(app: Any, docname: str) -> dict:
    """The notebook of the chapter ``docname`` (nbformat 4, as a dict)."""
    import jupytext
    import nbformat

    source = Path(app.env.doc2path(docname))
    nb = jupytext.read(source)
    bib_files = [Path(app.srcdir, f) for f in getattr(app.config, "bibtex_bibfiles", [])]
    bib = Bibliography(bib_files)
    executed = Path(app.outdir).parent / "jupyter_execute" / f"{docname}.ipynb"
    resolve = Resolver(app, docname, bib, glued_values(executed))
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            attachments: dict = {}
            cell.source = convert_markdown(cell.source, resolve, attachments)
            if attachments:
                cell["attachments"] = attachments
        elif cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
            cell.source = re.sub(r"^from myst_nb import glue$", GLUE_STUB, cell.source, flags=re.M)
    if bib.cited:
        nb.cells.append(nbformat.v4.new_markdown_cell(bib.reference_cell()))
    nb.metadata.pop("jupytext", None)
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    nbformat.validate(nb)
    return nb


def on_page(app: Any, pagename: str, templatename: str, context: dict, doctree: Any) -> None:
    if not pagename.startswith(CHAPTERS) or doctree is None or app.builder.format != "html":
        return
    import nbformat

    nb = chapter_notebook(app, pagename)
    rel = f"{pagename}.ipynb"
    target = Path(app.outdir) / "_sources" / rel
    target.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nbformat.from_dict(nb), target)
    context["ipynb_source"] = rel  # the theme's download button offers it as .ipynb


def setup(app: Any) -> dict:
    app.connect("html-page-context", on_page, priority=400)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}
