"""The studies a scene can ask for with ``study.kind``: the one list of them.

Adding a study touches its own module (which defines a :class:`~experiments.studies.study.Study`)
and this list (and the choices of ``study.kind`` in experiments.scene.schema, which a test
keeps equal to it).
"""

from __future__ import annotations

from experiments.calibration.study import CALIBRATION
from experiments.errors import SceneError
from experiments.run.simulate import SCENE
from experiments.studies.pareto.invalidation_study import INVALIDATION
from experiments.studies.pareto.study import PARETO
from experiments.studies.study import Study

__all__ = ["STUDIES", "study_kind"]

#: study.kind -> Study
STUDIES: dict[str, Study] = {s.kind: s for s in (SCENE, PARETO, CALIBRATION, INVALIDATION)}


def study_kind(kind: str) -> Study:
    """The Study of ``kind``; SceneError naming the known kinds otherwise."""
    try:
        return STUDIES[kind]
    except KeyError:
        raise SceneError(f"study.kind must be one of {', '.join(map(repr, STUDIES))}, "
                         f"got {kind!r}") from None
