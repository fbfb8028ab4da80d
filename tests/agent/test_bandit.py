"""The Thompson-sampling member bandit: posteriors from episodes, draws that follow them."""

from __future__ import annotations

import numpy as np

from hypcli.agent.bandit import MemberBandit

NAMES = ["A/m0", "A/m1", "A/m2", "B/m0", "B/m1"]


def test_members_group_by_subgoal_and_masking_hides_members_that_hold():
    bandit = MemberBandit(NAMES, seed=0)
    assert bandit.subgoals == ["A", "B"] and bandit.groups == [[0, 1, 2], [3, 4]]
    fires = np.array([True, False, True, True, True])
    assert list(bandit.allowed(fires)) == [True, False]
    assert list(bandit.allowed(None)) == [True, True]
    assert {bandit.choose(0, fires) for _ in range(50)} == {1}


def test_fired_executions_of_rewarded_episodes_succeed_and_the_rest_fail():
    bandit = MemberBandit(NAMES, seed=0)
    bandit.executed(0, fired=True)
    bandit.executed(1, fired=False)
    bandit.episode_end(rewarded=True)
    bandit.executed(2, fired=True)
    bandit.episode_end(rewarded=False)
    assert list(bandit.successes[:3]) == [1, 0, 0] and list(bandit.failures[:3]) == [0, 1, 1]
    assert bandit.pending == []
    assert np.allclose(bandit.means()[:3], [2 / 3, 1 / 3, 1 / 3])


def test_a_discount_credits_a_fired_member_by_its_distance_to_the_reward():
    """Two fired members of one rewarded episode, ending 2 and 5 env steps before its reward."""
    bandit = MemberBandit(NAMES, seed=0, discount=0.5)
    bandit.executed(0, fired=True, step=10)
    bandit.executed(1, fired=True, step=13)
    bandit.executed(2, fired=False, step=14)
    bandit.episode_end(rewarded=True, step=15)
    assert np.allclose(bandit.successes[:3], [0.5 ** 5, 0.5 ** 2, 0])
    assert np.allclose(bandit.failures[:3], [1 - 0.5 ** 5, 1 - 0.5 ** 2, 1])
    assert bandit.means()[1] > bandit.means()[0] > bandit.means()[2]
    assert MemberBandit(NAMES, seed=0).successes.dtype == np.int64  # whole successes without one


def test_draws_concentrate_on_the_member_that_leads_to_reward():
    """A toy task: an episode is rewarded when the chosen member of A is m1 (and it fired)."""
    bandit = MemberBandit(NAMES, seed=3)
    picks = []
    for _ in range(300):
        m = bandit.choose(0, None)
        picks.append(m)
        bandit.executed(m, fired=True)
        bandit.episode_end(rewarded=m == 1)
    assert np.mean(np.array(picks[-100:]) == 1) > 0.9


def test_the_same_seed_draws_the_same_members():
    def run(seed: int) -> list[int]:
        bandit, picks = MemberBandit(NAMES, seed=seed), []
        for t in range(40):
            picks.append(bandit.choose(t % 2, None))
            bandit.executed(picks[-1], fired=t % 3 == 0)
            bandit.episode_end(rewarded=t % 5 == 0)
        return picks
    assert run(1) == run(1) and run(1) != run(2)
