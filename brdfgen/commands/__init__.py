"""One module per ``brdfgen`` subcommand, each with ``register(subparsers)``."""
