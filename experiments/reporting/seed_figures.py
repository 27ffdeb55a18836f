"""The seed's published figures that more than one experiment kind measures, written once.

Each kind still declares its own ``Target`` (its quantity in its own words) in
``kinds/<kind>/targets.py``; the published number comes from here.
"""

from __future__ import annotations

__all__ = ["TORQUE_ERROR_PCT"]

#: the torque reconstruction error the seed's static CMEs stay below, in % of the maximum
#: static torque of the DOF (Fig. 3-3; docs/spec.md 2.5): the static sweep and the
#: movement CMEs both measure it
TORQUE_ERROR_PCT = 0.15
