"""Execute a notebook with nbclient, waiting for each reply in slices of 1 s.

Imported by tests/test_chapter_notebooks.py (:func:`sliced_client`, from the book's
extension ``_ext/sliced_wait.py``) and run as a script by
another interpreter, e.g. a student's venv, where it needs nothing but nbformat and nbclient
(both come with nbgrader)::

    python run_notebook.py NOTEBOOK OUTPUT --timeout 300 --kernel python3

executes ``NOTEBOOK`` in its own folder and writes the executed notebook to ``OUTPUT``, also
when a cell raised (the error is in the cell's outputs). Exit status 0 when every cell ran.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

# the book's own extension holds the sliced wait (the build uses it too)
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "_ext"))
from sliced_wait import sliced_client  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    import nbformat
    from nbclient.exceptions import CellExecutionError

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("notebook", type=Path)
    parser.add_argument("output", type=Path)
    parser.add_argument("--timeout", type=int, default=300, help="seconds per cell")
    parser.add_argument("--kernel", default="python3")
    args = parser.parse_args(argv)
    nb = nbformat.read(args.notebook, as_version=4)
    client = sliced_client(
        nb,
        timeout=args.timeout,
        kernel_name=args.kernel,
        resources={"metadata": {"path": str(args.notebook.resolve().parent)}},
    )
    status = 0
    try:
        client.execute()
    except CellExecutionError as exc:
        print(str(exc)[-4000:], file=sys.stderr)
        status = 1
    args.output.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, args.output)
    return status


if __name__ == "__main__":
    sys.exit(main())
