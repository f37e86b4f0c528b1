"""Shared code of the lecture book on stochastic optimal control and reinforcement learning.

The chapters, exercises, tests and benchmarks import everything from here; the
algorithms live only in this package. Modules:

``pendulum``   the lecture's pendulum: dynamics, Euler and noisy steps, a balancing task
``mdp``        finite MDPs, trajectory sampling, Fact 1, exact returns
``grid``       the 4×4 gridworld and its pictures
``policies``   direct, softmax, neural softmax and Gaussian policies
``gradients``  the exact policy gradient and the REINFORCE estimators
``training``   the REINFORCE loop and rollouts of Gymnasium-style simulators
``dp``         backward recursion, value iteration, LQR
``plotting``   the book's figure style
``policy_evaluation``  exact and sampled costs of fixed, time-varying policy tables
``lq``         the exact expected cost of a linear feedback on a noisy linear system
``pendulum_grid``  the noisy pendulum discretized on a grid, for dynamic programming
``evidence``   the chapters' checks: check/show, finite differences, chi-square and binomial tests
"""

from . import (
    dp,
    evidence,
    gradients,
    grid,
    lq,
    mdp,
    pendulum,
    pendulum_grid,
    plotting,
    policies,
    policy_evaluation,
    training,
)
from .dp import backward_recursion, lqr, value_iteration
from .gradients import discounted_return, exact_policy_gradient, reinforce_gradient, reward_to_go
from .grid import gridworld
from .mdp import (
    FiniteMDP,
    Trajectories,
    discounted_values,
    discounted_visits,
    expected_return,
    policy_values,
    sample_trajectories,
    state_distributions,
    trajectory_probability,
)
from .policies import DirectPolicy, GaussianPolicy, NeuralSoftmaxPolicy, SoftmaxPolicy
from .training import reinforce, rollout

__all__ = [
    "dp", "gradients", "grid", "mdp", "pendulum", "plotting", "policies", "training",
    "evidence", "lq", "pendulum_grid", "policy_evaluation",
    "FiniteMDP", "Trajectories", "sample_trajectories", "trajectory_probability",
    "expected_return", "policy_values", "state_distributions", "discounted_values", "discounted_visits",
    "DirectPolicy", "SoftmaxPolicy", "NeuralSoftmaxPolicy", "GaussianPolicy",
    "discounted_return", "reward_to_go", "reinforce_gradient", "exact_policy_gradient",
    "backward_recursion", "value_iteration", "lqr", "gridworld", "reinforce", "rollout",
]
__version__ = "0.1.0"
