"""The `verlet-bench` application: the command line (`cli`, one module per subcommand in
`commands`) and the pytest entry point (`pytest_plugin`).

The top layer: it may import `verlet`, `reference`, `experiments` and `reports`; nothing
imports it.
"""
