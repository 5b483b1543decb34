"""What every layer may use: the errors, collective (all-rank) error handling, Ctrl-C, strict JSON,
and the result directories a command may write or replace.
"""
