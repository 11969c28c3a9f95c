"""The catheter's TF tree for one configuration (no rclpy).

kinematics_node publishes it on ``/tf`` with every ``catheter_state``, for
the measured configuration::

    catheter_base
      -> catheter_insertion        (only with an insertion stage: the stage
                                    position along catheter_base +z)
        -> catheter_segment_1_tip  (segment 1's tip frame)
          -> ...
            -> catheter_segment_N_tip
              -> catheter_tip      (the operator's tip frame: model.tip_pose)

Each link is the pose of the child in the parent (REP 103: right-handed,
metres; the parent is the fixed side), taken from the model's own frames
(``CatheterModel.forward_kinematics``): segment k's link is
``inv(frames[k-1]) @ frames[k] = rot_z(offset_k) @ T_k``, where the offset
turn puts the segment's base frame at the previous tip (how the tendons are
routed). ``catheter_segment_k_tip`` is the frame in which segment k's
bending vector (u_k, v_k) of catheter_state is measured. The last link turns
the last tip frame back by the sum of the offsets (see
``CatheterModel.tip_pose``), so composing the chain gives exactly
``tip_pose_measured`` of catheter_state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catheter_common.names import FRAME_BASE, FRAME_INSERTION, FRAME_TIP, segment_tip_frame

from .model import CatheterModel, quaternion_from_rotation, rot_z

__all__ = ['FrameLink', 'FrameTree', 'frame_chain']


@dataclass(frozen=True)
class FrameLink:
    """One edge of the TF tree: the pose of ``child`` in ``parent``."""

    parent: str
    child: str
    transform: np.ndarray      # 4x4 homogeneous, child in parent (m)
    translation: tuple         # (x, y, z), m, the child's origin in parent
    rotation: tuple            # unit quaternion (x, y, z, w), w >= 0: child's axes in parent


class FrameTree:
    """The links of one robot description, with or without an insertion stage.

    Build it once per model (it fixes the frame names and the constant
    transforms); ``links(q, insertion)`` then gives the chain of a
    configuration.
    """

    def __init__(self, model: CatheterModel, has_stage: bool = False):
        self.model = model
        self.has_stage = bool(has_stage)
        n = model.n_segments
        tips = [segment_tip_frame(k + 1) for k in range(n)]
        first_parent = FRAME_INSERTION if self.has_stage else FRAME_BASE
        #: (parent, child) of every link, base to tip
        self.edges = ([(FRAME_BASE, FRAME_INSERTION)] if self.has_stage else []) + \
            list(zip([first_parent] + tips[:-1], tips)) + [(tips[-1], FRAME_TIP)]
        self._offset_rotations = [rot_z(float(o)) for o in model.offsets]
        # catheter_tip in the last segment's tip frame: constant
        self._tip_link = rot_z(-float(np.sum(model.offsets)))
        self._tip_rotation = quaternion_from_rotation(self._tip_link[:3, :3])

    def transforms(self, q, insertion: float = 0.0) -> list[np.ndarray]:
        """The 4x4 transform of every link, in the order of ``edges``.

        ``q``: the configuration (rad, (u_1, v_1, ...)); ``insertion``: the
        stage position, m along catheter_base +z. Without a stage, a non-zero
        insertion goes into the first segment's link, so that the chain still
        composes to ``tip_pose(q, insertion)``.
        """
        q = self.model.check_configuration(q)
        segments = self.model.segment_transforms(q)
        out = []
        if self.has_stage:
            out.append(_translation_z(insertion))
        for k in range(self.model.n_segments):
            out.append(self._offset_rotations[k] @ segments[k])
        if not self.has_stage and insertion != 0.0:
            out[0] = _translation_z(insertion) @ out[0]
        out.append(self._tip_link.copy())  # a caller may change what it gets
        return out

    def links(self, q, insertion: float = 0.0) -> list[FrameLink]:
        """The chain of configuration ``q`` at ``insertion`` (m), base to tip."""
        transforms = self.transforms(q, insertion)
        last = len(transforms) - 1
        return [FrameLink(parent, child, T, tuple(T[:3, 3].tolist()),
                          self._tip_rotation if i == last else quaternion_from_rotation(T[:3, :3]))
                for i, ((parent, child), T) in enumerate(zip(self.edges, transforms))]


def frame_chain(model: CatheterModel, q, insertion: float = 0.0, has_stage: bool = False) -> list[FrameLink]:
    """The chain of ``q`` at ``insertion`` (m): ``FrameTree(model, has_stage).links(q, insertion)``."""
    return FrameTree(model, has_stage).links(q, insertion)


def _translation_z(distance: float) -> np.ndarray:
    """Homogeneous 4x4 translation by ``distance`` m along z."""
    T = np.eye(4)
    T[2, 3] = float(distance)
    return T
