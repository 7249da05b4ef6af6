"""A work script, not a command of the project: run ``lila ARGS`` (a study) with the loop wrapped so that every
episode of the simulated person writes one JSON line to TRACE_OUT: the controller (``ctl``), the task, the seconds
it spent in each phase of its own plan, the phases in order (with the time each began), the grasps it tried, and,
the last time it was lining up for a grasp or going down to it, how far the tool was from the part (``off``, m;
``dz``, its height over it) and how far it was turned from the grip it wanted (``turn``, rad).

    TRACE_OUT=phases.jsonl python trace_person.py study --scene breakfast --users 10 --persons practised \\
        --workers 2 --method tool-hand:lila-tool=MODEL --out runs/traced

Episodes run in forked workers, which inherit the wrapped loop; practice is not traced."""
import collections
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
from lila_simuser.plan import rotation, turn_error  # noqa: E402

import lila_core  # noqa: E402
import lila_core.loop as L  # noqa: E402

OUT = os.environ.get("TRACE_OUT", "phases.jsonl")
STEP_S = 0.05  # the breakfast scene's control period
_step, _run = L.ControlLoop._step, L.ControlLoop.run


def step(self: L.ControlLoop, *args: object, **kwargs: object) -> object:
    result = _step(self, *args, **kwargs)
    person = self.device
    plan = getattr(person, "plan", None)
    if plan is None or getattr(person, "practising", False):
        return result
    trace = getattr(self, "_person_trace", None)
    if trace is None or trace["task"] != plan.sheet.task:
        trace = self._person_trace = {"ctl": type(self.controller).__name__, "task": plan.sheet.task,
                                      "phase_s": collections.Counter(), "path": []}
    trace["phase_s"][plan.phase] += STEP_S
    if not trace["path"] or trace["path"][-1][0] != plan.phase:
        trace["path"].append([plan.phase, round(lila_core.now(), 1)])
    if plan.phase in ("above", "down") and person.looks:
        look = person.looks[-1]  # what the person last saw, as it saw it
        part, _ = plan.part(look)
        trace.update(off=float(np.linalg.norm(np.asarray(look.tool[:3]) - part)), dz=float(look.tool[2] - part[2]),
                     turn=float(turn_error(rotation(look.tool[3:7]), plan.grip_orientation(look))))
    trace["tries"] = plan.tries
    return result


def run(self: L.ControlLoop, *args: object, **kwargs: object) -> dict:
    summary = _run(self, *args, **kwargs)
    trace = getattr(self, "_person_trace", None)
    if trace:
        trace["subtasks"] = summary.get("subtasks")
        trace["phase_s"] = {phase: round(s, 1) for phase, s in trace["phase_s"].items()}
        with open(OUT, "a") as f:
            f.write(json.dumps(trace) + "\n")
    return summary


L.ControlLoop._step, L.ControlLoop.run = step, run
from lila_core.cli.main import main  # noqa: E402

sys.exit(main(sys.argv[1:]))
