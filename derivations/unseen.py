"""The clearance a person who has not been seen for a while may have used up.

The safety stop and the brake limit of the policy act on the estimated
distance d. While detections arrive, the estimate follows the person and
``stop_margin`` covers its error. Between detections the filter coasts on the
last velocity estimate, and a person who starts to walk, or turns towards the
robot, while unseen (occluded, out of the frame, missed) closes on the robot
faster than the estimate says: after a standing person starts walking at 1.2
m/s during a dropout, a robot that drove on the coasting estimate for the
0.5 s the track stays usable came within 0.77 m of them while still driving
towards them.

Over the time a = track_age the person has not been seen, beyond the nominal
interval a_0 between detections (one or two camera frames, which the
estimate's own error covers), they can have come at most v_h a closer than
predicted, for any walker no faster than v_h relative to their estimated
velocity. The clearance the robot may use is therefore the worst case

    x_unseen = d - d_stop - v_h max(a - a_0, 0)             (``unseen_clearance``)

and the policy's brake limit (and the stopping speed under a deceleration
limit) act on it in place of d - d_stop. With a fresh track (a <= a_0) nothing
changes; the older the track, the earlier the robot stops closing; the speed
limit is a common factor of (v, omega) like the brake limit itself, so V_dot
<= 0 still holds.
"""

import sympy as sp

distance, d_stop, v_h = sp.symbols("d d_stop v_h", positive=True)
age, a0 = sp.symbols("a a_0", nonnegative=True)

#: The worst-case clearance of a person not seen for ``age`` seconds (d - d_stop for age <= a0).
unseen_clearance = distance - d_stop - v_h * sp.Max(age - a0, 0)


def fresh_identity():
    """unseen_clearance at age = a0 (a fresh track) minus d - d_stop: 0."""
    return sp.simplify(unseen_clearance.subs(age, a0) - (distance - d_stop))


def worst_case_identity():
    """For age > a0: d - d_stop minus how far a person at v_h relative to the estimate
    closes in the unseen time beyond a0, minus unseen_clearance: 0."""
    later = sp.Symbol("delta", positive=True)  # age = a0 + delta
    return sp.simplify(unseen_clearance.subs(age, a0 + later) - (distance - d_stop - v_h * later))
