"""Result files and pictures: ParaView fields and time series, the step log, renders on the mesh,
and the figures of the studies and element tests.
"""
