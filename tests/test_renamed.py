"""Old names kept for users' code and scripts still work, and each use says the new name (DeprecationWarning)."""

from __future__ import annotations

import pytest


def test_the_step_draws_old_name_warns_and_is_the_new_class():
    import pursuit_marl.env as env
    from pursuit_marl.env import core

    with pytest.warns(DeprecationWarning, match=r"pursuit_marl\.env\.Draws is deprecated: it is now pursuit_marl\.env\.ReplayDraws"):
        assert env.Draws is env.ReplayDraws
    with pytest.warns(DeprecationWarning, match="ReplayDraws"):
        from pursuit_marl.env.core import Draws
    assert Draws is core.ReplayDraws
    with pytest.raises(AttributeError, match="has no attribute 'Drawz'"):
        env.Drawz  # noqa: B018  (any other missing name is still an error)
