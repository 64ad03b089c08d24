"""The compiled kernels' library (``arm/kernels.py``, ``arm/_kernels.c``) as the package loads it."""

import pytest


def test_a_library_built_from_another_source_is_not_called(monkeypatch):
    """A compiled library whose ``ers_kernels_version`` is not the code's (built from an older
    ``_kernels.c``, e.g. after a pull without a rebuild) is never called: its functions may take other
    arguments. The NumPy twins run, and a warning says how to rebuild it."""
    from ease_of_reach.arm import kernels

    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    assert kernels._load() is not None
    monkeypatch.setattr(kernels, "KERNELS_VERSION", kernels.KERNELS_VERSION + 1)
    with pytest.warns(RuntimeWarning, match="built from another _kernels.c.*pip install --no-deps -e"):
        assert kernels._load() is None
