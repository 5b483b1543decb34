"""Load steps in time (Eq. 13): the state at quadrature points, the frames, the driver, checkpoints
and material points carried by the increment field.
"""
