"""parse_selected_point on a table of real-looking replies."""

import pytest

from objnav_jax.models import FALLBACK_REASONS, parse_selected_point

CANDIDATES = [(120, 45), (30, 200), (300, 310)]
TOL = 20.0

CASES = [
    # (reply, expected index, expected reason)
    ("Selected Point: (120, 45) Reason: the value map is brightest there.", 0, "ok"),
    ("Selected Point:(30,200)Reason:near the bedroom", 1, "ok"),
    ("Selected Point :  ( 300 ,  310 )  Reason : open corridor", 2, "ok"),
    (
        "Reason: the sofa suggests a living room nearby. Selected Point: (31, 198)",
        1,
        "ok",
    ),  # reordered, snapped
    ("Selected Point: 120, 45 Reason: high value", 0, "ok"),  # no parentheses
    ("Selected Point: (120, 45 Reason: high value", 0, "ok"),  # missing closing parenthesis
    ("Selected Point: [299.6, 309.2]\nReason: ...", 2, "ok"),  # brackets, decimals
    ("selected_point = {x: 30, y: 200}", 1, "ok"),
    ("Selected Point: x=118 y=50", 0, "ok"),
    (
        "**Selected Point:** (30, 200)\n**Reason:** the bed is close to (120, 45).",
        1,
        "ok",
    ),  # markdown, several
    ("Selected Point: (30, 200) or (120, 45), both are good.", 1, "ok"),  # several points: the first
    ("I would go to (300, 310) because the kitchen is there.", 2, "ok"),  # no label: first pair
    ("Selected Point：（１２０，４５） 理由：価値が高い", 0, "ok"),  # full-width, non-ASCII
    ("Point sélectionné — Selected Point: (30, 200) Raison: près du lit", 1, "ok"),
    ("Selected Point: (5000, -40) Reason: outside the map", None, "off_candidates"),
    ("Selected Point: (60, 120) Reason: between two candidates", None, "off_candidates"),
    ("Selected Point: (x, y) Reason: [response]", None, "no_point"),
    ("The second frontier looks promising.", None, "no_point"),
    ("oor>-5353535353 refrigerator refrigeratorardrobe", None, "no_point"),  # tiny-model nonsense
    ("", None, "empty"),
    ("   \n\t ", None, "empty"),
    (None, None, "no_reply"),
]


@pytest.mark.parametrize("reply,index,reason", CASES)
def test_reply_table(reply, index, reason):
    result = parse_selected_point(reply, CANDIDATES, TOL)
    assert (result.index, result.reason) == (index, reason)
    assert reason == "ok" or reason in FALLBACK_REASONS


def test_point_is_kept_and_snapped_to_nearest():
    result = parse_selected_point("Selected Point: (31, 198)", CANDIDATES, TOL)
    assert result.point == (31.0, 198.0) and result.index == 1
    assert parse_selected_point("Selected Point: (31, 198)", CANDIDATES, 2.0).reason == "off_candidates"


def test_no_candidates():
    assert parse_selected_point("Selected Point: (1, 2)", [], TOL).reason == "no_candidates"
