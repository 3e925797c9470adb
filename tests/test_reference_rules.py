"""Hand-made scenarios checking the reference world against the rule book (docs/environment.md).

Each test sets up a tiny world by hand, takes one or two steps with chosen
priorities and respawn cells, and checks the outcome the rule book prescribes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pursuit_marl.env.config import PursuitConfig
from pursuit_marl.env.reference import ReferenceWorld, attack_cells, prey_steps_wanted

# Actions
STAY = 0
N_, NE, E_, SE, S_, SW, W_, NW = range(1, 9)
A_N, A_NE, A_E, A_SE, A_S, A_SW, A_W, A_NW = range(9, 17)


def cfg(**kw) -> PursuitConfig:
    base = dict(height=7, width=7, num_predators=2, num_prey=1, capture_threshold=1, max_steps=50)
    base.update(kw)
    return PursuitConfig(**base)


def prio(order_high_to_low, n):
    """Priority vector from a list of agent indices, highest priority first."""
    p = [0] * n
    for rank, agent in enumerate(order_high_to_low):
        p[agent] = n - 1 - rank
    return p


# ---------------------------------------------------------------------- moves
def test_two_agents_claim_same_cell_higher_priority_wins():
    c = cfg(num_predators=2, num_prey=1)
    for winner in (0, 1):
        w = ReferenceWorld(c, [], [(2, 2), (2, 4)], [(6, 6)])
        loser = 1 - winner
        res = w.step([E_, W_], [STAY], prio([winner, loser, 2], 3), [None])
        assert res.blocked == 1
        if winner == 0:
            assert w.predator_pos == [(2, 3), (2, 4)]
        else:
            assert w.predator_pos == [(2, 2), (2, 3)]


def test_cannot_enter_cell_being_left_in_same_substep():
    c = cfg(num_predators=2)
    for order in ([0, 1, 2], [1, 0, 2]):
        w = ReferenceWorld(c, [], [(2, 2), (2, 3)], [(6, 6)])
        res = w.step([E_, E_], [STAY], prio(order, 3), [None])
        # Predator 0 wants (2,3), covered by predator 1 at the start of the sub-step.
        assert w.predator_pos == [(2, 2), (2, 4)]
        assert res.blocked == 1


def test_swap_fails_for_both():
    w = ReferenceWorld(cfg(), [], [(2, 2), (2, 3)], [(6, 6)])
    res = w.step([E_, W_], [STAY], prio([0, 1, 2], 3), [None])
    assert w.predator_pos == [(2, 2), (2, 3)]
    assert res.blocked == 2


def test_walls_and_obstacles_block():
    w = ReferenceWorld(cfg(), [(3, 3)], [(0, 0), (3, 2)], [(6, 6)])
    res = w.step([NW, E_], [SE], prio([0, 1, 2], 3), [None])
    assert w.predator_pos == [(0, 0), (3, 2)]
    assert w.prey_pos == [(6, 6)]
    assert res.blocked == 3


def test_failed_higher_priority_claim_still_blocks():
    # A 2x2 predator at (3,3) moving N claims (2,3),(2,4),(3,3),(3,4); (2,4) is an obstacle,
    # so its claim fails. A prey at (2,2) moving E claims (2,3): it loses to the failed but
    # higher-priority claim, and wins when the predator's priority is lower.
    c = cfg(num_predators=1, predator_size=2, num_prey=1)
    w = ReferenceWorld(c, [(2, 4)], [(3, 3)], [(2, 2)])
    res = w.step([N_], [E_], prio([0, 1], 2), [None])
    assert w.predator_pos == [(3, 3)] and w.prey_pos == [(2, 2)]
    assert res.blocked == 2

    w = ReferenceWorld(c, [(2, 4)], [(3, 3)], [(2, 2)])
    res = w.step([N_], [E_], prio([1, 0], 2), [None])
    assert w.predator_pos == [(3, 3)] and w.prey_pos == [(2, 3)]
    assert res.blocked == 1


def test_own_cells_do_not_block_2x2():
    c = cfg(num_predators=1, predator_size=2)
    for action, expect in ((E_, (2, 3)), (S_, (3, 2)), (SE, (3, 3)), (NW, (1, 1)), (W_, (2, 1))):
        w = ReferenceWorld(c, [], [(2, 2)], [(6, 6)])
        res = w.step([action], [STAY], [1, 0], [None])
        assert w.predator_pos == [expect], action
        assert res.blocked == 0


def test_2x2_blocked_by_any_body_cell():
    c = cfg(num_predators=1, predator_size=2)
    # Moving E from (2,2) needs (2,4) and (3,4); a prey on (3,4) blocks it.
    w = ReferenceWorld(c, [], [(2, 2)], [(3, 4)])
    w.step([E_], [STAY], [1, 0], [None])
    assert w.predator_pos == [(2, 2)]
    # 2x2 cannot leave the grid: top-left (5,5) is the last valid anchor of a 7x7 grid.
    w = ReferenceWorld(c, [], [(5, 5)], [(0, 0)])
    w.step([SE], [STAY], [1, 0], [None])
    assert w.predator_pos == [(5, 5)]


def test_prey_speed_1_5_covers_one_then_two_cells():
    c = cfg(num_predators=1, num_prey=1, width=9, prey_speed=1.5)
    assert [prey_steps_wanted(t, 1.5) for t in range(6)] == [1, 2, 1, 2, 1, 2]
    w = ReferenceWorld(c, [], [(6, 0)], [(0, 0)])
    res = w.step([STAY], [E_], [0, 1], [None])
    assert w.prey_pos == [(0, 1)] and res.moved_cells == 1
    res = w.step([STAY], [E_], [0, 1], [None])
    assert w.prey_pos == [(0, 3)] and res.moved_cells == 2
    res = w.step([STAY], [E_], [0, 1], [None])
    assert w.prey_pos == [(0, 4)]


def test_prey_speed_2_5_and_1():
    assert [prey_steps_wanted(t, 2.5) for t in range(4)] == [2, 3, 2, 3]
    assert [prey_steps_wanted(t, 1.0) for t in range(4)] == [1, 1, 1, 1]
    assert [prey_steps_wanted(t, 0.5) for t in range(4)] == [0, 1, 0, 1]


def test_blocked_prey_stops_early():
    # Prey at speed 2 heading E from (0,0); obstacle at (0,2): it covers one cell and stops.
    c = cfg(num_predators=1, prey_speed=2.0)
    w = ReferenceWorld(c, [(0, 2)], [(6, 6)], [(0, 0)])
    res = w.step([STAY], [E_], [0, 1], [None])
    assert w.prey_pos == [(0, 1)]
    assert res.moved_cells == 1 and res.blocked == 1


def test_prey_second_substep_blocked_by_predator_that_moved_in():
    # Sub-step 0: prey (0,0)->(0,1) and predator (1,2)->(0,2) both succeed.
    # Sub-step 1: the prey claims (0,2), now covered by the predator, and stops.
    c = cfg(num_predators=1, prey_speed=2.0)
    w = ReferenceWorld(c, [], [(1, 2)], [(0, 0)])
    res = w.step([N_], [E_], [0, 1], [None])
    assert w.prey_pos == [(0, 1)] and w.predator_pos == [(0, 2)]
    assert res.blocked == 1


def test_attacking_predator_does_not_move_and_stay_stays():
    w = ReferenceWorld(cfg(), [], [(3, 3), (5, 5)], [(0, 0)])
    w.step([A_E, STAY], [STAY], [2, 1, 0], [None])
    assert w.predator_pos == [(3, 3), (5, 5)]


# ---------------------------------------------------------------------- attacks and rewards
def test_attack_cells_1x1_all_directions():
    expected = [(2, 3), (2, 4), (3, 4), (4, 4), (4, 3), (4, 2), (3, 2), (2, 2)]
    for d in range(8):
        assert attack_cells((3, 3), 1, d) == [expected[d]]


def test_2x2_predator_attack_every_direction():
    # Body (2,2)-(3,3). Each entry: direction -> prey cells it hits.
    hits = {
        A_N: [(1, 2), (1, 3)],
        A_NE: [(1, 4)],
        A_E: [(2, 4), (3, 4)],
        A_SE: [(4, 4)],
        A_S: [(4, 2), (4, 3)],
        A_SW: [(4, 1)],
        A_W: [(2, 1), (3, 1)],
        A_NW: [(1, 1)],
    }
    c = cfg(num_predators=1, predator_size=2, num_prey=1, capture_threshold=1, respawn_prey=True)
    ring = [(r, cc) for r in range(1, 5) for cc in range(1, 5) if not (2 <= r <= 3 and 2 <= cc <= 3)]
    for action, cells in hits.items():
        assert sorted(attack_cells((2, 2), 2, action - 9)) == sorted(cells)
        for prey_cell in ring:
            w = ReferenceWorld(c, [], [(2, 2)], [prey_cell])
            should_hit = prey_cell in cells
            respawn = [(6, 6)] if should_hit else [None]
            res = w.step([action], [STAY], [1, 0], respawn)
            assert res.hits == [1 if should_hit else 0], (action, prey_cell)
            assert res.predator_rewards == [1.0 if should_hit else 0.0]


def test_graded_rewards_and_hits_by_k():
    # Prey 0 at (3,3) hit by predators 0 (W of it), 1 (E), 2 (N); prey 1 at (3,5) hit by predator 1 too.
    c = cfg(num_predators=4, num_prey=2, capture_threshold=4, reward_mode="graded", attack_miss_penalty=-0.5)
    w = ReferenceWorld(c, [], [(3, 2), (3, 4), (2, 3), (6, 6)], [(3, 3), (3, 5)])
    res = w.step([A_E, A_W, A_S, A_N], [STAY, STAY], list(range(6)), [None, None])
    assert res.hits == [3, 0]  # predator 1 attacks W only, so prey 1 is not hit
    assert res.predator_rewards == [3.0, 3.0, 3.0, -0.5]
    assert res.prey_rewards == [-3.0, 0.0]
    assert res.hits_by_k == [0, 0, 1, 0, 0, 0, 0, 0]
    assert res.captures == 0


def test_graded_predator_hitting_two_prey_gets_sum():
    # A 2x2 predator attacking E hits both (2,4) and (3,4); another 1x1 predator also hits (3,4).
    c = cfg(num_predators=2, predator_size=2, num_prey=2, capture_threshold=2)
    w = ReferenceWorld(c, [], [(2, 2), (4, 4)], [(2, 4), (3, 4)])
    # Predator 1 (2x2 at (4,4)) attacking N hits (3,4),(3,5).
    res = w.step([A_E, A_N], [STAY, STAY], [3, 2, 1, 0], [None, (0, 0)])
    assert res.hits == [1, 2]
    assert res.predator_rewards == [1.0 + 2.0, 2.0]
    assert res.hits_by_k[:2] == [1, 1]
    assert res.captured == [False, True] and res.captures == 1
    assert res.prey_rewards == [-1.0, -2.0 - 10.0]


def test_sparse_rewards():
    c = cfg(
        num_predators=4, num_prey=1, capture_threshold=2, reward_mode="sparse",
        capture_reward=4.0, move_penalty=-0.2, attack_miss_penalty=-1.0, respawn_prey=False,
    )
    # Predators 0 and 1 capture the prey at (3,3); 2 moves into a wall (still penalised); 3 misses.
    w = ReferenceWorld(c, [], [(3, 2), (3, 4), (0, 0), (6, 6)], [(3, 3)])
    res = w.step([A_E, A_W, N_, A_N], [STAY], [0, 1, 2, 3, 4], [None])
    assert res.captured == [True]
    assert res.predator_rewards == [4.0, 4.0, -0.2, -1.0]
    assert res.prey_rewards == [-2.0 - 10.0]
    assert res.terminated and not res.truncated


def test_sparse_hit_without_capture_gets_nothing():
    c = cfg(num_predators=2, num_prey=1, capture_threshold=2, reward_mode="sparse")
    w = ReferenceWorld(c, [], [(3, 2), (0, 0)], [(3, 3)])
    res = w.step([A_E, STAY], [STAY], [0, 1, 2], [None])
    assert res.hits == [1] and res.captured == [False]
    assert res.predator_rewards == [0.0, 0.0]


def test_attacks_use_start_of_step_positions():
    # The prey moves away this step but the attack still hits it where it stood.
    c = cfg(num_predators=1, capture_threshold=1, respawn_prey=False, num_prey=2)
    w = ReferenceWorld(c, [], [(3, 2)], [(3, 3), (6, 6)])
    res = w.step([A_E], [E_, STAY], [2, 1, 0], [None, None])
    assert res.hits == [1, 0] and res.captured == [True, False]
    assert w.prey_alive == [False, True]
    assert not res.terminated


# ---------------------------------------------------------------------- capture, respawn, episode end
def test_captured_prey_does_not_block_moves_and_respawns():
    # Predator 0 captures the prey at (3,3) (threshold 1); predator 1 at (3,4) moves W into (3,3)
    # in the same step: the captured prey is gone before the moves.
    c = cfg(num_predators=2, capture_threshold=1, respawn_prey=True)
    w = ReferenceWorld(c, [], [(3, 2), (3, 4)], [(3, 3)])
    res = w.step([A_E, W_], [STAY], [0, 1, 2], [(0, 6)])
    assert res.captured == [True] and res.captures == 1
    assert w.predator_pos == [(3, 2), (3, 3)]
    assert w.prey_pos == [(0, 6)] and w.prey_alive == [True]
    assert not res.terminated
    # The respawned prey is visible again and keeps its step's action and reward in its features.
    feats = res.obs.prey_features[0]  # [index (1)] [last action (9)] [last reward] [row, col]
    assert feats[1 + STAY] == 1 and feats[10] == -1.0 - 10.0
    assert feats[11] == 0.0 and feats[12] == 1.0


def test_walls_count_rule_captures_a_cornered_prey_that_the_papers_rule_cannot():
    # A prey in the corner (0,0) has 3 neighbours: 3 strikes capture it only when walls count.
    for walls in (False, True):
        c = cfg(num_predators=4, capture_threshold=4, capture_counts_walls=walls)
        w = ReferenceWorld(c, [], [(0, 1), (1, 0), (1, 1), (5, 5)], [(0, 0)])
        res = w.step([A_W, A_N, A_NW, STAY], [STAY], [0, 1, 2, 3, 4], [(3, 5)] if walls else [None])
        assert res.hits == [3] and res.captured == [walls]
        assert w.strikes_to_capture(0) == 4  # the respawned prey stands in the open, or the rule is the paper's


def test_walls_count_rule_counts_obstacles_and_the_edge_not_bodies():
    c = cfg(num_predators=5, capture_threshold=4, capture_counts_walls=True)
    # along the top wall 5 neighbours: the threshold (4) still applies
    w = ReferenceWorld(c, [], [(0, 1), (1, 1), (1, 2), (5, 5), (6, 6)], [(0, 2)])
    assert w.most_strikers((0, 2)) == 5 and w.strikes_to_capture(0) == 4
    res = w.step([A_E, A_NE, A_N, STAY, STAY], [STAY], [0, 1, 2, 3, 4, 5], [None])
    assert res.hits == [3] and res.captured == [False]
    # obstacles around the prey count like walls; another body beside it does not
    w = ReferenceWorld(c, [(3, 2), (3, 4), (2, 3), (4, 3)], [(2, 2), (4, 4), (5, 5), (6, 6), (0, 0)], [(3, 3)])
    assert w.most_strikers((3, 3)) == 4 and w.strikes_to_capture(0) == 4
    w = ReferenceWorld(c, [(3, 2), (3, 4), (2, 3), (4, 3), (2, 4)], [(2, 2), (4, 4), (4, 2), (6, 6), (0, 0)],
                       [(3, 3)])
    assert w.strikes_to_capture(0) == 3
    res = w.step([A_SE, A_NW, A_NE, STAY, STAY], [STAY], [0, 1, 2, 3, 4, 5], [(6, 0)])
    assert res.hits == [3] and res.captured == [True]
    # a prey walled in on every side needs one strike all the same (none can come)
    w = ReferenceWorld(cfg(num_predators=2, capture_threshold=2, capture_counts_walls=True),
                       [(0, 1), (1, 0), (1, 1)], [(5, 5), (6, 6)], [(0, 0)])
    assert w.most_strikers((0, 0)) == 0 and w.strikes_to_capture(0) == 1


def test_walls_count_rule_with_2x2_bodies_counts_the_bodies_that_fit():
    c = cfg(num_predators=4, predator_size=2, capture_threshold=4, capture_counts_walls=True, height=8, width=8)
    w = ReferenceWorld(c, [], [(0, 4), (4, 4), (4, 0), (6, 6)], [(0, 0)])
    assert w.most_strikers((0, 0)) == 1  # in a corner one 2x2 body fits beside the prey
    assert w.most_strikers((0, 3)) == 2  # along a wall two
    assert w.most_strikers((4, 4)) == 4  # in the open four


def test_capacity_table_matches_the_reference_count_on_random_maps():
    """The batched world's table (geometry.capture_capacity_table) against the reference's plain search."""
    import torch

    from pursuit_marl.env import geometry

    rng = np.random.default_rng(3)
    for size in (1, 2):
        anchors = geometry.striking_anchors(size)
        table = geometry.capture_capacity_table(size)
        for _ in range(40):
            obstacles = {(int(r), int(q)) for r, q in rng.integers(0, 6, size=(int(rng.integers(0, 12)), 2))}
            free = [(r, q) for r in range(6) for q in range(6) if (r, q) not in obstacles]
            prey = free[int(rng.integers(len(free)))]
            w = ReferenceWorld.__new__(ReferenceWorld)  # only the grid and the obstacles: the prey may be walled in
            w.H = w.W = 6
            w.size, w.obstacles = size, obstacles
            bits = 0
            for a, (dr, dc) in enumerate(anchors):
                cells = [(prey[0] + dr + i, prey[1] + dc + j) for i in range(size) for j in range(size)]
                bits |= all(w.inside(x) and x not in obstacles for x in cells) << a
            assert int(table[bits]) == w.most_strikers(prey), (size, prey, sorted(obstacles))
        assert isinstance(table, torch.Tensor) and int(table[(1 << len(anchors)) - 1]) == (8 if size == 1 else 4)


def test_captured_prey_move_action_is_void():
    c = cfg(num_predators=1, capture_threshold=1, respawn_prey=True)
    w = ReferenceWorld(c, [], [(3, 2)], [(3, 3)])
    w.step([A_E], [E_], [0, 1], [(0, 0)])
    assert w.prey_pos == [(0, 0)]


def test_respawn_cell_checks():
    c = cfg(num_predators=2, capture_threshold=1, respawn_prey=True)
    w = ReferenceWorld(c, [(0, 6)], [(3, 2), (3, 4)], [(3, 3)])
    with pytest.raises(AssertionError):
        w.step([A_E, STAY], [STAY], [0, 1, 2], [None])  # missing
    w = ReferenceWorld(c, [(0, 6)], [(3, 2), (3, 4)], [(3, 3)])
    with pytest.raises(AssertionError):
        w.step([A_E, STAY], [STAY], [0, 1, 2], [(0, 6)])  # obstacle
    w = ReferenceWorld(c, [(0, 6)], [(3, 2), (3, 4)], [(3, 3)])
    with pytest.raises(AssertionError):
        w.step([A_E, STAY], [STAY], [0, 1, 2], [(3, 4)])  # covered by a predator
    w = ReferenceWorld(c, [(0, 6)], [(3, 2), (3, 4)], [(3, 3)])
    with pytest.raises(AssertionError):
        w.step([STAY, STAY], [STAY], [0, 1, 2], [(1, 1)])  # not captured but given a cell
    w = ReferenceWorld(c, [(0, 6)], [(3, 2), (3, 4)], [(3, 3)])
    w.step([A_E, STAY], [STAY], [0, 1, 2], [(0, 0)])  # a free cell is accepted
    assert w.prey_pos == [(0, 0)]
    w.step([STAY, STAY], [STAY], [0, 1, 2], [(-1, -1)])  # (-1, -1) means "not respawned"


def test_respawn_cell_may_be_the_capture_cell():
    c = cfg(num_predators=1, capture_threshold=1, respawn_prey=True)
    w = ReferenceWorld(c, [], [(3, 2)], [(3, 3)])
    w.step([A_E], [STAY], [0, 1], [(3, 3)])
    assert w.prey_pos == [(3, 3)] and w.prey_alive == [True]


def test_no_respawn_terminates_when_all_prey_gone_and_dead_prey_invisible():
    c = cfg(num_predators=2, num_prey=2, capture_threshold=1, respawn_prey=False)
    w = ReferenceWorld(c, [], [(3, 2), (0, 1)], [(3, 3), (0, 2)])
    res = w.step([A_E, STAY], [STAY, STAY], [0, 1, 2, 3], [None, None])
    assert w.prey_alive == [False, True] and not res.terminated
    # Dead prey: all-zero view and features; nobody sees it.
    assert not res.obs.prey_view[0].any() and not res.obs.prey_features[0].any()
    R = c.predator_view_radius
    assert res.obs.predator_view[0, 2, R, R + 1] == 0
    # A dead prey takes no part any more: attacking its old cell hits nothing.
    res = w.step([A_E, A_E], [STAY, STAY], [0, 1, 2, 3], [None, None])
    assert res.hits == [0, 1] and res.terminated and not res.truncated
    # The second step's prey rewards: dead prey gets 0.
    assert res.prey_rewards == [0.0, -1.0 - 10.0]


def test_truncation_at_max_steps():
    c = cfg(max_steps=3)
    w = ReferenceWorld(c, [], [(0, 0), (6, 6)], [(3, 3)])
    flags = [w.step([STAY, STAY], [STAY], [0, 1, 2], [None]).truncated for _ in range(3)]
    assert flags == [False, False, True]
    assert w.step_count == 3


def test_termination_wins_over_truncation():
    c = cfg(max_steps=1, capture_threshold=1, respawn_prey=False)
    w = ReferenceWorld(c, [], [(3, 2), (6, 6)], [(3, 3)])
    res = w.step([A_E, STAY], [STAY], [0, 1, 2], [None])
    assert res.terminated and not res.truncated


# ---------------------------------------------------------------------- observations
def test_predator_view_1x1_geometry_and_mask():
    c = cfg(height=9, width=9, num_predators=2, num_prey=1, predator_view_radius=3)
    w = ReferenceWorld(c, [(1, 1)], [(1, 2), (3, 2)], [(1, 5)])
    obs = w.observe()
    v = obs.predator_view[0]
    R = 3
    assert v.shape == (4, 7, 7)
    # Mask: distance from (R,R) <= R.
    for a in range(7):
        for b in range(7):
            inside = (a - R) ** 2 + (b - R) ** 2 <= R * R
            assert v[3, a, b] == inside
            if not inside:
                assert not v[:3, a, b].any()
    # Window cell (a, b) is grid cell (a - 2, b - 1). Window (0, 3) = grid (-2, 2): outside the
    # grid and at distance exactly R, so visible -> channel 0 set.
    assert v[3, 0, 3] == 1 and v[0, 0, 3] == 1
    assert v[0, 1, 3] == 1 and v[0, 2, 3] == 0
    assert v[0, R, R - 1] == 1  # obstacle at (1,1), window (3,2)
    assert v[1, R + 2, R] == 1  # other predator at (3,2)
    assert v[1, R, R] == 0  # itself is not in channel 1
    assert v[2, R, R + 3] == 1  # prey at (1,5): window (3,6)
    assert v[0, R, R] == 0


def test_predator_view_2x2_geometry():
    c = cfg(height=10, width=10, num_predators=2, predator_size=2, num_prey=1, predator_view_radius=3)
    w = ReferenceWorld(c, [], [(4, 4), (0, 0)], [(4, 7)])
    v = w.observe().predator_view[0]
    R = 3
    assert v.shape == (4, 8, 8)
    # Mask is symmetric about the body's centre (window 3.5, 3.5).
    for a in range(8):
        for b in range(8):
            inside = (a - 3.5) ** 2 + (b - 3.5) ** 2 <= 9
            assert v[3, a, b] == inside
    # Own body is not drawn; prey at (4,7): window (R, R+3) = (3,6).
    assert not v[1, R : R + 2, R : R + 2].any()
    assert v[2, 3, 6] == 1
    # Predator 1 at (0,0): window rows/cols -3..4. Predator 0's cell (4,4) is window (7,7), which is
    # outside the circle (3.5^2 * 2 > 9), so channel 1 is empty; grid (-1, 0) = window (2, 3) is visible.
    v1 = w.observe().predator_view[1]
    assert v1[3, 7, 7] == 0 and not v1[1].any()
    assert v1[3, 2, 3] == 1 and v1[0, 2, 3] == 1
    assert v1[0, 3, 3] == 0 and v1[1, 3, 3] == 0  # its own top-left cell


def test_prey_view_channels():
    c = cfg(num_predators=1, num_prey=2, prey_view_radius=2)
    w = ReferenceWorld(c, [], [(3, 4)], [(3, 3), (2, 3)])
    v = w.observe().prey_view[0]
    assert v.shape == (4, 5, 5)
    assert v[1, 2, 3] == 1  # predator at (3,4)
    assert v[2, 1, 2] == 1  # other prey at (2,3)
    assert v[2, 2, 2] == 0  # itself


def test_features_layout():
    c = cfg(height=7, width=11, num_predators=2, num_prey=1, capture_threshold=1, respawn_prey=True)
    w = ReferenceWorld(c, [], [(3, 2), (6, 10)], [(3, 3)])
    f = w.observe().predator_features
    assert f.shape == (2, 2 + 17 + 1 + 2)
    assert f[0, :2].tolist() == [1, 0] and f[1, :2].tolist() == [0, 1]
    assert not f[:, 2:20].any()  # no last action/reward at reset
    assert f[1, 19] == 0 and f[1, 20] == 1.0 and f[1, 21] == 1.0
    assert f[0, 20] == np.float32(3 / 6) and f[0, 21] == np.float32(2 / 10)
    res = w.step([A_E, STAY], [E_], [0, 1, 2], [(0, 0)])
    f = res.obs.predator_features
    assert f[0, 2 + A_E] == 1 and f[0, 2:19].sum() == 1 and f[0, 19] == 1.0
    assert f[1, 2 + STAY] == 1 and f[1, 19] == 0.0
    p = res.obs.prey_features[0]
    assert p.shape == (1 + 9 + 1 + 2,)
    assert p[1 + E_] == 1 and p[10] == -1.0 - 10.0 and p[11] == 0 and p[12] == 0

    c2 = dataclasses.replace(c, obs_agent_index=False, obs_last_action=False)
    w = ReferenceWorld(c2, [], [(3, 2), (6, 10)], [(3, 3)])
    assert w.observe().predator_features.shape == (2, 3)
    c3 = dataclasses.replace(c, obs_agent_index=False, obs_last_action=False, obs_last_reward=False, obs_position=False)
    w = ReferenceWorld(c3, [], [(3, 2), (6, 10)], [(3, 3)])
    assert w.observe().predator_features.shape == (2, 0)


def test_constructor_rejects_overlaps():
    with pytest.raises(AssertionError):
        ReferenceWorld(cfg(), [], [(1, 1), (1, 1)], [(3, 3)])
    with pytest.raises(AssertionError):
        ReferenceWorld(cfg(), [(3, 3)], [(1, 1), (2, 2)], [(3, 3)])
    with pytest.raises(AssertionError):
        ReferenceWorld(cfg(predator_size=2), [], [(6, 0), (0, 0)], [(3, 3)])
