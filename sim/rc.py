"""RC pulse widths (µs), named once by meaning (DESIGN.md §3).

- the stick range: every stick value the stick path (``sim.sticks_to_command``)
  reads lies in [STICK_MIN_US, STICK_MAX_US], centre STICK_CENTRE_US; the
  throttle's low end is no thrust, the elevator's and rudder's centre no
  tilt and no tail thrust;
- neutral sticks: throttle low, elevator and rudder centred (main, tilt, tail);
- the valid frame range: a pulse width the RC link (and ``PUT
  /api/flight/sticks``) accepts; wider than the stick range so that trims and
  uncalibrated transmitters give frames, which calibration and the stick path
  then bring into the stick range.
"""

from __future__ import annotations

STICK_MIN_US = 1000
STICK_CENTRE_US = 1500
STICK_MAX_US = 2000
#: (main, tilt, tail): throttle low, elevator and rudder centred
NEUTRAL_STICKS_US: tuple[int, int, int] = (STICK_MIN_US, STICK_CENTRE_US, STICK_CENTRE_US)
FRAME_MIN_US = 800
FRAME_MAX_US = 2200
