"""The notebook client waits for each kernel reply in slices of 1 s (book build and tests).

On these machines nbclient has been seen to miss a kernel's reply: both processes idle,
the reply already sent, and the client's wait waking only when its timeout (the cell's
300 s) ran out; one chapter of a book build took 312 s instead of 12 s that way. A new
wait sees the waiting reply at once, so waiting in slices of 1 s bounds such a stall to a
second and changes nothing else (the cell's own time limit still holds).

As a Sphinx extension (``_config.yml``, ``local_extensions``) it makes the build's
notebook client (myst-nb through jupyter-cache, which runs nbclient in the build's
process) wait so. ``tests/run_notebook.py`` uses :func:`sliced_client` for the chapters
the tests run on their own; it needs nothing but nbclient.
"""

from __future__ import annotations

import time
from queue import Empty
from typing import Any


def sliced(get_msg: Any) -> Any:
    """A channel's ``get_msg`` that waits at most 1 s at a time, up to ``timeout``."""

    async def get_msg_sliced(timeout: float | None = None) -> Any:
        end = None if timeout is None else time.monotonic() + timeout
        while True:
            left = None if end is None else end - time.monotonic()
            try:
                return await get_msg(timeout=1.0 if left is None else max(0.0, min(1.0, left)))
            except Empty:
                if left is not None and left <= 1.0:
                    raise

    return get_msg_sliced


def _patch(client_class: Any) -> None:
    """Make ``client_class`` (an nbclient NotebookClient class) wait in slices."""
    if getattr(client_class, "_sliced_wait", False):
        return
    start = client_class.async_start_new_kernel_client

    async def async_start_new_kernel_client(self: Any) -> Any:
        kc = await start(self)
        kc.shell_channel.get_msg = sliced(kc.shell_channel.get_msg)
        return kc

    client_class.async_start_new_kernel_client = async_start_new_kernel_client
    client_class._sliced_wait = True


def sliced_client(nb: Any, **kwargs: Any) -> Any:
    """An nbclient NotebookClient of ``nb`` that waits for each reply in slices of 1 s."""
    from nbclient import NotebookClient

    class Sliced(NotebookClient):
        pass

    _patch(Sliced)
    return Sliced(nb, **kwargs)


def setup(app: Any) -> dict:
    from nbclient.client import NotebookClient

    _patch(NotebookClient)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}
