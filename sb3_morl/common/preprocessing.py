"""The shape of a preference-conditioned observation space: one helper for each question about it."""

from gymnasium import spaces

OBSERVATION_KEY = "observation"
WEIGHT_KEY = "weight"


def is_preference_conditioned(observation_space: spaces.Space) -> bool:
    """
    Whether an observation space is the ``{"observation", "weight"}`` Dict of ``PreferenceConditionedWrapper``.

    :param observation_space: The space to check.
    """
    return (
        isinstance(observation_space, spaces.Dict)
        and WEIGHT_KEY in observation_space.spaces
        and isinstance(observation_space[WEIGHT_KEY], spaces.Box)
        and len(observation_space[WEIGHT_KEY].shape) == 1
    )


def get_n_objectives(observation_space: spaces.Space, name: str = "observation_space") -> int:
    """
    Number of objectives of a preference-conditioned observation space: the length of its ``"weight"`` Box.

    :param observation_space: The ``{"observation", "weight"}`` Dict of ``PreferenceConditionedWrapper``.
    :param name: What the space belongs to, used in the error message.
    :return: The number of objectives.
    :raises ValueError: When the space is not preference-conditioned, naming the missing key.
    """
    if not is_preference_conditioned(observation_space):
        missing = (
            f' (it has no "{WEIGHT_KEY}" key)'
            if isinstance(observation_space, spaces.Dict) and WEIGHT_KEY not in observation_space.spaces
            else ""
        )
        raise ValueError(
            f'{name} must be a Dict with a 1-D Box under "{WEIGHT_KEY}" (wrap the env in '
            f"sb3_morl.PreferenceConditionedWrapper){missing}, got {observation_space}"
        )
    return int(observation_space[WEIGHT_KEY].shape[0])  # type: ignore[index]
