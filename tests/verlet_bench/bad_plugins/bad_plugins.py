"""verlet-bench plug-ins that are wrong on purpose, one way each (the entry points of this
folder's pyproject.toml; tests/verlet_bench/test_plugins.py)."""

from reference.engine import EngineBase


class NotAnEngine:
    """Called like an engine but no `EngineBase` subclass."""

    name = "not-an-engine"


class NeedsALicence(EngineBase):
    """An engine whose constructor fails, as one needing a licence server would."""

    def __init__(self) -> None:
        raise RuntimeError("no licence server")


def not_a_catalog_entry() -> None:
    """A function, where a scenario plug-in names an `experiments.scenarios.ScenarioType`."""
