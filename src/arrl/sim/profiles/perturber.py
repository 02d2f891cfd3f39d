"""A draw's physical axes written into a compiled ``MjModel`` (and the nominal model restored)."""

from __future__ import annotations

import mujoco
import numpy as np

from arrl.model.params import JOINT_NAMES
from arrl.sim.profiles.profile import ProfileDraw

_MODEL_FIELDS = ("body_mass", "body_inertia", "body_ipos", "body_sameframe", "geom_sameframe", "site_sameframe",
                 "dof_damping", "dof_frictionloss", "jnt_actfrcrange", "actuator_forcerange",
                 "geom_friction", "geom_solref")


class ModelPerturber:
    """Writes a :class:`ProfileDraw`'s physical axes into a compiled model, in place.

    Records the model's nominal values at construction; :meth:`apply` restores them, then
    scales masses and inertias (robot bodies 1..nbody-1), offsets the trunk's CoM, adds to
    the 12 joints' damping and dry friction, scales their torque limit (``jnt_actfrcrange``)
    and the PD actuators' stall-torque clip (``actuator_forcerange``), and sets the sliding
    friction and scales the contact time constant of the floor and of every robot geom that
    collides with it (MuJoCo combines a pair's friction by max and its solref by mean, so all
    of them are set; a geom of its own friction, a stick's, keeps its ratio to the floor's).
    Gains and sensor axes are not the model's business.

    ``body_subtreemass`` and the other constants derived from the inertias are recomputed by
    ``mj_setConst`` (``mj_forward`` does not), on a private ``MjData``.
    """

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self._data = mujoco.MjData(model)  # scratch for mj_setConst, never the simulator's
        self.n_bodies = model.nbody - 1
        self._trunk = model.body("trunk").id
        joints = np.array([model.joint(n).id for n in JOINT_NAMES])
        self._joints = joints
        self._dofs = model.jnt_dofadr[joints]
        self._actuators = np.array([model.actuator(n).id for n in JOINT_NAMES])
        floor = model.geom("floor").id
        collides = ((model.geom_contype & model.geom_conaffinity[floor]) != 0) | (
            (model.geom_conaffinity & model.geom_contype[floor]) != 0)
        robot = np.flatnonzero(collides & (model.geom_bodyid > 0))
        self.contact_geoms = np.concatenate([[floor], robot])
        # geoms of their own friction (StickParams.friction: they outrank the floor) keep their
        # share of the floor's under a friction draw
        own = robot[model.geom_priority[robot] > model.geom_priority[floor]]
        self._own_friction = own, model.geom_friction[own, 0] / model.geom_friction[floor, 0]
        self._trunk_geoms = np.flatnonzero(model.geom_bodyid == self._trunk)
        self._trunk_sites = np.flatnonzero(model.site_bodyid == self._trunk)
        self._nominal = {f: getattr(model, f).copy() for f in _MODEL_FIELDS}
        self._inertia_dirty = False
        self.draw = ProfileDraw.identity(self.n_bodies)

    def nominal(self, field: str) -> np.ndarray:
        """A copy of a recorded nominal model array (e.g. ``"body_mass"``)."""
        return self._nominal[field].copy()

    def restore(self) -> None:
        """Back to the nominal model, exactly."""
        self.apply(ProfileDraw.identity(self.n_bodies))

    def apply(self, draw: ProfileDraw) -> None:
        m, nom = self.model, self._nominal
        if draw.mass_scale.shape != (self.n_bodies,):
            raise ValueError(f"draw has {draw.mass_scale.shape[0]} body factors, the model {self.n_bodies} robot bodies")
        for f in _MODEL_FIELDS:
            getattr(m, f)[...] = nom[f]

        inertial = bool(np.any(draw.mass_scale != 1.0) or draw.com_offset.any())
        m.body_mass[1:] = nom["body_mass"][1:] * draw.mass_scale
        m.body_inertia[1:] = nom["body_inertia"][1:] * draw.mass_scale[:, None]
        if draw.com_offset.any():
            t = self._trunk
            m.body_ipos[t] = nom["body_ipos"][t] + draw.com_offset
            # MuJoCo's same-frame shortcuts would ignore a moved inertial frame
            if m.body_sameframe[t] == mujoco.mjtSameFrame.mjSAMEFRAME_BODY:
                m.body_sameframe[t] = mujoco.mjtSameFrame.mjSAMEFRAME_BODYROT
            inertia_frames = (mujoco.mjtSameFrame.mjSAMEFRAME_INERTIA, mujoco.mjtSameFrame.mjSAMEFRAME_INERTIAROT)
            for arr, ids in ((m.geom_sameframe, self._trunk_geoms), (m.site_sameframe, self._trunk_sites)):
                for i in ids:
                    if arr[i] in inertia_frames:
                        arr[i] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE

        dofs = self._dofs
        m.dof_damping[dofs] = np.maximum(nom["dof_damping"][dofs] + draw.joint_damping, 0.0)
        m.dof_frictionloss[dofs] = np.maximum(nom["dof_frictionloss"][dofs] + draw.joint_frictionloss, 0.0)
        m.jnt_actfrcrange[self._joints] = nom["jnt_actfrcrange"][self._joints] * draw.torque_scale[:, None]
        m.actuator_forcerange[self._actuators] = nom["actuator_forcerange"][self._actuators] * draw.torque_scale[:, None]

        geoms = self.contact_geoms
        if draw.ground_friction is not None:
            m.geom_friction[geoms, 0] = draw.ground_friction
            own, share = self._own_friction
            m.geom_friction[own, 0] = share * draw.ground_friction
        m.geom_solref[geoms, 0] = nom["geom_solref"][geoms, 0] * draw.contact_timeconst_scale

        if inertial or self._inertia_dirty:
            mujoco.mj_setConst(m, self._data)
        self._inertia_dirty = inertial
        self.draw = draw
