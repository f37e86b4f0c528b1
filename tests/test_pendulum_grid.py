"""lib.pendulum_grid: the discretized pendulum's kernel and cost against hand computation."""

from __future__ import annotations

import numpy as np
import pytest

from lib import pendulum
from lib.pendulum_grid import pendulum_grid_problem

BOX, TORQUES, SIGMA, DT = np.array([0.6, 3.0]), np.array([-10.0, 0.0, 10.0]), np.array([0.05, 0.3]), 0.05


def test_shapes_and_rows_that_are_probability_vectors():
    grid, P, cost = pendulum_grid_problem(5, BOX, TORQUES, SIGMA, DT)
    assert grid.shape == (25, 2) and P.shape == (25, 3, 25) and cost.shape == (25, 3)
    assert np.all(P >= 0) and np.allclose(P.sum(axis=2), 1.0, atol=1e-14)


def test_one_kernel_entry_by_hand():
    n = 4
    grid, P, _ = pendulum_grid_problem(n, BOX, TORQUES, SIGMA, DT)
    s, a = 5, 2
    mean = np.clip(pendulum.euler_step(grid[s], DT, u=TORQUES[a]), -BOX, BOX)
    weights = np.exp(-0.5 * ((grid[:, 0] - mean[0]) / SIGMA[0]) ** 2 - 0.5 * ((grid[:, 1] - mean[1]) / SIGMA[1]) ** 2)
    assert np.allclose(P[s, a], weights / weights.sum(), rtol=1e-12, atol=1e-300)


def test_small_noise_puts_the_mass_on_the_grid_point_nearest_the_mean():
    grid, P, _ = pendulum_grid_problem(9, BOX, TORQUES, np.array([1e-3, 1e-3]), DT)
    states = np.broadcast_to(grid[:, None, :], (len(grid), len(TORQUES), 2))
    mean = np.clip(pendulum.euler_step(states, DT, u=TORQUES[None, :]), -BOX, BOX)
    dist = ((grid[None, None, :, :] - mean[:, :, None, :]) ** 2).sum(axis=3)
    chosen = np.take_along_axis(dist, P.argmax(axis=2)[..., None], axis=2)[..., 0]
    assert np.allclose(chosen, dist.min(axis=2), rtol=0, atol=1e-12)


def test_cost_is_the_quadratic_of_the_grid_point_and_the_torque():
    grid, _, cost = pendulum_grid_problem(3, BOX, TORQUES, SIGMA, DT, weights=(2.0, 0.5, 0.1))
    assert grid[0].tolist() == [-0.6, -3.0]
    assert cost[0].tolist() == pytest.approx([2 * 0.36 + 0.5 * 9 + 0.1 * t**2 for t in TORQUES])


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="sigma must hold two standard deviations > 0"):
        pendulum_grid_problem(3, BOX, TORQUES, [0.0, 0.1], DT)
    with pytest.raises(ValueError, match="box must hold two half-widths"):
        pendulum_grid_problem(3, [0.6, -1.0], TORQUES, SIGMA, DT)
