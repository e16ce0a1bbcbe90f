"""Where the package's data files are, in a source checkout and after a colcon install."""

from __future__ import annotations

from pathlib import Path

PACKAGE = "affordance_ros"
_SOURCE_ROOT = Path(__file__).resolve().parents[1]


def share_dir() -> Path:
    """
    Return the directory holding config/ and msg_defs/.

    The source tree if run from it, else the ament share.
    """
    if (_SOURCE_ROOT / "package.xml").is_file() and (_SOURCE_ROOT / "config").is_dir():
        return _SOURCE_ROOT
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(PACKAGE))


def config_path(name: str) -> Path:
    return share_dir() / "config" / name


def msg_def_path(name: str) -> Path:
    return share_dir() / "msg_defs" / name


def load_yaml(path) -> dict:
    import yaml

    with open(path, "r", encoding="utf-8") as fh:
        data = yaml.safe_load(fh) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level")
    return data


def deep_update(base: dict, over) -> dict:
    """Merge mapping ``over`` into ``base`` recursively (values copied); returns ``base``."""
    import copy
    from collections.abc import Mapping

    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(base.get(k), dict):
            deep_update(base[k], v)
        else:
            base[k] = copy.deepcopy(v)
    return base


def load_named_config(kind: str, name_or_path: str, known, overrides=None) -> dict:
    """
    ``config/<kind>_<name>.yaml`` for a known name, or any YAML path.

    then ``overrides`` merged in.
    """
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml"):
        cfg = load_yaml(p)
    elif name_or_path in known:
        cfg = load_yaml(config_path(f"{kind}_{name_or_path}.yaml"))
    else:
        raise ValueError(
            f"unknown {kind} {name_or_path!r}; expected one of {tuple(known)} or a YAML file"
        )
    return deep_update(cfg, overrides) if overrides else cfg
