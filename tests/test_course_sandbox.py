"""Tests of robotsense.course.sandbox: limits, mode choice, the bwrap command, the kernel env.

The last tests start a real process through bubblewrap when it works here (skipped otherwise).
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from robotsense.course import sandbox
from robotsense.course.sandbox import (
    BASE_UID,
    UID_SPAN,
    Limits,
    bwrap_command,
    choose_mode,
    kernel_env,
    kernel_uid,
    python_binds,
)

FIELDS = [f.name for f in dataclasses.fields(Limits)]


# ---------------------------------------------------------------------------- user ids
def test_a_slots_consecutive_kernels_alternate_between_two_user_ids_of_its_own():
    # the next student's kernel starts while the current one runs: never as the same user
    for slot in (0, 1, 63, 64, UID_SPAN - 1):
        uids = [kernel_uid(slot, n) for n in range(4)]
        assert uids[0] != uids[1] and uids[0] == uids[2] and uids[1] == uids[3]
        assert uids[0] == BASE_UID + slot  # the first kernel: the slot's documented uid
    every = {kernel_uid(slot, n) for slot in range(UID_SPAN) for n in (0, 1)}
    assert len(every) == 2 * UID_SPAN  # no two slots share a user id
    assert min(every) == BASE_UID and max(every) < 65534  # 65534: nobody


@pytest.mark.parametrize("bad", [-1, UID_SPAN, UID_SPAN + 5])
def test_kernel_uid_refuses_a_slot_outside_its_span_naming_it(bad):
    with pytest.raises(ValueError, match=r"slot must be in \[0, 256\)"):
        kernel_uid(bad, 0)


# ---------------------------------------------------------------------------- Limits
def test_limits_defaults_are_valid_and_as_dict_round_trips():
    limits = Limits()
    assert set(limits.as_dict()) == set(FIELDS)
    assert Limits(**limits.as_dict()) == limits


@pytest.mark.parametrize("name", FIELDS)
@pytest.mark.parametrize("bad", [0, -1, True, 1.5, "10", None], ids=repr)
def test_limits_refuse_a_value_that_is_not_a_positive_integer_naming_the_field(name, bad):
    with pytest.raises(ValueError, match=rf"Limits\.{name} must be a positive integer"):
        Limits(**{name: bad})


def test_limits_accept_one_as_the_smallest_value():
    assert Limits(**dict.fromkeys(FIELDS, 1)).as_dict() == dict.fromkeys(FIELDS, 1)


# ------------------------------------------------------------------------ choose_mode
def _bwrap_must_not_run():
    raise AssertionError("bwrap_works() was called")


def test_choose_mode_limits_never_probes_bwrap(monkeypatch):
    monkeypatch.setattr(sandbox, "bwrap_works", _bwrap_must_not_run)
    assert choose_mode("limits") == "limits"


@pytest.mark.parametrize(("works", "mode"), [(True, "bwrap"), (False, "limits")])
def test_choose_mode_auto_takes_bwrap_only_when_it_works(monkeypatch, works, mode):
    monkeypatch.setattr(sandbox, "bwrap_works", lambda: works)
    assert choose_mode("auto") == mode
    assert choose_mode() == mode


def test_choose_mode_bwrap_asked_for_but_not_working_raises(monkeypatch):
    monkeypatch.setattr(sandbox, "bwrap_works", lambda: False)
    with pytest.raises(ValueError, match="bubblewrap cannot run here"):
        choose_mode("bwrap")


def test_choose_mode_bwrap_when_it_works(monkeypatch):
    monkeypatch.setattr(sandbox, "bwrap_works", lambda: True)
    assert choose_mode("bwrap") == "bwrap"


@pytest.mark.parametrize("bad", ["", "none", "BWRAP", "off", None])
def test_choose_mode_refuses_an_unknown_value(monkeypatch, bad):
    monkeypatch.setattr(sandbox, "bwrap_works", _bwrap_must_not_run)
    with pytest.raises(ValueError, match="sandbox must be 'auto', 'bwrap' or 'limits'"):
        choose_mode(bad)


def test_bwrap_works_is_false_without_a_bwrap_executable(monkeypatch):
    monkeypatch.setattr(sandbox.shutil, "which", lambda name: None)
    assert sandbox.bwrap_works() is False


# ---------------------------------------------------------------------- bwrap_command
KERNEL = ["/opt/env/bin/python", "-m", "ipykernel_launcher", "-f", "/k/connection.json"]
BINDS = ["/opt/env", "/srv/course-tools/lib", "/srv/course-tools/.venv"]


def _split(cmd: list[str]) -> tuple[list[str], list[str]]:
    """(bwrap's options, what it runs): split at the first "--"."""
    cut = cmd.index("--")
    return cmd[:cut], cmd[cut + 1 :]


def _mounts(options: list[str]) -> list[tuple[int, str, str, str]]:
    """(index, option, source, destination) of each bind in bwrap's options."""
    found = []
    for i, opt in enumerate(options):
        if opt in ("--bind", "--ro-bind", "--dev-bind", "--bind-try", "--ro-bind-try"):
            found.append((i, opt, options[i + 1], options[i + 2]))
    return found


def _created_before(options: list[str], index: int) -> set[str]:
    """Folders that exist in the sandbox before option ``index``: mounts and --dir."""
    made = {"/"}
    for i, opt in enumerate(options[:index]):
        if opt in ("--bind", "--ro-bind", "--symlink"):
            made.add(options[i + 2])
        elif opt in ("--dir", "--tmpfs", "--proc", "--dev"):
            made.add(options[i + 1])
    return made


@pytest.fixture(params=[None, BASE_UID + 3], ids=["as-user", "as-root-uid"])
def command(request, tmp_path):
    kernel_dir = tmp_path / "slot-3" / "kernels" / "kernel-abc"
    (kernel_dir / "ipc").mkdir(parents=True)
    (kernel_dir / "connection.json").write_text("{}")
    uid = request.param
    return bwrap_command(KERNEL, kernel_dir, BINDS, uid), kernel_dir, uid


def test_bwrap_command_cuts_the_network_pids_and_dies_with_its_parent(command):
    cmd, _, _ = command
    options, _ = _split(cmd)
    assert Path(options[0]).name == "bwrap"
    for flag in ("--unshare-net", "--unshare-pid", "--die-with-parent", "--unshare-ipc"):
        assert flag in options
    for flag in ("--share-net", "--unshare-all", "--dev-bind", "--bind-try"):
        assert flag not in options


def test_bwrap_command_kernel_dir_is_a_sized_tmpfs_and_only_its_ipc_is_a_writable_bind(command):
    cmd, kernel_dir, _ = command
    options, _ = _split(cmd)
    mounts = _mounts(options)
    writable = [(src, dst) for _, opt, src, dst in mounts if opt == "--bind"]
    assert writable == [(str(kernel_dir / "ipc"), str(kernel_dir / "ipc"))]
    tmpfs = options.index("--tmpfs", options.index("/tmp") + 1)
    assert options[tmpfs + 1] == str(kernel_dir)
    assert options[tmpfs - 2 : tmpfs] == ["--size", str(Limits().disk_bytes)]
    # the host's ipc folder and connection file are mounted into the tmpfs, after it
    (ipc_at,) = [i for i, _, src, _ in mounts if src == str(kernel_dir / "ipc")]
    (conn_at,) = [i for i, o, src, _ in mounts if src.endswith("connection.json")]
    assert tmpfs < ipc_at and tmpfs < conn_at
    assert options[conn_at] == "--ro-bind"
    read_only = {src for _, opt, src, dst in mounts if opt == "--ro-bind" and src == dst}
    assert set(BINDS) <= read_only
    assert {"/usr", "/etc"} <= read_only
    assert "/" not in {src for _, _, src, _ in mounts}
    assert all(src == dst for _, _, src, dst in mounts)


def test_bwrap_command_makes_each_ancestor_of_a_bind_0755_before_it(command):
    cmd, kernel_dir, _ = command
    options, _ = _split(cmd)
    for i, opt in enumerate(options):
        if opt == "--dir":  # the kernel's own folders (in its tmpfs) are writable by it
            mode = "0777" if Path(options[i + 1]).parent == kernel_dir else "0755"
            assert options[i - 2 : i] == ["--perms", mode], f"--dir {options[i + 1]}"
    for index, _, _, dst in _mounts(options):
        made = _created_before(options, index)
        for parent in Path(dst).parents:
            assert str(parent) in made, f"{parent} (of {dst}) not made before its bind"
    dirs = [options[i + 1] for i, opt in enumerate(options) if opt == "--dir"]
    assert len(dirs) == len(set(dirs))  # each made once
    assert str(kernel_dir.parent) in dirs


def test_bwrap_command_starts_in_the_kernels_work_folder_and_runs_the_kernel_last(command):
    cmd, kernel_dir, _ = command
    options, run = _split(cmd)
    assert options[options.index("--chdir") + 1] == str(kernel_dir / "work")
    assert run[-len(KERNEL) :] == KERNEL


def test_bwrap_command_with_a_uid_drops_to_it_with_setpriv_inside(tmp_path):
    uid = BASE_UID + 7
    cmd = bwrap_command(KERNEL, tmp_path / "k", BINDS, uid)
    options, run = _split(cmd)
    assert "--unshare-user" not in options
    assert Path(run[0]).name == "setpriv"
    assert run[1:5] == [f"--reuid={uid}", f"--regid={uid}", "--clear-groups", "--"]
    assert run[5:] == KERNEL
    assert options[options.index("--cap-drop") + 1] == "ALL"
    added = {options[i + 1] for i, o in enumerate(options) if o == "--cap-add"}
    assert added == {"CAP_SETUID", "CAP_SETGID"}


def test_bwrap_command_without_a_uid_makes_a_user_namespace_and_no_setpriv(tmp_path):
    cmd = bwrap_command(KERNEL, tmp_path / "k", BINDS, None)
    options, run = _split(cmd)
    assert "--unshare-user" in options
    assert options[options.index("--cap-drop") + 1] == "ALL"
    assert "--cap-add" not in options
    assert not any("setpriv" in a for a in cmd)
    assert run == KERNEL


# ------------------------------------------------------------------------ python_binds
def _is_cwd_or_parent(path: str, cwd: str) -> bool:
    return cwd == path or cwd.startswith(path.rstrip("/") + "/")


@pytest.fixture
def in_course(tmp_path, monkeypatch):
    """cwd = <tmp>/course/scratch/work; sys.path holds it, its parents and system folders."""
    course = tmp_path / "course"
    cwd = course / "scratch" / "work"
    cwd.mkdir(parents=True)
    (tmp_path / "link-to-course").symlink_to(course)
    tools = tmp_path / "tools"  # a folder that may be bound: outside the course
    tools.mkdir()
    monkeypatch.chdir(cwd)
    entries = [
        str(cwd),
        str(cwd.parent),
        str(course),
        str(tmp_path / "link-to-course"),
        str(tmp_path),
        "/",
        "/usr",
        "/etc",
        str(tools),
        "",
        "relative/path",
        str(tmp_path / "does-not-exist"),
    ]
    monkeypatch.setattr(sys, "path", [*entries, *sys.path])
    return os.path.realpath(cwd), str(tools)


def test_python_binds_never_hold_the_cwd_a_parent_of_it_or_system_roots(in_course):
    cwd, tools = in_course
    binds = python_binds()
    assert binds
    for path in binds:
        assert not _is_cwd_or_parent(os.path.realpath(path), cwd), path
        assert not _is_cwd_or_parent(path, cwd), path
        assert path not in ("/", "/usr", "/etc")
        assert os.path.isabs(path)
    assert tools in binds
    assert os.path.realpath(sys.prefix) in binds or any(
        os.path.realpath(sys.prefix).startswith(b + "/") for b in binds
    )


def test_python_binds_hold_no_folder_inside_another(in_course):
    binds = python_binds()
    for a in binds:
        for b in binds:
            assert a == b or not a.startswith(b.rstrip("/") + "/"), (a, b)


def test_python_binds_leave_out_the_environment_when_it_contains_the_cwd(monkeypatch):
    monkeypatch.chdir(os.path.realpath(sys.prefix))
    prefix = os.path.realpath(sys.prefix)
    assert all(not _is_cwd_or_parent(os.path.realpath(p), prefix) for p in python_binds())


def test_python_binds_leave_out_a_symlinked_prefix_that_leads_to_the_cwd(tmp_path, monkeypatch):
    course = tmp_path / "course"
    (course / "work").mkdir(parents=True)
    (tmp_path / "prefix-link").symlink_to(course)
    monkeypatch.chdir(course / "work")
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "prefix-link"))
    cwd = os.path.realpath(course / "work")
    assert all(not _is_cwd_or_parent(os.path.realpath(p), cwd) for p in python_binds())


# -------------------------------------------------------------------------- kernel_env
def test_kernel_env_holds_nothing_of_the_parent_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("COURSE_SECRET_TOKEN", "hunter2-secret")
    monkeypatch.setenv("PYTHONPATH", "/solutions")
    monkeypatch.setenv("LD_PRELOAD", "/evil.so")
    monkeypatch.setenv("JUPYTER_PATH", "/course")
    monkeypatch.setenv("HOME", "/root-of-the-grader")
    env = kernel_env(tmp_path / "k", "/venv/bin:/usr/bin:/bin")
    assert set(env) == {
        "PATH",
        "HOME",
        "TMPDIR",
        "LANG",
        "LC_ALL",
        "MPLBACKEND",
        "MPLCONFIGDIR",
        "IPYTHONDIR",
        "JUPYTER_CONFIG_DIR",
        "PYTHONNOUSERSITE",
        "PYTHONDONTWRITEBYTECODE",
        "OPENBLAS_NUM_THREADS",
        "OMP_NUM_THREADS",
        "MKL_NUM_THREADS",
    }
    assert all(isinstance(v, str) for v in env.values())
    assert not any("hunter2" in v or "/solutions" in v or "evil" in v for v in env.values())
    assert env["PATH"] == "/venv/bin:/usr/bin:/bin"
    home = str(tmp_path / "k" / "home")
    assert env["HOME"] == home
    for key in ("MPLCONFIGDIR", "IPYTHONDIR", "JUPYTER_CONFIG_DIR"):
        assert env[key].startswith(home + "/")
    assert env["OMP_NUM_THREADS"] == "1"


# ------------------------------------------------------------------ a real sandbox run
#: The kernel's writable space in the real runs (small, so filling it is quick).
DISK = 16 * 2**20
PROBE = r"""
import errno, json, os, socket, sys
secret, other = sys.argv[1], sys.argv[2]
def attempt(fn):
    try:
        fn()
        return "ok"
    except OSError as exc:
        return errno.errorcode.get(exc.errno, str(exc.errno))
def write(path):
    with open(path, "w") as f:
        f.write("x")
r = {}
r["net"] = attempt(lambda: socket.create_connection(("1.1.1.1", 80), timeout=10).close())
r["secret_exists"] = os.path.exists(secret) or os.path.exists(os.path.dirname(secret))
r["other_exists"] = os.path.exists(other)
write("written.txt")
r["work"] = open("written.txt").read()
r["cwd"] = os.getcwd()
r["root"] = attempt(lambda: write("/planted"))
r["usr"] = attempt(lambda: write("/usr/planted"))
r["prefix"] = attempt(lambda: write(os.path.join(sys.prefix, "planted")))
r["tmp"] = attempt(lambda: write("/tmp/planted"))
r["shm"] = attempt(lambda: write("/dev/shm/planted"))
r["tmpdir"] = attempt(lambda: write(os.path.join(os.environ.get("TMPDIR", "/nonexistent"), "t")))
r["uid"], r["gid"], r["groups"] = os.getuid(), os.getgid(), os.getgroups()
r["pids"] = sorted(int(p) for p in os.listdir("/proc") if p.isdigit())
r["env"] = sorted(os.environ)
r["ipc"] = attempt(lambda: write(os.path.join(os.path.dirname(os.getcwd()), "ipc", "sock")))
def fill():
    # many files, each well under the per-file limit, until the kernel's space is full
    chunk = b"\0" * 2**20
    total = 0
    for i in range(4 * DISK // len(chunk)):
        try:
            with open(f"fill-{i}.bin", "wb") as f:
                f.write(chunk)
            total += len(chunk)
        except OSError as exc:
            return total, errno.errorcode.get(exc.errno, str(exc.errno))
    return total, "ok"
r["filled"], r["fill_error"] = fill()
for name in os.listdir("."):
    if name.startswith("fill-"):
        os.remove(name)
print(json.dumps(r))
""".replace("DISK", str(DISK))

needs_bwrap = pytest.mark.skipif(not sandbox.bwrap_works(), reason="bubblewrap cannot run here")
as_root = os.geteuid() == 0


def _run_in_sandbox(tmp_path, monkeypatch, uid, python=sys.executable, binds=None, runner=()):
    """Run PROBE through bwrap_command (its kernel_dir under ``tmp_path``); its JSON report."""
    monkeypatch.setenv("COURSE_SECRET_TOKEN", "hunter2-secret")
    course = Path(tempfile.mkdtemp(prefix="course-secret-", dir="/var/tmp"))
    try:
        secret = course / "gradebook-secret.txt"
        secret.write_text("solutions")
        kernels = tmp_path / "kernels"
        kernel_dir = kernels / "kernel-mine"
        other = kernels / "kernel-other" / "secret.txt"
        other.parent.mkdir(parents=True)
        other.write_text("another student's work")
        for sub in ("home", "work", "tmp", "ipc"):
            (kernel_dir / sub).mkdir(parents=True)
        kernel_dir.chmod(0o755)
        if uid is not None or runner:
            owner = uid if uid is not None else 65534
            for folder, dirs, files in os.walk(kernel_dir):
                for name in [folder, *(os.path.join(folder, n) for n in dirs + files)]:
                    os.chown(name, owner, owner)
        cmd = bwrap_command(
            [python, "-c", PROBE, str(secret), str(other)],
            kernel_dir,
            python_binds() if binds is None else binds,
            uid,
            disk_bytes=DISK,
        )
        done = subprocess.run(
            [*runner, *cmd],
            env=kernel_env(kernel_dir, os.pathsep.join([str(Path(python).parent), "/usr/bin"])),
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )
        assert done.returncode == 0, done.stderr
        report = json.loads(done.stdout)
        report["kernel_dir"] = str(kernel_dir)
        written = kernel_dir / "work" / "written.txt"
        report["host_written"] = written.read_text() if written.exists() else None
        report["host_ipc"] = sorted(p.name for p in (kernel_dir / "ipc").iterdir())
        return report
    finally:
        shutil.rmtree(course, ignore_errors=True)


@pytest.fixture(scope="module")
def module_monkeypatch():
    with pytest.MonkeyPatch.context() as mp:
        yield mp


@pytest.fixture(scope="module")
def report(tmp_path_factory, module_monkeypatch):
    if not sandbox.bwrap_works():
        pytest.skip("bubblewrap cannot run here")
    uid = BASE_UID if as_root else None
    return _run_in_sandbox(tmp_path_factory.mktemp("sandbox"), module_monkeypatch, uid)


@needs_bwrap
def test_real_sandbox_has_no_network(report):
    assert report["net"] == "ENETUNREACH"


@needs_bwrap
def test_real_sandbox_cannot_see_the_course_folder_or_another_kernel(report):
    assert report["secret_exists"] is False
    assert report["other_exists"] is False


@needs_bwrap
def test_real_sandbox_kernel_dir_is_writable_and_the_cwd(report):
    assert report["cwd"] == str(Path(report["kernel_dir"]) / "work")
    assert report["work"] == "x"
    # the kernel's folder is a tmpfs: what it writes never reaches the grader's disk ...
    assert report["host_written"] is None
    # ... except the sockets it creates in ipc/, the one folder the worker shares with it
    assert report["ipc"] == "ok" and report["host_ipc"] == ["sock"]


@needs_bwrap
def test_real_sandbox_many_files_under_the_file_limit_stop_at_the_disk_limit(report):
    # issue 11: files each under the per-file limit filled the grader's disk ("database or
    # disk is full" for everybody); now the kernel's tmpfs is full first
    assert report["fill_error"] == "ENOSPC"
    assert DISK - 2 * 2**20 <= report["filled"] <= DISK


@needs_bwrap
def test_real_sandbox_system_and_python_are_read_only(report):
    assert report["usr"] == "EROFS"
    assert report["prefix"] == "EROFS"
    assert report["root"] in ("EROFS", "EACCES", "EPERM")


@needs_bwrap
def test_real_sandbox_has_its_own_pid_namespace_and_environment(report):
    assert report["pids"][0] == 1 and len(report["pids"]) <= 3
    assert "COURSE_SECRET_TOKEN" not in report["env"]
    assert set(report["env"]) <= set(kernel_env(Path("/k"), "")) | {"PWD", "LC_CTYPE"}


@needs_bwrap
@pytest.mark.skipif(not as_root, reason="grading as root only")
def test_real_sandbox_as_root_runs_the_kernel_as_the_slot_uid(report):
    assert (report["uid"], report["gid"], report["groups"]) == (BASE_UID, BASE_UID, [])


@needs_bwrap
@pytest.mark.skipif(not as_root, reason="grading as root only")
def test_real_sandbox_memory_backed_tmp_and_shm_are_read_only_tmpdir_is_writable(report):
    # /tmp and /dev/shm are tmpfs: files there would use memory the address-space limit
    # does not count, so they are read-only and TMPDIR points into the kernel's own folder
    assert (report["tmp"], report["shm"], report["tmpdir"]) == ("EROFS", "EROFS", "ok")


@needs_bwrap
@pytest.mark.skipif(not as_root, reason="needs root to become an unprivileged user first")
@pytest.mark.skipif(shutil.which("setpriv") is None, reason="needs setpriv")
def test_real_sandbox_as_a_plain_user_root_is_read_only(monkeypatch):
    # the mode used when `course grade` does not run as root: bwrap makes a user namespace
    runner = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", "--"]
    python = "/usr/bin/python3" if Path("/usr/bin/python3").exists() else sys.executable
    base = Path(tempfile.mkdtemp(prefix="sandbox-user-", dir="/var/tmp"))  # traversable
    base.chmod(0o755)
    try:
        got = _run_in_sandbox(base, monkeypatch, None, python=python, binds=[], runner=runner)
    finally:
        shutil.rmtree(base, ignore_errors=True)
    assert got["net"] == "ENETUNREACH" and got["secret_exists"] is False  # the rest holds
    assert got["root"] in ("EROFS", "EACCES", "EPERM")
