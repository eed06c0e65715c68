"""Scene constants of the paper's three scenes: the one place they are written down (metres, s).

Goal region at the top of the arena, obstacles crossing it from top to bottom, the vessel
starting at the bottom. Values from the paper's Section 4.2.1 unless marked as our reading.
"""

from __future__ import annotations

import math

ARENA_HALF_SIZE_M = 10.0
"""The arena is the square [-10, 10] m x [-10, 10] m; leaving it ends the episode as a failure
(our addition: the paper does not say what happens at its edges)."""

OBSTACLE_RADIUS_M = 0.5
"""Radius of each dynamic obstacle (m)."""
OBSTACLE_MAX_SPEED_M_S = 1.0
"""Largest speed of an obstacle (m/s); obstacles cruise at it."""
OBSTACLE_START_CENTRES_M = ((0.0, 6.0), (5.0, 5.0), (-5.0, 5.0))
"""Centres of the squares the three obstacles start in."""
OBSTACLE_END_CENTRES_M = ((0.0, -6.0), (-5.0, -5.0), (5.0, -5.0))
"""Centres of the squares the obstacles head for. The paper prints (5, 5) for the last, the
second start point; we read it as the mirror of the second end point so the paths cross."""
OBSTACLE_SQUARE_SIDE_M = 2.0
"""Side of the start and end squares (area 4 m^2)."""
OBSTACLE_PARKING_M = ((100.0, 100.0), (105.0, 100.0), (110.0, 100.0))
"""Where the obstacle bodies wait, far outside the arena, in the goal approaching scene."""

CRUISE_SPEED_M_S = 1.0
"""Speed the autopilot is asked to hold (m/s)."""
ACTION_COURSES_RAD = tuple(math.radians(d) for d in (0.0, 45.0, 90.0, 135.0, 180.0))
"""The five course commands (rad from +x, counter-clockwise), over the forward half plane."""

USV_START_X_M = (-2.0, 2.0)
"""Start x range of the vessel in the obstacle avoidance and main scenes."""
USV_START_Y_M = -8.0
"""Start y of the vessel in the obstacle avoidance and main scenes."""
AVOIDANCE_START_Y_REGION_M = (-8.0, -4.0)
"""Start y range of the vessel in the obstacle avoidance scene as the paper prints it
(Section 4.1 (1), "[-4 m, -8 m]"); the paper profile's reading (`scenes.Readings`)."""
GOAL_SCENE_START_X_M = (-6.0, 6.0)
"""Start x range of the vessel in the goal approaching scene."""
GOAL_SCENE_START_Y_M = (-8.0, 4.0)
"""Start y range of the vessel in the goal approaching scene."""
USV_START_HEADING_RAD = math.pi / 2
"""The vessel starts at rest, bow towards the goal region (north)."""

GOAL_SIZE_M = (5.0, 1.0)
"""Goal rectangle (width along x, height along y)."""
GOAL_CENTRE_Y_M = 8.0
"""y of the goal rectangle's centre."""
GOAL_CENTRE_X_M = (-5.0, 5.0)
"""Range of the goal centre's x."""

NEAR_MISS_MARGIN_M = 0.05
"""Near miss: centre distance within this margin beyond the sum of radii (1.0 < d < 1.05)."""

CONTROL_TIMESTEP_S = 0.2
"""Time between two decisions of the agent (s)."""
PHYSICS_TIMESTEP_S = 0.04
"""Physics substep in the scenes (s), 5 per control step; `simulate` defaults to the MJCF's
0.01 s. On a 30 s full-rudder turn the two differ by 0.13% of the path length (0.01 s and a
0.0025 s reference: 0.03%), a price worth the 2x faster environment step."""
TIME_LIMIT_S = 60.0
"""Episode time limit (s): a 17 m crossing takes 17 s at cruise speed, so a 20 m detour fits
with room to spare."""
MAX_CURRENT_M_S = 0.3
"""Largest current speed drawn per episode in the current variant (m/s)."""
NOISY_SENSOR_STD_M = 0.2
"""Standard deviation of obstacle position noise in the noisy variant (m)."""
WIND_SPEED_M_S = 5.0
"""Mean wind of the wind variant (m/s, 10-minute mean with NORSOK gusts), blowing east across
the northbound crossing: 7.1 m/s at the Otter's scale (Froude, x sqrt 2), Beaufort 4
("moderate breeze", 5.5-7.9 m/s)."""
STORM_WIND_SPEED_M_S = 7.0
"""Mean wind of the storm variant (m/s): 9.9 m/s at the Otter's scale, Beaufort 5 ("fresh
breeze", 8.0-10.7 m/s)."""
WEATHER_DIRECTION_RAD = 0.0
"""Where the variants' wind blows and their waves travel (rad, east: abeam of the crossing)."""
SEA_STATE_2 = (0.15, 2.96, 3.3)
"""JONSWAP (Hs m, w0 rad/s, gamma) of the waves variant: WMO sea state 2 ("smooth", Hs
0.1-0.5 m) at the Otter's scale, Hs 0.3 m, Tp 3.0 s, Froude-scaled by 2 to Hs 0.15 m,
Tp 2.12 s."""
SEA_STATE_3 = (0.375, 2.22, 3.3)
"""JONSWAP (Hs m, w0 rad/s, gamma) of the storm variant: WMO sea state 3 ("slight", Hs
0.5-1.25 m) at the Otter's scale, Hs 0.75 m, Tp 4.0 s, Froude-scaled by 2 to Hs 0.375 m,
Tp 2.83 s."""
WEATHER_COMPONENTS = 16
"""Gust harmonics and component waves each variant's episodes draw (frequencies jittered
within their bins: the record does not repeat within an episode)."""

OBSTACLE_ORCA_TIME_HORIZON_S = 2.0
"""ORCA time horizon among obstacles (s)."""
OBSTACLE_ORCA_NEIGHBOR_DIST_M = 6.0
"""ORCA neighbour distance among obstacles (m)."""
OBSTACLE_ORCA_SAFETY_MARGIN_M = 0.05
"""Extra radius ORCA keeps between obstacles so that discrete steps never let them touch (m)."""
ASTAR_GRID_RESOLUTION_M = 1.0
"""Cell size of the A* grid over the arena (m)."""
PATH_LOOKAHEAD_M = 1.5
"""Pure-pursuit look-ahead along an obstacle's A* path (m)."""
