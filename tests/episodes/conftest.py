"""Small hand-made navigability maps for the episode tests (MuJoCo world x, y in metres, 5 cm cells)."""

import numpy as np
import pytest

from mjsocial.asset.navmap import NavMap

RESOLUTION = 0.05


def _navmap(free: np.ndarray) -> NavMap:
    return NavMap(free=free, origin=(0.0, 0.0), resolution=RESOLUTION, robot_radius=0.25)


@pytest.fixture(scope="session")
def two_rooms() -> NavMap:
    """Two 4 x 4 m rooms side by side (x in [0, 8.2] m), joined by a 1 m door in the wall at x = 4 m."""
    free = np.zeros((84, 164), dtype=bool)
    free[2:-2, 2:-2] = True
    free[:, 80:84] = False          # wall, 0.2 m thick
    free[32:52, 80:84] = True       # door, y in [1.6, 2.6] m
    return _navmap(free)


@pytest.fixture(scope="session")
def l_corridor() -> NavMap:
    """An L-shaped corridor 1.4 m wide with 7 m legs along +x and +y, meeting at the origin corner."""
    free = np.zeros((144, 144), dtype=bool)
    free[2:30, 2:142] = True        # leg along +x
    free[2:142, 2:30] = True        # leg along +y
    return _navmap(free)


@pytest.fixture(scope="session")
def islands() -> NavMap:
    """A 6 x 4 m room and, apart from it, a 2 x 2 m room: two navigable components."""
    free = np.zeros((84, 184), dtype=bool)
    free[2:82, 2:122] = True
    free[2:42, 140:180] = True
    return _navmap(free)
