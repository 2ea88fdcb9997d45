"""Malloc's thresholds for the batched engine: set once per process where glibc has mallopt."""

import ctypes
import platform

import pytest

from gcs.experiments import allocator


def test_thresholds_are_set_once_and_the_answer_is_kept(monkeypatch):
    first = allocator.keep_freed_memory()
    calls = []
    monkeypatch.setattr(allocator, "_set_thresholds", lambda: calls.append(1) or False)
    assert allocator.keep_freed_memory() is first
    assert calls == []


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="mallopt is glibc's")
def test_glibc_takes_the_thresholds():
    assert allocator._set_thresholds() is True
    assert hasattr(ctypes.CDLL(None), "mallopt")
