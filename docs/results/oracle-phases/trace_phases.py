"""A work script, not a command of the project: run ``lila ARGS`` (a study) with the loop wrapped so that every
episode of the oracle writes one JSON line to TRACE_OUT: the waypoint it was working toward at the end (``phase``
of ``n_goals``), whether the object was held, and where the object lies against its target.

    TRACE_OUT=usual.jsonl python trace_phases.py study --scene breakfast --method lila --users 10 \\
        --persons oracle --workers 2 --out runs/oracle-lila
    RANDOMIZE=0 TRACE_OUT=fixed.jsonl python trace_phases.py study ...   # every object at its usual place

Episodes run in forked workers, which inherit the wrapped loop (and the scene's changed default)."""
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
import lila_core  # noqa: E402
import lila_core.loop as L  # noqa: E402

if "RANDOMIZE" in os.environ:  # the breakfast scene's object placement noise, for every world built
    import lila_panda_bullet.config as C

    C.BreakfastConfig.model_fields["randomize"].default = float(os.environ["RANDOMIZE"])
    C.BreakfastConfig.model_rebuild(force=True)
OUT = os.environ.get("TRACE_OUT", "phases.jsonl")
_step, _run = L.ControlLoop._step, L.ControlLoop.run


def step(self: L.ControlLoop, *args: object, **kwargs: object) -> object:
    result = _step(self, *args, **kwargs)
    sc, dev = self.scene, self.device
    if sc is not None and sc.task and hasattr(dev, "phase"):  # the oracle keeps its waypoint's index
        task = sc.task
        name = sc._object(task)
        info = {"task": task, "t": round(lila_core.now(), 2), "phase": dev.phase, "n_goals": len(sc.subgoals(task)),
                "held": sc.holding(name), "gave_up": dev.gave_up, "tries": dev.tries}
        if task == "pick-banana":
            d = sc._local(sc._outline("banana"), "basket")
            info.update(placed=sc._contained("banana", "basket"), lo=d.min(0).round(3).tolist(),
                        hi=d.max(0).round(3).tolist())
        elif task in ("pick-fruit-basket", "pick-cereal"):
            d = sc._local(sc._outline(name), "tray")
            info.update(placed=sc._on_tray(name), upright=sc._upright(name), lo=d.min(0).round(3).tolist(),
                        hi=d.max(0).round(3).tolist())
        else:
            target = "bowl" if task == "pour-cereal" else "coffee"
            info.update(marbles=len(sc.marble_ids), in_cup=sc._in_cup(),
                        inside=sum(sc._inside(np.asarray(sc.sim.getBasePositionAndOrientation(m)[0]), target)
                                   for m in sc.marble_ids))
        self._trace = info
    return result


def run(self: L.ControlLoop, *args: object, **kwargs: object) -> dict:
    summary = _run(self, *args, **kwargs)
    if getattr(self, "_trace", None):
        self._trace["subtasks"] = summary.get("subtasks")
        with open(OUT, "a") as f:
            f.write(json.dumps(self._trace) + "\n")
    return summary


L.ControlLoop._step, L.ControlLoop.run = step, run
from lila_core.cli.main import main  # noqa: E402

sys.exit(main(sys.argv[1:]))
