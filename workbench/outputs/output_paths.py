"""Output paths checked before any work: each file or folder a command will write, refused with
a :class:`~workbench.task.request.RequestError` naming the option and the path.

:func:`check_writable` (output files: a directory, a missing or unwritable folder, a file that
cannot be replaced, the same file for two outputs), :func:`check_not_input` (an output that would
overwrite the input read), :func:`check_new_directory` (a ROS 2 bag's
path, which must not exist yet) and :func:`check_output_dir` (``sweep``'s folder, created if
missing). Checked before planning, so that a plan is never made to be lost.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from workbench.task.request import RequestError
from workbench.task.request_errors import shorten_path


def _refuse_path(option: str, path: Path, why: str) -> RequestError:
    return RequestError(f"{option} {shorten_path(path)}: {why}")


def _probe_directory(option: str, target: Path, folder: Path) -> None:
    """Create and remove a file in ``folder``: the honest test that an output can be written there."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".workbench-probe-", dir=folder)
    except OSError as exc:
        raise _refuse_path(option, target, f"cannot write in {shorten_path(folder)} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def check_writable(*targets: tuple[str, Path | None]) -> None:
    """:class:`RequestError` naming the option and path for an output file that cannot be written.

    ``targets`` are ``(option, path)`` pairs; checked before planning: a directory, a folder
    that does not exist or cannot be written in, an existing file that cannot be replaced, and
    two options naming the same file are refused.
    """
    seen: dict[str, str] = {}
    for option, target in targets:
        if target is None:
            continue
        try:
            is_dir, folder_ok = target.is_dir(), target.parent.is_dir()
            replaceable = not target.exists() or (target.is_file() and os.access(target, os.W_OK))
            key = os.path.realpath(target)
        except (OSError, ValueError) as exc:
            raise _refuse_path(option, target, f"not a usable file name ({exc})") from None
        folder = target.parent
        if is_dir:
            raise _refuse_path(option, target, "is a directory, expected a file name")
        if not folder_ok:
            raise _refuse_path(option, target, f"no such directory {shorten_path(folder)}")
        if not replaceable:
            raise _refuse_path(option, target, "exists and cannot be replaced (not a writable regular file)")
        if key in seen:
            raise _refuse_path(option, target, f"is also the file of {seen[key]}; give each output its own file")
        seen[key] = option
        _probe_directory(option, target, folder)


def check_not_input(source: Path, *targets: tuple[str, Path | None]) -> None:
    """:class:`RequestError` for an output that is the input file itself (or lies inside the input folder,
    a bag's): writing it would destroy what is being read."""
    try:
        src = Path(os.path.realpath(source))
    except (OSError, ValueError):
        return  # reading the input says what is wrong with its name
    for option, target in targets:
        if target is None:
            continue
        dst = Path(os.path.realpath(target))
        if dst == src or src in dst.parents:
            raise _refuse_path(option, target, f"is the input {shorten_path(source)}; give the output its own file")


def check_new_directory(option: str, target: Path | None) -> None:
    """A path that must not exist yet (a ROS 2 bag is written as a new directory, never over one)."""
    if target is None:
        return
    try:
        exists = target.exists() or target.is_symlink()
    except (OSError, ValueError) as exc:
        raise _refuse_path(option, target, f"not a usable file name ({exc})") from None
    if exists:
        raise _refuse_path(option, target, "exists; a bag is written as a new directory, give a name not yet taken")


def check_output_dir(option: str, folder: Path) -> None:
    """The output folder of ``sweep``: created if missing; refused if it is a file or cannot be written in."""
    try:
        is_file = folder.exists() and not folder.is_dir()
    except (OSError, ValueError) as exc:
        raise _refuse_path(option, folder, f"not a usable directory name ({exc})") from None
    if is_file:
        raise _refuse_path(option, folder, "exists and is not a directory (sweep writes a folder of files)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as exc:
        raise _refuse_path(option, folder, f"cannot create the directory ({getattr(exc, 'strerror', None) or exc})") \
            from None
    _probe_directory(option, folder, folder)
