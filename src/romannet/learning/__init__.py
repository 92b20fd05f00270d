"""The learning maths of PAC-RoManNet: rewards (eq. 2-6), the robust loss, exploration (eq. 7-9) and replay.

Pure functions and small classes on numpy arrays and torch tensors; nothing here knows the simulator or the
networks.
"""
