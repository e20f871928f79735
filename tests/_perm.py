"""Unreadable files for the tests, as any user, wherever the checkout lives."""
import contextlib
import ctypes
import os
import shutil
import tempfile
from pathlib import Path

_CAP_VERSION_3 = 0x20080522
_CAP_DAC_OVERRIDE, _CAP_DAC_READ_SEARCH = 1, 2
_SYS_CAPGET, _SYS_CAPSET = {"x86_64": (125, 126), "aarch64": (90, 91)}.get(os.uname().machine, (None, None))


class _Header(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]


class _Data(ctypes.Structure):
    _fields_ = [("effective", ctypes.c_uint32), ("permitted", ctypes.c_uint32), ("inheritable", ctypes.c_uint32)]


def _caps(new_effective=None):
    """This thread's capability sets (version 3: two 32-bit words); with `new_effective`, set the effective ones."""
    libc = ctypes.CDLL(None, use_errno=True)
    head = _Header(_CAP_VERSION_3, 0)
    data = (_Data * 2)()
    if libc.syscall(_SYS_CAPGET, ctypes.byref(head), data) != 0:
        raise OSError(ctypes.get_errno(), "capget failed")
    old = (data[0].effective, data[1].effective)
    if new_effective is not None:
        data[0].effective, data[1].effective = new_effective
        if libc.syscall(_SYS_CAPSET, ctypes.byref(head), data) != 0:
            raise OSError(ctypes.get_errno(), "capset failed")
    return old


@contextlib.contextmanager
def unreadable_folder():
    """
    ``(folder, drop)``: a fresh folder in which ``chmod 000`` files are unreadable once ``drop()`` ran.

    As root, where ``chmod 000`` stops nobody, ``drop()`` takes CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH
    out of this thread's effective capabilities (they stay permitted and come back when the block ends).
    The process keeps its uid, so the checkout and every module not yet imported stay readable wherever
    the clone lives (a mode-0700 folder, a home folder), unlike switching to another user.
    """
    d = Path(tempfile.mkdtemp(prefix="hierusd-perm-"))
    saved = None
    try:
        if os.geteuid() == 0:
            if _SYS_CAPGET is None:
                raise RuntimeError(f"no capget syscall number known for {os.uname().machine}")

            def drop():
                nonlocal saved
                saved = _caps()
                mask = ~((1 << _CAP_DAC_OVERRIDE) | (1 << _CAP_DAC_READ_SEARCH)) & 0xFFFFFFFF
                _caps((saved[0] & mask, saved[1]))

            yield d, drop
        else:
            yield d, lambda: None
    finally:
        if saved is not None:
            _caps(saved)
        shutil.rmtree(d, ignore_errors=True)
