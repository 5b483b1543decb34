"""What the commands compute from the layers below: a run with its checkpoints and result
directory, points tracked through it, the paper's study, the sweep, and convergence helpers.
"""
