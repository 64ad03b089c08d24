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


def test_the_compiled_fk_is_the_numpy_product_of_exponentials(monkeypatch):
    """``ArmIK.fk`` through the kernels (``kernels.chain_ends``) gives the NumPy product's end poses, to
    rounding, for each shipped analytical arm; and pinocchio's, so neither drifted from the model."""
    import numpy as np
    import pinocchio as pin

    from ease_of_reach.arm import kernels
    from ease_of_reach.arm.model import shared_arm

    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    for name in ("jaco", "panda", "ur5"):
        ik = shared_arm(name).arm.ik()
        q = np.random.default_rng(1).uniform(-3.0, 3.0, (200, ik.dof))
        fast = ik.fk(q)
        with monkeypatch.context() as m:
            m.setattr(kernels, "_LIB", None)
            slow = ik.fk(q)
        assert fast.shape == slow.shape == (200, 4, 4)
        assert np.abs(fast - slow).max() < 1e-12, name
        data = ik.model.createData()
        for k in (0, 57, 199):
            pin.framesForwardKinematics(ik.model, data, q[k])
            assert np.allclose(fast[k], data.oMf[ik.ee_frame_id].homogeneous, atol=1e-9), name
