"""The ``hypoflow`` command."""
