"""What every layer may use: the errors, collective (all-rank) error handling, Ctrl-C, strict JSON,
the result directories a command may write or replace, and where the package comes from (its
checkout and version).
"""
