"""Keep hidden tests out of the students' feedback (nbgrader issue #917).

nbgrader's feedback shows the autograded notebook, in which every test cell holds its
full source again, hidden tests included; a failing cell's traceback also prints the lines
around the failing one. :class:`HideHiddenTests` is added in front of nbgrader's feedback
preprocessors by ``course feedback``: in each cell with a ``### BEGIN HIDDEN TESTS`` region
it removes the region from the source (as ``generate_assignment`` does) and shortens every
error output to its last line, ``ExceptionName: message``, so the student keeps the
checker's message (input, expected, returned, hint) but not the test code. The lines a
checker prints for each passing case (``ok  f(x) -> y``) are counted instead of shown: they
would tell the hidden inputs and their answers.

Since ``course grade`` runs the test cells in a trusted process (:mod:`.trusted`), the
hidden tests never reach the student's kernel, so no student cell can print them. As a
second line of defence (and for notebooks graded the earlier way, with the tests in the
kernel), before anything is cleared every line of every hidden region is collected, and
each output line of every cell (streams, results, errors) that contains one of them is
replaced by a placeholder. Lines are compared with their blanks made plain (a no-break or
other Unicode space counts as a space, runs of blanks as one, zero-width characters are
ignored), so a hidden line printed with other blanks is still found.
"""

from __future__ import annotations

import re
import unicodedata

from nbgrader.preprocessors import ClearHiddenTests

from robotsense.grading import display_lines

#: Hidden-test lines shorter than this (")", "else:") are too common to scrub outputs for.
MIN_SCRUBBED = 12
PLACEHOLDER = "[a line of a hidden test was removed here]"


_INVISIBLE = re.compile("[\u200b-\u200d\u2060\ufeff\u00ad]")
_BLANKS = re.compile(r"\s+")


def plain(text: str) -> str:
    """``text`` with its blanks made plain: compatibility forms (NFKC, e.g. a no-break
    space becomes a space), zero-width characters removed, every run of blanks one space."""
    text = _INVISIBLE.sub("", unicodedata.normalize("NFKC", text))
    return _BLANKS.sub(" ", text).strip()


def hidden_lines(source: str, begin: str, end: str) -> set[str]:
    """The lines between ``begin`` and ``end`` markers of ``source``, blanks made plain."""
    lines, inside = set(), False
    for line in source.splitlines():
        if begin in line:
            inside = True
        elif end in line:
            inside = False
        elif inside and len(line.strip()) >= MIN_SCRUBBED:
            lines.add(plain(line))
    return lines


#: A checker's line for one passing case (``  ok  f(x) -> y``, ``  ok  f(x) raised ...``):
#: in a hidden test it shows a hidden input and its expected result.
_CASE_LINE = re.compile(r"^\s*ok\s\s")


def _without_cases(text: str) -> str:
    """``text`` with each run of passing-case lines replaced by one line counting them."""
    out: list[str] = []
    run = 0
    for line in [*text.split("\n"), None]:
        if line is not None and _CASE_LINE.match(line):
            run += 1
            continue
        if run:
            out.append(f"  ok  {run} hidden case(s) (inputs and results are not shown)")
            run = 0
        if line is not None:
            out.append(line)
    return "\n".join(out)


def _scrub(text: str, secret: set[str]) -> str:
    out = []
    for line in text.split("\n"):
        shown = plain(line)
        out.append(PLACEHOLDER if any(s in shown for s in secret) else line)
    return "\n".join(out)


class HideHiddenTests(ClearHiddenTests):
    """ClearHiddenTests that also cuts the tracebacks of the cells it cleared and removes
    hidden-test lines from every output."""

    _secret: set[str]  # the hidden-test lines of the notebook being processed

    def preprocess(self, nb, resources):  # noqa: D102 - nbconvert's API
        self._secret = set()
        for cell in nb.cells:
            if cell.cell_type == "code":
                self._secret |= hidden_lines(
                    cell.source, self.begin_test_delimeter, self.end_test_delimeter
                )
        return super().preprocess(nb, resources)

    def _scrub_outputs(self, cell) -> None:
        secret: set[str] = getattr(self, "_secret", set())
        if not secret:
            return
        for output in cell.get("outputs", []):
            if "text" in output:
                output["text"] = _scrub(output["text"], secret)
            for key, value in list(output.get("data", {}).items()):
                if key.startswith("text/") and isinstance(value, str):
                    output["data"][key] = _scrub(value, secret)
            if output.get("output_type") == "error":
                output["evalue"] = _scrub(output.get("evalue", ""), secret)
                output["traceback"] = [_scrub(t, secret) for t in output.get("traceback", [])]

    def preprocess_cell(self, cell, resources, cell_index):
        had_hidden = self.begin_test_delimeter in cell.get("source", "")
        cell, resources = super().preprocess_cell(cell, resources, cell_index)
        if cell.cell_type == "code":
            self._scrub_outputs(cell)
        if had_hidden and cell.cell_type == "code":
            for output in cell.get("outputs", []):
                if output.get("output_type") == "stream" and isinstance(output.get("text"), str):
                    output["text"] = _without_cases(output["text"])
                if output.get("output_type") == "error":
                    # the message alone, wrapped and shortened as the student sees a visible
                    # test's (at most 15 lines of under 80 characters)
                    output["traceback"] = display_lines(
                        f"{output.get('ename', 'Error')}: {output.get('evalue', '')}"
                    )
        return cell, resources
