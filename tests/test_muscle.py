"""The standalone muscle: parameter checks, input checks, basic physics (OpenSim checks: test_opensim.py)."""

import math

import numpy as np
import pytest

from ptl_mj.physics.muscle import MuscleParams, equilibrium, simulate

P = MuscleParams(1000.0, 0.12, 0.13)


@pytest.mark.parametrize("field", ["max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                                   "max_contraction_velocity", "activation_time_constant"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan])
def test_non_positive_or_nan_parameter_names_the_field(field, value):
    kwargs = dict(max_isometric_force=1000.0, optimal_fiber_length=0.12, tendon_slack_length=0.13)
    kwargs[field] = value
    with pytest.raises(ValueError, match=field):
        MuscleParams(**kwargs)


@pytest.mark.parametrize("angle", [math.pi / 2, 2.0, -0.1])
def test_pennation_outside_0_to_90_degrees_is_rejected(angle):
    with pytest.raises(ValueError, match="pennation_angle"):
        MuscleParams(1000.0, 0.12, 0.13, pennation_angle=angle)


def test_defaults_are_opensims():
    assert (P.max_contraction_velocity, P.activation_time_constant, P.deactivation_time_constant) == (10, 0.015, 0.05)
    assert (P.tendon_strain_at_max_force, P.muscle_strain_at_max_force, P.active_shape, P.passive_shape) == (0.04, 0.6, 0.45, 5)
    assert (P.force_velocity_shape, P.max_lengthening_force, P.fv_linear_threshold) == (0.25, 1.4, 0.95)
    assert P.max_pennation_angle == pytest.approx(math.acos(0.1)) and P.minimum_activation == 0.01


def test_pack_round_trip():
    p = MuscleParams(700.0, 0.1, 0.187, pennation_angle=0.2, active_shape=0.5)
    assert MuscleParams.unpack(*p.pack()) == p


@pytest.mark.parametrize("u", [1.5, -0.2, math.nan])
def test_excitation_outside_0_1_is_rejected(u):
    with pytest.raises(ValueError, match="excitation"):
        simulate(P, lambda t: u if t > 0.01 else 0.5, lambda t: 0.25, 0.05)


def test_bad_lengths_and_times_are_rejected():
    with pytest.raises(ValueError, match="mtu_length"):
        simulate(P, lambda t: 0.5, lambda t: math.nan, 0.05)
    with pytest.raises(ValueError, match="dt"):
        simulate(P, lambda t: 0.5, lambda t: 0.25, 0.05, dt=0)
    with pytest.raises(ValueError, match="mtu_length"):
        equilibrium(P, 0.5, -1.0)
    with pytest.raises(ValueError, match="activation"):
        equilibrium(P, math.nan, 0.25)


def test_equilibrium_at_optimal_length_gives_F0():
    """Rigid-ish tendon at lMT = lts(1 + e0) + lopt: fiber near lopt, tendon force near F0."""
    lce, force = equilibrium(P, 1.0, P.tendon_slack_length * 1.04 + P.optimal_fiber_length)
    assert lce == pytest.approx(P.optimal_fiber_length, rel=1e-3)
    assert force == pytest.approx(P.max_isometric_force, rel=1e-3)


def test_equilibrium_is_at_rest():
    lmt = 0.26
    lce, force = equilibrium(P, 0.3, lmt)
    run = simulate(P, lambda t: 0.3, lambda t: lmt, 0.2, activation=0.3, fiber_length=lce)
    np.testing.assert_allclose(run["tendon_force"], force, rtol=1e-9)


def test_simulate_samples_and_shapes():
    run = simulate(P, lambda t: 1.0 if t >= 0.1 else 0.0, lambda t: 0.25, 0.3)
    assert set(run) == {"time", "activation", "fiber_length", "tendon_force"}
    assert all(v.shape == (301,) for v in run.values())
    np.testing.assert_allclose(run["time"][[0, 1, -1]], [0, 1e-3, 0.3])
    # right-continuous excitation: the rise starts in the step that begins at 0.1 s
    assert run["activation"][100] == pytest.approx(0.01)
    assert run["activation"][101] > 0.1
    assert (run["tendon_force"] >= 0).all()


def test_stiff_inactive_stretch_stays_stable():
    """An inactive muscle stretched fast (eigenvalues below -1e4 1/s) stays finite and sane at 1 ms."""
    run = simulate(P, lambda t: 0.0, lambda t: 0.24 + 0.3 * t, 0.2)
    assert np.isfinite(run["tendon_force"]).all()
    assert run["tendon_force"].max() < 2 * P.max_isometric_force
