"""The `verlet-bench` application: the command line (`cli`, one module per subcommand in
`commands`), the pytest entry point (`pytest_plugin`) and the Python API for results folders
(`results`: ``open_results(path)``).

The top layer: it may import `verlet`, `reference`, `experiments` and `reports`; nothing
imports it.
"""

from __future__ import annotations

from typing import Any

__all__ = ["open_results"]


def __getattr__(name: str) -> Any:  # imported on first use: `verlet-bench --help` stays fast
    if name == "open_results":
        from verlet_bench.results import open_results

        return open_results
    raise AttributeError(f"module 'verlet_bench' has no attribute {name!r}")
