"""The parts behind ``python -m candere.tune``: trial list, result logging, progress, cost
model, Ray connection, storage checks and the experiment runner. Each module is small and
has one role; :mod:`candere.tune` is the command line over them."""
