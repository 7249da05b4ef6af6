"""What is not a command is never taken as one: questions and negated requests are refused before retrieval,
a typed "stop" is STOP, and real requests (the release's crowd paraphrases, the scene's phrasings) still pass."""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import LILA_DATA, ROOT

from lila_core import Grounded, Grounding, InputFrame
from lila_core.speech import screen

# written for these tests; none is in the scene's phrasings or the release's annotations
QUESTIONS = ["how many calories are in a banana split", "is the coffee hot", "is the coffee hot?",
             "what is in the green bowl", "where did the banana go?", "why is the arm so slow",
             "does the basket have a handle", "are there marbles in the blue cup", "which cup is mine?",
             "who put the bowl there", "do you like cereal", "should the banana be in the basket?",
             "the coffee is ready?", "Is The Cup Empty", "Can you tell me if the coffee is hot?",
             "can you see the banana?", "could you check whether the cup is full", "tell me if the bowl is empty",
             "I wonder whether the cup is full"]
NEGATIONS = ["don't touch the banana", "do not pour the coffee", "never put the bowl on the tray",
             "leave the banana alone", "please don't move the basket", "I don't want the banana in the basket",
             "you shouldn't pour the cereal", "no banana today", "Don’t spill the marbles",
             "keep away from the coffee cup", "avoid the bowl", "not the banana",
             "pick up the cup, but don't pour it", "hands off the basket", "the banana should not go in the basket",
             "I really don't want the banana in the basket", "I'd rather you didn't touch the banana",
             "leave the banana where it is", "stay away from the banana", "keep the banana out of the basket",
             "forget the banana", "nevermind", "don't stop pouring"]
STOPS = ["stop", "stop!", "STOP", "stop the arm", "please stop", "Stop now.", "halt", "freeze",
         "stop pouring the coffee", "don't move", "emergency stop", "stop moving", "Hey, stop!", "Robot, stop",
         "Arm, stop!", "Ok, stop", "Wait, stop", "Please, stop", "No, stop!", "Robot, don't move!",
         "put the banana in the basket and stop", "can you stop?", "could you please stop", "I said stop",
         "you need to stop"]
REQUESTS = ["put the banana in the basket", "can you put the banana in the basket?",
            "could you pour me some coffee?", "would you mind moving the bowl to the tray",
            "please pour the marbles into the coffee cup", "I want the basket on the tray",
            "lower the arm until it can't go further, then close the gripper", "now put the bowl on the tray",
            "may I have my cereal bowl on the tray?", "banana in the basket please",
            "Hey robot, can you put the banana in the basket?", "Ok, could you pour the coffee?",
            "do you mind putting the banana in the basket?", "is it possible to put the banana in the basket?",
            "why don't you put the banana in the basket", "how about pouring the coffee",
            "pour the coffee, will you?", "put the banana in the basket, ok?", "shall we pour the coffee?",
            "put the banana in the basket, no rush", "pour the coffee, not too fast",
            "no wait, put the banana in the basket", "you don't have to hurry, pour the coffee"]


@pytest.mark.parametrize("text", QUESTIONS)
def test_questions_are_refused(text):
    assert screen(text).kind == "question" and "question, not a request" in screen(text).reason


@pytest.mark.parametrize("text", NEGATIONS)
def test_negated_requests_are_refused(text):
    assert screen(text).kind == "negated" and "should not do" in screen(text).reason


@pytest.mark.parametrize("text", STOPS)
def test_a_typed_stop_is_stop(text):
    assert screen(text).kind == "stop"


@pytest.mark.parametrize("text", REQUESTS)
def test_requests_pass(text):
    assert screen(text).kind == "request" and screen(text).reason is None


def _real_requests() -> list[str]:
    import sys

    sys.path.insert(0, str(ROOT / "robots"))
    from lila_panda_bullet.language import ANNOTATIONS
    from lila_panda_bullet.language import REQUESTS as HELD_OUT

    texts = [t for table in (ANNOTATIONS, HELD_OUT) for phrasings in table.values() for t in phrasings]
    for path in sorted(LILA_DATA.glob("*/*.jsonl")) if LILA_DATA.exists() else []:
        texts += [t for line in path.read_text().splitlines() for t in json.loads(line)["language"]]
    return texts


def test_real_requests_are_kept():
    """The screening costs no real request: none of the scene's 95 phrasings, and (with ../shared/lila-data)
    none of the release's 3,375 crowd paraphrases, is refused by it."""
    texts = _real_requests()
    refused = [t for t in texts if screen(t).kind != "request"]
    assert len(texts) >= 95 and refused == []


class Everything(Grounding):
    """Grounds every text to pick-banana, as a sentence embedding does "don't touch the banana"."""

    def __init__(self) -> None:
        self.asked: list[str] = []

    def ground(self, utterance):  # type: ignore[no-untyped-def]
        self.asked.append(utterance)
        return Grounded(utterance, "put the banana in the basket", np.zeros(4), "up", 0.69, True)


def test_the_grounding_is_never_asked_about_what_is_not_a_request():
    g = Everything()
    out = g.understand_many(["don't touch the banana", "put the banana in the basket", "is the coffee hot"])
    assert [r.kind for r in out] == ["negated", "request", "question"]
    assert [r.accepted for r in out] == [False, True, False] and g.asked == ["put the banana in the basket"]
    assert out[0].reason and out[0].task is None and out[0].embedding is None


def test_a_typed_stop_latches_stop_in_the_loop(tmp_path):
    from conftest import read_steps
    from test_loop import Scripted, loop

    lp, robot = loop(Scripted([InputFrame(axes=(1.0, 0.0))]), steps=40, folder=tmp_path)
    lp.grounding = Everything()
    typed = {10: "is the cup full?", 15: "stop the arm"}

    def observer(now: float) -> None:
        if lp.steps in typed:
            lp.submit_instruction(typed[lp.steps])
    lp.observers.append(observer)
    lp.run()
    steps = read_steps(tmp_path)
    stop = next(i for i, s in enumerate(steps) if "stop" in s["events"])
    assert stop == 15 and all("stop" in s["safety"] for s in steps[stop:])
    assert steps[12]["accepted"] is False and steps[12]["task"] is None  # the question was not taken as "up"
    assert lp.grounding.asked == []
