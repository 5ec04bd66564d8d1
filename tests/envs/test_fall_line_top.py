"""The fall-line top environment: checkers, determinism, pickling, vector envs, the printed-outcome reward."""

import math
import pickle

import gymnasium as gym
import numpy as np
import pytest

import envs
from envs.fall_line_top import FallLineTopEnv
from envs.outcome import PrintedTop, run_time_s, written_z_mm
from envs.tops import TOP_KINDS, TopSpec, random_top
from nozzlepath.cspace.nozzle import Nozzle
from nozzlepath.deposit.beads import rasterise, run_beads
from nozzlepath.errors import NozzlePathError, ParameterError
from nozzlepath.gcode.motion import estimate_gcode
from nozzlepath.gcode.printer import MotionLimits
from nozzlepath.gcode.read import parse_gcode
from nozzlepath.gcode.write import gcode_text
from nozzlepath.paths.top.fall_line import plan_top
from nozzlepath.sim.simulate import simulate
from nozzlepath.surface.zmap import ZMap

TINY = TopSpec(size_mm=4.0)  # 41 x 41 nodes: an episode of about a hundred steps


def episode(env, policy, seed=0, options=None):
    """(return, summed terms, last info) of one whole episode."""
    env.reset(seed=seed, options=options)
    total, terms = 0.0, {}
    while True:
        _, reward, terminated, truncated, info = env.step(policy(env))
        total += reward
        for k, v in info["reward_terms"].items():
            terms[k] = terms.get(k, 0.0) + v
        if terminated or truncated:
            return total, terms, info


def fraction(f):
    return lambda e: e.action_for_fraction(f)


def greedy(e):
    return e.greedy_action()


@pytest.mark.parametrize("env_id", envs.FALL_LINE_IDS)
def test_env_checkers(env_id):
    from gymnasium.utils.env_checker import check_env

    check_env(gym.make(env_id, top_spec=TINY, render_mode="rgb_array").unwrapped)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(gym.make(env_id, top_spec=TINY).unwrapped, warn=True)


def test_registration_and_spaces():
    discrete, continuous = (gym.make(i) for i in envs.FALL_LINE_IDS)
    assert discrete.spec.max_episode_steps == envs.FALL_LINE_MAX_EPISODE_STEPS
    assert isinstance(discrete.action_space, gym.spaces.Discrete)
    assert continuous.action_space.shape == (1,) and continuous.action_space.dtype == np.float32
    k = len(discrete.unwrapped.lookahead_mm)
    assert discrete.observation_space.shape == (2 * k + 6,)


@pytest.mark.parametrize("env_id", envs.FALL_LINE_IDS)
def test_same_seed_same_rollout(env_id):
    def run(seed):
        env = gym.make(env_id, top_spec=TINY)
        env.action_space.seed(5)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(60):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            out.append((obs, reward))
            if terminated or truncated:
                break
        return out

    a, b = run(7), run(7)
    np.testing.assert_array_equal(a[0], b[0])
    for (oa, ra), (ob, rb) in zip(a[1:], b[1:], strict=True):
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb
    assert not np.array_equal(run(8)[0], a[0])


def test_pickled_env_continues_identically():
    env = FallLineTopEnv(top_spec=TINY)
    env.reset(seed=3)
    for _ in range(10):
        env.step(4)
    clone = pickle.loads(pickle.dumps(env))
    for k in [8, 0, 3, 8, 2] * 6:
        a, b = env.step(k), clone.step(k)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        if a[2]:
            break


def test_gymnasium_async_vector_env():
    vec = gym.make_vec("envs:nozzlepath/FallLineTop-v0", num_envs=2, vectorization_mode="async", top_spec=TINY)
    try:
        obs, _ = vec.reset(seed=[1, 2])
        assert obs.shape == (2, *vec.single_observation_space.shape) and not np.array_equal(obs[0], obs[1])
        for _ in range(20):
            obs, reward, _, _, _ = vec.step(np.array([8, 1]))
        assert np.isfinite(reward).all() and obs.dtype == np.float32
    finally:
        vec.close()


def test_sb3_subproc_vec_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = make_vec_env("envs:nozzlepath/FallLineTopContinuous-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv,
                       env_kwargs={"top_spec": TINY})
    try:
        vec.reset()
        for _ in range(20):
            _, reward, _, info = vec.step(np.zeros((2, 1), dtype=np.float32))
        assert np.isfinite(reward).all() and set(info[0]["reward_terms"]) == {"error", "time", "point"}
    finally:
        vec.close()


def test_render_draws_the_top():
    env = FallLineTopEnv(top_spec=TINY, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step(3)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3 and frame.std() > 0
    assert FallLineTopEnv(top_spec=TINY).render() is None


# --- the printed-outcome reward ---------------------------------------------------------------


@pytest.mark.parametrize("continuous", [False, True])
def test_reward_is_the_sum_of_its_terms_and_the_return_the_top_outcome(continuous):
    env = FallLineTopEnv(top_spec=TINY, continuous=continuous, w_rms=0.7, w_time=0.3, w_point=0.01)
    env.reset(seed=2)
    total = {"error": 0.0, "time": 0.0, "point": 0.0}
    run_times = 0.0
    interior = int(env.printed.interior.sum())
    while True:
        sse = env.printed.sse_mm2
        _, reward, terminated, _, info = env.step(env.action_space.sample())
        terms = info["reward_terms"]
        assert reward == pytest.approx(sum(terms.values()), abs=1e-12)
        # each step is charged for what its bead added to the squared error, linearised at rms_ref_mm
        last_linear = -0.7 * 1000 * (env.printed.sse_mm2 - sse) / (2 * interior * env.rms_ref_mm)
        if not terminated:
            assert terms["error"] == pytest.approx(last_linear, rel=1e-9, abs=1e-15)
        run_times += info["run_time_s"]
        for k in total:
            total[k] += terms[k]
        if terminated:
            break
    assert total["error"] == pytest.approx(-0.7 * 1000 * info["rms_mm"], rel=1e-9)
    assert terms["error"] != pytest.approx(last_linear, rel=1e-6)  # the finishing step carries the correction
    assert total["time"] == pytest.approx(-0.3 * info["time_s"], rel=1e-9) and run_times == info["time_s"]
    expected = sum(run_time_s(p, env.feed_mm_min, env._rate, env.limits) for p, _, _ in env.runs)
    assert info["time_s"] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 4])
def test_rms_is_the_simulators_and_the_return_ranks_tops_as_printed(seed):
    """Two complete tops (greedy and 1/8 steps), written as G-code and simulated: the environment's RMS is the
    simulator's, and the return orders them as the simulated RMS and print time do."""
    env = FallLineTopEnv(top_spec=TopSpec(size_mm=6.0), continuous=True)
    outcome = {}
    for name, policy in (("greedy", greedy), ("short", fraction(0.125))):
        ret, _, info = episode(env, policy, seed)
        text = gcode_text(env.toolpath())
        sim = simulate(parse_gcode(text), env.nls.zmap).report["interior"]["rms_mm"]
        assert info["rms_mm"] == pytest.approx(sim, rel=1e-3)  # the file's E (5 decimals) varies its beads
        outcome[name] = (ret, sim, estimate_gcode(text, MotionLimits()).total_s, info["time_s"])
    (rg, sg, tg, eg), (rs, ss, ts, es) = outcome["greedy"], outcome["short"]
    assert (ss < sg and ts <= tg + 0.05) or (sg < ss and tg <= ts + 0.05)  # one dominates (time: within travels)
    assert (rs > rg) == (ss < sg)
    # the time term alone ranks by the runs' time, which differs from the file's only by its travels
    assert (tg - eg) == pytest.approx(ts - es, abs=0.05)


def test_rule_policy_reproduces_plan_top():
    env = FallLineTopEnv(top_spec=TopSpec(size_mm=6.0), continuous=True)
    episode(env, lambda e: e.rule_action(), seed=3)
    ours = sorted(tuple(map(tuple, p.points)) for p in env.toolpath().passes)
    planned = sorted(tuple(map(tuple, p.points)) for p in plan_top(env.nls, env.params).passes)
    assert ours == planned


def test_greedy_is_the_longest_step_within_tol():
    env = FallLineTopEnv(top_spec=TINY, continuous=True)
    env.reset(seed=1)
    for _ in range(15):
        a = env.greedy_action()
        f = env.fraction_of(a)
        state = pickle.dumps(env)
        _, _, _, _, info = env.step(a)
        assert info["splits"] == 0  # the checked step took the greedy length whole
        if f < 0.99:
            longer = pickle.loads(state)
            assert longer.step(longer.action_for_fraction(f * 1.05))[4]["splits"] > 0


def test_shorter_steps_print_a_smoother_top_here():
    """On a curved top, 1/8 steps leave a lower RMS than full steps, in about the same run time."""
    env = FallLineTopEnv(surfaces=[dome()], continuous=True)
    _, _, full = episode(env, fraction(1.0), options={"surface_index": 0})
    _, _, short = episode(env, fraction(0.125), options={"surface_index": 0})
    assert short["rms_mm"] < full["rms_mm"] and short["n_points"] > full["n_points"]
    assert short["time_s"] == pytest.approx(full["time_s"], rel=0.02)


def dome(size_mm=6.0, radius_mm=8.0):
    h = 0.1
    c = h * np.arange(int(round(size_mm / h)) + 1) - size_mm / 2
    x, y = np.meshgrid(c, c)
    return ZMap(np.sqrt(radius_mm**2 - x * x - y * y), h)


# --- the deposit and the time of a run --------------------------------------------------------------


def test_printed_top_is_order_free_undoable_and_the_simulators():
    rng = np.random.default_rng(0)
    zm = dome()
    pts = np.column_stack((np.linspace(1, 5, 9), 3 + 0.3 * rng.standard_normal(9), np.linspace(7.6, 7.9, 9)))
    beads = run_beads(pts, 0.45, 0.1)
    joints = [(beads.prev_dir[k] if k else None, beads.next_dir[k] if k < len(pts) - 2 else None)
              for k in range(len(pts) - 1)]
    forward, backward = PrintedTop(zm, 0.45, 0.1), PrintedTop(zm, 0.45, 0.1)
    for k in range(len(pts) - 1):
        forward.lay(pts[k], pts[k + 1], *joints[k])
    for k in reversed(range(len(pts) - 1)):
        backward.lay(pts[k], pts[k + 1], *joints[k])
    stray = backward.lay([0.5, 0.5, 8.0], [2.0, 4.0, 8.0])
    assert backward.rms_mm != forward.rms_mm
    backward.undo(stray)
    written = pts.copy()
    written[:, 2] = written_z_mm(pts[:, 2])
    reference, _, _ = rasterise(run_beads(written, 0.45, 0.1), zm)
    for top in (forward, backward):
        np.testing.assert_array_equal(top.height_mm(), reference)
    err = (reference - zm.z)[forward.interior & np.isfinite(reference)]
    assert forward.rms_mm == pytest.approx(math.sqrt(np.mean(err * err)), rel=1e-12)
    assert backward.rms_mm == pytest.approx(forward.rms_mm, rel=1e-12)


def test_run_time_is_length_over_feed_when_nothing_limits_it():
    limits = MotionLimits(accel_mm_s2=1e9, max_accel_mm_s2=(1e9, 1e9, 1e9, 1e9), max_feed_mm_s=(1e3, 1e3, 1e3, 1e3),
                          minimum_cruise_ratio=0.0, extruder_corner_velocity_mm_s=1e3)
    pts = np.array([[0.0, 0.0, 1.0], [3.0, 0.0, 1.0], [6.0, 0.0, 1.0]])
    assert run_time_s(pts, 1200.0, 0.05, limits) == pytest.approx(6.0 / 20.0, rel=1e-6)
    assert run_time_s(pts, 1200.0, 0.05, MotionLimits()) > 6.0 / 20.0  # accelerating from standstill


# --- surfaces --------------------------------------------------------------------------------------


def test_tops_are_seeded_of_every_kind_and_within_slope():
    kinds = set()
    for seed in range(12):
        zm, kind = random_top(np.random.default_rng(seed), TINY)
        again, _ = random_top(np.random.default_rng(seed), TINY)
        np.testing.assert_array_equal(zm.z, again.z)
        gy, gx = np.gradient(zm.z, zm.spacing_mm)
        assert np.degrees(np.arctan(np.hypot(gx, gy).max())) <= TINY.max_slope_deg + 1e-6
        kinds.add(kind)
    assert kinds == set(TOP_KINDS)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"kinds": ("cube",)}, "kinds"), ({"size_mm": 1.0}, "size_mm"), ({"relief_mm": (2.0, 1.0)}, "relief_mm"),
    ({"mesh_vertices": (5, 2)}, "mesh_vertices"), ({"max_slope_deg": 90.0}, "max_slope_deg"),
])
def test_bad_top_spec_is_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        TopSpec(**kwargs)


# --- bad input -------------------------------------------------------------------------------------


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"nozzle": Nozzle(tip_diameter_mm=0.4)}, "point tip"), ({"w_rms": -1.0}, "w_rms"),
    ({"w_time": math.nan}, "w_time"), ({"top_spec": {"size_mm": 4}}, "top_spec"), ({"surfaces": []}, "surfaces"),
    ({"step_fractions": (0.5, 0.2)}, "step_fractions"),
    ({"continuous": "yes"}, "continuous"), ({"render_mode": "human"}, "render_mode"), ({"limits": {}}, "limits"),
])
def test_bad_env_arguments_are_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        FallLineTopEnv(**kwargs)


def test_bad_actions_steps_and_options_are_refused():
    env = FallLineTopEnv(top_spec=TINY)
    with pytest.raises(NozzlePathError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    for bad in (9, -1, 1.5, "a", None):
        with pytest.raises(ParameterError, match="action"):
            env.step(bad)
    with pytest.raises(ParameterError, match="surface_index"):
        env.reset(options={"surface_index": 0})
    with pytest.raises(ParameterError, match="reset options"):
        env.reset(options={"seed": 1})
    cont = FallLineTopEnv(top_spec=TINY, continuous=True)
    cont.reset(seed=0)
    for bad in (np.array([np.nan], np.float32), [0.1, 0.2], "x"):
        with pytest.raises(ParameterError, match="action"):
            cont.step(bad)
    fixed = FallLineTopEnv(surfaces=[dome()])
    with pytest.raises(ParameterError, match="surface_index"):
        fixed.reset(options={"surface_index": 1})
    episode(fixed, lambda e: 8, options={"surface_index": 0})
    with pytest.raises(NozzlePathError, match="reset"):
        fixed.step(0)
    unfinished = FallLineTopEnv(top_spec=TINY)
    unfinished.reset(seed=0)
    with pytest.raises(NozzlePathError, match="not finished"):
        unfinished.toolpath()
