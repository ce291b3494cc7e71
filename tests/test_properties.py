"""Property tests (hypothesis) for the relabelling maths and the buffer's episode bookkeeping."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sb3_morl.buffers.relabelling import (
    cosine_acceptance,
    return_aligned_weights,
    sample_neighbourhood_weights,
    utility_acceptance,
)
from sb3_morl.common.weights import project_to_simplex
from tests.test_buffers import EpisodeWriter, make_buffer

finite = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)


def simplex_points(n_objectives: int = 2, max_rows: int = 20):
    """Rows on the simplex, corners and faces included."""
    raw = arrays(np.float64, st.tuples(st.integers(1, max_rows), st.just(n_objectives)), elements=st.floats(0.0, 10.0))
    corner_heavy = raw.map(lambda x: np.where(x < 3.0, 0.0, x))
    return (
        st.one_of(raw, corner_heavy)
        .filter(lambda x: np.all(x.sum(axis=1) > 0))
        .map(lambda x: x / x.sum(axis=1, keepdims=True))
    )


def on_simplex(weights: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(weights)) and np.all(weights >= 0) and np.allclose(weights.sum(axis=1), 1.0, atol=1e-9))


@given(arrays(np.float64, st.tuples(st.integers(1, 10), st.integers(1, 5)), elements=finite))
def test_projection_on_simplex_and_idempotent(x):
    projected = project_to_simplex(x)
    assert on_simplex(projected)
    np.testing.assert_allclose(project_to_simplex(projected), projected, atol=1e-12)


@given(simplex_points(n_objectives=3), st.floats(1e-6, 1e6), st.integers(0, 2**32 - 1))
def test_neighbourhood_weights_always_on_simplex(weights, kappa, seed):
    assert on_simplex(sample_neighbourhood_weights(weights, kappa, np.random.default_rng(seed)))


@given(simplex_points(), arrays(np.float64, (20, 2), elements=finite), st.floats(0.0, 1.0))
def test_return_aligned_weights_always_on_simplex(weights, returns, mix):
    assert on_simplex(return_aligned_weights(returns[: len(weights)], weights, mix))


@given(simplex_points(), simplex_points(), arrays(np.float64, (20, 2), elements=finite), st.floats(-1, 1), st.floats(0, 100))
def test_filters_never_accept_what_their_inequality_rejects(new, weights, returns, tau, epsilon):
    n = min(len(new), len(weights))
    new, weights, returns = new[:n], weights[:n], returns[:n]
    norms = np.linalg.norm(new, axis=1) * np.linalg.norm(returns, axis=1)
    cosine = np.divide(np.sum(new * returns, axis=1), norms, out=np.full(n, -np.inf), where=norms > 0)
    assert not np.any(cosine_acceptance(new, returns, tau) & (cosine < tau))
    gain = np.sum(new * returns, axis=1) - np.sum(weights * returns, axis=1)
    assert not np.any(utility_acceptance(new, weights, returns, epsilon) & (gain < -epsilon))


@settings(max_examples=40, deadline=None)
@given(
    st.integers(2, 30),
    st.integers(1, 3),
    st.lists(st.booleans(), min_size=10, max_size=200),
    st.sampled_from(["neighbourhood", "return_aligned", "mixed"]),
)
def test_buffer_never_returns_overwritten_episode_data(buffer_size, n_envs, done_pattern, strategy):
    buffer = make_buffer(buffer_size=buffer_size * n_envs, n_envs=n_envs, relabel_ratio=1.0, strategy=strategy)
    writer = EpisodeWriter(buffer)
    for i, done in enumerate(done_pattern):
        writer.step(np.array([done ^ (env_idx == i % n_envs) for env_idx in range(n_envs)]))
    batch = buffer.sample(64)
    assert on_simplex(
        batch.observations["weight"].numpy().astype(np.float64) / batch.observations["weight"].numpy().sum(1, keepdims=True)
    )
    for slot, env_idx in zip(*np.nonzero(buffer.ep_length > 0), strict=True):
        # A finished transition's return is its own episode's, even after the start of that episode was overwritten.
        step_id = int(buffer.observations["observation"][slot, env_idx, 0])
        np.testing.assert_allclose(
            buffer.episode_returns[slot, env_idx], writer.returns_by_step[step_id], rtol=1e-4, atol=1e-4
        )
    for slot, env_idx in zip(*np.nonzero(buffer.ep_length == 0), strict=True):
        if slot < (buffer.buffer_size if buffer.full else buffer.pos):
            assert int(buffer.observations["observation"][slot, env_idx, 0]) not in writer.returns_by_step
