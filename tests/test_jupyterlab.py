"""Run All in a real JupyterLab, as a student has it (README, "For students").

JupyterLab 4 and Notebook 7 send every cell of "Run All" to the kernel at once, each with
``stop_on_error: true`` unless the cell has the tag ``raises-exception``
(``OutputArea.execute`` in @jupyterlab/outputarea): the kernel then aborts every queued
cell after the first error, so one failing test would hide the results of all later
tasks. Test cells therefore carry ``raises-exception``. nbgrader ignores the tag (its
execution allows errors anyway, and a cell with an error output scores 0), and so does
nbclient except that it does not raise for such a cell.

The test here installs the students' wheel in a fresh venv (README's one command), starts
that venv's JupyterLab on 127.0.0.1 with a token, and drives it with Chromium (playwright):
open a notebook with one wrong and every other answer right, "Restart Kernel and Run All
Cells", and check on the saved notebook that every cell ran and every test cell has its
result. Screenshots go to ``$JUPYTERLAB_SCREENSHOTS`` (default: the test's tmp folder).
It also checks the student's tools: the Nbgrader menu shows the Assignment List and the
notebook the Validate button, but neither Formgrader nor Create Assignment, while the
instructor's environment (``.venv``) still has them.

Without chromium or python3.11 the tests are skipped, except in CI (``CI`` set).
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import nbformat
import pytest
from autograde_helpers import (
    fill_release,
    graded_test_cells,
    nbgrader_meta,
    release_notebook,
    source_notebook,
)
from student_helpers import make_student_venv, skip_or_fail

from robotsense.course import wheel as wheel_mod

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = Path(os.environ.get("BOOK_CHROMIUM", "/usr/bin/chromium"))
TAG = "raises-exception"
ASSIGNMENT = "01_sensors"
WRONG = {"tof_distance": "def tof_distance(t, speed):\n    return t * speed\n"}
WRONG_CELL = "tof_distance_tests"
TIMEOUT_S = 300


def is_test_cell(cell) -> bool:
    meta = nbgrader_meta(cell)
    return cell.cell_type == "code" and meta.get("grade") and not meta.get("solution")


def tagged(nb):
    """A copy of ``nb`` whose test cells carry the tag (for the mechanism's tests)."""
    nb = nbformat.from_dict(json.loads(json.dumps(nb)))
    for cell in nb.cells:
        if is_test_cell(cell) and TAG not in cell.metadata.get("tags", []):
            cell.metadata.setdefault("tags", []).append(TAG)
    return nb


def student_notebook() -> nbformat.NotebookNode:
    """The student version with every answer right but one (``tof_distance``)."""
    return tagged(fill_release(release_notebook(ASSIGNMENT), source_notebook(ASSIGNMENT), WRONG))


# ----------------------------------------------------------------------- the tag itself
def calls_a_task(cell, tasks: set[str]) -> bool:
    """A code cell that is neither a task nor a test but calls a task's function ("Try it")."""
    meta = nbgrader_meta(cell)
    if cell.cell_type != "code" or meta.get("solution") or meta.get("grade"):
        return False
    return any(re.search(rf"\b{re.escape(t)}\s*\(", cell.source) for t in tasks)


def untagged(folder: str, try_it: bool) -> list[str]:
    """Test cells (or, with ``try_it``, "Try it" cells calling a task) without the tag."""
    missing = []
    for path in sorted((ROOT / folder).glob("*/*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        tasks = {
            m.group(1)
            for c in nb.cells
            if nbgrader_meta(c).get("solution") and (m := re.match(r"def (\w+)\(", c.source))
        }
        for index, cell in enumerate(nb.cells):
            if TAG in cell.metadata.get("tags", []):
                continue
            if not try_it and is_test_cell(cell):
                missing.append(f"{path.parent.name}: test cell {nbgrader_meta(cell)['grade_id']}")
            elif try_it and calls_a_task(cell, tasks):
                missing.append(f"{path.parent.name}: cell {index} (calls a task's function)")
    return missing


@pytest.mark.parametrize("folder", ["solutions", "exercises"])
def test_every_test_cell_of_every_assignment_has_the_tag(folder):
    missing = untagged(folder, try_it=False)
    assert not missing, f"test cells without the tag {TAG!r}:\n" + "\n".join(missing)


@pytest.mark.parametrize("folder", ["solutions", "exercises"])
def test_every_try_it_cell_that_calls_a_task_has_the_tag(folder):
    """Without the tag, Run All stops at the first "Try it" cell that fails on an answer."""
    missing = untagged(folder, try_it=True)
    assert not missing, f"cells without the tag {TAG!r}:\n" + "\n".join(missing)


def test_nbgrader_scores_a_tagged_failing_cell_0_and_a_passing_one_full(tmp_path):
    """Execution as nbgrader's autograde and validate do it (its Execute preprocessor),
    then nbgrader's own determine_grade on every test cell."""
    from nbgrader.preprocessors import Execute
    from nbgrader.utils import determine_grade

    nb = student_notebook()
    Execute(timeout=120).preprocess(nb, {"metadata": {"path": str(tmp_path)}})
    scores = {}
    for grade_id, cell in graded_test_cells(nb).items():
        assert TAG in cell.metadata["tags"]
        scores[grade_id] = determine_grade(cell, None)
    assert scores[WRONG_CELL][0] == 0 and scores[WRONG_CELL][1] > 0
    right = {g: s for g, s in scores.items() if g != WRONG_CELL}
    assert right and all(score == maximum > 0 for score, maximum in right.values()), scores


def test_nbgrader_validate_reports_exactly_the_failing_tagged_cell(tmp_path):
    path = tmp_path / f"{ASSIGNMENT}.ipynb"
    nbformat.write(student_notebook(), path)
    out = subprocess.run(
        [str(Path(sys.executable).parent / "nbgrader"), "validate", path.name],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    ).stdout
    assert "VALIDATION FAILED ON 1 CELL(S)" in out, out[-3000:]
    assert "tof_distance: case 1 of" in out and "robotsense/grading" not in out


# ----------------------------------------------------------------------- a real server
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Lab:
    """A JupyterLab server of ``bin`` serving ``root`` on 127.0.0.1 with a token."""

    def __init__(self, bin_dir: Path, root: Path, env: dict[str, str]):
        self.token = secrets.token_hex(16)
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = root.parent / f"lab-{self.port}.log"
        self.proc = subprocess.Popen(
            [
                str(bin_dir / "jupyter"),
                "lab",
                "--no-browser",
                "--ServerApp.ip=127.0.0.1",
                f"--ServerApp.port={self.port}",
                f"--IdentityProvider.token={self.token}",
                f"--ServerApp.root_dir={root}",
                "--ServerApp.open_browser=False",
                *(["--allow-root"] if os.geteuid() == 0 else []),
            ],
            cwd=root,
            env=env,
            stdout=self.log.open("w"),
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + 120
        while True:
            try:
                self.get("/api/status")
                break
            except OSError as exc:
                if self.proc.poll() is not None or time.monotonic() > deadline:
                    self.stop()
                    log = self.log.read_text()
                    raise RuntimeError(f"JupyterLab did not start:\n{log}") from exc
                time.sleep(0.5)

    def get(self, path: str) -> tuple[int, str]:
        sep = "&" if "?" in path else "?"
        try:
            with urllib.request.urlopen(
                f"{self.url}{path}{sep}token={self.token}", timeout=30
            ) as r:
                return r.status, r.read().decode()
        except urllib.error.HTTPError as exc:
            return exc.code, ""

    def page_config(self) -> dict:
        status, html = self.get("/lab")
        assert status == 200
        data = re.search(r'id="jupyter-config-data"[^>]*>(.*?)</script>', html, re.S)
        return json.loads(data.group(1))

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture(scope="module")
def student_lab_venv(tmp_path_factory):
    wheel = wheel_mod.build_wheel()
    download = tmp_path_factory.mktemp("lab-download")
    shutil.copy(wheel, download / wheel.name)
    venv, env, _ = make_student_venv(11, download)
    return venv, env


@pytest.fixture
def screenshots(tmp_path) -> Path:
    folder = Path(os.environ.get("JUPYTERLAB_SCREENSHOTS", tmp_path / "screenshots"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def executed(path: Path) -> bool:
    try:
        nb = nbformat.read(path, as_version=4)
    except Exception:  # noqa: BLE001 - being written
        return False
    return all(c.execution_count for c in nb.cells if c.cell_type == "code")


def test_instructor_environment_keeps_formgrader_and_create_assignment(tmp_path):
    env = {
        **os.environ,
        "HOME": str(tmp_path / "home"),
        "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}",
    }
    (tmp_path / "home").mkdir()
    (tmp_path / "root").mkdir()
    lab = Lab(Path(sys.executable).parent, tmp_path / "root", env)
    try:
        disabled = lab.page_config().get("disabledExtensions", [])
        assert not [d for d in disabled if "nbgrader" in d], disabled
        assert lab.get("/formgrader")[0] == 200
    finally:
        lab.stop()


def test_run_all_in_jupyterlab_shows_every_test_result_and_student_tools(
    student_lab_venv, tmp_path, screenshots
):
    if not CHROMIUM.exists():
        skip_or_fail(f"no chromium at {CHROMIUM}")
    playwright = pytest.importorskip("playwright.sync_api")
    venv, env = student_lab_venv
    root = tmp_path / "work"
    root.mkdir()
    name = f"{ASSIGNMENT}.ipynb"
    nbformat.write(student_notebook(), root / name)
    lab = Lab(venv / "bin", root, env)
    try:
        disabled = lab.page_config().get("disabledExtensions", [])
        assert "@jupyter/nbgrader:formgrader" in disabled
        assert "@jupyter/nbgrader:create-assignment" in disabled
        assert lab.get("/formgrader")[0] == 404  # the server extension is off too
        with playwright.sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=str(CHROMIUM),
                headless=True,
                args=["--no-sandbox", "--disable-gpu", "--no-first-run"],
            )
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(f"{lab.url}/lab/tree/{name}?token={lab.token}")
            page.wait_for_selector(".jp-Notebook .jp-Cell", timeout=TIMEOUT_S * 1000)
            page.wait_for_selector("[data-command='notebook:restart-run-all']", timeout=120_000)
            time.sleep(3)  # the kernel starts
            page.click("[data-command='notebook:restart-run-all']")
            page.click(".jp-Dialog .jp-mod-accept", timeout=30_000)
            deadline = time.monotonic() + TIMEOUT_S
            while True:
                page.keyboard.press("Control+s")
                time.sleep(2)
                if executed(root / name) or time.monotonic() > deadline:
                    break
            nb = nbformat.read(root / name, as_version=4)
            page.screenshot(path=str(screenshots / "lab-after-run-all.png"))
            failing = page.locator(".jp-Cell", has_text="# Test of tof_distance").first
            failing.locator(".jp-OutputArea").first.scroll_into_view_if_needed()
            page.screenshot(path=str(screenshots / "lab-failing-test.png"))
            last = page.locator(".jp-Cell", has_text="# Test of precision").first
            last.locator(".jp-OutputArea").first.scroll_into_view_if_needed()
            page.screenshot(path=str(screenshots / "lab-last-test.png"))
            validate = page.locator(".jp-NotebookPanel-toolbar [title='Validate Assignment']")
            validate_buttons = validate.count()
            page.locator(".lm-MenuBar-itemLabel", has_text="Nbgrader").first.click()
            page.wait_for_selector(".lm-Menu .lm-Menu-itemLabel")
            menu = page.locator(".lm-Menu .lm-Menu-itemLabel").all_inner_texts()
            page.screenshot(path=str(screenshots / "lab-nbgrader-menu.png"))
            page.keyboard.press("Escape")
            create = page.get_by_text("Create Assignment").count()
            browser.close()
    finally:
        lab.stop()
    assert executed(root / name), "Run All stopped before the last cell"
    results = {}
    for grade_id, cell in graded_test_cells(nb).items():
        errors = [o for o in cell.outputs if o.output_type == "error"]
        text = "".join(o.get("text", "") for o in cell.outputs if o.output_type == "stream")
        if grade_id.endswith("hidden_tests"):  # only a comment in the student's version
            results[grade_id] = "ran" if cell.execution_count and not errors else "not run"
            continue
        results[grade_id] = "error" if errors else ("ok" if "ok" in text else "nothing")
        if grade_id == WRONG_CELL:
            shown = re.sub(r"\x1b\[[0-9;]*m", "", "\n".join(errors[0].traceback))
            assert shown.startswith("tof_distance: case 1 of"), shown
            assert len(shown.splitlines()) <= 15 and "robotsense/grading" not in shown
    assert results.pop(WRONG_CELL) == "error"
    assert results and set(results.values()) == {"ok", "ran"}, results
    items = [m.strip() for m in menu if m.strip()]
    assert "Assignment List" in items, items
    assert not [m for m in items if "Formgrader" in m or "Create Assignment" in m], items
    assert create == 0
    assert validate_buttons == 1  # nbgrader's Validate stays
