"""The base layer's file helpers: atomic writes and the OSError behind a re-raised failure."""

import errno

import pytest

from gmn.io import DISK_FULL_ERRNOS, atomic_write_text, os_error_in_chain


def _raise_chain():
    """RuntimeError <- (context) KeyError <- (cause) OSError(ENOSPC), as a library re-raises a failed write."""
    try:
        try:
            raise OSError(errno.ENOSPC, "No space left on device")
        except OSError as full:
            raise KeyError("writer") from full
    except KeyError:
        raise RuntimeError("[enforce fail at inline_container.cc]")


def test_os_error_in_chain_finds_the_oserror_behind_a_runtimeerror():
    with pytest.raises(RuntimeError) as info:
        _raise_chain()
    found = os_error_in_chain(info.value)
    assert isinstance(found, OSError) and found.errno == errno.ENOSPC
    assert os_error_in_chain(info.value, DISK_FULL_ERRNOS) is found
    assert os_error_in_chain(info.value, [errno.EACCES]) is None  # only the wanted errnos count


def test_os_error_in_chain_stops_on_a_cycle_and_on_none():
    a, b = ValueError("a"), ValueError("b")
    a.__context__, b.__context__ = b, a  # a cycle must not loop forever
    assert os_error_in_chain(a) is None
    assert os_error_in_chain(None) is None
    denied = PermissionError(errno.EACCES, "denied")
    assert os_error_in_chain(denied) is denied and os_error_in_chain(denied, DISK_FULL_ERRNOS) is None


def test_atomic_write_text_replaces_whole_and_leaves_no_temp(tmp_path):
    target = tmp_path / "sub" / "a.md"
    atomic_write_text(target, "one")
    atomic_write_text(target, "two")
    assert target.read_text() == "two"
    assert [p.name for p in target.parent.iterdir()] == ["a.md"]
