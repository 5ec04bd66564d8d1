"""The step-length environments: checkers, determinism, pickling, vector envs, reward sanity, kernels, training."""

import importlib.util
import math
import os
import pickle
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import envs
from envs.profile import chord_deviation, profile_features
from envs.step_length import StepLengthEnv
from envs.surfaces import SurfaceSpec, random_heights, random_surface
from nozzlepath.cspace.nozzle import Nozzle
from nozzlepath.errors import NozzlePathError, ParameterError
from nozzlepath.paths.top.steps import line_deviation, step_rule
from nozzlepath.surface.zmap import ZMap

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SMALL = SurfaceSpec(size_mm=5.0)  # 51 x 51 nodes: fast resets
H = 0.1
REGISTERED = sorted(i for i in gym.registry if i.startswith("nozzlepath/StepLength"))


def plane(size_mm=6.0, slope=0.0):
    n = int(round(size_mm / H)) + 1
    x = H * np.arange(n)
    return ZMap(np.tile(2.0 + slope * x, (n, 1)), H)


def cylinder(radius_mm, size_mm=6.0):
    """A convex cylinder with its axis along y: curvature 1 / R in the feed (x) direction."""
    n = int(round(size_mm / H)) + 1
    x = H * np.arange(n) - size_mm / 2
    z = np.sqrt(radius_mm**2 - x**2)
    return ZMap(np.tile(z, (n, 1)), H)


def rollout(env, policy, seed, max_steps=100_000):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info["n_points"])]
    for _ in range(max_steps):
        obs, reward, terminated, truncated, info = env.step(policy(env))
        out.append((obs, reward, info))
        if terminated or truncated:
            break
    return out


def episode_return(env, policy, seed=0):
    return sum(r for _, r, _ in rollout(env, policy, seed)[1:])


# --- checkers, registration, determinism, pickling, vector envs ---------------------------------


@pytest.mark.parametrize("env_id", REGISTERED)
def test_env_checkers(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, surface_spec=SMALL, render_mode="rgb_array")
    check_env(env.unwrapped)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(gym.make(env_id, surface_spec=SMALL).unwrapped, warn=True)


def test_envs_need_neither_torch_nor_sb3():
    code = "import sys, envs, envs.step_length; sys.exit(any(m in sys.modules for m in ('torch', 'stable_baselines3')))"
    assert subprocess.run([sys.executable, "-c", code], cwd=REPO).returncode == 0


def test_registered_ids_and_spaces():
    assert REGISTERED == sorted(envs.ENV_IDS)
    assert sorted(i for i in gym.registry if i.startswith("nozzlepath/")) == sorted(envs.ENV_IDS + envs.FALL_LINE_IDS)
    discrete = gym.make(envs.ENV_IDS[0])
    continuous = gym.make(envs.ENV_IDS[1])
    assert discrete.spec.max_episode_steps == envs.MAX_EPISODE_STEPS
    assert isinstance(discrete.action_space, gym.spaces.Discrete)
    assert discrete.action_space.n == len(discrete.unwrapped.step_fractions)
    assert isinstance(continuous.action_space, gym.spaces.Box)
    assert continuous.action_space.shape == (1,) and continuous.action_space.dtype == np.float32
    for env in (discrete, continuous):
        space = env.observation_space
        assert space.dtype == np.float32 and np.all(space.low == -1) and np.all(space.high == 1)


@pytest.mark.parametrize("env_id", REGISTERED)
def test_same_seed_same_rollout(env_id):
    def run():
        env = gym.make(env_id, surface_spec=SMALL)
        env.action_space.seed(5)
        return rollout(env, lambda e: e.action_space.sample(), seed=123, max_steps=300)

    a, b = run(), run()
    assert len(a) == len(b)
    for (oa, ra, _), (ob, rb, _) in zip(a, b, strict=True):
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb
    other = gym.make(env_id, surface_spec=SMALL)
    assert not np.array_equal(other.reset(seed=124)[0], a[0][0])


def test_truncation_at_the_step_limit_and_n_passes():
    env = gym.make(envs.ENV_IDS[0], surface_spec=SMALL, max_episode_steps=30)
    env.reset(seed=0)
    flags = [env.step(0)[2:4] for _ in range(30)]  # shortest steps: the part is far from covered
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])
    flat = StepLengthEnv(surfaces=[plane()], n_passes=2)
    last = rollout(flat, lambda e: 8, seed=0)[-1][2]
    assert last["pass_index"] == 2 and last["v_mm"] == pytest.approx(flat.params.width_mm)


def test_pickled_env_continues_identically():
    env = StepLengthEnv(surface_spec=SMALL)
    env.reset(seed=3)
    for _ in range(10):
        env.step(4)
    clone = pickle.loads(pickle.dumps(env))
    for k in [8, 0, 3, 8, 8, 2] * 5:
        a, b = env.step(k), clone.step(k)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]


def test_gymnasium_async_vector_env():
    vec = gym.make_vec("envs:nozzlepath/StepLength-v0", num_envs=2, vectorization_mode="async",
                       surface_spec=SMALL)
    try:
        obs, _ = vec.reset(seed=[1, 2])
        assert obs.shape == (2, *vec.single_observation_space.shape)
        assert not np.array_equal(obs[0], obs[1])
        for _ in range(20):
            obs, reward, terminated, truncated, _ = vec.step(np.array([8, 1]))
        assert np.isfinite(reward).all() and obs.dtype == np.float32
    finally:
        vec.close()


def test_sb3_subproc_vec_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = make_vec_env("envs:nozzlepath/StepLengthContinuous-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv,
                       env_kwargs={"surface_spec": SMALL})
    try:
        obs = vec.reset()
        assert obs.shape == (2, *vec.observation_space.shape)
        for _ in range(20):
            obs, reward, done, info = vec.step(np.zeros((2, 1), dtype=np.float32))
        assert np.isfinite(reward).all() and "reward_terms" in info[0]
    finally:
        vec.close()


def test_render_draws_the_pass():
    env = StepLengthEnv(surface_spec=SMALL, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step(3)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0  # something was drawn
    assert StepLengthEnv(surface_spec=SMALL).render() is None
    with pytest.raises(NozzlePathError, match="reset"):
        StepLengthEnv(surface_spec=SMALL, render_mode="rgb_array").render()


# --- rewards -------------------------------------------------------------------------------------


@pytest.mark.parametrize("continuous", [False, True])
def test_reward_is_the_sum_of_its_terms(continuous):
    env = StepLengthEnv(surface_spec=SMALL, continuous=continuous)
    env.action_space.seed(0)
    n_over = 0
    for _, reward, info in rollout(env, lambda e: e.action_space.sample(), seed=7, max_steps=400)[1:]:
        terms = info["reward_terms"]
        assert set(terms) == {"progress", "point", "violation", "excess"}
        assert reward == pytest.approx(sum(terms.values()), abs=1e-12)
        over = info["deviation_mm"] > env.params.tol_mm
        n_over += over
        assert (terms["violation"] < 0) == over and (terms["excess"] < 0) == over
    assert n_over > 0  # the random surfaces do punish some random steps


def test_flat_plane_lambda_max_is_best():
    env = StepLengthEnv(surfaces=[plane()], n_passes=3)
    returns = {k: episode_return(env, lambda e, k=k: k) for k in range(len(env.step_fractions))}
    best = max(returns, key=returns.get)
    assert best == len(env.step_fractions) - 1
    assert all(returns[k] < returns[best] for k in returns if k != best)
    # every full step is lambda_max long and exact; the greedy search agrees
    steps = rollout(env, lambda e: e.greedy_action(), seed=0)[1:]
    continuous = StepLengthEnv(surfaces=[plane()], n_passes=3, continuous=True)
    greedy_steps = rollout(continuous, lambda e: e.greedy_action(), seed=0)[1:]
    assert len(greedy_steps) == len(steps)
    for run in (steps, greedy_steps):
        full = [info for _, _, info in run if info["advance_mm"] > 1.9]  # segment ends cut the last one short
        assert len(full) > 0.6 * len(run) and all(info["step_mm"] == pytest.approx(2.0, abs=1e-6) for info in full)
        assert all(info["deviation_mm"] < 1e-9 for _, _, info in run)


def test_too_long_a_step_is_penalised():
    radius = 5.0  # the rule's step: 2 sqrt(2 tol R) = 0.63 mm; lambda_max = 2 mm sags 0.1 mm
    env = StepLengthEnv(surfaces=[cylinder(radius)], n_passes=1, continuous=True)
    env.reset(seed=0)
    _, r_long, _, _, info_long = env.step(np.array([1.0], np.float32))
    assert info_long["deviation_mm"] > 5 * env.params.tol_mm
    assert info_long["reward_terms"]["violation"] < 0 and info_long["reward_terms"]["excess"] < 0
    env.reset(seed=0)
    _, r_rule, _, _, info_rule = env.step(env.rule_action())
    assert info_rule["step_mm"] == pytest.approx(2 * math.sqrt(2 * env.params.tol_mm * radius), rel=0.05)
    assert r_rule > r_long
    assert episode_return(env, lambda e: e.greedy_action()) > episode_return(env, lambda e: np.array([1.0]))


def test_greedy_is_the_longest_step_within_tol():
    """No sample end farther than the greedy's (within lambda_max) stays within tol; the greedy's does."""
    env = StepLengthEnv(surface_spec=SMALL, continuous=True)
    env.reset(seed=11)
    tol = env.params.tol_mm
    checked_longer = 0
    for _ in range(40):
        a = env.greedy_action()
        s1 = env.end_of(a)
        _, _, _, _, info = pickle.loads(pickle.dumps(env)).step(a)
        assert info["deviation_mm"] <= tol or info["advance_mm"] <= env.min_fraction * env._feed_per_fraction() + 1e-9
        p, per = env._profile, env._feed_per_fraction()
        for sk in p.s_mm[(p.s_mm > s1 + 1e-9) & (p.s_mm <= env._s + per)]:
            probe = pickle.loads(pickle.dumps(env))
            _, _, _, _, info_longer = probe.step(probe.action_for_fraction((sk - env._s) / per))
            if info_longer["advance_mm"] > info["advance_mm"] + 1e-9:
                assert info_longer["deviation_mm"] > tol
                checked_longer += 1
        if env.step(a)[2]:
            break
    assert checked_longer > 0


# --- the planner: the env wraps its rule and agrees with its deviation check --------------------


def test_observation_carries_the_planners_rule():
    env = StepLengthEnv(surface_spec=SMALL, continuous=True)
    obs, _ = env.reset(seed=2)
    k2 = 2 * env.lookahead_mm.size
    for _ in range(40):
        p, s = env._profile, env._s
        rule = step_rule(env.nls, env.frame, p.u_start_mm + s, p.v_mm, env.params, remaining_mm=p.length_mm - s)
        assert obs[k2] == pytest.approx(rule.alpha_f_deg / 90, abs=1e-6)
        assert obs[k2 + 1] == pytest.approx(rule.alpha_p_deg / 90, abs=1e-6)
        assert obs[k2 + 3] == pytest.approx(min(1.0, rule.lambda_mm / env.params.lambda_max_mm), abs=1e-6)
        # the paper's advance: lambda cos(alpha_f) along the feed
        _, _, _, _, info = env.step(env.rule_action())
        if info["advance_mm"] < p.length_mm - s - 1e-9 and rule.lambda_mm < env.params.lambda_max_mm:
            expected = rule.lambda_mm * math.cos(math.radians(rule.alpha_f_deg))
            assert info["advance_mm"] == pytest.approx(expected, rel=1e-5)
        obs = env._observation()


@pytest.mark.parametrize("angle_deg", [0.0, 30.0])
def test_nl_points_and_passes_follow_the_planner(angle_deg):
    """NL-point heights are the planner's; passes start at v = 0 and step by min(w cos(alpha_p))."""
    env = StepLengthEnv(surface_spec=SMALL, continuous=True, angle_deg=angle_deg)
    env.reset(seed=8)
    vs, cos_min = [env._v], 1.0
    while True:
        v = env._v
        cos_min = min(cos_min, math.cos(math.radians(env._rule[3])))
        _, _, terminated, _, info = env.step(np.array([0.3], np.float32))
        x1, y1, z1 = info["line_mm"][3:]
        assert z1 == pytest.approx(float(env.nls.height_at(x1, y1)), abs=1e-12)
        if terminated:
            break
        if env._v != v:
            assert env._v - v == pytest.approx(min(env.params.width_mm * cos_min, env._v_max - v), abs=1e-9)
            vs.append(env._v)
            cos_min = 1.0
    # the last pass is at v_max; passes without material (a corner at an angle) emit nothing
    assert env._v == pytest.approx(env._v_max) and env._v_max - vs[-1] <= env.params.width_mm + 1e-9
    assert vs[0] <= env.params.width_mm and len(vs) > 8


def test_deviation_matches_the_planners_line_check():
    """The per-step deviation (samples <= h/2 apart) agrees with steps.line_deviation (exact, bisected)."""
    worst = 0.0
    for seed in range(3):
        env = StepLengthEnv(surface_spec=SMALL, continuous=True)
        env.reset(seed=seed)
        for a in [1.0, 0.5, -0.5, 1.0, 0.0, 0.7] * 5:
            _, _, terminated, _, info = env.step(np.array([a], np.float32))
            line = info["line_mm"]
            gouge, flt = line_deviation(env.nls, line[:3], line[3:])
            worst = max(worst, abs(info["gouge_mm"] - gouge), abs(info["float_mm"] - flt))
            if terminated:
                break
    assert worst <= 2e-4


def test_planner_line_check_scores_with_line_deviation():
    """line_check="planner" scores each line with steps.line_deviation (stop = tol); same NL-points either way."""
    nozzle = Nozzle(tip_diameter_mm=0.4)  # a flat face, resting on the design between samples too
    exact = StepLengthEnv(surface_spec=SMALL, nozzle=nozzle, continuous=True, line_check="planner")
    sampled = StepLengthEnv(surface_spec=SMALL, nozzle=nozzle, continuous=True)
    exact.reset(seed=0)
    sampled.reset(seed=0)
    larger = 0
    for k in range(60):
        action = np.array([math.sin(k)], np.float32)
        _, _, done, _, info = exact.step(action)
        _, _, _, _, info_sampled = sampled.step(action)
        line = info["line_mm"]
        assert line == info_sampled["line_mm"]
        gouge, flt = line_deviation(exact.nls, line[:3], line[3:], stop_mm=exact.params.tol_mm)
        assert (info["gouge_mm"], info["float_mm"]) == (gouge, flt)
        larger += info["deviation_mm"] > info_sampled["deviation_mm"] + 1e-3
        if done:
            break
    # the samples' C-space ripples between them, but under the face's rest on the bilinear design
    # (nozzlepath.cspace.face), which the sampled check follows: both checks see the same deviations
    assert larger == 0
    with pytest.raises(ParameterError, match="line_check"):
        StepLengthEnv(line_check="exact")


# --- kernels against numpy references ----------------------------------------------------------


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=3, max_size=60), st.data())
def test_chord_deviation_matches_brute_force(zs, data):
    z = np.array(zs)
    spacing = 0.05
    s_all = spacing * np.arange(z.size)
    s0 = data.draw(st.floats(0.0, s_all[-1] - 1e-3))
    s1 = data.draw(st.floats(s0 + 1e-4, s_all[-1]))
    z0, z1 = data.draw(st.floats(-5, 5)), data.draw(st.floats(-5, 5))
    inside = (s_all > s0) & (s_all < s1)
    d = z0 + (z1 - z0) * (s_all[inside] - s0) / (s1 - s0) - z[inside]
    gouge, flt = chord_deviation(z, spacing, s0, z0, s1, z1)
    assert gouge == pytest.approx(max(0.0, -d.min(initial=0.0)), abs=1e-9)
    assert flt == pytest.approx(max(0.0, d.max(initial=0.0)), abs=1e-9)


def test_profile_features_match_numpy_interpolation():
    rng = np.random.default_rng(0)
    spacing = 0.05
    u = spacing * np.arange(147)
    z = np.sin(u) + 0.01 * rng.standard_normal(u.size)
    dists = np.array([0.25, 0.5, 1.0, 3.0, 9.0])
    tol = 0.01
    for s0 in (0.0, 2.0, 2.013, 7.0, u[-1]):
        z0 = float(np.interp(s0, u, z)) + 0.003
        out = np.empty(2 * dists.size)
        profile_features(z, spacing, s0, z0, dists, tol, 2.0, 4.0, out)
        d = np.minimum(dists, u[-1] - s0)
        knots_u = np.concatenate(([s0], u[u > s0]))
        knots_z = np.concatenate(([z0], z[u > s0]))
        zd = np.interp(s0 + d, knots_u, knots_z)
        zh = np.interp(s0 + d / 2, knots_u, knots_z)
        with np.errstate(invalid="ignore", divide="ignore"):
            slope = np.where(d > 0, np.clip((zd - z0) / d / 2.0, -1, 1), 0.0)
            sag = np.where(d > 0, np.tanh((zh - (z0 + zd) / 2) / (4 * tol)), 0.0)
        np.testing.assert_allclose(out, np.concatenate([slope, sag]), atol=1e-9)


# --- surfaces ------------------------------------------------------------------------------------


def test_random_surfaces_are_seeded_smooth_and_within_slope():
    spec = SurfaceSpec(size_mm=8.0, max_slope_deg=25.0)
    a = random_heights(np.random.default_rng(9), spec)
    b = random_heights(np.random.default_rng(9), spec)
    c = random_heights(np.random.default_rng(10), spec)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.shape == (spec.n_nodes, spec.n_nodes) == (81, 81)
    gy, gx = np.gradient(a, spec.spacing_mm)
    assert np.hypot(gx, gy).max() <= math.tan(math.radians(25.0)) + 1e-9
    assert isinstance(random_surface(np.random.default_rng(1), spec), ZMap)


def test_surface_curvature_follows_its_range():
    """One bump, no slope scaling: its peak curvature |A| / s^2 lies in the requested range."""
    spec = SurfaceSpec(size_mm=30.0, n_features=(1, 1), kinds=("bump",), feature_size_mm=(3.0, 3.0),
                       curvature_per_mm=(0.02, 0.04), max_slope_deg=89.0)
    checked = 0
    for seed in range(5):
        z = random_heights(np.random.default_rng(seed), spec) - spec.base_height_mm
        i, j = np.unravel_index(np.argmax(np.abs(z)), z.shape)
        if not (5 < i < z.shape[0] - 6 and 5 < j < z.shape[1] - 6):
            continue  # bump centred near the edge: its peak is not on the grid
        kappa = abs(z[i, j]) / 9.0
        assert 0.02 * 0.99 <= kappa <= 0.04 * 1.01
        # and the discrete curvature at the peak agrees: |z_xx| = |A| / s^2 at a Gaussian's centre
        z_xx = (z[i, j + 1] - 2 * z[i, j] + z[i, j - 1]) / spec.spacing_mm**2
        assert abs(z_xx) == pytest.approx(kappa, rel=0.02)
        checked += 1
    assert checked >= 3


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"size_mm": 0.1}, "size_mm"),
        ({"spacing_mm": 0.0}, "spacing_mm"),
        ({"n_features": (3, 2)}, "n_features"),
        ({"feature_size_mm": (2.0, -1.0)}, "feature_size_mm"),
        ({"curvature_per_mm": (0.0, 0.1)}, "curvature_per_mm"),
        ({"max_slope_deg": 90.0}, "max_slope_deg"),
        ({"kinds": ("bump", "spike")}, "kinds"),
        ({"base_height_mm": float("nan")}, "base_height_mm"),
        ({"n_features": (2.5, 3)}, "n_features"),
        ({"spacing_mm": "fine"}, "spacing_mm"),
        ({"size_mm": True}, "size_mm"),
        ({"max_slope_deg": "steep"}, "max_slope_deg"),
        ({"feature_size_mm": (1.0, float("inf"))}, "feature_size_mm"),
    ],
)
def test_bad_surface_spec_is_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        SurfaceSpec(**kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"step_fractions": (0.5, 0.25)}, "step_fractions"),
        ({"step_fractions": (0.5, 1.5)}, "step_fractions"),
        ({"step_fractions": ()}, "step_fractions"),
        ({"min_fraction": 1.0}, "min_fraction"),
        ({"min_fraction": 0.0}, "min_fraction"),
        ({"lookahead_fractions": (0.5, float("inf"))}, "lookahead_fractions"),
        ({"n_passes": 0}, "n_passes"),
        ({"n_passes": True}, "n_passes"),
        ({"continuous": "no"}, "continuous"),
        ({"sample_spacing_mm": -0.1}, "sample_spacing_mm"),
        ({"w_point": -1.0}, "w_point"),
        ({"excess_clip_tol": 0.0}, "excess_clip_tol"),
        ({"render_mode": "human"}, "render_mode"),
        ({"surfaces": []}, "surfaces"),
        ({"surface_spec": "big"}, "surface_spec"),
        ({"nozzle": "E3D"}, "nozzle"),
        ({"width_mm": 0.0}, "width"),
        ({"tol_mm": -1.0}, "tol"),
    ],
)
def test_bad_env_arguments_are_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        StepLengthEnv(**kwargs)


def test_step_outside_an_episode_is_refused():
    env = StepLengthEnv(surfaces=[plane()], n_passes=1)
    with pytest.raises(NozzlePathError, match="reset"):
        env.step(0)
    rollout(env, lambda e: 8, seed=0)
    with pytest.raises(NozzlePathError, match="reset"):
        env.step(8)
    env.reset(seed=0)
    env.step(8)


@pytest.mark.parametrize("action", [-1, 9, 2.7, np.array([3]), "4", None])
def test_bad_discrete_action_is_refused(action):
    """No silent wrap-around (-1 is not the longest rung), truncation (2.7) or IndexError."""
    env = StepLengthEnv(surfaces=[plane()], n_passes=1)
    env.reset(seed=0)
    with pytest.raises(ParameterError, match=r"action must be an integer in \[0, 8\]"):
        env.step(action)
    assert env.step(np.int64(8))[4]["advance_mm"] == pytest.approx(2.0)  # the episode goes on


@pytest.mark.parametrize("action", [np.array([np.nan], np.float32), np.array([0.1, 0.2], np.float32), "x"])
def test_bad_continuous_action_is_refused(action):
    """NaN is not silently the shortest step, nor a second component ignored."""
    env = StepLengthEnv(surfaces=[plane()], n_passes=1, continuous=True)
    env.reset(seed=0)
    with pytest.raises(ParameterError, match="action must be one finite number"):
        env.step(action)
    assert env.step(np.array([1.0], np.float32))[4]["advance_mm"] == pytest.approx(2.0)


def test_bad_surface_index_is_refused():
    env = StepLengthEnv(surfaces=[plane()])
    with pytest.raises(ParameterError, match="surface_index"):
        env.reset(options={"surface_index": 1})
    with pytest.raises(ParameterError, match=r"options must be among .*surface_index.*got \['surface_idx'\]"):
        env.reset(options={"surface_idx": 0})  # not silently ignored
    with pytest.raises(ParameterError, match="surface_index"):
        StepLengthEnv(surface_spec=SMALL).reset(options={"surface_index": 0})


# --- training smoke test -------------------------------------------------------------------------


def _load_script(name):
    spec = importlib.util.spec_from_file_location(name, os.path.join(REPO, "experiments", f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_training_default_folder_is_fresh(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    train = _load_script("train_step_length")
    now = time.strptime("2026-12-22 04:05:06", "%Y-%m-%d %H:%M:%S")
    first = train.fresh_log_folder(str(tmp_path), "ppo", 3, now)
    assert first == str(tmp_path / "ppo-seed3-20261222-040506")
    os.makedirs(first)
    second = train.fresh_log_folder(str(tmp_path), "ppo", 3, now)
    assert second == first + "-2" and not os.path.exists(second)
    os.makedirs(second)
    assert train.fresh_log_folder(str(tmp_path), "ppo", 3, now) == first + "-3"
    assert train.build_parser().parse_args([]).log_folder is None


def test_training_prints_progress_lines_when_not_a_terminal(tmp_path, capsys):
    """Under pytest stderr is no terminal: no bar, a line every --progress-every steps on stdout instead."""
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    train = _load_script("train_step_length")
    config = tmp_path / "tiny.yaml"
    config.write_text("ppo:\n  policy: MlpPolicy\n  n_steps: 64\n  batch_size: 32\n  n_epochs: 1\n  policy_kwargs:\n"
                      "    net_arch: [8]\nenv_kwargs:\n  surface_spec:\n    size_mm: 5.0\n")
    args = ["--config", str(config), "--n-timesteps", "128", "--n-envs", "1", "--seed", "0", "--eval-freq", "128",
            "--no-tensorboard"]
    assert train.main([*args, "--log-folder", str(tmp_path / "a"), "--progress-every", "32"]) == 0
    out, err = capsys.readouterr()
    lines = [line for line in out.splitlines() if line.startswith("step ")]
    assert [line.split(" (")[0] for line in lines] == ["step 32/128", "step 64/128", "step 96/128", "step 128/128"]
    assert "steps/s" in lines[-1] and "it/s" not in err  # no tqdm bar
    assert train.main([*args, "--log-folder", str(tmp_path / "b"), "--quiet"]) == 0
    assert "step " not in capsys.readouterr().out
    with pytest.raises(SystemExit, match="--progress-every must be >= 0"):
        train.main([*args, "--progress-every", "-1"])


@pytest.mark.parametrize("algo", ["ppo", "dqn"])
def test_training_smoke(tmp_path, algo):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    train = _load_script("train_step_length")
    out = tmp_path / algo
    config = tmp_path / "tiny.yaml"
    hyper = {"ppo": "n_steps: 64\n  batch_size: 32\n  n_epochs: 2",
             "dqn": "learning_starts: 64\n  buffer_size: 1000\n  batch_size: 32"}[algo]
    config.write_text(f"{algo}:\n  policy: MlpPolicy\n  {hyper}\n  policy_kwargs:\n    net_arch: [8]\n"
                      "env_kwargs:\n  surface_spec:\n    size_mm: 5.0\n")
    rc = train.main(["--algo", algo, "--config", str(config), "--n-timesteps", "256", "--n-envs", "1",
                     "--seed", "0", "--log-folder", str(out), "--eval-freq", "128", "--quiet"])
    assert rc == 0
    assert (out / "model.zip").exists() and (out / "config.yaml").exists() and (out / "command.txt").exists()
    assert (out / "evaluations.npz").exists()
    if importlib.util.find_spec("tensorboard") is not None:
        assert any((out / "runs").rglob("events.out.tfevents.*"))
    from stable_baselines3 import DQN, PPO

    model = {"ppo": PPO, "dqn": DQN}[algo].load(out / "model.zip")
    env = StepLengthEnv(surface_spec=SMALL)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(int(action))


def test_evaluation_runs_the_agents_training_environment():
    """evaluate_step_length builds its environments from the agents' env_kwargs, and refuses mixed or stale ones."""
    pytest.importorskip("stable_baselines3")
    yaml = pytest.importorskip("yaml")
    train, evaluate = _load_script("train_step_length"), _load_script("evaluate_step_length")
    env_id = envs.ENV_IDS[0]

    def config(kwargs):
        resolved = train.resolved_env_kwargs(env_id, train.env_kwargs_from_config(kwargs))
        return {"env_id": env_id, "env_kwargs": kwargs, "env_resolved": resolved}

    assert evaluate.training_env_kwargs([]) == {}
    tol = {"tol_mm": 0.02}
    assert evaluate.training_env_kwargs([("a", config(tol)), ("b", config(tol))]) == tol
    with pytest.raises(SystemExit, match="--model b trained with env_kwargs {}"):
        evaluate.training_env_kwargs([("a", config(tol)), ("b", config({}))])
    stale = config({})
    stale["env_resolved"] = {**stale["env_resolved"], "lambda_max_mm": 3.0}
    with pytest.raises(SystemExit, match="--model old: .*lambda_max_mm"):
        evaluate.training_env_kwargs([("old", stale)])
    # The committed agents trained on today's environment (arguments added since are not in their configs).
    runs = os.path.join(REPO, "experiments", "results", "step_length_runs")
    configs = []
    for run in sorted(os.listdir(runs)):
        with open(os.path.join(runs, run, "config.yaml"), encoding="utf-8") as fh:
            configs.append((run, yaml.safe_load(fh)))
    assert len(configs) >= 4 and evaluate.training_env_kwargs(configs) == {}


def test_config_env_kwargs_build_the_nozzle_and_the_surface_spec():
    """A config's env_kwargs may hold the mappings config.yaml records under env_resolved."""
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    train = _load_script("train_step_length")
    kwargs = train.env_kwargs_from_config({"nozzle": {"tip_diameter_mm": 0.4, "block_offset_mm": [0.0, 0.0]},
                                           "surface_spec": {"size_mm": 5.0, "n_features": [1, 2]}})
    env = StepLengthEnv(**kwargs)
    assert env.nozzle == Nozzle(tip_diameter_mm=0.4)
    assert env.surface_spec == SurfaceSpec(size_mm=5.0, n_features=(1, 2))


def test_training_that_fails_leaves_no_run_files(tmp_path, monkeypatch):
    """config.yaml, command.txt and model.zip are written together, once training has finished."""
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    train = _load_script("train_step_length")

    class Broken(train.PPO):
        def learn(self, *args, **kwargs):
            raise KeyboardInterrupt  # an interrupted run

    monkeypatch.setitem(train.ALGOS, "ppo", Broken)
    config = tmp_path / "tiny.yaml"
    config.write_text("ppo:\n  n_steps: 64\n  batch_size: 32\nenv_kwargs:\n  surface_spec:\n    size_mm: 5.0\n")
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        train.main(["--algo", "ppo", "--config", str(config), "--n-timesteps", "64", "--log-folder", str(out),
                    "--quiet", "--no-tensorboard"])
    assert not any((out / name).exists() for name in ("config.yaml", "command.txt", "model.zip"))
