"""Shared pytest configuration: a deterministic hypothesis profile, a seeded generator, and
the split of the suite over pytest-xdist's workers.

``make test`` runs ``pytest -n 2 --dist loadgroup --no-loadscope-reorder``: the tests go to
two workers one by one in the order of the collection, except those of a group, which go
together to one worker. xdist 3.8's own ``loadgroup`` does not group with pytest 9.2 (it
renames the node ids, which pytest 9.2 no longer lets it do: pytest-xdist issue 1386), so
here the workers write the groups into the run's shared folder and the controller's
scheduler (:class:`GroupScheduling`, xdist's scope scheduler) reads them. Here (only under
xdist):

- the tests that share an expensive module-scoped fixture get one group, so that it is made
  once (:data:`BY_FILE`, :data:`BY_PARAM`); what several files share (the built book, the
  generated course, the student venvs) is made once per run by :mod:`shared_cache`;
- the collection is put in an order that keeps both workers busy: the book build first
  (the longest chain), then the other long groups, the quick tests, and last the tests
  that read the built book, which is ready by the time a worker gets there
  (:data:`FIRST`, :data:`LAST`).
"""

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
import shared_cache
from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60)
settings.load_profile("ci")

#: files whose tests share a module-scoped fixture that takes long to make: one group each
BY_FILE = {
    "test_book.py",
    "test_browser.py",
    "test_jupyterlab.py",
    "test_course_hostile.py",
    "test_course_cluster.py",
    "test_course_every_assignment.py",
    "test_course_sync.py",
    "test_course_trusted.py",
    "test_course_sandbox.py",
}
#: files with a parametrized module-scoped fixture (fixture, its parameter): the tests that
#: use it get one group per value (one assignment's autograding run, one Python's venv)
BY_PARAM = {
    "test_assignments.py": ("graded", "assignment"),
    "test_student_install.py": ("student_env", "student_env"),
    "test_course_redact.py": ("built", "built"),
}
#: files handed out first, longest first (the book build is the longest chain)
FIRST = [
    "test_book.py",
    "test_course_hostile.py",
    "test_assignments.py",
    "test_student_install.py",
    "test_course_cluster.py",
    "test_jupyterlab.py",
    "test_course_postgres.py",
    "test_course_every_assignment.py",
    "test_course.py",
    "test_course_damage.py",
]
#: files handed out last: they need the built book
LAST = ["test_browser.py", "test_chapter_notebooks.py"]
#: the shared folder this process made (the controller's), removed at the end of the run
_SHARED = pytest.StashKey[str]()


def pytest_configure(config: pytest.Config) -> None:
    """The controlling process (not an xdist worker) makes the run's shared folder and, under
    xdist, uses the grouping scheduler."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        return
    if not os.environ.get(shared_cache.ENV):
        folder = tempfile.mkdtemp(prefix="robotsense-tests-")
        os.environ[shared_cache.ENV] = folder  # inherited by the workers it starts
        config.stash[_SHARED] = folder
    if config.pluginmanager.hasplugin("xdist"):
        config.pluginmanager.register(_Scheduler(), "robotsense-scheduler")


def _groups_file() -> Path:
    return shared_cache.shared_root() / f"groups-{os.environ['PYTEST_XDIST_WORKER']}.json"


class _Scheduler:
    @pytest.hookimpl
    def pytest_xdist_make_scheduler(self, config: pytest.Config, log):
        if config.getvalue("dist") != "loadgroup":
            return None
        from xdist.scheduler import LoadScopeScheduling

        class GroupScheduling(LoadScopeScheduling):
            """xdist's scope scheduler, with the groups the workers wrote (else one test)."""

            groups: dict[str, str] | None = None

            def _split_scope(self, nodeid: str) -> str:
                if self.groups is None:
                    found = sorted(shared_cache.shared_root().glob("groups-*.json"))
                    self.groups = json.loads(found[0].read_text()) if found else {}
                return self.groups.get(nodeid, nodeid)

        return GroupScheduling(config, log)


def pytest_unconfigure(config: pytest.Config) -> None:
    folder = config.stash.get(_SHARED, None)
    if folder is not None:
        del os.environ[shared_cache.ENV]
        if not os.environ.get("KEEP_BOOK_BUILD"):
            shutil.rmtree(folder, ignore_errors=True)


def _group(item: pytest.Item) -> str | None:
    name = Path(str(item.fspath)).name
    if name in BY_FILE:
        return name
    if name in BY_PARAM:
        fixture, param = BY_PARAM[name]
        callspec = getattr(item, "callspec", None)
        if fixture in getattr(item, "fixturenames", ()) and callspec is not None:
            return f"{name}[{callspec.params[param]}]"
    return None


def _rank(item: pytest.Item) -> int:
    name = Path(str(item.fspath)).name
    if name in FIRST:
        return FIRST.index(name)
    if name in LAST:
        return len(FIRST) + 1 + LAST.index(name)
    return len(FIRST)


@pytest.hookimpl(wrapper=True)
def pytest_collection_modifyitems(items: list[pytest.Item]):
    """Under xdist: the order (after pytest's own) and the groups, for GroupScheduling."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return (yield)
    groups = {}
    result = yield
    items.sort(key=_rank)  # stable: the order within a file stays pytest's
    for item in items:
        group = _group(item)
        if group is not None:
            groups[item.nodeid] = group
    _groups_file().write_text(json.dumps(groups))  # read by GroupScheduling
    return result


@pytest.fixture
def rng() -> np.random.Generator:
    """A freshly seeded generator: every test that uses it sees the same numbers."""
    return np.random.default_rng(20261214)
