"""Forward kinematics and the arc-length metric against the paper's closed forms (eqs. 14, 17)."""

import numpy as np
import pytest

import oracle
from geoplan.kinematics import kinematics
from geoplan.metrics import ArcLength, metric_function
from geoplan.robot import YOUBOT

RNG = np.random.default_rng(20261213)
CONFIGS = RNG.uniform(YOUBOT.lower, YOUBOT.upper, size=(25, 5))


@pytest.mark.parametrize("q", CONFIGS)
def test_position_equals_eq14(q):
    """PoE forward kinematics equals eq. 14 to rounding (1e-12 m)."""
    p = np.asarray(kinematics(YOUBOT).position(q)).ravel()
    assert np.abs(p - oracle.position(q)).max() <= 1e-12


def test_reference_configuration():
    """theta = 0: the arm fully extended upward, g_st(0) = (I, (0, 0, l1+..+l5)) (eq. 8)."""
    g = np.asarray(kinematics(YOUBOT).pose(np.zeros(5)))
    assert np.allclose(g[:3, :3], np.eye(3), atol=1e-15)
    assert np.allclose(g[:3, 3], [0, 0, 0.583], atol=1e-15)


@pytest.mark.parametrize("q", CONFIGS)
def test_metric_equals_eq17(q):
    """With joints 1-3 active and theta4 = pi/2, G = Jp^T Jp equals eq. 17 entry by entry (1e-12)."""
    q = q.copy()
    q[3] = np.pi / 2
    g = np.asarray(metric_function(YOUBOT, ArcLength(), (0, 1, 2))(q))
    assert np.abs(g - oracle.metric17(q)).max() <= 1e-12


@pytest.mark.parametrize("q", CONFIGS[:10])
def test_jacobian_matches_finite_differences(q):
    """The AD Jacobian matches central differences: step 1e-6 gives truncation ~1e-13 and
    rounding ~1e-10, so 1e-8 m/rad leaves a wide margin yet catches any wrong entry."""
    kin = kinematics(YOUBOT)
    jac = np.asarray(kin.jacobian(q))
    assert np.abs(jac - oracle.central_differences(oracle.position, q)).max() <= 1e-8


def test_four_active_joints_metric_is_singular():
    """With joints 1-4 active G is rank 3 everywhere (three parallel axes, eq. 16)."""
    for q in CONFIGS[:5]:
        g = np.asarray(metric_function(YOUBOT, ArcLength(), (0, 1, 2, 3))(q))
        assert np.linalg.matrix_rank(g, tol=1e-10) == 3


def test_joint5_does_not_move_end_effector():
    """Joint 5 turns about the last link's axis: dp/dtheta5 = 0."""
    for q in CONFIGS[:5]:
        assert np.abs(np.asarray(kinematics(YOUBOT).jacobian(q))[:, 4]).max() <= 1e-15
