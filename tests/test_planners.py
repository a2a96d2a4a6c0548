"""The planners: hand-computed MPPI internals, and planning to a goal with a toy analytic model."""
import numpy as np
import pytest

from vp2_eval.planners import CEMConfig, MPPIConfig, cem_plan, correlated_noise, mppi_plan, mppi_weights, warm_start


class PointMass:
    """A dot on a 64×64 frame: each action moves it by 4 pixels per unit; frames render the dot."""

    def __init__(self):
        self.position = np.array([10.0, 10.0])

    @staticmethod
    def render(position):
        frame = np.zeros((64, 64, 3))
        y, x = np.clip(np.round(position).astype(int), 0, 61)
        frame[y:y + 3, x:x + 3] = 1.0
        return frame

    def predict(self, context_frames, actions):
        batch, steps = actions.shape[:2]
        moves = np.concatenate([np.zeros((batch, 1, 2)), 4 * actions[:, 1:, :2]], axis=1)
        positions = np.clip(self.position + np.cumsum(moves, axis=1), 0, 61)  # (B, N, 2), clipped like the dot
        corner = np.round(positions).astype(int)
        frames = np.zeros((batch, steps, 64, 64, 3))
        b, t = np.indices((batch, steps))
        for dy in range(3):
            for dx in range(3):
                frames[b, t, corner[..., 0] + dy, corner[..., 1] + dx] = 1.0
        return frames


def sse_cost(predicted, goal):
    return ((predicted - goal) ** 2).sum(axis=(1, 2, 3, 4))


def distance_cost_model_goal(goal_position):
    """A smooth cost for the point mass (SSE of non-overlapping dots is flat): distance of the rendered dot."""
    def cost(predicted, goal):
        ys, xs = np.indices((64, 64))
        mass = predicted[..., 0].sum(axis=(2, 3)) + 1e-9
        cy, cx = (predicted[..., 0] * ys).sum(axis=(2, 3)) / mass, (predicted[..., 0] * xs).sum(axis=(2, 3)) / mass
        return np.hypot(cy - goal_position[0], cx - goal_position[1]).sum(axis=1)
    return cost


def test_warm_start_shifts_and_repeats_the_last_action():
    previous = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 1.0]])
    np.testing.assert_array_equal(warm_start(previous, 3, 2), [[2.0, 0.0], [3.0, 1.0], [3.0, 1.0]])
    np.testing.assert_array_equal(warm_start(None, 2, 2), np.zeros((2, 2)))


def test_mppi_weights_match_hand_computed_values():
    rewards = np.array([-10.0, -30.0, -10.0 - 20 * np.log(2)])
    weights = mppi_weights(rewards, gamma=0.05)
    # exp(0.05·(R - max R)) = 1, e^-1, 1/2, normalised
    expected = np.array([1.0, np.exp(-1.0), 0.5])
    np.testing.assert_allclose(weights, expected / expected.sum())


def test_correlated_noise_follows_vp2s_recursion():
    """VP²'s sampler: the first step at the full σ, then n_t = β·n_{t-1} + (1-β)·ε_t·σ; first_scale 1-β is the
    recursion from n_{-1} = 0 that this package drew before."""
    std = np.array([0.5, 0.0])
    epsilon = np.random.default_rng(0).standard_normal((3, 4, 2))
    for first_scale in (1.0, 0.5):
        noise = correlated_noise(np.random.default_rng(0), 3, 4, std, beta=0.5, first_scale=first_scale)
        expected = first_scale * epsilon[:, 0] * std
        np.testing.assert_allclose(noise[:, 0], expected)
        for t in range(1, 4):
            expected = 0.5 * expected + 0.5 * epsilon[:, t] * std
            np.testing.assert_allclose(noise[:, t], expected)
        assert (noise[..., 1] == 0).all(), "a zero std dimension never moves (the robosuite gripper)"
    np.testing.assert_allclose(correlated_noise(np.random.default_rng(0), 3, 4, std, beta=0.5)[:, 0],
                               epsilon[:, 0] * std)  # VP²'s is the default


def test_mppi_mean_is_the_weighted_average_of_the_samples():
    class Constant:
        def predict(self, context_frames, actions):
            return np.zeros((len(actions), actions.shape[1], 64, 64, 3))
    config = MPPIConfig(samples=5, horizon=2, noise_std=(0.5, 0.5))
    mean, info = mppi_plan(Constant(), np.zeros((2, 64, 64, 3)), np.zeros((64, 64, 3)), sse_cost, config,
                           np.random.default_rng(1))
    samples = np.clip(correlated_noise(np.random.default_rng(1), 5, 2, np.array([0.5, 0.5]), 0.5), -1, 1)
    np.testing.assert_allclose(mean, samples.mean(axis=0))  # equal rewards: equal weights


@pytest.mark.parametrize("plan", [mppi_plan, cem_plan])
def test_the_best_prediction_does_not_keep_the_batch_alive(plan):
    """An episode keeps every plan's best prediction: a view into the batch kept 15 batches (1.6 GB for the oracle's
    200 samples, 6 GB for the slide's 800) alive per episode, and growing memory slowed each planning call ~1 s."""
    class Recording:
        def predict(self, context_frames, actions):
            self.batch = np.zeros((len(actions), actions.shape[1], 64, 64, 3), np.float32)
            return self.batch
    model = Recording()
    config = MPPIConfig(samples=4, horizon=2, noise_std=(0.5, 0.5)) if plan is mppi_plan else CEMConfig(
        samples=4, horizon=2, initial_std=(0.5, 0.5), iterations=1)
    _, info = plan(model, np.zeros((2, 64, 64, 3)), np.zeros((64, 64, 3)), sse_cost, config, np.random.default_rng(0))
    assert info["best_prediction"].shape == (3, 64, 64, 3)
    assert not np.shares_memory(info["best_prediction"], model.batch)


@pytest.mark.parametrize("planner", ["mppi", "cem"])
def test_planning_moves_the_point_mass_to_the_goal(planner):
    model = PointMass()
    goal_position = np.array([40.0, 30.0])
    goal = model.render(goal_position)
    cost = distance_cost_model_goal(goal_position)
    rng = np.random.default_rng(0)
    mean, past, closest = None, np.zeros(2), np.inf
    for _ in range(14):
        if planner == "mppi":
            mean, _ = mppi_plan(model, np.zeros((2, 64, 64, 3)), goal, cost,
                                MPPIConfig(samples=100, noise_std=(0.5, 0.5), gamma=0.5), rng, mean, past)
        else:
            mean, _ = cem_plan(model, np.zeros((2, 64, 64, 3)), goal, cost,
                               CEMConfig(samples=100, initial_std=(0.5, 0.5)), rng, mean, past)
        past = mean[0]
        model.position = np.clip(model.position + 4 * past, 0, 61)
        closest = min(closest, np.hypot(*(model.position - goal_position)))
    assert closest < 2.0, "success counts at any step, as in the protocol"
