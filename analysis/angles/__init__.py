"""Anatomical joint angles of the arm from markers (ISB, Wu et al. 2005) and their files (bpy-free).

- :mod:`.markersets`: which marker plays which anatomical role (known sets and user maps);
- :mod:`.markers`: units, gap filling and the zero-phase low-pass of the trajectories;
- :mod:`.frames`: the ISB segment frames and the glenohumeral centre;
- :mod:`.joint_angles`: the angles (ISB and throwing conventions), side detection, release;
- :mod:`.events`: foot plant from the force plates;
- :mod:`.files`: angles.csv / angles.json / angles.mot / the plot;
- :mod:`.targets`: :func:`load_targets` (angles.csv or C3D) and :func:`thesis_targets`.
"""

from .joint_angles import (CONVENTIONS, DOFS, ISB_DOFS, THROW_DOFS, JointAngles, compute,
                           from_c3d, from_recording)
from .markers import AngleWarning
from .targets import THESIS_SOURCES, Targets, load_targets, sagittal_flexion, thesis_targets
from .files import write_all

__all__ = ["CONVENTIONS", "DOFS", "ISB_DOFS", "THROW_DOFS", "JointAngles", "compute", "from_c3d",
           "from_recording", "AngleWarning", "THESIS_SOURCES", "Targets", "load_targets",
           "sagittal_flexion", "thesis_targets", "write_all"]
