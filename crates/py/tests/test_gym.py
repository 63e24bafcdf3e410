"""The gymnasium environment: the checker passes, random play keeps the mass account."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
import airloop.gym  # noqa: E402  (registers the environment)
from gymnasium.utils.env_checker import check_env  # noqa: E402


def test_the_environment_passes_gymnasiums_checker():
    env = airloop.gym.AirloopEnv("double_bellows", episode="5 s")
    check_env(env, skip_render_check=True)
    env2 = gymnasium.make(airloop.gym.ENV_ID, episode=2.0, reward="tracking", target="50 kPa")
    obs, _ = env2.reset(seed=1)
    assert obs.shape == (3,)


def test_ten_thousand_random_steps_keep_the_mass_account():
    env = airloop.gym.AirloopEnv("double_bellows", dt=0.01, episode="30 s", reward="energy")
    env.reset(seed=7)
    accounts = []
    for _ in range(10_000):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.isfinite(r) and not term
        if trunc:
            accounts.append(info["mass"])
            env.reset()
    accounts.append(env.mass_account())
    assert len(accounts) == 4  # three 30 s episodes of 3000 steps and 1000 steps more
    for m in accounts:
        # What the integrator's default tolerances keep (engine tests/cosim.rs: 2e-5).
        assert abs(m["relative_imbalance"]) < 2e-5, m


def test_the_frequency_reward_counts_cycles_of_a_dido_schedule():
    env = airloop.gym.AirloopEnv("double_bellows", dt=0.01, episode="30 s")
    obs, _ = env.reset(seed=0)
    s = env.system
    v, n = s.valves.index, s.nodes.index
    total, phase, switches = 0.0, 0, 0
    chambers = [(n("c1"), v("inlet1"), v("outlet1")), (n("c2"), v("inlet2"), v("outlet2"))]
    for _ in range(3000):
        fill, vent = chambers[phase], chambers[1 - phase]
        if obs[fill[0]] >= env.p_high_pa and obs[vent[0]] <= env.p_low_pa:
            phase = 1 - phase
            fill, vent = vent, fill
            switches += 1
        a = np.zeros(len(s.valves), dtype=np.int8)
        a[fill[1]] = obs[fill[0]] < env.p_high_pa
        a[vent[2]] = obs[vent[0]] > env.p_low_pa
        obs, r, _, trunc, info = env.step(a)
        total += r
    # Each phase fills one chamber: the reward (cycles per chamber) is half the phases
    # completed, up to the phase under way at either end.
    assert switches > 10
    assert abs(total - switches / 2) <= 1
