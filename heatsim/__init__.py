"""heatsim: the heat-conduction-analogy surface deformation model (Zhong et al., ICRA 2005)."""

from heatsim.errors import *  # noqa: F403
