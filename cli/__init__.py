"""The ``hierusd`` command line. Each subcommand is a module here with ``register`` and ``run``."""
