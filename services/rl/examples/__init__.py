"""Runnable examples of the free-kick env (``python -m services.rl.examples.<name> --help``); each is
also run as a test on a few episodes (tests/rl/test_examples.py)."""
