"""The real rig of paper A: ODrive hand adapters (USB and ASCII serial) and their emulator, the UR arm, safety.

Everything here talks to hardware or pretends to; controllers stay pure and never import this package. The
optional drivers (pyserial, odrive, ur_rtde) are the `rig` extra, imported lazily where used.
"""
