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


def test_joint_placements_are_those_of_the_product_of_exponentials():
    """``kernels.joint_placements`` (the body pass's cached placements) gives ``base_T_joint`` of each
    configuration: the NumPy twin's product of exponentials, its last row dropped."""
    import numpy as np

    from ease_of_reach.arm import kernels
    from ease_of_reach.arm.model import shared_arm
    from ease_of_reach.arm.spheres import SphereCover

    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    cover = SphereCover.from_arm(shared_arm(None))
    q = np.random.default_rng(0).uniform(-3, 3, (25, len(cover.axes)))
    got = kernels.joint_placements(cover.consts, q)
    assert got.shape == (25, len(cover.axes) + 1, 3, 4)
    np.testing.assert_allclose(got, cover.joint_placements(q)[:, :, :3, :], atol=1e-12)
