"""Schedules and scripted policies, including the paper's schedule in closed loop."""

import numpy as np
import pytest

import ghc_gym  # noqa: F401
from ghc_gym.controller import parse_hierarchy, transition_alpha
from ghc_gym.schedules import PAPER_SCHEDULE, Schedule, SchedulePolicy


def test_schedule_phases_and_transitions():
    s = Schedule.parse("3>2>1 => 1>2>3 => 2>1>3", 10.0, 3, transition_time=2.0)
    a = [parse_hierarchy(h, 3) for h in ("3>2>1", "1>2>3", "2>1>3")]
    np.testing.assert_array_equal(s.alpha_at(0.0), a[0])
    np.testing.assert_array_equal(s.alpha_at(9.999), a[0])
    np.testing.assert_array_equal(s.alpha_at(10.0), a[0])  # eq. 15 starts at zero slope
    np.testing.assert_allclose(s.alpha_at(11.0), 0.5 * (a[0] + a[1]))
    np.testing.assert_array_equal(s.alpha_at(12.0), a[1])
    np.testing.assert_array_equal(s.alpha_at(25.0), a[2])
    assert s.phase_index(15.0) == 1 and s.duration == 20.0


def test_schedule_restarts_from_the_current_alpha_when_phases_are_shorter_than_transitions():
    s = Schedule([(0.0, "1>2>3"), (1.0, "2>1>3"), (1.5, "1>2>3")], 3, transition_time=1.0)
    a0, a1 = parse_hierarchy("1>2>3", 3), parse_hierarchy("2>1>3", 3)
    mid = transition_alpha(a0, a1, 1.5, 1.0, 2.0)
    np.testing.assert_allclose(s.alpha_at(1.5), mid)
    np.testing.assert_allclose(s.alpha_at(2.0), transition_alpha(mid, a0, 2.0, 1.5, 2.5))
    np.testing.assert_array_equal(s.alpha_at(3.0), a0)


@pytest.mark.parametrize(
    "entries, match",
    [
        ([], "at least one"),
        ([(1.0, "1>2")], "time 0"),
        ([(0.0, "1"), (0.0, "2")], "increase"),
        ([(0.0, "1>4")], "unknown task"),
    ],
)
def test_schedule_errors(entries, match):
    with pytest.raises(ValueError, match=match):
        Schedule(entries, 3)


def test_schedule_policy_in_the_registered_env_samples_transitions_at_the_policy_rate():
    import gymnasium as gym

    env = gym.make("ghc_gym/KukaPrioritySwitch-v1")  # transition_time 0, the schedule's 0.005 s
    schedule = Schedule.parse("1>2>3 => 2>1>3", 1.0, 3, transition_time=0.5)
    policy = SchedulePolicy(schedule, env)
    assert not policy.exact_transitions
    base = env.unwrapped
    obs, _ = env.reset(seed=0)
    for _ in range(60):
        t = obs[-1]
        action, _ = policy.predict(obs)
        obs, *_ = env.step(action)
        np.testing.assert_allclose(base.alpha, schedule.alpha_at(t + base.dt), atol=1e-6)
    assert obs[-1] == pytest.approx(1.2)
    batch, _ = policy.predict(np.stack([obs, obs]))
    np.testing.assert_allclose(batch, np.stack([policy.predict(obs)[0]] * 2))
    SchedulePolicy(Schedule.paper(), env)  # the paper's schedule too


def test_paper_schedule_top_task_converges_in_every_phase(record_property):
    """The paper's schedule, 10 s phases, 0.005 s transitions, paper targets and limits."""
    import gymnasium as gym

    schedule = Schedule.paper()
    assert " => ".join(schedule.labels) == PAPER_SCHEDULE
    env = gym.make("ghc_gym/KukaPrioritySwitch-v1", targets="paper", transition_time=schedule.transition_time)
    policy = SchedulePolicy(schedule, env)
    obs, _ = env.reset(seed=0)
    top = {"3>2>1": "posture", "1>2>3": "ee", "2>1>3": "elbow", "1>3": "ee"}
    ends = {}
    steps_per_phase = int(round(10.0 / env.unwrapped.dt))
    for k in range(5 * steps_per_phase):
        action, _ = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        assert not terminated
        assert info["max_torque_ratio"] <= 1.0 + 1e-9 and not info["fallback"]
        if (k + 1) % steps_per_phase == 0:
            phase = (k + 1) // steps_per_phase - 1
            label = schedule.labels[phase]
            ends[f"{phase + 1}: {label}"] = info["task_errors"][top[label]]
    assert truncated  # the registered episode holds the whole schedule
    record_property("top_task_error_at_phase_ends", ends)
    print("top-task error at the end of each phase:", {k: f"{v:.1e}" for k, v in ends.items()})
    # The README quotes these (1.8e-8 to 3.5e-7); kp = 30, kd = 20 over 10 s leave them below 1e-5.
    assert all(e < 1e-5 for e in ends.values()), ends
