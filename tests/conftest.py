"""Fixtures shared by test modules."""

import pytest


@pytest.fixture(scope="module")
def render_failure() -> str | None:
    """Why no GL backend can be created here, or None when rendering works."""
    import gymnasium

    env = gymnasium.make("usv_mujoco.gym:USV/PathPlanning-v0", render_mode="rgb_array",
                         width=8, height=8)
    try:
        env.reset(seed=0)
        env.render()
    except RuntimeError as err:
        return str(err)
    finally:
        env.close()
    return None
