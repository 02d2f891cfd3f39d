"""A toy robot: the Mini Cheetah with every length 1.2 times as long (inertias as length squared)."""

import dataclasses

from arrl.robots.mini_cheetah.params import PARAMS as MINI_CHEETAH

SCALE = 1.2


def _scaled(part):
    return dataclasses.replace(part, com=tuple(SCALE * c for c in part.com),
                               inertia=tuple(tuple(SCALE**2 * v for v in row) for row in part.inertia))


_m = MINI_CHEETAH
PARAMS = dataclasses.replace(
    _m, name="toy", body=_scaled(_m.body), body_size=tuple(SCALE * v for v in _m.body_size),
    abad_location=tuple(SCALE * v for v in _m.abad_location), abad_link=_scaled(_m.abad_link),
    hip_offset=SCALE * _m.hip_offset, thigh=_scaled(_m.thigh), thigh_length=SCALE * _m.thigh_length,
    shank=_scaled(_m.shank), shank_length=SCALE * _m.shank_length, foot_y_offset=SCALE * _m.foot_y_offset,
    foot_radius=SCALE * _m.foot_radius, knee_radius=SCALE * _m.knee_radius,
    stick=dataclasses.replace(_m.stick, length=SCALE * _m.stick.length, width=SCALE * _m.stick.width,
                              thickness=SCALE * _m.stick.thickness,
                              offset_below_knee=SCALE * _m.stick.offset_below_knee),
)
