"""The sandbox of the grading kernel: its limits, its view of the file system, its mode.

Modes (:func:`choose_mode`):

``bwrap``
    Debian's ``bubblewrap``: the kernel sees ``/usr``, ``/etc`` and the Python installation
    read-only, its own folder read-write, an empty private ``/tmp``; it has no network (a
    network namespace of its own with nothing but a loopback), its own process namespace
    (it cannot see or signal the worker or other students' kernels) and dies with its
    parent. Run as root, the kernel also gets an unprivileged user id of its own.
``limits``
    No bubblewrap (``bwrap`` missing or not allowed to create namespaces): only the
    resource limits and the private folder. The kernel could read what the worker's user
    can read and open network connections: ``course grade`` says so when it starts.

The limits (:class:`Limits`) hold in both modes.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

#: Unprivileged user id of job slot ``k`` when grading runs as root: ``BASE_UID + k``, and
#: ``BASE_UID + UID_SPAN + k`` for every other kernel of the slot (:func:`kernel_uid`).
BASE_UID = 61000
#: Slot numbers stay below this (local slots from 0, cluster slots from 64: .cluster).
UID_SPAN = 256


def kernel_uid(slot: int, number: int) -> int:
    """The user id of the ``number``-th kernel a job slot starts (when grading as root).

    A slot's kernels alternate between two user ids, so that the next student's kernel can
    start while the current one runs without sharing its user: the limit on processes
    counts per user, and a user may signal or trace its own processes.
    """
    if not 0 <= slot < UID_SPAN:
        raise ValueError(f"slot must be in [0, {UID_SPAN}), got {slot}")
    return BASE_UID + slot + UID_SPAN * (number % 2)


@dataclass(frozen=True)
class Limits:
    """Resource limits of one grading kernel (``setrlimit``; per process unless stated).

    Attributes
    ----------
    memory_bytes : int
        Address space (``RLIMIT_AS``): an allocation beyond it raises ``MemoryError``.
    processes : int
        Processes and threads of the kernel's user (``RLIMIT_NPROC``): stops a fork bomb.
    cpu_seconds : int
        CPU time of the kernel process (``RLIMIT_CPU``): a last resort behind the per-cell
        time limit, which is wall-clock.
    file_bytes : int
        Largest file the kernel may write (``RLIMIT_FSIZE``).
    open_files : int
        Open file descriptors (``RLIMIT_NOFILE``).
    output_bytes : int
        Output a cell may send back (text, images); the rest is cut with a note.
    disk_bytes : int
        Total size of everything the kernel may write (its folder is a tmpfs of this size
        in ``bwrap`` mode): many files under ``file_bytes`` cannot fill the disk.
    """

    memory_bytes: int = 4 * 2**30
    processes: int = 256
    cpu_seconds: int = 1800
    file_bytes: int = 256 * 2**20
    open_files: int = 1024
    output_bytes: int = 2 * 2**20
    disk_bytes: int = 512 * 2**20

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise ValueError(f"Limits.{name} must be a positive integer, got {value!r}")

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


def bwrap_works() -> bool:
    """Whether ``bwrap`` exists and may create the namespaces the sandbox needs."""
    exe = shutil.which("bwrap")
    if exe is None:
        return False
    probe = [exe, "--unshare-all", "--die-with-parent", "--ro-bind", "/", "/", "true"]
    try:
        done = subprocess.run(probe, capture_output=True, timeout=30, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


def choose_mode(requested: str = "auto") -> str:
    """``"bwrap"`` or ``"limits"``; ``requested`` is "auto", "bwrap" or "limits".

    Raises ValueError for "bwrap" when bubblewrap cannot run here, and for other values.
    """
    if requested not in ("auto", "bwrap", "limits"):
        raise ValueError(f"sandbox must be 'auto', 'bwrap' or 'limits', got {requested!r}")
    if requested == "limits":
        return "limits"
    works = bwrap_works()
    if requested == "bwrap" and not works:
        raise ValueError(
            "sandbox 'bwrap' asked for, but bubblewrap cannot run here (install Debian's "
            "bubblewrap package; it needs user namespaces or root)"
        )
    return "bwrap" if works else "limits"


def python_binds() -> list[str]:
    """Folders the kernel needs read-only: the Python installation, the environment, and
    every folder of ``sys.path`` outside them (e.g. an editable install's source folder).

    The course folder and the working directory are never among them.
    """
    paths = {os.path.realpath(sys.base_prefix), os.path.realpath(sys.prefix), sys.prefix}
    for entry in sys.path:
        if entry and os.path.isabs(entry) and os.path.isdir(entry):
            paths.add(os.path.realpath(entry))
    cwd = os.path.realpath(os.getcwd())
    keep: list[str] = []
    for p in sorted(paths, key=len):
        real = os.path.realpath(p)
        if real in ("/", "/usr", "/etc") or cwd == real or cwd.startswith(real + os.sep):
            continue
        if any(p == k or p.startswith(k + os.sep) for k in keep):
            continue
        keep.append(p)
    return keep


def bwrap_command(
    kernel: list[str],
    kernel_dir: Path,
    binds: list[str],
    uid: int | None = None,
    disk_bytes: int = Limits.disk_bytes,
    overlay: tuple[str, str] | None = None,
) -> list[str]:
    """The ``bwrap`` command line that runs ``kernel`` in the sandbox described above.

    With ``uid`` (grading as root), bwrap runs privileged, without a user namespace, and
    the kernel drops to ``uid`` with ``setpriv`` inside it, so that the limit on processes
    applies (root is exempt from it); otherwise bwrap makes a user namespace as the user.

    Inside the sandbox ``kernel_dir`` is a tmpfs of ``disk_bytes`` bytes holding empty
    ``home``, ``work`` and ``tmp`` folders: all the kernel may write, in memory, never on the
    grader's disk. Only ``kernel_dir/ipc`` (where the kernel creates the sockets the worker
    connects to) and ``kernel_dir/connection.json`` (read-only) are the host's, when they
    exist as this command is built.

    ``overlay`` ``(copy, folder)`` mounts the folder ``copy`` read-only over ``folder`` (one
    of the bound ones): the library without the graded tasks' answers
    (:mod:`.redact`) in place of the package, whose own files the kernel then cannot see.
    """
    if not isinstance(disk_bytes, int) or isinstance(disk_bytes, bool) or disk_bytes <= 0:
        raise ValueError(f"disk_bytes must be a positive integer, got {disk_bytes!r}")
    exe = shutil.which("bwrap") or "bwrap"
    cmd = [exe, "--die-with-parent", "--unshare-ipc", "--unshare-pid", "--unshare-net"]
    cmd += ["--unshare-uts", "--unshare-cgroup-try"]
    if uid is None:
        cmd += ["--unshare-user", "--cap-drop", "ALL"]
    else:
        cmd += ["--cap-drop", "ALL", "--cap-add", "CAP_SETUID", "--cap-add", "CAP_SETGID"]
    cmd += ["--ro-bind", "/usr", "/usr", "--ro-bind", "/etc", "/etc"]
    for top in ("bin", "sbin", "lib", "lib32", "lib64", "libx32"):
        path = Path("/") / top
        if path.is_symlink():
            cmd += ["--symlink", os.readlink(path), str(path)]
        elif path.is_dir():
            cmd += ["--ro-bind", str(path), str(path)]
    cmd += ["--proc", "/proc", "--dev", "/dev", "--tmpfs", "/tmp"]
    made: set[str] = {"/", "/usr", "/etc", "/tmp", "/proc", "/dev"}
    for bind in [*binds, str(kernel_dir)]:
        # bwrap makes missing parents of a mount point 0700: make them traversable
        for parent in reversed(Path(bind).parents):
            if str(parent) not in made:
                made.add(str(parent))
                cmd += ["--perms", "0755", "--dir", str(parent)]
        made.add(bind)
        if bind != str(kernel_dir):
            cmd += ["--ro-bind", bind, bind]
    if overlay is not None:
        copy, folder = overlay
        if not any(folder == b or folder.startswith(b.rstrip("/") + "/") for b in binds):
            raise ValueError(f"overlay folder {folder!r} is not inside a bound folder")
        cmd += ["--ro-bind", copy, folder]
    # the kernel's folder: a size-limited tmpfs (world-writable folders inside it, because
    # as root the tmpfs belongs to root and the kernel runs as another user)
    cmd += ["--perms", "0755", "--size", str(disk_bytes), "--tmpfs", str(kernel_dir)]
    for sub in ("home", "work", "tmp"):
        cmd += ["--perms", "0777", "--dir", str(kernel_dir / sub)]
    if (kernel_dir / "ipc").is_dir():
        cmd += ["--bind", str(kernel_dir / "ipc"), str(kernel_dir / "ipc")]
    if (kernel_dir / "connection.json").is_file():
        connection = str(kernel_dir / "connection.json")
        cmd += ["--ro-bind", connection, connection]
    # nothing but the kernel's folder is writable: not bwrap's own root, not /tmp or
    # /dev/shm (memory no limit would count); TMPDIR is kernel_dir/tmp, in the sized tmpfs
    cmd += ["--remount-ro", "/", "--remount-ro", "/tmp", "--remount-ro", "/dev"]
    cmd += ["--chdir", str(kernel_dir / "work"), "--"]
    if uid is not None:
        setpriv = shutil.which("setpriv") or "/usr/bin/setpriv"
        cmd += [setpriv, f"--reuid={uid}", f"--regid={uid}", "--clear-groups", "--"]
    return [*cmd, *kernel]


def kernel_env(kernel_dir: Path, path: str) -> dict[str, str]:
    """The kernel's whole environment: nothing of the worker's, no secrets, one thread."""
    home = str(kernel_dir / "home")
    return {
        "PATH": path,
        "HOME": home,
        "TMPDIR": str(kernel_dir / "tmp"),
        "LANG": "C.UTF-8",
        "LC_ALL": "C.UTF-8",
        "MPLBACKEND": "Agg",
        "MPLCONFIGDIR": os.path.join(home, ".matplotlib"),
        "IPYTHONDIR": os.path.join(home, ".ipython"),
        "JUPYTER_CONFIG_DIR": os.path.join(home, ".jupyter"),
        "PYTHONNOUSERSITE": "1",
        "PYTHONDONTWRITEBYTECODE": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
    }
