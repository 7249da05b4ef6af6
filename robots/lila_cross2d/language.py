"""Phrasings for the cross tasks, written for this project: ``ANNOTATIONS`` label demonstrations, ``REQUESTS``
are what a person types at the console (held out from training)."""

ANNOTATIONS = {
    "up": ["go up", "move up to the top goal", "head to the top", "go to the point at the top",
           "move straight up", "go north", "reach the upper target", "drive upwards to the top end"],
    "down": ["go down", "move down to the bottom goal", "head to the bottom", "go to the point at the bottom",
             "move straight down", "go south", "reach the lower target", "drive downwards to the bottom end"],
    "left": ["go left", "move left to the left goal", "head to the left side", "go to the point on the left",
             "move straight left", "go west", "reach the left target", "drive leftwards to the left end"],
    "right": ["go right", "move right to the right goal", "head to the right side", "go to the point on the right",
              "move straight right", "go east", "reach the right target", "drive rightwards to the right end"],
}

REQUESTS = {
    "up": ["take me to the top one", "upwards please", "the top point", "top", "go to the top",
           "up to the top target please", "move upward", "top goal", "go upwards", "north please"],
    "down": ["take me to the bottom one", "downwards please", "the bottom point", "bottom", "go to the bottom",
             "down to the bottom target please", "move downward", "bottom goal", "go downwards", "south please"],
    "left": ["take me to the left one", "to the left please", "the left point", "left side", "go to the left",
             "over to the left target please", "move leftward", "left goal", "go leftwards", "west please"],
    "right": ["take me to the right one", "to the right please", "the right point", "right side", "go to the right",
              "over to the right target please", "move rightward", "right goal", "go rightwards", "east please"],
}
