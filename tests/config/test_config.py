"""Config groups: every YAML composes into the schema; a typo key, a wrong type or an impossible
value is rejected with a message naming the key, in Python (plain dicts here, composed overrides in
tests/config/test_validation.py) and on the command line, before any simulation (no result file written)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra.errors import MissingConfigException

from museum_lab import app
from museum_lab.config import compose, schema
from museum_lab.config.validate import ConfigError, to_schema

pytestmark = pytest.mark.xdist_group("test_config")  # one worker: `cli_rejections` (module scope) is made once

CONF = Path(compose.CONF_DIR)
GROUP_FILES = sorted(p.relative_to(CONF) for p in CONF.rglob("*.yaml") if p.parent != CONF)


def override_for(rel: Path) -> str:
    group, option = rel.parent.as_posix(), rel.stem
    return f"+{group}={option}" if group in ("experiment", "scenario") else f"{group}={option}"


@pytest.mark.parametrize("rel", GROUP_FILES, ids=str)
def test_every_group_option_composes_into_the_schema(compose_cfg, rel):
    try:
        # comm acts on shared memory's messages only (validate.py)
        cfg = compose_cfg(override_for(rel), *(["search_policy=shared"] if rel.parts[0] == "comm" else []))
    except MissingConfigException as e:
        if not str(e.missing_cfg_file).startswith("hydra/"):
            raise
        pytest.skip(f"needs the Hydra plugin providing {e.missing_cfg_file} (an optional extra)")
    c = to_schema(cfg)
    group = rel.parent.as_posix()
    if group in ("tracker", "search_policy", "policy", "comm"):
        assert getattr(c, group).name == rel.stem  # the option's own values, not the default's


def test_primary_config_composes_into_the_schema(compose_cfg):
    assert isinstance(to_schema(compose_cfg()), schema.MuseumConfig)


@pytest.mark.parametrize("cfg, key", [
    ({"world": {"sensro_range": 1.0}}, "world.sensro_range"),
    ({"world": {"robots": "three"}}, "world.robots"),
    ({"world": {"sensor_range": -0.5}}, "world.sensor_range"),
    ({"tracker": {"ro1": 0.35}}, "tracker.ro1"),  # breakpoints out of order
])
def test_to_schema_rejects_plain_dicts_naming_the_key(cfg, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        to_schema(cfg)


# Bad values rejected on the command line, with the key the message must name. (tests/test_validation.py
# holds the full table of bad inputs and more command lines: typos, group options and sweeps.)
CLI_BAD = {
    "wrong type": (["world.robots=three"], "world.robots"),
    "negative sensor range": (["world.sensor_range=-0.5"], "world.sensor_range"),
}


@pytest.fixture(scope="module")
def cli_rejections(finish_cli, start_cli, tmp_path_factory):
    """Both bad command lines at once (each is an interpreter start-up), each with its own outputs root."""
    root = tmp_path_factory.mktemp("cli_rejections")
    started = {case: (start_cli([*args, "steps=100", "episodes=1"], root / str(i)), root / str(i))
               for i, (case, (args, _)) in enumerate(sorted(CLI_BAD.items()))}
    return {case: (finish_cli(proc), out) for case, (proc, out) in started.items()}


@pytest.mark.parametrize("case", sorted(CLI_BAD))
def test_cli_rejects_bad_config_before_writing_anything(case, cli_rejections):
    done, outputs = cli_rejections[case]
    assert done.returncode != 0, done.stdout
    assert CLI_BAD[case][1] in done.stderr
    assert [p for p in outputs.rglob("*") if p.is_file()] == []



def test_a_config_already_of_the_schemas_keys_and_types_is_typed_without_the_merge(compose_cfg, monkeypatch):
    """Hydra's config.yaml of a job (as every reader of results reads it) and a typed composed
    config take the short way to the dataclass; anything else the merge, which converts, fills
    defaults and names errors. Both give the same config."""
    import copy

    import yaml
    from omegaconf import OmegaConf

    from museum_lab.config import validate

    def merged(d):
        return OmegaConf.to_object(OmegaConf.merge(validate._schema(), d))

    composed = compose_cfg("+experiment=museum")
    plain = yaml.safe_load(OmegaConf.to_yaml(composed))  # as a job's config.yaml holds it
    merges = []
    real = OmegaConf.merge
    monkeypatch.setattr(OmegaConf, "merge", lambda *a, **k: merges.append(a) or real(*a, **k))
    assert to_schema(plain) == to_schema(composed) == merged(plain) and len(merges) == 1  # the comparison's
    # An int for a float, a float list holding an int, a bool for an int, a missing key (its default).
    for path, value in [(("world", "size"), 5), (("world", "doors"), [[0, 1.5]]), (("world", "grid"), None),
                        (("seed",), True)]:
        d = copy.deepcopy(plain)
        node = d if len(path) == 1 else d[path[0]]
        if value is None:
            del node[path[-1]]
        else:
            node[path[-1]] = value
        merges.clear()
        try:
            assert to_schema(d) == merged(d), path
        except ConfigError:  # the merge refuses it: the short way must not have taken it
            pass
        assert merges, path


def _nodes(cfg, path="") -> list:
    """(key path, type, metadata, flags) of every node of a config, its root included."""
    from omegaconf import Container

    meta = cfg._metadata
    out = [(path, type(cfg).__name__, meta.ref_type, meta.object_type if isinstance(cfg, Container) else None,
            getattr(meta, "key_type", None), getattr(meta, "element_type", None), meta.optional,
            dict(meta.flags or {}), None if isinstance(cfg, Container) else cfg._value())]
    if isinstance(cfg, Container) and not cfg._is_none() and not cfg._is_missing():
        keys = cfg.keys() if hasattr(cfg, "keys") else range(len(cfg))
        for k in keys:
            out += _nodes(cfg._get_node(k), f"{path}.{k}")
    return out


@pytest.mark.parametrize("experiment", ["search_memory", "museum"])
def test_a_kept_config_copies_as_a_deep_copy_does_metadata_and_flags_included(experiment):
    """compose._copy (pickled) stands in for copy.deepcopy of loaded and composed configs: the same
    nodes with the same types, schema, flags and values, and nothing shared with the original."""
    import copy
    import pickle

    from omegaconf import open_dict

    with compose.session():
        master = compose.multirun_config([f"+experiment={experiment}"])
        job = compose.Sweep(master).config(compose.sweep_job_overrides(master)[0])
    for cfg in (master, job):
        kept = compose._copy(pickle.dumps(cfg))
        assert _nodes(kept) == _nodes(copy.deepcopy(cfg)) == _nodes(cfg)
        with open_dict(kept):
            kept.tracker.good_range, kept.hydra.job.name = 0.123, "changed"
        assert cfg.tracker.good_range != 0.123 and cfg.hydra.job.name != "changed"
