"""Example plug-in rules for museum_lab: select them from YAML, no museum_lab edit needed.

    # conf/tracker/proportional.yaml
    defaults: [conditional]
    name: proportional
    impl: custom_rules:proportional_weight

    # conf/search_policy/recent.yaml
    defaults: [local]
    name: recent
    impl: custom_rules:recency_score

Run with this folder importable, e.g. `PYTHONPATH=examples python -m museum_lab tracker=proportional`.
Signatures: museum_lab/engine/plugins.py.
"""

import numba


@numba.njit
def proportional_weight(d, dmin, n_sensing, rule, ratio):
    """Share a target among its watchers in proportion to nearness: the nearest robot keeps
    weight 1, a robot twice as far gets 1/2 (instead of the paper's fixed reduction ratio)."""
    if n_sensing < 2 or d <= 0.0:
        return 1.0
    return dmin / d


@numba.njit
def recency_score(f1, f2, tau):
    """The paper's p = f1 * f2 / t, but what was seen fades with the square of its age, so a
    grid checked empty long ago is worth visiting again sooner (and a hot spot cools faster)."""
    return f1 * (f2 / tau) * (f2 / tau)
