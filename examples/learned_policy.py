"""A learned tracker for the museum problem: a linear policy over Eq.-2-like features, trained by the
cross-entropy method on the batched engine (museum_lab.engine.vector), numpy only.

Every robot's drive force is linear in one weight vector w (FEATURES, 27 weights) shared by all
robots, computed from the robot's own observation row (museum_lab/engine/observe.py) only:

    F = sum over listed targets s of  pull_s * u_s
        + w[goal_search] * g   (the robot senses no target)  or  w[goal_track] * g  (it senses some)
        + w[robots] * sum over listed robots r of (1 - d_r / sensor) * (-u_r)

u_s and u_r are unit vectors towards target s and robot r, g the unit vector towards the search
goal (GOAL_DX, GOAL_DY), and F is clipped to the spec's action limit. A target's pull is a learned
profile of its distance, piecewise linear between six knots at 0, 0.2, ..., 1.0 sensor ranges
(like Fig. 1a's attraction), one profile per sharing case read from SENSING and DMIN:

    alone_b    only this robot senses it (SENSING = 1);
    nearest_b  other robots sense it too, this robot is the nearest (D = DMIN);
    farther_b  another robot is nearer (D > DMIN: Eq. 2's reduced term);

plus, for the nearest listed target only, the `first_b` profile (what the conditional rule follows).
The robot term adds to the world's own robot repulsion, which an action does not replace.

The paper's weighted field is one point of this space (Fig. 1a's breakpoints at 0.1, 0.3 and
0.4 m are knots for the 0.5 m sensor: alone_b = nearest_b = Fig. 1a, farther_b = 0.1 x Fig. 1a,
goal_search = 1, the rest 0); the conditional rule's switch to the nearest target is not linear,
the `first` profile is what can stand in for it. Training (`cem`) starts from all-zero weights: a
Gaussian over the weight vector, each iteration scoring `population` samples (and the current
mean) by mean P on the same `museums` episodes of `steps` steps, all as one batch of museums, then
refitting the Gaussian to the best quarter. Iteration i uses the episodes of master seed `seed + i`
(seed 1000 by default); `evaluate` uses the paper's master seed 0, and refuses weights whose
training episodes include one of its own.

    python examples/learned_policy.py train [--iterations 50 --population 32 ...]  # -> learned_policy.npz
    python examples/learned_policy.py evaluate [--episodes 40 --steps 45000]       # vs the conditional rule

In a job: policy.impl=examples.learned_policy:make (the policy protocol's factory, from the
repository root).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from museum_lab.config.compose import CONF_DIR, load
from museum_lab.engine import kernel, vector
from museum_lab.engine.observe import ROBOT, SELF, TARGET
from museum_lab.model.params import M, episode_seed, pack

WEIGHTS = Path(__file__).with_suffix(".npz")
CONF = Path(CONF_DIR)
EXPERIMENT = "+experiment=tracking_algorithms"  # Fig. 4: 3 robots, 9 random targets, sensor 0.5 m
EVAL_SEED = 0  # the paper's episodes
BASIS = 6
FEATURES = tuple(f"{kind}_{b}" for kind in ("alone", "nearest", "farther", "first") for b in range(BASIS)) + (
    "goal_search", "goal_track", "robots")
GOAL_SEARCH, GOAL_TRACK, ROBOTS = (FEATURES.index(f) for f in ("goal_search", "goal_track", "robots"))
SIGMA0, SIGMA_FLOOR, ELITE = 1.0, 0.05, 0.25


def unit(dx: np.ndarray, dy: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(dx, dy) / d stacked on a last axis, 0 where d = 0."""
    safe = np.where(d > 0.0, d, 1.0)
    return np.where((d > 0.0)[..., None], np.stack([dx, dy], -1) / safe[..., None], 0.0)


def drive(obs: np.ndarray, layout, sensor: float, w: np.ndarray) -> np.ndarray:
    """Every robot's drive force (N, R, 2) under weights w (N, K), museum n's robots by w[n]:
    each listed target pulls along its unit vector by its profile at its distance, the profile of
    its sharing case plus, for the nearest, the `first` profile; then the goal and robot terms."""
    tr = layout.target_rows(obs)
    present, d = tr[..., TARGET.PRESENT] == 1.0, tr[..., TARGET.D]
    u = unit(tr[..., TARGET.DX], tr[..., TARGET.DY], d) * present[..., None]
    knots = np.linspace(0.0, sensor, BASIS)
    phi = np.maximum(0.0, 1.0 - np.abs(d[..., None] - knots) / knots[1])  # (N, R, T, BASIS)
    alone, farther = tr[..., TARGET.SENSING] == 1.0, d > tr[..., TARGET.DMIN]
    case = np.where(alone, 0, np.where(farther, 2, 1))  # alone, nearest, farther: FEATURES' order
    profiles = w[:, :4 * BASIS].reshape(len(w), 4, BASIS)
    each = np.matmul(phi.reshape(len(w), -1, BASIS), profiles.transpose(0, 2, 1)).reshape(phi.shape[:-1] + (4,))
    pull = np.take_along_axis(each, case[..., None], -1)[..., 0]
    pull[:, :, 0] += each[:, :, 0, 3]  # the nearest target's `first` profile
    force = (pull[..., None] * u).sum(axis=2)
    gdx, gdy = obs[..., SELF.GOAL_DX], obs[..., SELF.GOAL_DY]
    sensing = present[..., 0]
    force += unit(gdx, gdy, np.hypot(gdx, gdy)) * np.where(sensing, w[:, None, GOAL_TRACK],
                                                           w[:, None, GOAL_SEARCH])[..., None]
    rr = layout.robot_rows(obs)
    near = (rr[..., ROBOT.PRESENT] == 1.0) * np.maximum(0.0, 1.0 - rr[..., ROBOT.D] / sensor)
    away = -(unit(rr[..., ROBOT.DX], rr[..., ROBOT.DY], rr[..., ROBOT.D]) * near[..., None]).sum(axis=2)
    return force + w[:, None, ROBOTS, None] * away


def policy(spec: vector.PolicySpec, weights: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """act(obs (N, R, D)) -> drive forces (N, R, 2) under `weights`: one vector (K,) for every
    museum, or one per museum (N, K)."""
    if spec.layout.max_targets < 1:
        raise ValueError("env.max_targets: the learned policy needs at least the nearest target listed (>= 1)")
    w = np.asarray(weights, dtype=np.float64)
    sensor, limit = float(spec.config.world.sensor_range), spec.action_limit

    def act(obs: np.ndarray) -> np.ndarray:
        return np.clip(drive(obs, spec.layout, sensor, np.broadcast_to(w, (len(obs), len(FEATURES)))), -limit, limit)

    return act


def load_weights(path: Path = WEIGHTS) -> dict:
    with np.load(path) as f:
        saved = {k: f[k] for k in f.files}
    if tuple(saved["features"]) != FEATURES:
        raise ValueError(f"{path}: weights for features {list(saved['features'])}, this module has {list(FEATURES)}")
    return saved


def make(spec: vector.PolicySpec) -> Callable[[np.ndarray], np.ndarray]:
    """The policy protocol's factory: the committed weights (learned_policy.npz) as act."""
    return policy(spec, load_weights()["weights"])


def config(steps: int, tracker: str = "conditional"):
    """The Fig. 4 tracking setting; the tracker is the rule `evaluate` compares with (robots given
    an action do not use it)."""
    return load([EXPERIMENT, f"steps={steps}", f"tracker={tracker}", "progress=false"])


def seeds(master: int, n: int) -> list:
    return [episode_seed(master, k) for k in range(n)]


def iteration_seeds(seed: int, i: int, museums: int) -> list:
    """The episodes training iteration i scores on (i = iterations: the final score's)."""
    return seeds(seed + i, museums)


def scores(spec: vector.PolicySpec, weights: np.ndarray, episode_seeds: Sequence[int], threads: int) -> np.ndarray:
    """Mean P of each weight vector (C, K) over the same episodes, as one batch of C x episodes museums."""
    m = len(episode_seeds)
    out = vector.run_policy(spec, list(episode_seeds) * len(weights), policy(spec, np.repeat(weights, m, axis=0)),
                            threads)
    return out.metrics[:, M.P].reshape(len(weights), m).mean(axis=1)


def cem(spec: vector.PolicySpec, iterations: int, population: int, museums: int, seed: int, threads: int = 1,
        log: Callable[[str], None] = lambda line: None) -> np.ndarray:
    """The cross-entropy method over the weight vector (module docstring); returns the final mean."""
    rng = np.random.default_rng(seed)
    mean, sigma = np.zeros(len(FEATURES)), np.full(len(FEATURES), SIGMA0)
    n_elite = max(2, round(ELITE * population))
    for i in range(iterations):
        start = time.perf_counter()
        samples = mean + sigma * rng.standard_normal((population, len(FEATURES)))
        p = scores(spec, np.vstack([mean, samples]), iteration_seeds(seed, i, museums), threads)
        elite = samples[np.argsort(-p[1:], kind="stable")[:n_elite]]
        mean, sigma = elite.mean(axis=0), np.maximum(elite.std(axis=0), SIGMA_FLOOR)
        log(f"iteration {i + 1:3d}/{iterations}: P of the mean {p[0]:.3f}, best sample {p[1:].max():.3f}, "
            f"elite {np.sort(p[1:])[-n_elite:].mean():.3f}, sigma {sigma.mean():.3f} "
            f"({time.perf_counter() - start:.1f} s)")
    return mean


def train(a: argparse.Namespace) -> None:
    if a.seed <= EVAL_SEED < a.seed + a.iterations + 1:
        raise SystemExit(f"--seed: training master seeds {a.seed}..{a.seed + a.iterations} include the "
                         f"evaluation's {EVAL_SEED}")
    spec = vector.policy_spec(config(a.steps))
    start = time.perf_counter()
    w = cem(spec, a.iterations, a.population, a.museums, a.seed, a.threads, log=print)
    held_out = iteration_seeds(a.seed, a.iterations, a.final_museums)
    final = scores(spec, w[None], held_out, a.threads)[0]
    wall = time.perf_counter() - start
    print(f"final: P {final:.3f} on {a.final_museums} held-out training episodes (master seed "
          f"{a.seed + a.iterations}) of {a.steps} steps; {wall:.0f} s")
    trained = [s for i in range(a.iterations) for s in iteration_seeds(a.seed, i, a.museums)] + held_out
    np.savez(a.out, weights=w, features=np.array(FEATURES), train_seeds=np.array(trained, np.uint64), seed=a.seed,
             steps=a.steps, iterations=a.iterations, population=a.population, museums=a.museums, final_p=final,
             wall_s=wall)
    print(f"wrote {a.out}")


def evaluate(a: argparse.Namespace) -> None:
    from museum_lab.report.stats import mean_ci

    if not a.weights.exists():
        raise SystemExit(f"--weights: no file {a.weights} (the train command writes it)")
    saved = load_weights(a.weights)
    eval_seeds = seeds(EVAL_SEED, a.episodes)
    if set(saved["train_seeds"].tolist()) & set(eval_seeds):
        raise SystemExit(f"{a.weights}: trained on some of the evaluation's episodes (master seed {EVAL_SEED})")
    c = config(a.steps, a.tracker)
    spec, start = vector.policy_spec(c), time.perf_counter()
    learned = vector.run_policy(spec, eval_seeds, policy(spec, saved["weights"]), a.threads).metrics[:, M.P]
    p = pack(c)
    rule = np.array([kernel.run_episode(p, s)[0][M.P] for s in eval_seeds])
    rows = [("learned", learned), (f"{c.tracker.name} rule", rule), ("learned - rule (paired)", learned - rule)]
    print(f"P over the episodes 0..{a.episodes - 1} of master seed {EVAL_SEED}, {a.steps} steps each "
          f"({time.perf_counter() - start:.0f} s):")
    for name, v in rows:
        mean, half, n = mean_ci(v)
        print(f"  {name:24s} {mean:+.3f} ± {half:.3f} (95% t-interval, n = {n})")


def at_least(low: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        if int(text) < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, not {text}")
        return int(text)

    return parse


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="CEM over the weights; writes the npz")
    t.add_argument("--iterations", type=at_least(1), default=50)
    t.add_argument("--population", type=at_least(2), default=32, help="samples per iteration")
    t.add_argument("--museums", type=at_least(1), default=12, help="episodes each sample is scored on")
    t.add_argument("--steps", type=at_least(1), default=3000, help="steps per training episode")
    t.add_argument("--seed", type=int, default=1000, help="sampler seed and first training master seed")
    t.add_argument("--final-museums", type=at_least(1), default=32, help="episodes of the final score")
    t.add_argument("--out", type=Path, default=WEIGHTS)
    e = sub.add_parser("evaluate", help="P of the learned policy vs the conditional rule, paired by episode")
    e.add_argument("--episodes", type=at_least(2), default=40, help="at least 2, for the t-interval")
    e.add_argument("--steps", type=at_least(1), default=45000)
    e.add_argument("--weights", type=Path, default=WEIGHTS)
    e.add_argument("--tracker", default="conditional", help="the configured rule to compare with (conf/tracker)",
                   choices=sorted(p.stem for p in (CONF / "tracker").glob("*.yaml")))
    for p in (t, e):
        p.add_argument("--threads", type=at_least(1), default=2)
    a = ap.parse_args(argv)
    (train if a.command == "train" else evaluate)(a)


if __name__ == "__main__":
    main()
