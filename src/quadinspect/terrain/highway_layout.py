"""The highway cross-section of :mod:`quadinspect.terrain.highway`, laid out at 120 m (x in metres
west to east; every table scales with the site size)."""

DESIGN_SIZE = 120.0
"""Size (m) at which the cross-section below is laid out; other sizes scale it."""

# Cross-section profile at 120 m: (x m, z m) control points, linear between them. Two points at the
# same x (a hair apart) make an abrupt step.
_PROFILE = (
    (0.0, -0.3),
    (12.0, -0.8),
    (14.3, -1.93),
    (15.7, -1.93),
    (18.0, -0.8),
    (20.0, -0.8),
    (30.0, 2.2),
    (30.001, 2.4),
    (33.0, 2.4),
    (44.25, 2.625),
    (46.25, 2.625),
    (57.5, 2.4),
    (60.5, 2.4),
    (60.501, 2.2),
    (70.0, -0.3),
    (78.0, 0.0),
    (86.0, 1.5),
    (86.001, 1.75),
    (96.0, 3.0),
    (96.001, 3.3),
    (108.0, 5.0),
    (120.0, 5.1),
)
# Weight of the small-scale roughness by position (x m, weight): 0 on paving and under the guardrails
# (so the creep gap is constant), 0.25 on the median's grass strip.
_ROUGH_WEIGHT = (
    (0.0, 1.0),
    (11.0, 1.0),
    (12.5, 0.3),
    (17.5, 0.3),
    (19.0, 0.6),
    (21.0, 0.4),
    (29.9, 0.4),
    (29.95, 0.0),
    (44.7, 0.0),
    (44.9, 0.25),
    (45.6, 0.25),
    (45.8, 0.0),
    (60.55, 0.0),
    (60.6, 0.4),
    (69.0, 0.4),
    (71.0, 1.0),
    (77.0, 1.0),
    (79.0, 0.5),
    (107.0, 0.5),
    (110.0, 1.0),
    (120.0, 1.0),
)
# Weight of the large-scale undulation: natural ground only.
_UNDULATION_WEIGHT = (
    (0.0, 1.0),
    (10.0, 1.0),
    (12.0, 0.0),
    (70.0, 0.0),
    (72.0, 1.0),
    (78.0, 1.0),
    (80.0, 0.3),
    (106.0, 0.3),
    (110.0, 1.0),
    (120.0, 1.0),
)
# Strips (type, name, x0, x1) at 120 m, for the component list.
_STRIPS = (
    ("rough_ground", "west unpaved ground", 0.0, 12.0),
    ("drainage_ditch", "drainage ditch", 12.0, 18.0),
    ("rough_ground", "berm", 18.0, 20.0),
    ("embankment_slope", "west embankment slope", 20.0, 30.0),
    ("shoulder", "west shoulder", 30.0, 33.0),
    ("carriageway", "westbound carriageway", 33.0, 44.25),
    ("median", "central median", 44.25, 46.25),
    ("carriageway", "eastbound carriageway", 46.25, 57.5),
    ("shoulder", "east shoulder", 57.5, 60.5),
    ("embankment_slope", "east embankment slope", 60.5, 70.0),
    ("rough_ground", "east unpaved ground", 70.0, 78.0),
    ("cut_slope", "cut slope, lower terrace", 78.0, 86.0),
    ("cut_slope", "cut slope, middle terrace", 86.0, 96.0),
    ("cut_slope", "cut slope, upper terrace", 96.0, 108.0),
    ("rough_ground", "hilltop", 108.0, 120.0),
)
# Abrupt transitions (x at 120 m, name).
_STEPS = (
    (30.0, "west kerb step"),
    (60.5, "east kerb step"),
    (86.0, "lower terrace step"),
    (96.0, "upper terrace step"),
)
# Gutter channels (x0, x1 at 120 m) just inside each kerb: narrow gaps across the route's rows.
_GUTTERS = ((30.3, 30.6), (59.9, 60.2))
# Guardrail lines (x at 120 m): shoulder edges and both sides of the median.
_GUARDRAILS = (31.0, 44.5, 46.0, 59.5)
# Unpaved zones for rocks/vegetation (x0, x1 at 120 m) and the carriageway for fallen rocks.
_NATURAL = ((0.5, 11.5), (18.5, 29.5), (61.0, 77.5), (78.5, 119.5))
_CARRIAGEWAY = ((33.5, 44.0), (46.5, 57.0))
_PAVED = (30.0, 60.5)
