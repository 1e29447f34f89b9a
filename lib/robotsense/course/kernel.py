"""Start the grading kernel (the one process that runs a student's code) inside a sandbox.

``python -m robotsense.course.kernel SETTINGS.json -f CONNECTION_FILE [kernel args]`` is the
command line of the kernel that :class:`.execute.GuardedExecute` starts. It runs as the
grading worker's user (trusted code, no student code yet) and then

1. copies the connection file into the kernel's own folder ``kernel_dir`` (the kernel
   talks to the worker over Unix sockets in ``kernel_dir/ipc``: no network is needed);
2. sets the resource limits of :class:`.sandbox.Limits` with ``setrlimit`` (address space,
   processes, CPU seconds, file size, open files, no core files);
3. when it runs as root, gives ``kernel_dir`` to the unprivileged ``uid`` of the job slot,
   which the kernel then runs as (the limit on processes counts per user, and root is
   exempt from it);
4. replaces itself by ``bwrap`` (bubblewrap) with the argument list of
   :func:`.sandbox.bwrap_command`: a read-only view of the system and of the Python
   environment, ``kernel_dir`` the only writable folder, a private ``/tmp``, no network,
   its own process namespace, dying with its parent; or, in ``limits`` mode (no bwrap),
   directly by the kernel with those limits.

The kernel is IPython's (``ipykernel_launcher``), started by :data:`LAUNCHER`, which first
imports the modules of the settings' ``preload`` list (the library and numpy, which the
grader imports before any student code anyway: done while the kernel starts, nothing is
bound in the notebook's namespace).

The kernel never sees the course folder, the gradebook, the other submissions, the
solutions or the notebook it is grading: the worker sends it one cell at a time.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import sys
from pathlib import Path

from .sandbox import Limits, bwrap_command, kernel_env

#: ``python -c`` program of the kernel: import the modules named in ``sys.argv[1]`` (a JSON
#: list; one that cannot be imported is skipped), then run IPython's kernel as
#: ``python -m ipykernel_launcher`` does with the rest of the command line. (This module's
#: names are not the notebook's: the kernel's shell makes its own ``__main__``.)
LAUNCHER = (
    "import sys, json, importlib\n"
    "if sys.path and sys.path[0] == '':\n"
    "    del sys.path[0]\n"
    "for _name in json.loads(sys.argv.pop(1)):\n"
    "    try:\n"
    "        importlib.import_module(_name)\n"
    "    except Exception:\n"
    "        pass\n"
    "from ipykernel import kernelapp\n"
    "kernelapp.launch_new_instance()\n"
)


def kernel_command(python: str, connection: str, extra: list[str], preload: list[str]) -> list:
    """The kernel's command line: :data:`LAUNCHER` with the modules to import first."""
    names = [str(m) for m in preload if isinstance(m, str) and m.replace(".", "").isidentifier()]
    return [python, "-c", LAUNCHER, json.dumps(names), "-f", connection, *extra]


def _set_limits(limits: Limits, uid: int | None) -> None:
    nproc = limits.processes
    if uid is None:  # same user as the worker: count the user's processes already running
        nproc += _processes_of(os.getuid())
    pairs = [
        (resource.RLIMIT_AS, limits.memory_bytes),
        (resource.RLIMIT_NPROC, nproc),
        (resource.RLIMIT_CPU, limits.cpu_seconds),
        (resource.RLIMIT_FSIZE, limits.file_bytes),
        (resource.RLIMIT_NOFILE, limits.open_files),
        (resource.RLIMIT_CORE, 0),
    ]
    for what, value in pairs:
        _, hard = resource.getrlimit(what)
        if hard != resource.RLIM_INFINITY:
            value = min(value, hard)
        resource.setrlimit(what, (value, value))


def _processes_of(uid: int) -> int:
    count = 0
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            if entry.stat().st_uid == uid:
                count += 1
        except OSError:
            pass
    return count


def _reachable(path: str) -> bool:
    """Whether any user may run ``path``: every folder above it passable by others."""
    real = Path(os.path.realpath(path))
    return all(os.stat(p).st_mode & 0o001 for p in real.parents) and bool(
        os.stat(real).st_mode & 0o001
    )


def _chown_tree(top: Path, uid: int) -> None:
    os.chown(top, uid, uid)
    for folder, dirs, files in os.walk(top):
        for name in dirs + files:
            os.chown(os.path.join(folder, name), uid, uid, follow_symlinks=False)


def main(argv: list[str]) -> int:
    if len(argv) < 3 or argv[1] != "-f":
        sys.stderr.write(
            "usage: python -m robotsense.course.kernel SETTINGS.json -f CONNECTION_FILE ...\n"
        )
        return 2
    settings = json.loads(Path(argv[0]).read_text())
    kernel_dir = Path(settings["kernel_dir"])
    connection = kernel_dir / "connection.json"
    shutil.copyfile(argv[2], connection)
    extra = [a for a in argv[3:] if a.startswith("--HistoryManager.")]
    limits = Limits(**settings["limits"])
    uid = settings.get("uid") if os.geteuid() == 0 else None
    if uid is not None and settings["mode"] != "bwrap" and not _reachable(settings["python"]):
        uid = None  # without bwrap the other user could not even start Python: stay root
    if uid is not None:
        _chown_tree(kernel_dir, uid)
    python = settings["python"]
    kernel = kernel_command(python, str(connection), extra, settings.get("preload", []))
    env = kernel_env(kernel_dir, settings["path"])
    library = settings.get("library")  # [copy, package]: see robotsense.course.redact
    if library and settings["mode"] != "bwrap":
        env["PYTHONPATH"] = os.path.dirname(library[0])
    # what the kernel (or a student's C code) writes to its own stdout/stderr goes to a file
    log = os.open(kernel_dir / "kernel.log", os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.close(log)
    _set_limits(limits, uid)
    if settings["mode"] == "bwrap":  # bwrap (as root: setpriv inside it) drops the user id
        command = bwrap_command(
            kernel,
            kernel_dir,
            settings["binds"],
            uid,
            disk_bytes=limits.disk_bytes,
            overlay=tuple(library) if library else None,
        )
    else:
        command = kernel
        os.chdir(kernel_dir / "work")
        if uid is not None:
            os.setgroups([])
            os.setgid(uid)
            os.setuid(uid)
    os.execve(command[0], command, env)
    return 127  # not reached


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
